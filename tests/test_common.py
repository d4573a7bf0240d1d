"""scikit-learn's own conformance checks on every estimator skgranular exports.

Estimators are found by discovery, so a new public estimator is checked without
editing this file.  No check is switched off: there are no expected failures.
"""

import inspect

from sklearn.base import BaseEstimator
from sklearn.utils.estimator_checks import parametrize_with_checks

import skgranular

EXPECTED_FAILURES: dict[str, dict[str, str]] = {}


def _discover():
    found = []
    for name in skgranular.__all__:
        obj = getattr(skgranular, name)
        if inspect.isclass(obj) and issubclass(obj, BaseEstimator):
            found.append(obj())
    return found


ESTIMATORS = _discover()


def test_discovery_finds_the_public_estimators():
    names = {type(e).__name__ for e in ESTIMATORS}
    assert {
        "EulerianStencilTransformer",
        "LagrangianStencilTransformer",
        "MultiquadricRBFRegressor",
    } <= names


@parametrize_with_checks(
    ESTIMATORS,
    expected_failed_checks=lambda est: EXPECTED_FAILURES.get(type(est).__name__, {}),
)
def test_sklearn_compatible_estimator(estimator, check):
    check(estimator)
