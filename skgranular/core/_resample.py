"""Resampling numerics shared by the frameworks and the metrics (private).

Pure functions on arrays: conservative remaps of cell-averaged profiles onto a
new spacing, linear resampling in time, the map from material points back to
fixed points, and the initial column on a grid.  The interfaces that use them
(:mod:`skgranular.learning.frameworks`, :mod:`skgranular.metrics`, the solver) validate
their arguments first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from skgranular.core.trajectory import CollapseTrajectory

__all__ = [
    "SPACING_TOLERANCE",
    "as_trajectory_list",
    "change_units",
    "check_not_finer",
    "clip_dry",
    "column_profile",
    "material_to_fixed",
    "profiles_at",
    "remap_profiles",
    "resample_times",
]

#: Relative slack of "no finer than the data": rounding of measured grids and
#: times is not invention.
SPACING_TOLERANCE = 1e-2


def change_units(
    traj: CollapseTrajectory, *, length: float, height: float, time: float, settings: dict
) -> CollapseTrajectory:
    """The same trajectory in other units: lengths (positions, the column width, the
    material points' positions) times ``length``, heights times ``height``, times times
    ``time`` and velocities times ``length / time``, with ``settings`` as its settings."""
    speed = length / time

    def times(values, factor):
        return None if values is None else np.asarray(values) * factor

    return CollapseTrajectory(
        t=traj.t * time,
        x=traj.x * length,
        h=traj.h * height,
        u=traj.u * speed,
        column_width=traj.column_width * length,
        aspect_ratio=traj.aspect_ratio,
        settings=settings,
        material_x0=times(traj.material_x0, length),
        material_x=times(traj.material_x, length),
        material_h=times(traj.material_h, height),
        material_u=times(traj.material_u, speed),
        t_rest=None if traj.t_rest is None else traj.t_rest * time,
    )


def check_not_finer(value: float, spacing: float, name: str, what: str, advice: str = "") -> None:
    """Refuse a spacing ``value`` finer than the data's ``spacing`` (it would invent data)."""
    if value < spacing * (1.0 - SPACING_TOLERANCE):
        raise ValueError(
            f"{name}={value!r} is finer than the trajectory's {what} {spacing:g}"
            + (advice or f"; use {name} >= the {what} of the data.")
        )


def as_trajectory_list(trajectories) -> list[CollapseTrajectory]:
    """A non-empty list of trajectories from one trajectory or a sequence of them."""
    if isinstance(trajectories, CollapseTrajectory):
        return [trajectories]
    if isinstance(trajectories, (str, bytes)) or not isinstance(trajectories, Sequence):
        raise TypeError(
            "trajectories must be a CollapseTrajectory or a sequence of them, got "
            f"{type(trajectories).__name__}."
        )
    out = list(trajectories)
    if not out:
        raise ValueError("trajectories must hold at least one trajectory, got an empty sequence.")
    for k, traj in enumerate(out):
        if not isinstance(traj, CollapseTrajectory):
            # a PhysicalTrajectory (in metres) holds the scaled one it was made from
            hint = (
                "; its .scaled is one"
                if isinstance(getattr(traj, "scaled", None), CollapseTrajectory)
                else ""
            )
            raise TypeError(
                f"trajectories[{k}] must be a CollapseTrajectory, got {type(traj).__name__}{hint}."
            )
    return out


def resample_times(traj: CollapseTrajectory, dt: float):
    """Sample times ``t0 + n dt`` and profiles linearly interpolated there.

    Returns ``(t, h, u)`` with ``t`` of shape (n_samples,).
    """
    if traj.n_times < 2:
        raise ValueError(
            f"the trajectory holds a single profile (t={float(traj.t[0])!r}): no step to "
            f"learn from at dt={dt!r}."
        )
    spacing = float(np.max(np.diff(traj.t)))
    check_not_finer(
        dt,
        spacing,
        "dt",
        "output interval",
        ": resampling would invent states between outputs; use dt >= the interval.",
    )
    duration = traj.t[-1] - traj.t[0]
    n = int(math.floor(duration / dt + 1e-9))
    if n < 1:
        raise ValueError(
            f"dt={dt!r} is longer than the trajectory ({duration:g}): no step to learn from."
        )
    times = traj.t[0] + dt * np.arange(n + 1)
    times[-1] = min(times[-1], traj.t[-1])
    h, u = profiles_at(traj.t, traj.h, traj.u, times)
    return times, h, u


def profiles_at(t: np.ndarray, h: np.ndarray, u: np.ndarray, times: np.ndarray):
    """Profiles ``(h, u)`` stored at times ``t``, interpolated linearly onto ``times``
    and held at the first and last stored profiles outside them.  A time within 1e-9
    of an interval's length of a stored one takes the stored profile itself, free of
    round-off."""
    if t.size == 1:
        return np.repeat(h, times.size, axis=0), np.repeat(u, times.size, axis=0)
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 2)
    w = np.clip((times - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0)[:, None]
    H = h[k] * (1 - w) + h[k + 1] * w
    U = u[k] * (1 - w) + u[k + 1] * w
    for hit, idx in ((w[:, 0] < 1e-9, k), (w[:, 0] > 1 - 1e-9, k + 1)):
        H[hit], U[hit] = h[idx[hit]], u[idx[hit]]
    return H, U


def remap_profiles(x: np.ndarray, h: np.ndarray, u: np.ndarray, dx: float, n_points: int):
    """Conservative remap of cell-averaged profiles onto cells of size ``dx``.

    Mass and momentum of every new cell are the integrals of the piecewise-constant
    source profiles over it, so total mass is kept exactly where the new grid
    covers the old one; ``U`` is momentum over mass (zero where dry).
    """
    src_dx = x[1] - x[0]
    check_not_finer(dx, src_dx, "dx", "grid spacing")
    ratio = dx / src_dx
    k = int(round(ratio))
    if abs(ratio - k) < 1e-9 and abs(x[0] - 0.5 * src_dx) < 1e-9 * src_dx:
        # whole source cells per new cell: block sums, free of cumsum round-off
        n_src = k * n_points
        pad = max(0, n_src - x.size)
        hp = np.pad(h, ((0, 0), (0, pad)))[:, :n_src]
        up = np.pad(u, ((0, 0), (0, pad)))[:, :n_src]
        if k == 1:
            return hp.copy(), up.copy()
        mass = hp.reshape(h.shape[0], n_points, k).sum(axis=2)
        mom = (hp * up).reshape(h.shape[0], n_points, k).sum(axis=2)
        H = mass / k
        U = np.divide(mom, mass, out=np.zeros_like(mom), where=H > 1e-12)
        return H, U
    faces = x[0] - 0.5 * src_dx + src_dx * np.arange(x.size + 1)
    cum_h = np.zeros((h.shape[0], x.size + 1))
    cum_q = np.zeros_like(cum_h)
    np.cumsum(h * src_dx, axis=1, out=cum_h[:, 1:])
    np.cumsum(h * u * src_dx, axis=1, out=cum_q[:, 1:])
    new_faces = dx * np.arange(n_points + 1)
    s = np.clip((new_faces - faces[0]) / src_dx, 0.0, x.size)
    j = np.minimum(np.floor(s).astype(np.int64), x.size - 1)
    w = s - j
    big_h = cum_h[:, j] * (1 - w) + cum_h[:, j + 1] * w
    big_q = cum_q[:, j] * (1 - w) + cum_q[:, j + 1] * w
    H = np.maximum(np.diff(big_h, axis=1) / dx, 0.0)
    Q = np.diff(big_q, axis=1) / dx
    U = np.divide(Q, H, out=np.zeros_like(Q), where=H > 1e-12)
    return H, U


def material_to_fixed(x_mat, h_mat, u_mat, X):
    """Interpolate material-point values back onto the fixed points X (paper Fig. 2b),
    with the wall mirror on the left and dry beyond the last point."""
    # material points cannot overtake each other; where rounding or a large step
    # makes them, the later one is held level with the earlier
    x_mat = np.maximum.accumulate(x_mat)
    xs = np.concatenate((-x_mat[:1], x_mat))
    hs = np.concatenate((h_mat[:1], h_mat))
    us = np.concatenate((-u_mat[:1], u_mat))
    if xs[0] == xs[1]:  # the first point sits on the wall: no mirror needed
        xs, hs, us = xs[1:], hs[1:], us[1:]
    h_new = np.interp(X, xs, hs, right=0.0)
    u_new = np.interp(X, xs, us, right=0.0)
    u_new = np.where(h_new > 0.0, u_new, 0.0)
    return h_new, u_new


def column_profile(column_width: float, dx: float, n_cells: int) -> np.ndarray:
    """Cell averages of the column ``h = 1`` on ``0 < x < L``: the gate falls inside
    a cell in general, and that cell holds the part of the column it covers."""
    x = (np.arange(n_cells) + 0.5) * dx
    return np.clip((column_width - (x - 0.5 * dx)) / dx, 0.0, 1.0)


def clip_dry(h_pred: np.ndarray, u_pred: np.ndarray, dry_depth: float):
    """Predicted heights at most ``dry_depth`` are regression noise, not material: set
    them and their velocities to zero.  NaN stays NaN, for the caller to see."""
    h = h_pred.copy()
    h[h <= dry_depth] = 0.0
    return h, np.where(h != 0.0, u_pred, 0.0)
