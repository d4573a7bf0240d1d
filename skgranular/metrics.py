"""Errors of a forecast collapse against a solved one, and scorers for ``scoring=``.

All errors are in the scaled units of eq. 3, where the initial column height
``h0`` is one, so an error is already relative to ``h0``.  Both trajectories are
compared on the forecast's grid: the reference is remapped onto it (conservative
cell averages) and interpolated linearly in time onto the forecast's times (the
stored profile itself where the times coincide); after the reference ends its last
profile stands for all later times, with a :class:`ShortReferenceWarning` unless the
reference is known to be at rest.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core._resample import SPACING_TOLERANCE, profiles_at, remap_profiles
from skgranular.core.quantities import runout_distance
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import ShortReferenceWarning, warn

if TYPE_CHECKING:
    from sklearn.base import BaseEstimator

__all__ = [
    "FAILED_ROLLOUT_ERROR",
    "WET_HEIGHT",
    "failed_rollouts",
    "final_profile_error",
    "final_profile_scorer",
    "mass_drift",
    "mass_drift_scorer",
    "data_rmse",
    "on_reference_grid",
    "reference_on",
    "rmse_scorer",
    "rollout_rmse",
    "runout_error",
    "runout_scorer",
    "score_forecasts",
    "search_scorer",
]


#: Heights (scaled, h0 = 1) at or below which a point is dry to the errors' footprint:
#: remapping a profile onto cells that do not line up with its own leaves round-off of
#: about 1e-15 in cells beyond the material, which is not material.
WET_HEIGHT = 1e-12


def _check_trajectory(name: str, value) -> None:
    """Refuse, in one line naming the argument, what is not a trajectory in the scaled
    units of eq. 3 (a list of them, a physical trajectory, ...)."""
    if not isinstance(value, CollapseTrajectory):
        hint = ": pass its to_scaled()" if hasattr(value, "to_scaled") else ""
        raise TypeError(
            f"{name} must be a CollapseTrajectory (in the scaled units of eq. 3), got "
            f"{type(value).__name__}{hint}."
        )


def reference_on(pred: CollapseTrajectory, truth: CollapseTrajectory) -> np.ndarray:
    """Heights of ``truth`` on the grid and at the times of ``pred``, as every error here
    compares them: remapped conservatively onto the forecast's cells, linear in time
    between stored profiles (the stored profile itself where the times coincide), and
    the last profile after the reference ends.

    Parameters
    ----------
    pred : CollapseTrajectory
        The forecast: its grid and times are those of the result.
    truth : CollapseTrajectory
        The reference, on cells no coarser than ``pred``'s.

    Returns
    -------
    ndarray of shape pred.h.shape

    Raises
    ------
    TypeError
        If ``pred`` or ``truth`` is not a :class:`~skgranular.CollapseTrajectory`.
    ValueError
        If ``pred``'s cells are finer than ``truth``'s.

    Warns
    -----
    ShortReferenceWarning
        When ``truth`` ends before ``pred`` and is not known to be at rest.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import reference_on
    >>> fine = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.05)
    >>> coarse = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
    >>> reference_on(coarse, fine).shape == coarse.h.shape
    True
    """
    _check_trajectory("pred", pred)
    _check_trajectory("truth", truth)
    if pred.dx < truth.dx * (1.0 - SPACING_TOLERANCE):
        raise ValueError(
            f"pred's cells (dx={pred.dx:g}) are finer than truth's (dx={truth.dx:g}): the "
            "errors compare on pred's grid, and truth is not known between its cells; "
            "compare on truth's grid with rollout_rmse(truth, on_reference_grid(pred, truth))."
        )
    t = pred.t
    tol = 1e-9 * max(1.0, float(abs(t[-1])))
    late = t > truth.t[-1] + tol
    if late.any() and truth.t_rest is None:
        warn(
            f"the reference ends at t={truth.t[-1]:.4g}, before the forecast (t={t[-1]:.4g}), "
            f"and is not known to be at rest: its last profile stands for the last "
            f"{int(late.sum())} times of the forecast.",
            ShortReferenceWarning,
        )
    h, u = profiles_at(truth.t, truth.h, truth.u, t)
    H, _ = remap_profiles(truth.x, h, u, pred.dx, pred.x.size)
    return H


def on_reference_grid(
    forecast: CollapseTrajectory, reference: CollapseTrajectory
) -> CollapseTrajectory:
    """The forecast's cell averages integrated exactly over the reference's cells.

    :func:`rollout_rmse` compares on the forecast's grid; a forecast on cells coarser
    than the data's bins (a model fitted on a coarse grid, scored against measured
    profiles) is scored on the data's bins with ``rollout_rmse(on_reference_grid(
    forecast, data), data)``.  Mass and momentum are kept (zero beyond the forecast's
    domain); the times stay the forecast's, its last profile standing after it ends.

    Parameters
    ----------
    forecast : CollapseTrajectory
        The forecast to remap.
    reference : CollapseTrajectory
        Only its grid is used.

    Returns
    -------
    CollapseTrajectory
        On ``reference.x``, at ``forecast.t``.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import on_reference_grid
    >>> coarse = simulate_collapse(column_width=0.5, dx=0.04, output_interval=0.1)
    >>> fine = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.1)
    >>> on_fine = on_reference_grid(coarse, fine)
    >>> on_fine.h.shape[1] == fine.x.size, bool(np.allclose(on_fine.mass(), coarse.mass()))
    (True, True)
    """
    _check_trajectory("forecast", forecast)
    _check_trajectory("reference", reference)
    same = abs(forecast.dx - reference.dx) <= 1e-9 * reference.dx
    if same and abs(forecast.x[0] - reference.x[0]) <= 1e-9 * reference.dx:
        # the same cells: copied (padded with dry cells or cut), free of round-off
        n = reference.x.size
        pad = ((0, 0), (0, max(0, n - forecast.x.size)))
        h, u = np.pad(forecast.h, pad)[:, :n], np.pad(forecast.u, pad)[:, :n]
    else:
        faces = forecast.x[0] - 0.5 * forecast.dx + forecast.dx * np.arange(forecast.x.size + 1)
        targets = (
            reference.x[0] - 0.5 * reference.dx + reference.dx * np.arange(reference.x.size + 1)
        )
        pad = np.zeros((forecast.n_times, 1))
        cum_h = np.hstack((pad, np.cumsum(forecast.h, axis=1) * forecast.dx))
        cum_q = np.hstack((pad, np.cumsum(forecast.h * forecast.u, axis=1) * forecast.dx))
        mass = np.diff(np.array([np.interp(targets, faces, c) for c in cum_h]), axis=1)
        mom = np.diff(np.array([np.interp(targets, faces, c) for c in cum_q]), axis=1)
        h = np.maximum(mass / reference.dx, 0.0)
        u = np.divide(mom, mass, out=np.zeros_like(mom), where=mass > 1e-14)
    return CollapseTrajectory(
        t=forecast.t,
        x=reference.x,
        h=h,
        u=u,
        column_width=forecast.column_width,
        settings=dict(forecast.settings),
        t_rest=float(forecast.t[-1]),
    )


def data_rmse(forecast: CollapseTrajectory, data: CollapseTrajectory) -> float:
    """Eq. 18 of a forecast (or a solver's run) against measured data, on the data's bins
    and frames, the data's deposit held until the forecast ends.

    The forecast is integrated over the data's bins (:func:`on_reference_grid`) and
    compared at the data's frames; when the forecast runs past the data's end, the data
    stand at their last profile for as many more frames (at the data's last interval),
    so motion after the data came to rest is scored too: a model that keeps flowing
    after the material stopped is charged for it.  Data not known to be at rest
    (``t_rest`` None) are compared over their own frames only.

    Parameters
    ----------
    forecast : CollapseTrajectory
        On any grid.
    data : CollapseTrajectory
        The reference, e.g. DEM profiles or a measurement.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For data of a single profile, which hold no frame to score against.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import data_rmse
    >>> run = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.02)
    >>> data_rmse(run, run)
    0.0
    """
    _check_trajectory("forecast", forecast)
    _check_trajectory("data", data)
    if data.n_times < 2:
        raise ValueError(
            f"data hold a single profile (t={float(data.t[0])!r}): eq. 18 sums over the "
            "frames after the first, and there is none to score against."
        )
    reference = data
    end = float(forecast.t[-1])
    if data.t_rest is not None and end > float(data.t[-1]):
        step = float(data.t[-1] - data.t[-2])
        extra = data.t[-1] + step * np.arange(1, int(np.ceil((end - data.t[-1]) / step)) + 1)
        n = extra.size
        reference = CollapseTrajectory(
            t=np.concatenate((data.t, extra)),
            x=data.x,
            h=np.vstack((data.h, np.repeat(data.h[-1:], n, axis=0))),
            u=np.vstack((data.u, np.zeros((n, data.x.size)))),
            column_width=data.column_width,
            t_rest=data.t_rest,
        )
    return rollout_rmse(on_reference_grid(forecast, reference), reference)


def rollout_rmse(truth: CollapseTrajectory, pred: CollapseTrajectory) -> float:
    """Root-mean-square error of heights over the whole process (paper eq. 18), over h0.

    The sum runs over every step after the initial one and over the points of the
    footprint: the points wet (above ``WET_HEIGHT``, 1e-12) at some time in either
    trajectory, so the dry margin of the domain does not dilute the error.

    Parameters
    ----------
    truth : CollapseTrajectory
        The reference, e.g. from :func:`~skgranular.simulate_collapse`.
    pred : CollapseTrajectory
        The forecast, of at least two profiles.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For a forecast of a single profile, which has no step to score.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import rollout_rmse
    >>> traj = simulate_collapse(column_width=0.5, dx=0.02)
    >>> rollout_rmse(traj, traj)
    0.0
    """
    ref = reference_on(pred, truth)  # checks both are trajectories
    if pred.n_times < 2:
        # no step after the initial one: the mean over none is not a perfect score
        raise ValueError(
            f"pred holds a single profile (t={float(pred.t[0])!r}): eq. 18 sums over the "
            "steps after the initial one, and there is none to score."
        )
    footprint = (ref > WET_HEIGHT).any(axis=0) | (pred.h > WET_HEIGHT).any(axis=0)
    diff = (pred.h[1:] - ref[1:])[:, footprint]
    return float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0


def final_profile_error(truth: CollapseTrajectory, pred: CollapseTrajectory) -> float:
    """RMS error of the final height profile over the footprint, over h0.

    The footprint is where either final profile is wet (above :data:`WET_HEIGHT`).

    Parameters
    ----------
    truth : CollapseTrajectory
        The reference (solved or measured), on any grid no coarser than ``pred``'s.
    pred : CollapseTrajectory
        The forecast, compared on its own grid and at its own times
        (:func:`reference_on`).

    Returns
    -------
    float
        0 for an empty footprint.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import final_profile_error
    >>> fine, coarse = (simulate_collapse(column_width=0.5, dx=d) for d in (0.01, 0.02))
    >>> bool(final_profile_error(fine, fine) == 0.0 < final_profile_error(fine, coarse) < 0.05)
    True
    """
    ref = reference_on(pred, truth)[-1]
    footprint = (ref > WET_HEIGHT) | (pred.h[-1] > WET_HEIGHT)
    diff = (pred.h[-1] - ref)[footprint]
    return float(np.sqrt(np.mean(diff**2))) if diff.size else 0.0


def runout_error(
    truth: CollapseTrajectory, pred: CollapseTrajectory, threshold: float = 1e-2
) -> float:
    """Absolute error of the final front position (where h falls below ``threshold``).

    Parameters
    ----------
    truth : CollapseTrajectory
        The reference.
    pred : CollapseTrajectory
        The forecast.
    threshold : float, default=1e-2
        The fronts' height threshold (:func:`~skgranular.core.quantities.runout_distance`).

    Returns
    -------
    float
        ``|runout(pred) - runout(truth)|``, in scaled units.

    Raises
    ------
    TypeError
        If ``truth`` or ``pred`` is not a :class:`~skgranular.CollapseTrajectory`.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import runout_error
    >>> coarse = simulate_collapse(column_width=0.5, dx=0.02)
    >>> fine = simulate_collapse(column_width=0.5, dx=0.01)
    >>> bool(0 < runout_error(fine, coarse) < 0.2)
    True
    """
    _check_trajectory("truth", truth)
    _check_trajectory("pred", pred)
    return abs(runout_distance(pred, threshold) - runout_distance(truth, threshold))


def mass_drift(pred: CollapseTrajectory) -> float:
    """Largest relative change of mass ``sum(h) dx`` during a forecast, relative to its
    first profile's.

    Parameters
    ----------
    pred : CollapseTrajectory
        The forecast.

    Returns
    -------
    float
        ``max |m(t) - m(0)| / m(0)``.

    Raises
    ------
    TypeError
        If ``pred`` is not a :class:`~skgranular.CollapseTrajectory`.
    ValueError
        If its first profile holds no mass.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import mass_drift
    >>> bool(mass_drift(simulate_collapse(column_width=0.5, dx=0.02)) < 1e-12)
    True
    """
    _check_trajectory("pred", pred)
    mass = pred.mass()
    if not mass[0] > 0:
        raise ValueError(
            f"pred's first profile holds no mass (t={float(pred.t[0])!r}, every height is "
            "0): a drift relative to it is not defined."
        )
    return float(np.max(np.abs(mass - mass[0])) / mass[0])


#: The error charged for a forecast whose rollout failed: far beyond any forecast that
#: ran (RMSE/h0 of a still column is about 0.3), finite so that a search's means
#: and standard deviations stay numbers and failed candidates rank last.
FAILED_ROLLOUT_ERROR = 1000.0


def score_forecasts(
    error: Callable[..., float],
    forecasts: Sequence[CollapseTrajectory],
    references: Sequence[CollapseTrajectory] | None = None,
) -> float:
    """Minus the mean ``error`` over forecasts; a failed rollout counts as
    :data:`FAILED_ROLLOUT_ERROR`.

    The one implementation of a forecast score: :meth:`CollapseForecaster.score
    <skgranular.CollapseForecaster.score>` and the scorers below call it.

    Parameters
    ----------
    error : callable
        ``error(reference, forecast)``, or ``error(forecast)`` when ``references``
        is None.
    forecasts : list of CollapseTrajectory
        The forecasts; those whose ``rollout_status`` is not ``ok`` are charged
        :data:`FAILED_ROLLOUT_ERROR`.
    references : list of CollapseTrajectory, optional
        One per forecast, passed to ``error`` first.

    Returns
    -------
    float
        Higher is better, as scikit-learn's scorers are; always finite.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import mass_drift, rollout_rmse, score_forecasts
    >>> solved = [simulate_collapse(column_width=w, dx=0.02) for w in (0.5, 1.0)]
    >>> score_forecasts(rollout_rmse, solved, solved), score_forecasts(mass_drift, solved) > -1e-12
    (-0.0, True)
    """
    if references is None:
        references = [None] * len(forecasts)
    errors = []
    for ref, pred in zip(references, forecasts, strict=True):
        if not pred.rollout_status.ok:
            errors.append(FAILED_ROLLOUT_ERROR)
        else:
            errors.append(error(pred) if ref is None else error(ref, pred))
    return -float(np.mean(errors))


def failed_rollouts(forecasts: Iterable[CollapseTrajectory]) -> int:
    """Number of forecasts whose rollout failed (whose ``rollout_status`` is not ``ok``).

    Parameters
    ----------
    forecasts : iterable of CollapseTrajectory
        Forecasts, as ``predict(X, on_failure="flag")`` returns them.

    Returns
    -------
    int

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.metrics import failed_rollouts
    >>> failed_rollouts([simulate_collapse(column_width=0.5, dx=0.05)])
    0
    """
    return sum(not p.rollout_status.ok for p in forecasts)


def _scorer(error, name, needs_reference=True):
    def scorer(estimator: BaseEstimator, X: Sequence, y: None = None) -> float:
        if needs_reference:
            return score_forecasts(error, *estimator.forecast_with_reference(X, on_failure="flag"))
        return score_forecasts(error, estimator.predict(X, on_failure="flag"))

    scorer.__name__ = name
    scorer.__doc__ = (
        f"Scorer for ``scoring=``: minus the mean :func:`{error.__name__}` over the\n"
        "configurations X (a failed rollout counts as ``FAILED_ROLLOUT_ERROR``, with a\n"
        ":class:`~skgranular.RolloutWarning`); ``(estimator, X, y=None)``.\n\n"
        "Parameters\n----------\n"
        "estimator : CollapseForecaster or CollapseEnsemble\n"
        "    Fitted.\n"
        "X : sequence of float, PhysicalColumn or CollapseTrajectory\n"
        "    The configurations to forecast"
        + (" (trajectories: forecast against them)" if needs_reference else "")
        + ".\n"
        "y : None, default=None\n"
        "    Ignored.\n\n"
        "Returns\n-------\nfloat\n    Higher is better, at most 0.\n\n"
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


def search_scorer(estimator: BaseEstimator, X: Sequence, y: None = None) -> dict:
    """Multi-metric scorer for searches: ``{"rmse": ..., "failed_rollouts": ...}``.

    ``"rmse"`` is :func:`rmse_scorer`'s value; ``"failed_rollouts"`` counts the
    configurations of the fold whose rollout failed, so that ``cv_results_`` says
    which candidates failed even when the search runs in parallel and the
    warnings stay in the workers.  Use it with ``refit="rmse"``.

    Parameters
    ----------
    estimator : CollapseForecaster or CollapseEnsemble
        Fitted.
    X : sequence of float, PhysicalColumn or CollapseTrajectory
        The configurations to forecast (trajectories: forecast against them).
    y : None, default=None
        Ignored.

    Returns
    -------
    dict
        ``{"rmse": float, "failed_rollouts": int}``.

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgranular import (CollapseForecaster, EulerianStencilTransformer,
    ...                         MultiquadricRBFRegressor)
    >>> from skgranular.metrics import search_scorer
    >>> pipe = make_pipeline(EulerianStencilTransformer(dx=0.04, dt=0.02),
    ...     MultiquadricRBFRegressor(epsilon=30, n_centers=300, alpha=1e-2, random_state=0))
    >>> f = CollapseForecaster(pipe, solver_dx=0.02).fit([0.5, 1.5])
    >>> sorted(search_scorer(f, [1.0]))
    ['failed_rollouts', 'rmse']
    """
    forecasts, references = estimator.forecast_with_reference(X, on_failure="flag")
    return {
        "rmse": score_forecasts(rollout_rmse, forecasts, references),
        "failed_rollouts": failed_rollouts(forecasts),
    }


rmse_scorer = _scorer(rollout_rmse, "rmse_scorer")
final_profile_scorer = _scorer(final_profile_error, "final_profile_scorer")
runout_scorer = _scorer(runout_error, "runout_scorer")
mass_drift_scorer = _scorer(mass_drift, "mass_drift_scorer", needs_reference=False)
