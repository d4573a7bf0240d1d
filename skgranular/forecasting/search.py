"""Searches whose candidates fail: a refit rule that says so.

In a :class:`~sklearn.model_selection.GridSearchCV` over forecasters, a candidate
whose rollout fails in a fold is charged
:data:`~skgranular.metrics.FAILED_ROLLOUT_ERROR` there, so it ranks below every
candidate that works.  When *every* candidate fails somewhere, the ranking among
them says little, and scikit-learn's ``best_params_`` would be whichever of them the
charges happen to favour.  Pass :func:`refit_working` as ``refit=``: it picks the best
candidate that never failed, and when there is none it warns
(:class:`FailedSearchWarning`, naming how many folds each failed) and picks the one
that failed in the fewest folds, the best mean score breaking ties.

Examples
--------
>>> import numpy as np
>>> from skgranular.forecasting.search import refit_working
>>> results = {"mean_test_score": np.array([-0.02, -0.01, -500.0]),
...            "split0_test_score": np.array([-0.02, -0.01, -0.02]),
...            "split1_test_score": np.array([-0.02, -0.01, -999.98])}
>>> int(refit_working(results))   # the best of the candidates that never failed
1
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

from skgranular.exceptions import FailedSearchWarning, warn
from skgranular.metrics import FAILED_ROLLOUT_ERROR

__all__ = ["FAILED_FOLD_SCORE", "failed_folds", "refit_working"]

#: A fold's score at or below this counts as a failed rollout: real RMSE/h0 values
#: stay below 2 (the height guard), and one failed configuration in a fold of up to 100
#: is charged at least ``FAILED_ROLLOUT_ERROR / 100 = 10``.
FAILED_FOLD_SCORE = -FAILED_ROLLOUT_ERROR / 100


def _candidates(count) -> str:
    """``"1 candidate"``, ``"3 candidates"`` (a count that is not a number as it is)."""
    return f"{count} candidate" if count == 1 else f"{count} candidates"


def _check_results(cv_results, name: str = "cv_results") -> Mapping:
    """A search's ``cv_results_``, or a one-line error naming the argument and the value."""
    if not isinstance(cv_results, Mapping):
        shown = " ".join(repr(cv_results).split())
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        hint = ""
        if hasattr(cv_results, "fit"):
            hint = "; pass the search's cv_results_, not the search"
        raise TypeError(
            f"{name} must be a search's cv_results_ (a dict of arrays), got {shown} "
            f"({type(cv_results).__name__}){hint}."
        )
    if len(cv_results) == 0:
        raise ValueError(f"{name} must hold a search's results, got an empty dict {{}}.")
    return cv_results


def _column(cv_results: Mapping, key: str, like: str | None = None) -> np.ndarray:
    """``cv_results[key]`` as a 1-D float array of one number per candidate, as many as
    ``cv_results[like]`` holds, or a one-line error naming the key and what it holds."""
    value = cv_results[key]
    try:
        column = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        shown = " ".join(repr(value).split())[:80]
        raise ValueError(
            f"cv_results[{key!r}] must hold one number per candidate, got {shown}."
        ) from None
    if column.ndim != 1 or column.size == 0:
        shape = "x".join(map(str, column.shape)) if column.ndim else "a scalar"
        raise ValueError(
            f"cv_results[{key!r}] must hold one number per candidate, got an array of "
            f"shape {shape}."
        )
    if like is not None and column.size != len(cv_results[like]):
        raise ValueError(
            f"cv_results[{key!r}] holds {_candidates(column.size)} and cv_results[{like!r}] "
            f"{len(cv_results[like])}: the columns of one search's results disagree."
        )
    return column


def _metric(cv_results: dict) -> str:
    if "mean_test_score" in cv_results:
        return "score"
    for candidate in ("rmse", "rmse_scorer"):
        if f"mean_test_{candidate}" in cv_results:
            return candidate
    keys = [k for k in cv_results if isinstance(k, str)]
    names = sorted(k[len("mean_test_") :] for k in keys if k.startswith("mean_test_"))
    if len(names) == 1:
        return names[0]
    if not names:
        shown = ", ".join(map(repr, list(cv_results)[:8])) + (", ..." if len(keys) > 8 else "")
        raise ValueError(
            "refit_working needs one score to rank by: cv_results_ holds no mean_test_<metric> "
            f"column (it holds {shown})."
        )
    raise ValueError(
        "refit_working needs one score to rank by: cv_results_ holds mean_test_score, "
        f"mean_test_rmse or a single metric, got the metrics {names}."
    )


def failed_folds(cv_results: dict) -> np.ndarray:
    """Number of folds in which each candidate's rollout failed.

    Read from the ``failed_rollouts`` columns of :func:`skgranular.metrics.search_scorer`
    when present, else from fold scores at or below :data:`FAILED_FOLD_SCORE`.

    Parameters
    ----------
    cv_results : dict
        A search's ``cv_results_``, with ``split<k>_test_failed_rollouts`` columns or
        the per-fold scores of its metric (``split<k>_test_score``, or of ``"rmse"``).

    Returns
    -------
    ndarray of int of shape (n_candidates,)
        NaN scores count as failed.

    Raises
    ------
    ValueError
        If ``cv_results`` holds no per-fold scores.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.search import failed_folds
    >>> failed_folds({"mean_test_score": np.array([-0.1, -500.0]),
    ...               "split0_test_score": np.array([-0.1, -1000.0]),
    ...               "split1_test_score": np.array([-0.1, -0.1])}).tolist()
    [0, 1]
    """
    cv_results = _check_results(cv_results)
    keys = [k for k in cv_results if isinstance(k, str)]
    splits = sorted(
        (k for k in keys if re.fullmatch(r"split\d+_test_failed_rollouts", k)),
        key=lambda k: int(k[5 : k.index("_")]),
    )
    if not splits:
        metric = _metric(cv_results)
        splits = [k for k in keys if re.fullmatch(rf"split\d+_test_{re.escape(metric)}", k)]
        if not splits:
            raise ValueError(f"cv_results_ holds no per-fold scores split<k>_test_{metric}.")
    _column(cv_results, splits[0])
    columns = np.column_stack([_column(cv_results, k, splits[0]) for k in splits])
    if splits[0].endswith("_failed_rollouts"):
        # NaN (a fit that raised, scored with error_score=nan) counts as failed
        return (~(columns <= 0)).sum(axis=1)
    return (~(columns > FAILED_FOLD_SCORE)).sum(axis=1)  # NaN counts as failed


def refit_working(cv_results: dict) -> int:
    """``refit=`` rule: the best candidate whose rollouts never failed.

    Parameters
    ----------
    cv_results : dict
        A search's ``cv_results_`` (scikit-learn passes it).

    Returns
    -------
    int
        The index of the chosen candidate (``best_index_``).

    Raises
    ------
    TypeError
        When ``cv_results`` is not a dict (None, a list, the search itself).
    ValueError
        When it is empty, holds no score to rank by, or its columns disagree (other
        numbers of candidates, or entries that are not numbers); the message names the
        column.

    Warns
    -----
    FailedSearchWarning
        When every candidate failed in some fold; the one with the fewest failed folds
        (then the best mean score) is chosen, and the message says how many.

    Examples
    --------
    >>> import warnings
    >>> import numpy as np
    >>> from skgranular.forecasting.search import FailedSearchWarning, refit_working
    >>> results = {"mean_test_score": np.array([-500.0, -334.0]),
    ...            "split0_test_score": np.array([-1000.0, -1000.0]),
    ...            "split1_test_score": np.array([-0.02, -1.0]),
    ...            "split2_test_score": np.array([-1000.0, -1.0])}
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     best = refit_working(results)
    >>> int(best), caught[0].category is FailedSearchWarning
    (1, True)
    """
    failed = failed_folds(cv_results)
    mean = _column(cv_results, f"mean_test_{_metric(cv_results)}")
    if mean.size != failed.size:
        raise ValueError(
            f"cv_results[{f'mean_test_{_metric(cv_results)}'!r}] holds {_candidates(mean.size)} "
            f"and its per-fold columns {failed.size}: the columns of one search's results "
            "disagree."
        )
    mean = np.where(np.isfinite(mean), mean, -np.inf)
    params = cv_results.get("params")
    if params is not None and (isinstance(params, (str, bytes)) or len(params) != failed.size):
        count = len(params) if hasattr(params, "__len__") else type(params).__name__
        raise ValueError(
            f"cv_results['params'] holds {_candidates(count)} and the scores {failed.size}: "
            "the columns of one search's results disagree."
        )
    fewest = int(failed.min())
    # lexicographic: fewest failed folds first, then the best mean score
    candidates = np.flatnonzero(failed == fewest)
    best = int(candidates[np.argmax(mean[candidates])])
    if fewest > 0:
        named = f" ({params[best]})" if params is not None else ""
        warn(
            f"every one of the {failed.size} candidates of the search had a rollout fail in "
            f"at least {fewest} fold(s), so no candidate is known to work; chose candidate "
            f"{best}{named}, which failed in the fewest folds ({fewest}). Widen the grid "
            "(smaller dt, a larger radius, the conservative framework) before trusting it.",
            FailedSearchWarning,
        )
    return best
