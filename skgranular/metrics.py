"""Errors of a forecast collapse against a solved one, and scorers for ``scoring=``.

All errors are in the scaled units of eq. 3, where the initial column height
``h0`` is one, so an error is already relative to ``h0``.  Both trajectories are
compared on the forecast's grid: the reference is remapped onto it (conservative
cell averages) and sampled at its times; after the reference has come to rest
its last profile stands for all later times.
"""

from __future__ import annotations

import numpy as np

from ._resample import remap_profiles
from .trajectory import CollapseTrajectory

__all__ = [
    "final_profile_error",
    "final_profile_scorer",
    "mass_drift",
    "mass_drift_scorer",
    "rollout_rmse",
    "rmse_scorer",
    "runout_error",
    "runout_scorer",
    "score_forecasts",
]


def _reference_on(pred: CollapseTrajectory, truth: CollapseTrajectory) -> np.ndarray:
    """Heights of ``truth`` on the grid and at the times of ``pred``."""
    idx = np.searchsorted(truth.t, pred.t - 1e-9 * max(1.0, float(pred.t[-1])), side="left")
    idx = np.minimum(idx, truth.n_times - 1)
    h, _ = remap_profiles(truth.x, truth.h[idx], truth.u[idx], pred.dx, pred.x.size)
    return h


def rollout_rmse(truth: CollapseTrajectory, pred: CollapseTrajectory) -> float:
    """Root-mean-square error of heights over the whole process (paper eq. 18), over h0.

    The sum runs over every step after the initial one and over the points of the
    footprint: the points wet at some time in either trajectory, so the dry
    margin of the domain does not dilute the error.

    Parameters
    ----------
    truth : CollapseTrajectory
        The reference, e.g. from :func:`~skgranular.simulate_collapse`.
    pred : CollapseTrajectory
        The forecast.

    Returns
    -------
    float

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import rollout_rmse
    >>> traj = simulate_collapse(column_width=0.5, dx=0.02)
    >>> rollout_rmse(traj, traj)
    0.0
    """
    ref = _reference_on(pred, truth)
    footprint = (ref > 0).any(axis=0) | (pred.h > 0).any(axis=0)
    diff = (pred.h[1:] - ref[1:])[:, footprint]
    return float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0


def final_profile_error(truth: CollapseTrajectory, pred: CollapseTrajectory) -> float:
    """RMS error of the final height profile over the footprint, over h0.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import final_profile_error
    >>> fine, coarse = (simulate_collapse(column_width=0.5, dx=d) for d in (0.01, 0.02))
    >>> bool(final_profile_error(fine, fine) == 0.0 < final_profile_error(fine, coarse) < 0.05)
    True
    """
    ref = _reference_on(pred, truth)[-1]
    footprint = (ref > 0) | (pred.h[-1] > 0)
    diff = (pred.h[-1] - ref)[footprint]
    return float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0


def runout_error(
    truth: CollapseTrajectory, pred: CollapseTrajectory, threshold: float = 1e-2
) -> float:
    """Absolute error of the final front position (where h falls below ``threshold``).

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import runout_error
    >>> coarse = simulate_collapse(column_width=0.5, dx=0.02)
    >>> fine = simulate_collapse(column_width=0.5, dx=0.01)
    >>> bool(0 < runout_error(fine, coarse) < 0.2)
    True
    """
    return float(abs(pred.front_position(threshold)[-1] - truth.front_position(threshold)[-1]))


def mass_drift(pred: CollapseTrajectory) -> float:
    """Largest relative change of mass ``sum(h) dx`` during a forecast.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import mass_drift
    >>> bool(mass_drift(simulate_collapse(column_width=0.5, dx=0.02)) < 1e-12)
    True
    """
    mass = pred.mass()
    return float(np.max(np.abs(mass - mass[0])) / mass[0])


def score_forecasts(error, forecasts, references=None) -> float:
    """Minus the mean ``error`` over forecasts, or ``-inf`` if any rollout failed.

    The one implementation of a forecast score: :meth:`CollapseForecaster.score
    <skgranular.CollapseForecaster.score>` and the scorers below call it.

    Parameters
    ----------
    error : callable
        ``error(reference, forecast)``, or ``error(forecast)`` when ``references``
        is None.
    forecasts : list of CollapseTrajectory
    references : list of CollapseTrajectory, optional

    Returns
    -------
    float
        Higher is better, as scikit-learn's scorers are.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import mass_drift, rollout_rmse, score_forecasts
    >>> solved = [simulate_collapse(column_width=w, dx=0.02) for w in (0.5, 1.0)]
    >>> score_forecasts(rollout_rmse, solved, solved), score_forecasts(mass_drift, solved) > -1e-12
    (-0.0, True)
    """
    if any(p.settings.get("rollout_status", "ok") != "ok" for p in forecasts):
        return -np.inf
    if references is None:
        return -float(np.mean([error(p) for p in forecasts]))
    pairs = zip(references, forecasts, strict=True)
    return -float(np.mean([error(t, p) for t, p in pairs]))


def _scorer(error, name, needs_reference=True):
    def scorer(estimator, X, y=None) -> float:
        if needs_reference:
            return score_forecasts(error, *estimator.forecast_with_reference(X))
        return score_forecasts(error, estimator.predict(X))

    scorer.__name__ = name
    scorer.__doc__ = (
        f"Scorer for ``scoring=``: minus the mean :func:`{error.__name__}` over the\n"
        "configurations X (``-inf`` if a rollout failed); ``(estimator, X, y=None)``.\n\n"
        "Examples\n--------\n"
        ">>> from sklearn.pipeline import make_pipeline\n"
        ">>> from skgranular import (CollapseForecaster, EulerianStencilTransformer,\n"
        "...                         MultiquadricRBFRegressor)\n"
        f">>> from skgranular.metrics import {name}\n"
        ">>> pipe = make_pipeline(EulerianStencilTransformer(dx=0.04, dt=0.02),\n"
        "...     MultiquadricRBFRegressor(epsilon=30, n_centers=300, alpha=1e-2,\n"
        "...                              random_state=0))\n"
        ">>> f = CollapseForecaster(pipe, solver_dx=0.02, on_failure='flag').fit([0.5, 1.5])\n"
        f">>> bool({name}(f, [1.0]) <= 0)\n"
        "True\n"
    )
    return scorer


rmse_scorer = _scorer(rollout_rmse, "rmse_scorer")
final_profile_scorer = _scorer(final_profile_error, "final_profile_scorer")
runout_scorer = _scorer(runout_error, "runout_scorer")
mass_drift_scorer = _scorer(mass_drift, "mass_drift_scorer", needs_reference=False)
