"""Engineering quantities of a collapse: runout, front, stopping time, wall height, mass.

Each is a function of one :class:`~skgranular.CollapseTrajectory` (solved, forecast or
measured), in the trajectory's own units (the scaled units of eq. 3 unless the
trajectory says otherwise), with its definition stated and its threshold or tolerance
a parameter:

* the *front* at a time is the right face of the last sample whose height exceeds
  ``threshold`` (default 1e-2 of the initial column height), or, with
  ``interpolate=True``, where the profile, linear between sample centres, falls to
  ``threshold`` after that sample: a front that moves continuously with the profile
  instead of in steps of a cell;
* the *runout distance* is the final front position, and the *normalised runout* is
  ``(l_inf - l0) / l0`` with ``l0`` the initial column width (both warn when no sample
  of the last profile exceeds ``threshold``: the front is then at the wall, 0);
* the *stopping time* is the first output time from which every later profile has
  ``|u| <= tolerance`` wherever it is wet (``h > threshold``), or, with
  ``interpolate=True``, the time between that output and the one before at which the
  largest wet speed, linear in time between the two, falls to ``tolerance``; it warns,
  as the runout does, when the last profile has no wet sample;
* the *final wall height* is the height of the first sample, next to the wall;
* the *deposit mass* is ``sum(h) dx`` of the last profile.

A forecast whose rollout failed part-way (``on_failure="flag"``) ends at its last good
step, so what these read off its last profile is not the end of the collapse: each of
them warns (:class:`~skgranular.RolloutWarning`, with the cause and the time) for such
a trajectory, as :func:`front_positions`, which is per time, does not.

For the model's Coulomb problem (Kerswell 2005) the front moves as ``L + 2 t - t^2 / 2``
and stops at ``t = 2``, ``2`` beyond the gate, so the normalised runout is ``2 / L =
2 K A / tan(delta)`` (see :func:`~skgranular.column_width_from_aspect_ratio`).

Examples
--------
>>> from skgranular import simulate_collapse
>>> from skgranular.core.quantities import normalised_runout, runout_distance, stopping_time
>>> traj = simulate_collapse(column_width=0.5, dx=0.005)
>>> round(runout_distance(traj), 2), round(stopping_time(traj), 2)
(2.01, 1.86)
>>> round(normalised_runout(traj), 2)
3.02
"""

from __future__ import annotations

import numbers

import numpy as np

from skgranular._validation import check_real
from skgranular.core.base import RolloutStatus, ScaledTrajectory
from skgranular.core.defaults import FRONT_THRESHOLD, REST_TOLERANCE
from skgranular.exceptions import RolloutWarning, warn

__all__ = [
    "FRONT_THRESHOLD",
    "REST_TOLERANCE",
    "deposit_mass",
    "final_wall_height",
    "front_positions",
    "mass_fronts",
    "normalised_runout",
    "runout_distance",
    "stopping_time",
]


def _check(traj, threshold: float) -> None:
    if not isinstance(traj, ScaledTrajectory):
        raise TypeError(f"trajectory must be a CollapseTrajectory, got {type(traj).__name__}.")
    check_real(threshold, "threshold")


def failure_note(trajectory: ScaledTrajectory) -> str | None:
    """What a forecast that failed part-way says of itself, or None when it did not."""
    return RolloutStatus.from_settings(trajectory.settings).note()


def _warn_if_failed(trajectory: ScaledTrajectory, quantity: str) -> None:
    note = failure_note(trajectory)
    if note is not None:
        warn(
            f"{quantity} of a forecast whose rollout failed part-way: {note}, so this is the "
            f"{quantity} of its last good profile, at (scaled) t = {trajectory.t[-1]:.4g}, "
            "not of the end of the collapse.",
            RolloutWarning,
        )


def _warn_if_no_front(trajectory: ScaledTrajectory, threshold: float, quantity: str) -> None:
    """Warn when no sample of the last profile exceeds ``threshold``: its front is then put
    at the wall (0), which is no runout of a deposit that lies below the threshold, and no
    sample's speed counts for its rest."""
    last = np.asarray(trajectory.h[-1], dtype=float)
    if (last > threshold).any():
        return
    what = (
        f"its highest sample is {float(last.max()):.3g}" if last.any() else "it holds no material"
    )
    warn(
        f"{quantity}: no sample of the last profile (t = {float(trajectory.t[-1]):.4g}) "
        f"exceeds threshold={threshold!r} ({what}), so "
        + (
            "the deposit counts as at rest from when it fell below the threshold, moving or "
            "not; give a lower threshold."
            if quantity == "stopping_time"
            else "the front is put at the wall, 0; a deposit thinner than the threshold (a "
            "tall column's) has its front at a lower threshold, or by mass with mass_fronts."
        ),
    )


def front_positions(
    trajectory: ScaledTrajectory, threshold: float = FRONT_THRESHOLD, interpolate: bool = False
) -> np.ndarray:
    """Front position at every output time (shape ``(n_times,)``).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).
    threshold : float, default=1e-2
        Height below which the bed counts as dry.
    interpolate : bool, default=False
        Place the front where the profile, linear between the centre of the last sample
        above ``threshold`` and the next one's (or a dry bed beyond the domain), falls
        to ``threshold``, within a cell of that sample's centre, instead of at its right
        face.  The front then moves continuously as the profile does, and compares
        across grids: the face moves in whole cells.

    Returns
    -------
    ndarray of shape (n_times,)
        Positions from the wall; 0 for a dry profile.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import front_positions
    >>> front = front_positions(simulate_collapse(column_width=0.5, dx=0.01))
    >>> float(front[0]), round(float(front[-1]), 2)
    (0.5, 1.99)

    A wedge falling to zero at x = 1.0, sampled at cell centres 0.05, 0.15, ...: the
    interpolated front finds where it crosses 0.22, at x = 0.78, the face only the cell.

    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory
    >>> x = (np.arange(20) + 0.5) * 0.1
    >>> h = np.clip(1.0 - x, 0.0, None)[None]
    >>> wedge = CollapseTrajectory(t=[0.0], x=x, h=h, u=0 * h, column_width=1.0)
    >>> face = front_positions(wedge, 0.22)
    >>> within = front_positions(wedge, 0.22, interpolate=True)
    >>> round(float(face[0]), 12), round(float(within[0]), 12)
    (0.8, 0.78)
    """
    _check(trajectory, threshold)
    if not isinstance(interpolate, (bool, np.bool_)):
        raise TypeError(f"interpolate must be True or False, got {interpolate!r}.")
    if not interpolate:
        return trajectory.front_position(threshold)
    return _interpolated_front(trajectory, threshold)


def _interpolated_front(trajectory: ScaledTrajectory, threshold: float) -> np.ndarray:
    h = np.asarray(trajectory.h, dtype=float)
    x = np.asarray(trajectory.x, dtype=float)
    dx = float(trajectory.dx)
    n = x.size
    wet = h > threshold
    any_wet = wet.any(axis=1)
    last = np.where(any_wet, n - 1 - np.argmax(wet[:, ::-1], axis=1), 0)
    rows = np.arange(h.shape[0])
    above = h[rows, last]
    # beyond the domain the bed is dry; the next sample is at or below the threshold
    below = np.where(last + 1 < n, h[rows, np.minimum(last + 1, n - 1)], 0.0)
    drop = above - below
    share = np.divide(above - threshold, drop, out=np.ones_like(above), where=drop > 0)
    front = np.minimum(x[last] + np.clip(share, 0.0, 1.0) * dx, x[-1] + 0.5 * dx)
    return np.where(any_wet, front, 0.0)


def runout_distance(
    trajectory: ScaledTrajectory, threshold: float = FRONT_THRESHOLD, interpolate: bool = False
) -> float:
    """The final front position ``l_inf`` (from the wall), see :func:`front_positions`
    (``interpolate`` too).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).
    threshold : float, default=1e-2
        Height below which the bed counts as dry (:func:`front_positions`).
    interpolate : bool, default=False
        Interpolate the front within a cell (:func:`front_positions`).

    Returns
    -------
    float

    Warns
    -----
    RolloutWarning
        For a forecast whose rollout failed part-way: the value is that of its last good
        profile.
    UserWarning
        When no sample of the last profile exceeds ``threshold`` (a deposit thinner
        than it): the front is then put at the wall, 0.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import runout_distance
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01)
    >>> round(runout_distance(traj), 2), round(runout_distance(traj, threshold=1e-6), 2)
    (1.99, 2.2)
    """
    front = front_positions(trajectory, threshold, interpolate)
    _warn_if_failed(trajectory, "runout_distance")
    _warn_if_no_front(trajectory, threshold, "runout_distance")
    return float(front[-1])


def mass_fronts(trajectory: ScaledTrajectory, fraction: float = 0.99) -> np.ndarray:
    """Where ``fraction`` of the mass lies behind, at every output time, from the wall.

    A front by mass, not by height: unlike :func:`front_positions` it is not set by a
    lone grain or a thin film ahead of the deposit (a DEM column's front at 1e-2 h0 moves
    with single discs, and 0.1 h0 lies above the whole deposit of a tall column).  The
    cumulative mass of each cell-averaged profile is interpolated across the cells.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).
    fraction : float, default=0.99
        The share of the mass behind the front, in (0, 1].

    Returns
    -------
    ndarray of shape (n_times,)
        Positions in the trajectory's units; 0 for a profile without mass.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory
    >>> x = (np.arange(20) + 0.5) * 0.1                   # cells of 0.1 up to x = 2
    >>> h = np.where(x < 1, 1.0, 0.0)[None].repeat(2, 0)  # a block on 0 < x < 1
    >>> traj = CollapseTrajectory(t=[0, 1], x=x, h=h, u=0 * h, column_width=1.0)
    >>> mass_fronts(traj, 0.5).round(12).tolist(), mass_fronts(traj).round(12).tolist()
    ([0.5, 0.5], [0.99, 0.99])
    """
    _check(trajectory, FRONT_THRESHOLD)
    check_real(fraction, "fraction")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}.")
    h = np.asarray(trajectory.h, dtype=float)
    dx = float(trajectory.dx)
    faces = np.concatenate(([trajectory.x[0] - 0.5 * dx], trajectory.x + 0.5 * dx))
    cum = np.concatenate((np.zeros((h.shape[0], 1)), np.cumsum(h * dx, axis=1)), axis=1)
    target = fraction * cum[:, -1]
    # the first face with at least the mass wanted behind it, then linear within the cell
    # before it (which holds mass, so the division is by a positive number)
    k = np.minimum((cum < target[:, None]).sum(axis=1), cum.shape[1] - 1)
    rows = np.arange(h.shape[0])
    before = np.maximum(k - 1, 0)
    held = cum[rows, k] - cum[rows, before]
    share = np.divide(target - cum[rows, before], held, out=np.zeros_like(target), where=held > 0)
    out = np.where(k > 0, faces[before] + share * dx, faces[0])
    return np.where(cum[:, -1] > 0, out, 0.0)


def normalised_runout(
    trajectory: ScaledTrajectory, threshold: float = FRONT_THRESHOLD, interpolate: bool = False
) -> float:
    """``(l_inf - l0) / l0``, with ``l0`` the trajectory's initial column width (the
    front of :func:`front_positions`, ``interpolate`` too).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).
    threshold : float, default=1e-2
        Height below which the bed counts as dry (:func:`front_positions`).
    interpolate : bool, default=False
        Interpolate the front within a cell (:func:`front_positions`).

    Returns
    -------
    float

    Warns
    -----
    RolloutWarning
        For a forecast whose rollout failed part-way: the value is that of its last good
        profile.
    UserWarning
        When no sample of the last profile exceeds ``threshold`` (a deposit thinner
        than it): the front is then put at the wall, 0.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import normalised_runout, runout_distance
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01)
    >>> normalised_runout(traj) == (runout_distance(traj) - 0.5) / 0.5
    True
    """
    l0 = float(trajectory.column_width) if isinstance(trajectory, ScaledTrajectory) else 0.0
    front = front_positions(trajectory, threshold, interpolate)
    _warn_if_failed(trajectory, "normalised_runout")
    _warn_if_no_front(trajectory, threshold, "normalised_runout")
    return (float(front[-1]) - l0) / l0


def stopping_time(
    trajectory: ScaledTrajectory,
    tolerance: float = REST_TOLERANCE,
    threshold: float = FRONT_THRESHOLD,
    interpolate: bool = False,
) -> float | None:
    """First output time from which the deposit is at rest to ``tolerance``.

    At rest: ``|u| <= tolerance`` wherever ``h > threshold``, at that output time and
    every later one.  ``None`` if the last profile is not at rest.  A forecast held at
    rest past the training data's rest (``settings["held_from"]``, see
    ``CollapseForecaster(hold_after_rest=True)``) is judged by its predicted profiles
    only: its held ones are at rest by decree, so a deposit still moving when the hold
    began has no stopping time (None), as without the hold.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).
    tolerance : float, default=1e-3
        Largest speed of material at rest.
    threshold : float, default=1e-2
        Height below which a sample is dry and its speed does not count.
    interpolate : bool, default=False
        Between that output time and the one before (when the deposit was moving), the
        time at which the largest wet speed, linear in time between the two, falls to
        ``tolerance``: a stop time that moves continuously, not in output intervals.

    Returns
    -------
    float or None
        None if the last profile is not at rest.

    Warns
    -----
    RolloutWarning
        For a forecast whose rollout failed part-way: the value is that of its last good
        profile.
    UserWarning
        When no sample of the last profile exceeds ``threshold``: the deposit then
        counts as at rest from when it fell below the threshold.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import stopping_time
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01)
    >>> 1.8 < stopping_time(traj) <= traj.t_rest + 1e-12
    True
    >>> step, at_output = float(traj.t[1] - traj.t[0]), stopping_time(traj)
    >>> bool(at_output - step < stopping_time(traj, interpolate=True) <= at_output)
    True
    """
    _check(trajectory, threshold)
    check_real(tolerance, "tolerance")
    if not isinstance(interpolate, (bool, np.bool_)):
        raise TypeError(f"interpolate must be True or False, got {interpolate!r}.")
    _warn_if_failed(trajectory, "stopping_time")
    _warn_if_no_front(trajectory, threshold, "stopping_time")
    moving = (np.abs(trajectory.u) > tolerance) & (trajectory.h > threshold)
    held = trajectory.settings.get("held_from")
    if isinstance(held, numbers.Real) and not isinstance(held, bool):
        # the profiles from held_from on were not predicted: u = 0 was set
        predicted = int(np.searchsorted(trajectory.t, held - 1e-9 * max(1.0, abs(held))))
        moving = moving[: max(predicted, 1)]
    still = ~moving.any(axis=1)
    if not still[-1]:
        return None
    # the first index of the final run of resting profiles
    moving_times = np.flatnonzero(~still)
    first = 0 if moving_times.size == 0 else int(moving_times[-1]) + 1
    if not interpolate or first == 0:
        return float(trajectory.t[first])
    wet = trajectory.h[first - 1 : first + 1] > threshold
    speed = np.where(wet, np.abs(trajectory.u[first - 1 : first + 1]), 0.0).max(axis=1)
    # speed[0] > tolerance >= speed[1]: the crossing lies in (t[first - 1], t[first]]
    share = (speed[0] - tolerance) / (speed[0] - speed[1])
    t0, t1 = float(trajectory.t[first - 1]), float(trajectory.t[first])
    return t0 + share * (t1 - t0)


def final_wall_height(trajectory: ScaledTrajectory) -> float:
    """Height of the last profile next to the wall (its first sample).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).

    Returns
    -------
    float

    Warns
    -----
    RolloutWarning
        For a forecast whose rollout failed part-way: the value is that of its last good
        profile.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import final_wall_height
    >>> 0.6 < final_wall_height(simulate_collapse(column_width=0.5, dx=0.01)) < 1.0
    True
    """
    _check(trajectory, 1.0)
    _warn_if_failed(trajectory, "final_wall_height")
    return float(trajectory.h[-1, 0])


def deposit_mass(trajectory: ScaledTrajectory) -> float:
    """Mass ``sum(h) dx`` of the last profile (per unit width).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        A solved, measured or forecast collapse (scaled units).

    Returns
    -------
    float

    Warns
    -----
    RolloutWarning
        For a forecast whose rollout failed part-way: the value is that of its last good
        profile.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.quantities import deposit_mass
    >>> round(deposit_mass(simulate_collapse(column_width=0.5, dx=0.01)), 12)   # h = 1 on L
    0.5
    """
    _check(trajectory, 1.0)
    _warn_if_failed(trajectory, "deposit_mass")
    return float(trajectory.mass()[-1])
