"""The forecast of an ensemble: members on one grid, their mean, bands and quantities.

An :class:`EnsembleForecast` is what :meth:`skgranular.CollapseEnsemble.predict` returns
for one configuration; it can also be made from any forecasts that share a grid.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from skgranular.core.base import STATUS_KEY, RolloutStatus
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.quantities import (
    FRONT_THRESHOLD,
    REST_TOLERANCE,
    deposit_mass,
    final_wall_height,
    normalised_runout,
    runout_distance,
    stopping_time,
)
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.forecasting.conformal import (
    CALIBRATED_QUANTITIES,
    FOLD_PAIRINGS,
    ConformalCalibration,
    quantity_functions,
    spread_of,
)

__all__ = ["QUANTITIES", "EnsembleForecast"]

#: The quantities :meth:`EnsembleForecast.quantity` knows by name.
QUANTITIES = {
    f.__name__: f
    for f in (runout_distance, normalised_runout, stopping_time, final_wall_height, deposit_mass)
}


def _check_level(level) -> float:
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be a number strictly between 0 and 1, got {level!r}.")
    return float(level)


def _grid(traj: CollapseTrajectory) -> str:
    return f"{traj.x.size} points of dx={traj.dx:.6g}, {traj.n_times} times to t={traj.t[-1]:.6g}"


def failure_refusal(n_failed: int, n_total: int) -> str | None:
    """Why a band of ``n_total`` members, ``n_failed`` of which failed (or have no
    value), would narrow, or None: more than half failed, or all but one (the survivors
    agree more than the whole ensemble would; one survivor's spread is none).

    Parameters
    ----------
    n_failed, n_total : int
        The members that failed, and all of them.

    Returns
    -------
    str or None

    Examples
    --------
    >>> from skgranular.forecasting.ensemble_forecast import failure_refusal
    >>> failure_refusal(1, 3) is None, failure_refusal(1, 2)
    (True, '1 of 2 members failed on it (all but one)')
    """
    if n_failed > n_total / 2 or (n_failed and n_total - n_failed < 2):
        share = "more than half" if n_failed > n_total / 2 else "all but one"
        return f"{n_failed} of {n_total} members failed on it ({share})"
    return None


@dataclass(eq=False)
class EnsembleForecast:
    """The forecasts of an ensemble's members for one configuration.

    Parameters
    ----------
    members : list of CollapseTrajectory
        The members' forecasts that ran, all on one grid (the same ``x`` and ``t``;
        a ``ValueError`` says which member differs).
    member_ids : list of int, optional
        Their positions in the ``members_`` of their :class:`~skgranular.CollapseEnsemble`
        (``0, 1, ...`` by default).
    failed : dict, optional
        ``{member id: cause}`` of the members whose rollout failed, left out.
    calibration : ConformalCalibration, optional
        Scores of the ensemble's training columns: :meth:`band` and
        :meth:`quantity_band` are then calibrated intervals (``interval="conformal"``)
        instead of the members' spread.
    refusal : str, optional
        Why no band can be trusted (the column lies outside the training range, or more
        than half the members failed on it, or all but one): every band is then
        unbounded, ``[0, inf)`` for heights and ``(-inf, inf)`` for quantities, whatever
        the members' spread.
    warned : dict, optional
        ``{member id: messages}`` of the warnings (an
        :class:`~skgranular.exceptions.ExtrapolationWarning`, say) the members raised.

    Attributes
    ----------
    t, x : ndarray
        The members' output times and points.
    heights : ndarray of shape (n_members, n_times, n_points)
        The members' ``h``.
    mean : ndarray of shape (n_times, n_points)
        The pointwise mean of ``h``.
    n_failed : int
        Members that failed and were left out.

    Notes
    -----
    Without ``calibration``, :meth:`band` is pointwise: at each ``(x, t)`` it takes the
    quantiles ``(1 - level) / 2`` and ``(1 + level) / 2`` of the members' heights
    (numpy's linear interpolation between ranks).  The mean lies inside the 90% band of
    up to 20 members; in a larger ensemble one outlying member can pull it out.  That
    band is the spread of the fit, not its error (docs, "Uncertainty").  With it, the
    band is the mean plus or minus the calibrated half-width (never below 0), and a
    quantity's interval is centred on the members' median corrected by the calibration
    columns' mean residual (:mod:`skgranular.forecasting.conformal`).

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory, EnsembleForecast
    >>> x = np.array([0.25, 0.75])
    >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
    ...                               u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
    >>> forecast = EnsembleForecast(members)
    >>> forecast.mean[1].tolist()
    [0.5, 0.2]
    >>> lower, upper = forecast.band(0.5)   # quantiles 0.25 and 0.75
    >>> lower[1].round(3).tolist(), upper[1].round(3).tolist()
    ([0.5, 0.15], [0.5, 0.25])
    """

    members: list
    member_ids: list | None = None
    failed: dict = field(default_factory=dict)
    calibration: ConformalCalibration | None = None
    refusal: str | None = None
    warned: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.members = list(self.members)
        if not self.members:
            raise ValueError("members must hold at least one forecast, got none.")
        for k, m in enumerate(self.members):
            if not isinstance(m, CollapseTrajectory):
                raise TypeError(f"members[{k}] must be a CollapseTrajectory, got {type(m)}.")
        self.member_ids = list(
            range(len(self.members)) if self.member_ids is None else self.member_ids
        )
        if len(self.member_ids) != len(self.members):
            raise ValueError(
                f"member_ids must have one entry per member ({len(self.members)}), "
                f"got {len(self.member_ids)}."
            )
        first = self.members[0]
        for k, m in zip(self.member_ids[1:], self.members[1:], strict=True):
            same_t = m.t.shape == first.t.shape and np.allclose(m.t, first.t, rtol=0, atol=1e-9)
            same_x = m.x.shape == first.x.shape and np.allclose(m.x, first.x, rtol=0, atol=1e-9)
            if not (same_t and same_x):
                raise ValueError(
                    f"the members' forecasts must share one grid: member {self.member_ids[0]} "
                    f"has {_grid(first)}, member {k} has {_grid(m)}; give every member the "
                    "same framework dx and dt and the same t_end."
                )
        self.t, self.x = first.t, first.x
        self.heights = np.stack([m.h for m in self.members])
        self.mean = self.heights.mean(axis=0)
        if self.refusal is None:  # however the forecast was made, failures never narrow it
            self.refusal = failure_refusal(self.n_failed, self.n_members + self.n_failed)

    @property
    def n_members(self) -> int:
        """Number of members that ran."""
        return len(self.members)

    @property
    def n_failed(self) -> int:
        """Number of members that failed and were left out."""
        return len(self.failed)

    @property
    def interval(self) -> str:
        """``"conformal"`` (calibrated) or ``"spread"`` (the members' quantiles)."""
        return "spread" if self.calibration is None else "conformal"

    def quantile(self, q: float | Sequence[float]) -> np.ndarray:
        """Pointwise quantile(s) of the members' ``h``.

        Parameters
        ----------
        q : float or sequence of float
            Quantile(s), in [0, 1].

        Returns
        -------
        ndarray of shape (n_times, n_points), or (len(q), n_times, n_points)
            The latter for a sequence ``q``.

        Raises
        ------
        ValueError
            If ``q`` is not a number or numbers in [0, 1].

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.quantile(0.5)[1].round(3).tolist(), forecast.quantile([0, 1]).shape
        ([0.5, 0.2], (2, 2, 2))
        """
        # a string or a bool would be converted ("0.5", True as 1): refused instead
        items = list(q) if isinstance(q, (list, tuple)) else [q]
        try:
            given = np.asarray(q)
            qs = given.astype(float) if given.dtype.kind in "iuf" else np.array(np.nan)
        except (TypeError, ValueError):
            qs = np.array(np.nan)
        if any(isinstance(v, (bool, np.bool_)) for v in items):
            qs = np.array(np.nan)
        if qs.ndim > 1 or not np.all((qs >= 0) & (qs <= 1)):
            raise ValueError(f"q must be a number or numbers in [0, 1], got {q!r}.")
        return np.quantile(self.heights, qs, axis=0)

    def band(self, level: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Pointwise band ``(lower, upper)`` of ``h(x, t)`` holding ``level`` of the
        members: the quantiles ``(1 - level) / 2`` and ``(1 + level) / 2``.

        Calibrated (``calibration`` given), the members' mean plus or minus the
        calibrated half-width (the lower bound not below 0); ``(0, inf)`` everywhere
        when the forecast is refused (``refusal``).

        Parameters
        ----------
        level : float, default=0.9
            The share of the members (calibrated: the probability) the band holds, in
            (0, 1).

        Returns
        -------
        lower, upper : ndarray of shape (n_times, n_points)

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> lower, upper = forecast.band(0.5)   # quantiles 0.25 and 0.75
        >>> lower[1].round(3).tolist(), upper[1].round(3).tolist()
        ([0.5, 0.15], [0.5, 0.25])
        """
        level = _check_level(level)
        if self.refusal is not None:
            return np.zeros_like(self.mean), np.full_like(self.mean, np.inf)
        if self.calibration is not None:
            q = self.calibration.height_halfwidth(level)
            return np.maximum(self.mean - q, 0.0), self.mean + q
        lower, upper = self.quantile([(1 - level) / 2, (1 + level) / 2])
        return lower, upper

    def quantity(self, name_or_callable: str | Callable) -> np.ndarray:
        """One value of a quantity per member.

        Parameters
        ----------
        name_or_callable : str or callable
            A name in :data:`QUANTITIES` (``"runout_distance"``, ``"stopping_time"``,
            ...) or ``f(trajectory) -> float or None``.

        Returns
        -------
        ndarray of shape (n_members,)
            NaN where the quantity is None.

        Raises
        ------
        ValueError
            If ``name_or_callable`` is neither a callable nor a name in ``QUANTITIES``.
        TypeError
            If it gives anything but a real number or None (a string, a bool, an array).

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.quantity(lambda m: float(m.h[-1, 1])).tolist()
        [0.1, 0.3]
        """
        func = name_or_callable
        if not callable(func):
            if not isinstance(func, str) or func not in QUANTITIES:
                raise ValueError(
                    f"name_or_callable must be a callable or one of {sorted(QUANTITIES)}, "
                    f"got {name_or_callable!r}."
                )
            func = QUANTITIES[func]
        values = [func(m) for m in self.members]
        for k, v in zip(self.member_ids, values, strict=True):
            real = isinstance(v, numbers.Real) or (
                isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "iuf"
            )
            if v is not None and (isinstance(v, (bool, np.bool_)) or not real):
                raise TypeError(
                    f"name_or_callable must give a real number or None per member, "
                    f"{name_or_callable!r} gave {type(v).__name__} {v!r} for member {k}."
                )
        return np.array([np.nan if v is None else float(v) for v in values])

    def quantity_band(
        self, name_or_callable: str | Callable, level: float = 0.9
    ) -> tuple[float, float]:
        """Band ``(lower, upper)`` of a quantity (see :meth:`quantity`) holding
        ``level`` of the members; members without a value (NaN) are left out, and the
        band is unbounded, ``(-inf, inf)``, when more than half of them have none or
        when one alone has one (of several members): the few with a value agree more
        than the ensemble would.

        Calibrated (``calibration`` given), the interval of a name in
        :data:`~skgranular.forecasting.conformal.CALIBRATED_QUANTITIES` (the runout and
        the stop time interpolated within a cell and an output interval, the stop time
        at its ``REST_TOLERANCE``) meant to hold the truth with probability ``level``,
        ``(-inf, inf)`` where the columns cannot calibrate ``level``; other quantities
        are refused.  Unbounded when the forecast is refused (``refusal``).

        Parameters
        ----------
        name_or_callable : str or callable
            As for :meth:`quantity`; calibrated, a name in ``CALIBRATED_QUANTITIES``.
        level : float, default=0.9
            The share of the members (calibrated: the probability) the band holds, in
            (0, 1).

        Returns
        -------
        lower, upper : float
            ``(nan, nan)`` when no member has a value (uncalibrated) or the calibrated
            estimate is missing.

        Raises
        ------
        ValueError
            Calibrated, if ``name_or_callable`` is not a calibrated quantity.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> lower, upper = forecast.quantity_band(lambda m: float(m.h[-1, 1]), level=0.5)
        >>> round(lower, 3), round(upper, 3)
        (0.15, 0.25)
        """
        level = _check_level(level)
        if self.refusal is not None:
            return -np.inf, np.inf
        if self.calibration is not None:
            name = self._calibrated_name(name_or_callable)
            estimate = self._median(name)
            return self.calibration.quantity_interval(
                name, estimate, level, self._spread(name), self._fold_medians(name)
            )
        values = self.quantity(name_or_callable)
        if np.isnan(values).all():
            return float("nan"), float("nan")
        n_valued = int(np.count_nonzero(~np.isnan(values)))
        n_total = self.n_members + self.n_failed  # the failed members have no value either
        if failure_refusal(n_total - n_valued, n_total):
            return -np.inf, np.inf  # a few members' agreement, not the ensemble's spread
        qs = [(1 - level) / 2, (1 + level) / 2]
        with np.errstate(invalid="ignore"):  # inf - inf between two infinite ranks
            lower, upper = np.nanquantile(values, qs)
        # an infinite value (of a callable) makes the linear interpolation NaN: the outer rank
        if np.isnan(lower):
            lower = np.nanquantile(values, qs[0], method="lower")
        if np.isnan(upper):
            upper = np.nanquantile(values, qs[1], method="higher")
        return float(lower), float(upper)

    def _calibrated_name(self, name_or_callable) -> str:
        # a str first: a list or a dict is no key of the dict (TypeError: unhashable)
        if not isinstance(name_or_callable, str) or name_or_callable not in CALIBRATED_QUANTITIES:
            raise ValueError(
                f"calibrated intervals exist for {sorted(CALIBRATED_QUANTITIES)}, got "
                f"{name_or_callable!r}; the members' spread of any quantity is quantity()."
            )
        return name_or_callable

    def _function(self, name: str):
        """The quantity ``name`` as this forecast's bands read it: as the calibration's
        residuals were, or, uncalibrated, as :meth:`quantity` reads it."""
        cal = self.calibration
        if cal is None:
            return QUANTITIES[name]
        return quantity_functions(cal.quantity_definitions)[name]

    def _median(self, name: str) -> float:
        values = self.quantity(self._function(name))
        return float(np.nanmedian(values)) if np.isfinite(values).any() else float("nan")

    def _spread(self, name: str) -> float:
        return spread_of(self.quantity(self._function(name)))

    def _fold_medians(self, name: str) -> dict | None:
        """``{group: median of its members' values}`` for a calibration that pairs by
        fold (member ``k`` in fold ``k mod F``, or the calibration's ``group_members``),
        ``{member id: its value}`` for ``pairing="member"``; None otherwise."""
        cal = self.calibration
        if cal is not None and cal.pairing == "member":  # each member's own value
            values = self.quantity(self._function(name))
            return {int(k): float(v) for k, v in zip(self.member_ids, values, strict=True)}
        if cal is None or cal.pairing not in FOLD_PAIRINGS:
            return None
        groups = cal.groups()
        if groups is None:
            n_folds = int(np.max(cal.column_folds)) + 1
            groups = [
                [k for k in self.member_ids if k % n_folds == fold] for fold in range(n_folds)
            ]
        values = self.quantity(self._function(name))
        position = {k: i for i, k in enumerate(self.member_ids)}
        out = {}
        for group, members in enumerate(groups):
            v = values[[position[k] for k in members if k in position]]
            v = v[np.isfinite(v)]
            out[group] = float(np.median(v)) if v.size else float("nan")
        return out

    def why_unbounded(self, level: float = 0.9) -> str:
        """Why a ``level`` band of this forecast that came out unbounded is so, in words
        for a reader (the command line's and the plots' reason alike).

        Parameters
        ----------
        level : float, default=0.9
            The band's level, in (0, 1).

        Returns
        -------
        str
            ``"refused: <refusal>"``; for a calibration, that its columns calibrate less
            than ``level``, or else that too many of them have no score; for the members'
            spread, that too few members have a value.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> run = CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, 0.2]],
        ...                          u=np.zeros((2, 2)), column_width=0.5)
        >>> EnsembleForecast([run], failed={1: "mass drifted"}).why_unbounded()
        'refused: 1 of 2 members failed on it (all but one)'
        """
        level = _check_level(level)
        if self.refusal is not None:
            return f"refused: {self.refusal}"
        cal = self.calibration
        if cal is None:
            return "too few members with a value"
        if level > cal.max_level + 1e-12:
            return f"{cal.n_columns} training columns calibrate at most {cal.max_level:.0%}"
        return (
            f"too many of the {cal.n_columns} training columns have no score (the members "
            "that skipped one failed on it or on this column, or it has no value)"
        )

    def quantity_estimate(self, name_or_callable: str | Callable) -> float:
        """The point forecast of a quantity: the members' median, corrected by the
        calibration columns' mean residual when calibrated.

        Parameters
        ----------
        name_or_callable : str or callable
            As for :meth:`quantity`; calibrated, a name in ``CALIBRATED_QUANTITIES``.

        Returns
        -------
        float
            NaN when no member has a value.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> round(forecast.quantity_estimate(lambda m: float(m.h[-1, 1])), 12)
        0.2
        """
        if self.calibration is None:
            values = self.quantity(name_or_callable)
            return float(np.nanmedian(values)) if np.isfinite(values).any() else float("nan")
        name = self._calibrated_name(name_or_callable)
        return self.calibration.quantity_estimate(
            name, self._median(name), self._spread(name), self._fold_medians(name)
        )

    def runout_distances(
        self, threshold: float = FRONT_THRESHOLD, interpolate: bool = False
    ) -> np.ndarray:
        """:func:`~skgranular.core.quantities.runout_distance` of every member (the
        calibrated runout is interpolated within a cell: ``interpolate=True``).

        Parameters
        ----------
        threshold : float, default=1e-2
            The front's height threshold, a fraction of h0.
        interpolate : bool, default=False
            Interpolate the front within a cell.

        Returns
        -------
        ndarray of shape (n_members,)

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.runout_distances().tolist()
        [1.0, 1.0]
        """
        return self.quantity(lambda m: runout_distance(m, threshold, interpolate))

    def stopping_times(
        self,
        tolerance: float = REST_TOLERANCE,
        threshold: float = FRONT_THRESHOLD,
        interpolate: bool = False,
    ) -> np.ndarray:
        """:func:`~skgranular.core.quantities.stopping_time` of every member.

        Parameters
        ----------
        tolerance : float, default=1e-3
            The speed below which the material is at rest (scaled units).
        threshold : float, default=1e-2
            Heights above this (a fraction of h0) count as material.
        interpolate : bool, default=False
            Interpolate the stopping time within an output interval.

        Returns
        -------
        ndarray of shape (n_members,)
            NaN for a member not at rest.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.stopping_times().tolist()
        [0.0, 0.0]
        """
        return self.quantity(lambda m: stopping_time(m, tolerance, threshold, interpolate))

    def final_wall_heights(self) -> np.ndarray:
        """:func:`~skgranular.core.quantities.final_wall_height` of every member.

        Returns
        -------
        ndarray of shape (n_members,)

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.final_wall_heights().tolist()
        [0.5, 0.5]
        """
        return self.quantity(final_wall_height)

    def mean_trajectory(self) -> CollapseTrajectory:
        """The pointwise mean of ``h`` and ``u`` as a :class:`CollapseTrajectory`, for
        the plots, metrics and quantities that take one.

        Returns
        -------
        CollapseTrajectory
            Its ``settings`` record the first member's framework and grid and the
            number of members.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory, EnsembleForecast
        >>> x = np.array([0.25, 0.75])
        >>> members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
        ...     u=np.zeros((2, 2)), column_width=0.5) for c in (0.1, 0.3)]
        >>> forecast = EnsembleForecast(members)
        >>> forecast.mean_trajectory().h[1].tolist()
        [0.5, 0.2]
        """
        first = self.members[0]
        keep = ("framework", "dx", "dt", PHYSICAL_KEY)
        settings = {k: first.settings[k] for k in keep if k in first.settings}
        settings.update(source="CollapseEnsemble", n_members=self.n_members)
        settings[STATUS_KEY] = RolloutStatus().cause  # the mean itself ran to its end
        # from the first held time of any member on, the mean is partly held, not predicted
        held = [m.settings.get("held_from") for m in self.members]
        held = [float(t) for t in held if isinstance(t, numbers.Real) and not isinstance(t, bool)]
        settings["held_from"] = min(held) if held else None
        u = np.mean([m.u for m in self.members], axis=0)
        return CollapseTrajectory(
            t=self.t,
            x=self.x,
            h=self.mean,
            u=u,
            column_width=first.column_width,
            aspect_ratio=first.aspect_ratio,
            settings=settings,
        )
