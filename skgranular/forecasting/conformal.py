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
from dataclasses import dataclass, field

import numpy as np

from skgranular.core.quantities import final_wall_height, runout_distance, stopping_time

__all__ = [
    "CALIBRATED_QUANTITIES",
    "ConformalCalibration",
    "REST_TOLERANCE",
    "WET_HEIGHT",
    "finite_sample_quantile",
    "max_level",
    "pooled_quantile",
]

#: Heights above which a point of a column or of its forecast is wet and scored.
WET_HEIGHT = 1e-2
#: Speed below which the calibrated stop time counts a deposit at rest.  The learned
#: maps creep at 1e-2 to 4e-2 after the collapse, so at the solver's 1e-3 no forecast
#: comes to rest.
REST_TOLERANCE = 5e-2


def _stopping_time(trajectory) -> float | None:
    return stopping_time(trajectory, REST_TOLERANCE)


_stopping_time.__name__ = "stopping_time"
#: The quantities an ensemble calibrates, by name: the definitions of
#: :mod:`skgranular.core.quantities` at their defaults, the stop time at ``REST_TOLERANCE``.
CALIBRATED_QUANTITIES = {
    "runout_distance": runout_distance,
    "stopping_time": _stopping_time,
    "final_wall_height": final_wall_height,
}


def _check_level(level) -> float:
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be a number strictly between 0 and 1, got {level!r}.")
    return float(level)


def max_level(n_columns: int) -> float:
    """The highest level ``n / (n + 1)`` that ``n`` exchangeable columns calibrate."""
    return n_columns / (n_columns + 1)


def finite_sample_quantile(scores, level: float) -> float:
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
    """
    level = _check_level(level)
    s = np.asarray(scores, dtype=float).ravel()
    s = np.where(np.isnan(s), np.inf, s)
    n = s.size
    rank = math.ceil((n + 1) * level - 1e-12)
    if n == 0 or rank > n:
        return math.inf
    return float(np.sort(s)[rank - 1])


def pooled_quantile(groups, level: float) -> float:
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
    failed : list of int
        Per column, the number of members that failed on it.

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

    @property
    def n_columns(self) -> int:
        """Number of calibration columns."""
        return len(self.height_errors)

    @property
    def max_level(self) -> float:
        """The highest level these columns calibrate, ``n / (n + 1)``."""
        return max_level(self.n_columns)

    def height_halfwidth(self, level: float) -> float:
        """Half-width of the ``level`` band of ``h(x, t)`` about the members' mean."""
        return pooled_quantile(self.height_errors, level)

    def quantity_interval(self, name: str, estimate: float, level: float) -> tuple[float, float]:
        """The ``level`` interval of a quantity whose members' median is ``estimate``:
        ``estimate + bias -/+ q``; NaN for a missing estimate, unbounded beyond
        :attr:`max_level`."""
        if name not in self.residuals:
            raise ValueError(
                f"no calibration of {name!r}; calibrated quantities: {sorted(self.residuals)}."
            )
        level = _check_level(level)
        if not np.isfinite(estimate):
            return math.nan, math.nan
        bias, scores = jackknife_scores(self.residuals[name])
        q = finite_sample_quantile(scores, level)
        if not np.isfinite(q):
            return -math.inf, math.inf
        centre = estimate + bias
        return float(centre - q), float(centre + q)

    def quantity_estimate(self, name: str, estimate: float) -> float:
        """The members' median corrected by the columns' mean residual."""
        if name not in self.residuals:
            raise ValueError(
                f"no calibration of {name!r}; calibrated quantities: {sorted(self.residuals)}."
            )
        bias, _ = jackknife_scores(self.residuals[name])
        return float(estimate + bias) if np.isfinite(bias) else math.nan
