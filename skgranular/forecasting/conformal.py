"""Conformal intervals with whole columns as the exchangeable units.

A :class:`~skgranular.CollapseEnsemble` fitted with ``interval="conformal"`` leaves one
training column out of each member (member ``k`` skips column ``k mod n``).  The members
that skipped column ``j`` forecast it from its first profile; their errors against the
column itself are the *nonconformity scores* of column ``j``.  Columns, not space-time
points, are the units: the points of one column share one forecast and are far from
independent.  :class:`ConformalCalibration` keeps the scores and turns them into
intervals at any level:

* heights ``h(x, t)``: the absolute errors ``|h - mean|`` of every wet point (the
  column or its forecast above ``WET_HEIGHT``, every time after the first), pooled with
  equal weight per column; the half-width of the band is their ``level`` quantile
  (:func:`pooled_quantile`), the same at every point;
* a quantity (runout, stop time, wall height, ...): one signed residual
  ``r_j = truth - median of the members`` per column.  The members share a bias, so the
  interval is centred on ``median + mean(r)`` and its half-width is the finite-sample
  conformal quantile (:func:`finite_sample_quantile`) of the jackknife scores
  ``|r_j - mean of the other r|``.

With ``n`` columns no level above ``n / (n + 1)`` can be calibrated: there the
interval is unbounded (``inf``), never silently narrower.  A column whose every member
failed, or whose quantity is missing (no member at rest), scores ``inf``.

These few lines are written here rather than taken from MAPIE or crepes (neither is a
dependency): both calibrate on exchangeable *rows* of one regressor, while the units
here are whole rolled-out columns and the scores come from an ensemble's members.

Examples
--------
>>> import numpy as np
>>> from skgranular.forecasting.conformal import finite_sample_quantile
>>> scores = np.arange(1.0, 20.0)                 # 19 columns
>>> finite_sample_quantile(scores, 0.9)           # rank ceil(20 * 0.9) = 18
18.0
>>> finite_sample_quantile(scores[:5], 0.9)       # 5 columns: at most 5/6 = 0.83
inf
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core.quantities import final_wall_height, runout_distance, stopping_time

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "CALIBRATED_QUANTITIES",
    "COLUMNS",
    "DEFINITIONS",
    "FOLD_PAIRINGS",
    "ConformalCalibration",
    "PAIRED",
    "PAIRINGS",
    "REST_TOLERANCE",
    "SCALES",
    "WET_HEIGHT",
    "finite_sample_quantile",
    "max_level",
    "pool_calibrations",
    "pooled_quantile",
    "quantity_functions",
    "spread_of",
]

#: Heights above which a point of a column or of its forecast is wet and scored.
WET_HEIGHT = 1e-2
#: Speed below which the calibrated stop time counts a deposit at rest.  The learned
#: maps creep at 1e-2 to 4e-2 after the collapse, so at the solver's 1e-3 no forecast
#: comes to rest.
REST_TOLERANCE = 5e-2


def _runout_distance(trajectory) -> float:
    return runout_distance(trajectory, interpolate=True)


def _stopping_time(trajectory) -> float | None:
    return stopping_time(trajectory, REST_TOLERANCE, interpolate=True)


def _counted_stopping_time(trajectory) -> float | None:
    return stopping_time(trajectory, REST_TOLERANCE)


_runout_distance.__name__ = "runout_distance"
_stopping_time.__name__ = _counted_stopping_time.__name__ = "stopping_time"
#: The quantities an ensemble calibrates, by name: the definitions of
#: :mod:`skgranular.core.quantities`, the runout and the stop time interpolated within a
#: cell and an output interval (``interpolate=True``: counted in whole cells and output
#: intervals, the estimate erred twice as much and the intervals were wider at the same
#: coverage, :doc:`/uncertainty`), the stop time at ``REST_TOLERANCE``.
CALIBRATED_QUANTITIES = {
    "runout_distance": _runout_distance,
    "stopping_time": _stopping_time,
    "final_wall_height": final_wall_height,
}
#: How a calibration's runout and stop time were read off the trajectories: within a
#: cell and an output interval (``"interpolated"``, what ensembles calibrate), or in
#: whole cells and output intervals (``"counted"``, the calibrations of skgranular model
#: files written before the interpolated ones, which record none).
DEFINITIONS = ("interpolated", "counted")
_COUNTED = {"runout_distance": runout_distance, "stopping_time": _counted_stopping_time}


def quantity_functions(definitions: str = "interpolated") -> dict:
    """The functions of the calibrated quantities, by name, read as ``definitions``
    says (:data:`DEFINITIONS`).

    Parameters
    ----------
    definitions : {"interpolated", "counted"}, default="interpolated"
        Within a cell and an output interval, or in whole ones.

    Returns
    -------
    dict of str to callable
        ``f(trajectory) -> float or None`` for each name of
        :data:`CALIBRATED_QUANTITIES`.

    Raises
    ------
    ValueError
        If ``definitions`` is not one of :data:`DEFINITIONS`.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.conformal import quantity_functions
    >>> traj = simulate_collapse(column_width=0.5, dx=0.04)
    >>> within = quantity_functions()["runout_distance"](traj)
    >>> counted = quantity_functions("counted")["runout_distance"](traj)
    >>> round(counted, 2), bool(abs(within - counted) <= 0.02)
    (1.84, True)
    """
    _check_in("definitions", definitions, DEFINITIONS)
    if definitions == "interpolated":
        return dict(CALIBRATED_QUANTITIES)
    return {**CALIBRATED_QUANTITIES, **_COUNTED}


#: How a quantity's residuals are scaled before they are ranked: ``"absolute"`` (as they
#: are), ``"relative"`` (divided by the members' median, the estimate), ``"spread"``
#: (divided by the members' interquartile range).
SCALES = ("absolute", "relative", "spread")
#: Which calibration columns score: ``"all"``, or ``"interior"``, those whose width lies
#: strictly inside the range of the columns their members learned from (a forecast
#: outside the training range is refused, so the columns that score are the kind that
#: is forecast).
COLUMNS = ("all", "interior")
#: What a quantity's residuals are added to: ``"ensemble"``, the median of all the
#: members; ``"fold"``, the median of the members of the column's own fold (CV+);
#: ``"fold-pooled"``, the same paired values, with scores of the error of the estimate
#: pooled over the folds (:meth:`ConformalCalibration.quantity_interval`); ``"member"``,
#: each member's own residual on a column it skipped added to its own value on the new
#: column, the median over the column's members (CV+ with every member a model).
PAIRINGS = ("ensemble", "fold", "fold-pooled", "member")
#: The pairings that add each residual to its own fold's forecast.
FOLD_PAIRINGS = ("fold", "fold-pooled")
#: The pairings whose interval is centred on paired values ``v_j`` of the new column.
PAIRED = (*FOLD_PAIRINGS, "member")


def _check_level(level) -> float:
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be a number strictly between 0 and 1, got {level!r}.")
    return float(level)


def max_level(n_columns: int) -> float:
    """The highest level ``n / (n + 1)`` that ``n`` exchangeable columns calibrate.

    Parameters
    ----------
    n_columns : int
        The number ``n`` of calibration columns.

    Returns
    -------
    float

    Examples
    --------
    >>> from skgranular.forecasting.conformal import max_level
    >>> max_level(9)
    0.9
    """
    return n_columns / (n_columns + 1)


def finite_sample_quantile(scores: ArrayLike, level: float) -> float:
    """The conformal quantile of one score per column: the ``ceil((n + 1) level)``-th
    smallest of the ``n`` scores (the empirical quantile at ``ceil((n + 1) level) / n``),
    ``inf`` when that rank exceeds ``n``.

    For exchangeable columns, the score of a new column is at most this with
    probability at least ``level`` (and below ``level + 1 / (n + 1)`` for distinct
    scores).

    Parameters
    ----------
    scores : array-like of shape (n,)
        ``inf`` and NaN count as the largest scores.
    level : float
        In (0, 1).

    Returns
    -------
    float
        The quantile, or ``inf``.

    Raises
    ------
    ValueError
        If ``level`` is not strictly between 0 and 1.

    Examples
    --------
    >>> from skgranular.forecasting.conformal import finite_sample_quantile
    >>> scores = [0.1 * k for k in range(1, 10)]   # nine columns
    >>> round(finite_sample_quantile(scores, 0.8), 12), finite_sample_quantile(scores, 0.95)
    (0.8, inf)
    """
    level = _check_level(level)
    s = np.asarray(scores, dtype=float).ravel()
    s = np.where(np.isnan(s), np.inf, s)
    n = s.size
    # at least the smallest: a level below the tolerance would rank 0, the largest score
    rank = max(1, math.ceil((n + 1) * level - 1e-12))
    if n == 0 or rank > n:
        return math.inf
    return float(np.sort(s)[rank - 1])


def pooled_quantile(groups: Sequence[ArrayLike], level: float) -> float:
    """The ``level`` quantile of scores pooled over columns, each column weighing the
    same whatever its number of points; ``inf`` above ``n / (n + 1)``.

    The points of a new column are then inside with a share of about ``level`` on
    average over columns (not a finite-sample bound: the points of a column are not
    exchangeable; the bound for columns, the quantile at ``level (n + 1) / n``, asks
    0.99 of ten columns for a 90 % band and over-covers, see the docs' "Uncertainty").

    Parameters
    ----------
    groups : list of array-like
        The scores of each column (``inf`` and NaN as the largest).
    level : float
        In (0, 1).

    Returns
    -------
    float
        The quantile, or ``inf``.

    Raises
    ------
    ValueError
        If ``level`` is not strictly between 0 and 1.

    Examples
    --------
    >>> from skgranular.forecasting.conformal import pooled_quantile
    >>> groups = [[0.1, 0.2, 0.3, 0.4]] + [[0.5]] * 9   # ten columns, one of four points
    >>> pooled_quantile(groups, 0.05), pooled_quantile(groups, 0.5), pooled_quantile(groups, 0.95)
    (0.2, 0.5, inf)
    """
    level = _check_level(level)
    groups = [np.asarray(g, dtype=float).ravel() for g in groups]
    groups = [g for g in groups if g.size]
    n = len(groups)
    if n == 0 or level > max_level(n) + 1e-12:
        return math.inf
    values = np.concatenate(groups)
    values = np.where(np.isnan(values), np.inf, values)
    weights = np.concatenate([np.full(g.size, 1.0 / (n * g.size)) for g in groups])
    order = np.argsort(values, kind="stable")
    cdf = np.cumsum(weights[order])
    k = int(np.searchsorted(cdf, level - 1e-12))
    return float(values[order][min(k, values.size - 1)])


def jackknife_scores(residuals) -> tuple[float, np.ndarray]:
    """The mean of the finite residuals, and each column's score ``|r_j - mean of the
    others|`` (``inf`` for a missing residual or with no other to compare)."""
    r = np.asarray(residuals, dtype=float).ravel()
    finite = np.isfinite(r)
    bias = float(r[finite].mean()) if finite.any() else math.nan
    scores = np.full(r.size, math.inf)
    total, count = r[finite].sum(), int(finite.sum())
    for j in np.flatnonzero(finite):
        if count > 1:
            scores[j] = abs(r[j] - (total - r[j]) / (count - 1))
    return bias, scores


def spread_of(values: ArrayLike) -> float:
    """The interquartile range of the finite ``values``: the members' spread a
    ``scale="spread"`` calibration divides by.

    Parameters
    ----------
    values : array-like
        The members' values; NaN and ``inf`` are left out.

    Returns
    -------
    float
        NaN with no finite value.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.conformal import spread_of
    >>> spread_of([1.0, 2.0, 3.0, 4.0, 5.0, np.nan]), spread_of([np.nan])
    (2.0, nan)
    """
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return math.nan
    q1, q3 = np.percentile(v, [25, 75])
    return float(q3 - q1)


def _check_in(name: str, value, allowed: tuple) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}.")
    return value


@dataclass(frozen=True, eq=False)
class ConformalCalibration:
    """The nonconformity scores of an ensemble's training columns, forecast by the
    members that did not learn from them.

    Parameters
    ----------
    height_errors : list of ndarray
        Per column, ``|h - mean|`` at its wet points (``[inf]`` when every member
        failed on it).
    residuals : dict of str to ndarray
        Per quantity name, ``truth - median of the members`` per column (NaN when
        missing).
    column_widths : ndarray
        The scaled widths ``L`` of the columns.
    failed : list of int, optional
        Per column, the number of members that failed on it.
    estimates : dict of str to ndarray, optional
        Per quantity name, the members' median per column (``scale="relative"``
        divides by it).
    spreads : dict of str to ndarray, optional
        Per quantity name, the interquartile range of the members' values per column
        (``scale="spread"`` divides by it).
    interior : ndarray of bool, optional
        Per column, whether its width lies strictly inside the range of the columns its
        members learned from (``columns="interior"`` keeps those alone).
    scale : {"absolute", "relative", "spread"}, default="absolute"
        The units a quantity's residuals are ranked in (:data:`SCALES`): the interval
        of a new column is ``estimate + d (bias -/+ q)``, ``bias`` and ``q`` the mean
        and the conformal quantile of the scaled residuals ``r / d``, and ``d`` 1, the
        estimate's magnitude or the members' spread.
    columns : {"all", "interior"}, default="all"
        Which columns score, heights and quantities alike (:data:`COLUMNS`).
    column_folds : ndarray of int, optional
        Per column, the group of the members that skipped it: its fold.
    pairing : {"ensemble", "fold", "fold-pooled", "member"}, default="ensemble"
        What a quantity's residuals are added to (:data:`PAIRINGS`): the median of all
        the members, or of the members of the column's own fold
        (:meth:`quantity_interval`), or, each member's own residual, that member's value
        (``"member"``, which needs ``column_members`` and ``member_residuals``).
        ``"fold"`` needs ``column_folds`` and ``scale="absolute"``; so does
        ``"fold-pooled"``, which scores the error of the estimate pooled over the folds.
    probe_fold_estimates : dict of str to ndarray, optional
        Per quantity name, an array of shape (n_probes, F): the median of each fold's
        members on *probe* columns, columns none of the members learned from (NaN where
        missing).  How much the folds disagree there says how independently they err
        (:meth:`fold_disagreement`, :meth:`pooling_factor`).  None: taken to err alike.
    quantity_definitions : {"interpolated", "counted"}, default="counted"
        How the residuals' runout and stop time were read (:data:`DEFINITIONS`;
        :func:`quantity_functions`), and so how a forecast's must be.  An ensemble
        records ``"interpolated"``; the default is what a calibration that records none,
        from an older model file, holds.
    group_members : tuple of tuple of int, optional
        Per group of ``column_folds``, the ids of its members.  None: the folds, member
        ``k`` in fold ``k mod F``.  An ensemble of several partitions into folds
        (``CollapseEnsemble(calibration_partitions=P)``) puts each column in a group of
        its own, the members that skipped it, which learned from different columns;
        ``"fold-pooled"`` needs the folds.
    column_members : tuple of tuple of int, optional
        Per column, the ids of the members that skipped it (``pairing="member"``).
    member_residuals : dict of str to list of ndarray, optional
        Per quantity name and column, ``truth - value`` of each member of
        ``column_members`` (NaN where it failed or has none): ``pairing="member"`` adds
        each to that member's own value on the new column.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.conformal import ConformalCalibration
    >>> cal = ConformalCalibration([np.full(3, 0.1)] * 19,
    ...                            {"runout_distance": np.linspace(0.4, 0.6, 19)},
    ...                            np.linspace(0.5, 2.0, 19), [0] * 19)
    >>> cal.height_halfwidth(0.9)
    0.1
    >>> lo, hi = cal.quantity_interval("runout_distance", 1.5, 0.9)
    >>> round(lo, 3), round(hi, 3)
    (1.894, 2.106)
    """

    height_errors: list
    residuals: dict
    column_widths: np.ndarray
    failed: list = field(default_factory=list)
    estimates: dict = field(default_factory=dict)
    spreads: dict = field(default_factory=dict)
    interior: np.ndarray | None = None
    scale: str = "absolute"
    columns: str = "all"
    column_folds: np.ndarray | None = None
    pairing: str = "ensemble"
    probe_fold_estimates: dict | None = None
    quantity_definitions: str = "counted"
    group_members: tuple | None = None
    column_members: tuple | None = None
    member_residuals: dict | None = None

    def __post_init__(self) -> None:
        _check_in("quantity_definitions", self.quantity_definitions, DEFINITIONS)
        _check_in("scale", self.scale, SCALES)
        _check_in("columns", self.columns, COLUMNS)
        _check_in("pairing", self.pairing, PAIRINGS)
        if self.pairing in FOLD_PAIRINGS and (
            self.column_folds is None or self.scale != "absolute"
        ):
            raise ValueError(
                f"pairing={self.pairing!r} adds each column's residual to the forecast of the "
                "members of its fold: it needs column_folds and scale='absolute'; got "
                f"column_folds={'None' if self.column_folds is None else 'given'} and "
                f"scale={self.scale!r}."
            )
        if self.pairing == "member" and (
            self.column_members is None or self.member_residuals is None or self.scale != "absolute"
        ):
            raise ValueError(
                "pairing='member' adds each member's residual on a column it skipped to its "
                "own forecast of the new column: it needs column_members, member_residuals "
                "and scale='absolute' (an ensemble records them); got "
                f"column_members={'None' if self.column_members is None else 'given'}, "
                f"member_residuals={'None' if self.member_residuals is None else 'given'} and "
                f"scale={self.scale!r}."
            )
        if self.pairing == "fold-pooled" and self.groups() is not None:
            raise ValueError(
                "pairing='fold-pooled' scores each column against the other columns of its "
                "fold, and these columns' members form a group per column (several "
                "partitions into folds): use pairing='fold' or 'ensemble'."
            )
        needs = {"relative": ("estimates", self.estimates), "spread": ("spreads", self.spreads)}
        if self.scale in needs:
            what, given = needs[self.scale]
            missing = sorted(set(self.residuals) - set(given or {}))
            if missing:
                raise ValueError(
                    f"scale={self.scale!r} divides each residual by the column's {what[:-1]}, "
                    f"and {what} has none for {missing}."
                )
        if self.columns == "interior" and self.interior is None:
            raise ValueError("columns='interior' needs interior, the columns' flags; got None.")

    def __setstate__(self, state: dict) -> None:
        """Unpickle, the fields a pickle of an earlier version lacks at their defaults
        (``quantity_definitions`` "counted", no member groups or residuals)."""
        for f in fields(self):
            if f.name not in state:
                state[f.name] = f.default if f.default is not MISSING else f.default_factory()
        object.__setattr__(self, "__dict__", state)

    def groups(self) -> tuple | None:
        """:attr:`group_members`, or None for the folds.

        Returns
        -------
        tuple of tuple of int, or None
        """
        return self.group_members

    def _kept(self) -> np.ndarray:
        """Indices of the columns that score."""
        n = len(self.height_errors)
        if self.columns == "all":
            return np.arange(n)
        return np.flatnonzero(np.asarray(self.interior, dtype=bool))

    @property
    def n_columns(self) -> int:
        """Number of calibration columns that score."""
        return int(self._kept().size)

    @property
    def max_level(self) -> float:
        """The highest level these columns calibrate, ``n / (n + 1)``."""
        return max_level(self.n_columns)

    def height_halfwidth(self, level: float) -> float:
        """Half-width of the ``level`` band of ``h(x, t)`` about the members' mean.

        Parameters
        ----------
        level : float
            In (0, 1).

        Returns
        -------
        float
            :func:`pooled_quantile` of the kept columns' height errors; ``inf`` above
            :attr:`max_level`.
        """
        return pooled_quantile([self.height_errors[j] for j in self._kept()], level)

    def _check_name(self, name: str) -> None:
        if name not in self.residuals:
            raise ValueError(
                f"no calibration of {name!r}; calibrated quantities: {sorted(self.residuals)}."
            )

    def _divisor(self, name: str, estimate: float, spread: float | None) -> float:
        if self.scale == "absolute":
            return 1.0
        if self.scale == "relative":
            return abs(float(estimate))
        if spread is None:
            raise ValueError(
                "scale='spread' sizes the interval by the members' spread: give spread, "
                "the interquartile range of the members' values (spread_of), got None."
            )
        return float(spread)

    def _scaled(self, name: str) -> tuple[float, np.ndarray]:
        """The mean and the jackknife scores of the kept columns' scaled residuals."""
        kept = self._kept()
        r = np.asarray(self.residuals[name], dtype=float)[kept]
        if self.scale != "absolute":
            source = self.estimates if self.scale == "relative" else self.spreads
            d = np.abs(np.asarray(source[name], dtype=float)[kept])
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(d > 0, r / d, np.nan)
        return jackknife_scores(r)

    def _paired(self, name: str, fold_estimates) -> np.ndarray:
        """``pairing="fold"`` or ``"fold-pooled"``: each kept column's residual plus the
        median of the members of its fold on the new column (NaN where either is
        missing).  ``pairing="member"``: per kept column, the median over the members
        that skipped it of their value on the new column plus their own residual
        (``fold_estimates`` then maps member ids to their values)."""
        if fold_estimates is None:
            raise ValueError(
                f"pairing={self.pairing!r} needs fold_estimates, the median of each fold's "
                "members (each member's value, for 'member') on the new column; got None."
            )
        kept = self._kept()
        if self.pairing == "member":
            out = np.full(kept.size, math.nan)
            for i, j in enumerate(kept):
                own = np.array(
                    [fold_estimates.get(int(k), math.nan) for k in self.column_members[j]],
                    dtype=float,
                )
                values = own + np.asarray(self.member_residuals[name][j], dtype=float)
                values = values[np.isfinite(values)]
                if values.size:
                    out[i] = float(np.median(values))
            return out
        folds = np.asarray(self.column_folds, dtype=int)[kept]
        by_fold = np.array([fold_estimates.get(int(f), math.nan) for f in folds], dtype=float)
        return by_fold + np.asarray(self.residuals[name], dtype=float)[kept]

    def fold_disagreement(self, name: str) -> float:
        """The variance between the folds' bias-corrected forecasts of the probe columns
        (each fold's median plus the mean residual of its kept columns), averaged over
        the probes every fold forecast.

        Parameters
        ----------
        name : str
            A calibrated quantity.

        Returns
        -------
        float
            NaN without probes.
        """
        probes = (self.probe_fold_estimates or {}).get(name)
        if probes is None:
            return math.nan
        probes = np.atleast_2d(np.asarray(probes, dtype=float))
        kept = self._kept()
        folds = np.asarray(self.column_folds, dtype=int)[kept]
        r = np.asarray(self.residuals[name], dtype=float)[kept]
        n_folds = probes.shape[1]
        bias = np.full(n_folds, math.nan)
        for k in range(n_folds):
            mine = r[(folds == k) & np.isfinite(r)]
            if mine.size:
                bias[k] = mine.mean()
        corrected = probes + bias
        complete = np.isfinite(corrected).all(axis=1)
        if n_folds < 2 or not complete.any():
            return math.nan
        return float(np.mean(np.var(corrected[complete], axis=1, ddof=1)))

    def pooling_factor(self, name: str, n_folds: int | None = None) -> float:
        """``pairing="fold-pooled"``: the ratio of the error of the estimate pooled over
        ``F`` folds to the error of one fold's, ``sqrt(1 - (F - 1) / F * D / S)``,
        clipped to ``[1 / sqrt(F), 1]``.

        ``S`` is the mean square of the columns' within-fold errors (the unscaled
        scores of :meth:`_pooled_scores`), the variance ``s^2`` of one fold's
        bias-corrected forecast; ``D`` is :meth:`fold_disagreement`, the variance
        between the folds' bias-corrected forecasts of columns none of them learned
        from, ``s^2 (1 - rho)`` for folds whose errors correlate by ``rho``.  The mean
        of ``F`` such errors has variance ``s^2 (1 + (F - 1) rho) / F``: the factor is
        its square root over ``s``.  Without probes the folds are taken to err alike
        (factor 1).

        Parameters
        ----------
        name : str
            A calibrated quantity.
        n_folds : int, optional
            ``F``; by default the number of groups of ``column_folds``.

        Returns
        -------
        float
            In ``[1 / sqrt(F), 1]``."""
        if n_folds is None:
            n_folds = len(set(np.asarray(self.column_folds, dtype=int)[self._kept()].tolist()))
        return self._factor(name, self._within_fold_errors(name), n_folds)

    def _factor(self, name: str, errors: np.ndarray, n_folds: int) -> float:
        """:meth:`pooling_factor` from the columns' within-fold ``errors``."""
        disagreement = self.fold_disagreement(name)
        errors = errors[np.isfinite(errors)]
        if n_folds < 2 or not np.isfinite(disagreement) or not errors.size:
            return 1.0
        spread = float(np.mean(errors**2))
        if not spread > 0:
            return 1.0
        share = 1.0 - (n_folds - 1) / n_folds * disagreement / spread
        return float(math.sqrt(min(1.0, max(1.0 / n_folds, share))))

    def _within_fold_errors(self, name: str) -> np.ndarray:
        """Per kept column, ``r_j - mean of the other r of its fold`` (NaN where ``r_j``
        is missing or its fold has no other residual)."""
        kept = self._kept()
        folds = np.asarray(self.column_folds, dtype=int)[kept]
        r = np.asarray(self.residuals[name], dtype=float)[kept]
        finite = np.isfinite(r)
        out = np.full(r.size, math.nan)
        for j in np.flatnonzero(finite):
            mates = finite & (folds == folds[j])
            mates[j] = False
            if mates.any():
                out[j] = r[j] - float(r[mates].mean())
        return out

    def _pooled_scores(self, name: str, paired: np.ndarray) -> np.ndarray:
        """``pairing="fold-pooled"``: per kept column, ``|r_j - mean of the other r of its
        fold|`` times :meth:`pooling_factor` for the ``F`` folds with a paired value on
        the new column; ``inf`` where ``v_j`` is missing or its fold has no other
        residual."""
        kept = self._kept()
        folds = np.asarray(self.column_folds, dtype=int)[kept]
        errors = self._within_fold_errors(name)
        finite = np.isfinite(paired) & np.isfinite(errors)
        factor = self._factor(name, errors, len(set(folds[np.isfinite(paired)].tolist())))
        return np.where(finite, np.abs(errors) * factor, math.inf)

    def quantity_interval(
        self,
        name: str,
        estimate: float,
        level: float,
        spread: float | None = None,
        fold_estimates: dict | None = None,
    ) -> tuple[float, float]:
        """The ``level`` interval of a quantity whose members' median is ``estimate``
        (and, for ``scale="spread"``, whose members' interquartile range is ``spread``):
        ``estimate + d (bias -/+ q)``; NaN for a missing estimate, unbounded beyond
        :attr:`max_level` or for a zero divisor.

        With ``pairing="fold"``, ``fold_estimates`` maps each fold to the median of its
        members on the new column; the interval is ``c -/+ q``, ``c`` the median of the
        paired values ``v_j = fold_estimates[fold of j] + r_j`` and ``q`` the conformal
        quantile of the scores ``|v_j - median of the other v|`` (the pairing of CV+,
        Barber et al. 2021: a fold's shared bias cancels).

        With ``pairing="fold-pooled"``, the same centre ``c``; the scores are those of
        the estimate's error rather than of one fold's: ``c`` pools the ``F`` folds
        forecasting the new column, so its error is about the mean of ``F`` folds'
        errors, while a column's ``v_j`` errs like one fold's.  Column ``j``'s score is
        its residual against the mean of the other residuals of its fold (the error of
        its fold's bias-corrected forecast), times :meth:`pooling_factor`: from
        ``1 / sqrt(F)`` for folds that err independently to 1 for folds that err alike,
        as their measured disagreement says.  A column alone in its fold has no
        fold-mate to score against: with one column a fold (leave one column out) every
        score is ``inf`` and the interval unbounded.

        Parameters
        ----------
        name : str
            A calibrated quantity.
        estimate : float
            The members' median on the new column.
        level : float
            In (0, 1).
        spread : float, optional
            The members' interquartile range on the new column (``scale="spread"``).
        fold_estimates : dict, optional
            For the paired pairings: each fold's median on the new column (by group of
            ``column_folds``), or each member's value (by member id, ``"member"``).

        Returns
        -------
        lower, upper : float
            NaN for a missing estimate; ``(-inf, inf)`` when unbounded.

        Raises
        ------
        ValueError
            If ``name`` is not calibrated or ``level`` is not in (0, 1).
        """
        self._check_name(name)
        level = _check_level(level)
        if not np.isfinite(estimate):
            return math.nan, math.nan
        if self.pairing in PAIRED:
            v = self._paired(name, fold_estimates)
            if self.pairing in ("fold", "member"):
                scores = np.full(v.size, math.inf)
                for j in np.flatnonzero(np.isfinite(v)):
                    others = np.delete(v, j)
                    others = others[np.isfinite(others)]
                    if others.size:
                        scores[j] = abs(v[j] - float(np.median(others)))
            else:
                scores = self._pooled_scores(name, v)
            q = finite_sample_quantile(scores, level)
            finite = v[np.isfinite(v)]
            if not (np.isfinite(q) and finite.size):
                return -math.inf, math.inf
            centre = float(np.median(finite))
            return centre - q, centre + q
        d = self._divisor(name, estimate, spread)
        bias, scores = self._scaled(name)
        q = finite_sample_quantile(scores, level)
        if not (np.isfinite(q) and np.isfinite(d) and d > 0):
            return -math.inf, math.inf
        centre = estimate + d * bias
        return float(centre - d * q), float(centre + d * q)

    def quantity_estimate(
        self,
        name: str,
        estimate: float,
        spread: float | None = None,
        fold_estimates: dict | None = None,
    ) -> float:
        """The members' median corrected by the columns' mean (scaled) residual; with
        ``pairing="fold"``, the median of the paired values (:meth:`quantity_interval`).

        Parameters
        ----------
        name : str
            A calibrated quantity.
        estimate : float
            The members' median on the new column.
        spread : float, optional
            The members' interquartile range there (``scale="spread"``).
        fold_estimates : dict, optional
            The paired pairings' values on the new column, by fold or member
            (:meth:`quantity_interval`).

        Returns
        -------
        float
            NaN for a missing estimate.
        """
        self._check_name(name)
        if self.pairing in PAIRED:
            v = self._paired(name, fold_estimates)
            v = v[np.isfinite(v)]
            return float(np.median(v)) if v.size and np.isfinite(estimate) else math.nan
        d = self._divisor(name, estimate, spread)
        bias, _ = self._scaled(name)
        return float(estimate + d * bias) if np.isfinite(bias) and np.isfinite(d) else math.nan

    def with_options(self, **options: str) -> ConformalCalibration:
        """The same scores with other ``scale``, ``columns`` or ``pairing``.

        Parameters
        ----------
        **options : str
            ``scale``, ``columns`` or ``pairing``, by name.

        Returns
        -------
        ConformalCalibration
            A copy with those options.

        Raises
        ------
        ValueError
            For any other keyword.
        """
        unknown = sorted(set(options) - {"scale", "columns", "pairing"})
        if unknown:
            raise ValueError(f"with_options takes scale, columns and pairing, got {unknown}.")
        return replace(self, **options)


def pool_calibrations(
    calibrations: Sequence[ConformalCalibration], **options: str
) -> ConformalCalibration:
    """One calibration from the columns of several (of ensembles of other materials, say):
    their scores side by side, ``n`` the sum of theirs, so a higher level can be
    calibrated.  The pooled columns must be exchangeable with the new ones: in scaled
    units (``scale="relative"``) columns of other materials may be, in absolute units
    less so (docs, "Uncertainty").

    Parameters
    ----------
    calibrations : sequence of ConformalCalibration
        At least one; the quantities calibrated by all of them are kept.
    **options : str
        ``scale`` and ``columns`` of the result (the first calibration's by default).

    Returns
    -------
    ConformalCalibration
        The columns of every calibration, in their order.

    Raises
    ------
    TypeError
        If ``calibrations`` is empty or holds anything but calibrations.
    ValueError
        If they read their quantities differently (``quantity_definitions``).

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.forecasting.conformal import ConformalCalibration, pool_calibrations
    >>> one = ConformalCalibration([np.ones(2)] * 5, {"runout_distance": np.zeros(5)}, np.ones(5))
    >>> one.max_level < 0.9 <= pool_calibrations([one, one]).max_level
    True
    """
    cals = list(calibrations)
    if not cals or not all(isinstance(c, ConformalCalibration) for c in cals):
        raise TypeError("calibrations must be a non-empty sequence of ConformalCalibration.")
    names = [n for n in cals[0].residuals if all(n in c.residuals for c in cals)]
    definitions = {c.quantity_definitions for c in cals}
    if len(definitions) > 1:
        raise ValueError(
            "calibrations must read their quantities alike to be pooled, got "
            f"quantity_definitions {sorted(definitions)} (an older model file's calibration "
            "counts its runout in whole cells)."
        )

    def joined(attr):
        if not all(n in getattr(c, attr) for c in cals for n in names):
            return {}
        return {n: np.concatenate([np.asarray(getattr(c, attr)[n], float) for c in cals])
                for n in names}  # fmt: skip

    interior = None
    if all(c.interior is not None for c in cals):
        interior = np.concatenate([np.asarray(c.interior, dtype=bool) for c in cals])
    pooled = ConformalCalibration(
        [e for c in cals for e in c.height_errors],
        {n: np.concatenate([np.asarray(c.residuals[n], float) for c in cals]) for n in names},
        np.concatenate([np.asarray(c.column_widths, float) for c in cals]),
        [f for c in cals for f in c.failed],
        estimates=joined("estimates"),
        spreads=joined("spreads"),
        interior=interior,
        scale="absolute",
        columns="all",
        quantity_definitions=cals[0].quantity_definitions,
    )
    if options.get("pairing", "ensemble") != "ensemble":
        raise ValueError(
            "pooled calibrations pair with the ensemble's median only: the folds of "
            f"different ensembles are different models; got pairing={options['pairing']!r}."
        )
    options.setdefault("scale", cals[0].scale)
    options.setdefault("columns", cals[0].columns)
    return pooled.with_options(**options)
