"""Denoising of measured or particle-based profiles before data collection.

Profiles reduced from particles (:mod:`skgranular.io.dem`) or read from a flume carry
noise that a solver's do not: a disc more or less in a bin, a velocity averaged over
a handful of discs.  A one-step map learned from such rows learns the noise too, and a
rollout compounds it.  :func:`smooth_profiles` filters a trajectory in space and in
time with the binomial kernel ``[1, 2, 1] / 4`` applied a given number of times
(``k`` passes make the kernel ``C(2k, j) / 4^k``, ``j = 0 .. 2k``: ``2k + 1`` taps,
standard deviation ``sqrt(k / 2)`` samples), and returns a new trajectory that
records what was done in ``settings["denoise"]``.

* Heights are filtered as they are, velocities through the momentum ``h u`` (so the
  smoothed velocity is the momentum-weighted mean of its neighbourhood, zero where
  the smoothed height is zero).
* In space the wall at ``x = 0`` is a mirror (heights even, momentum odd), as in the
  frameworks, and so is the far end of the grid; the kernel is symmetric and sums to
  one, so every pass keeps the mass ``sum(h) dx`` of every profile exactly (to
  round-off) and spreads material at most ``k`` samples beyond where it was.
* In time both ends are mirrors (the first profile's ghost is itself, as is the
  last's); the weights at every time sum to one, so each smoothed profile is a convex
  combination of stored ones and keeps their common mass.  Times are unchanged; the
  filter assumes them (nearly) uniform, as outputs of a run are.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from skgranular.core.trajectory import CollapseTrajectory

__all__ = ["smooth_profiles"]

#: Heights below this carry no velocity after smoothing.
_DRY = 1e-12


def check_passes(name: str, value) -> int:
    """``value`` as a number of filter passes: a non-negative integer, or a ValueError
    naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(
            f"{name} must be a non-negative integer (a number of passes), got {value!r}."
        )
    if value < 0:
        raise ValueError(
            f"{name} must be a non-negative integer (a number of passes), got {value!r}."
        )
    return int(value)


#: Most sample updates (passes x samples) one call of :func:`smooth_profiles` may take.
MAX_SMOOTHING_WORK = 2_000_000_000


def check_smoothing_work(name: str, passes: int, n_along: int, size: int) -> None:
    """Refuse ``passes`` whose kernel (standard deviation ``sqrt(passes / 2)`` samples)
    is wider than the ``n_along`` samples it runs along, where mirrored ends are all it
    would see, or whose work would exceed :data:`MAX_SMOOTHING_WORK`."""
    std = math.sqrt(passes / 2.0)
    if n_along > 1 and std > n_along:
        raise ValueError(
            f"{name}={passes!r} passes make a kernel of standard deviation {std:.3g} "
            f"samples, wider than the {n_along} samples it smooths along; at most "
            f"{2 * n_along * n_along} passes."
        )
    work = float(passes) * size
    if work > MAX_SMOOTHING_WORK:
        raise ValueError(
            f"{name}={passes!r} passes over {size} samples are {work:.3g} sample updates, "
            f"more than {MAX_SMOOTHING_WORK:g}; use fewer passes."
        )


def _binomial_passes(a: np.ndarray, passes: int, axis: int, odd: bool) -> np.ndarray:
    """``passes`` applications of ``[1, 2, 1] / 4`` along ``axis``, each end a mirror:
    the ghost beyond an end is the end sample itself (negated when ``odd``)."""
    a = np.moveaxis(np.array(a, dtype=float, copy=True), axis, -1)
    sign = -1.0 if odd else 1.0
    for _ in range(passes):
        left = np.concatenate((sign * a[..., :1], a[..., :-1]), axis=-1)
        right = np.concatenate((a[..., 1:], sign * a[..., -1:]), axis=-1)
        a = 0.25 * left + 0.5 * a + 0.25 * right
    return np.moveaxis(a, -1, axis)


def smooth_profiles(
    trajectory: CollapseTrajectory, *, space: int = 1, time: int = 0
) -> CollapseTrajectory:
    """Smooth a trajectory's profiles in space and time, keeping its mass exactly.

    Each pass applies the binomial kernel ``[1, 2, 1] / 4``: ``space`` passes along
    the grid (the wall at ``x = 0`` and the far end are mirrors), then ``time`` passes
    along the output times (both ends mirrors).  Heights are filtered directly and
    velocities through the momentum ``h u``.  Mass ``sum(h) dx`` is kept exactly by
    the spatial passes, and by the temporal ones wherever the stored profiles share
    one mass (each smoothed profile is a convex combination of stored ones).

    Parameters
    ----------
    trajectory : CollapseTrajectory
        The profiles to smooth (scaled or not; only the grid's order matters).
    space : int, default=1
        Number of passes along ``x``: a kernel of ``2 space + 1`` samples with
        standard deviation ``sqrt(space / 2)`` samples.  ``0`` leaves space alone.
    time : int, default=0
        Number of passes along ``t``, likewise in output intervals.

    Returns
    -------
    CollapseTrajectory
        A new trajectory on the same grid and times; the input is not modified.
        Its ``settings`` are a copy of the input's with ``settings["denoise"]``
        recording ``space``, ``time``, the kernel and the standard deviations in
        samples and in the trajectory's units.  Material paths (which a filter of the
        profiles would not move consistently) are not carried over.

    Raises
    ------
    TypeError
        If ``trajectory`` is not a :class:`~skgranular.CollapseTrajectory`.
    ValueError
        If ``space`` or ``time`` is not a non-negative integer, makes a kernel wider
        than the axis it smooths (more than ``2 n^2`` passes along ``n`` samples), or
        more than :data:`MAX_SMOOTHING_WORK` sample updates (naming it).

    See Also
    --------
    skgranular.load_dem_collapses : noisy profiles reduced from discs.

    Examples
    --------
    One pass spreads a step over one sample either side; the mass stays:

    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory
    >>> from skgranular.io.denoise import smooth_profiles
    >>> h = np.array([[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]])
    >>> traj = CollapseTrajectory(t=[0.0], x=np.arange(6) + 0.5, h=h, u=0 * h,
    ...                           column_width=3.0)
    >>> smooth = smooth_profiles(traj, space=1)
    >>> smooth.h[0].tolist()
    [1.0, 1.0, 0.75, 0.25, 0.0, 0.0]
    >>> bool(smooth.mass()[0] == traj.mass()[0]), smooth.settings["denoise"]["space"]
    (True, 1)
    """
    if not isinstance(trajectory, CollapseTrajectory):
        raise TypeError(
            f"trajectory must be a CollapseTrajectory, got {type(trajectory).__name__}."
        )
    space = check_passes("space", space)
    time = check_passes("time", time)
    n_times, n_cells = trajectory.h.shape
    check_smoothing_work("space", space, n_cells, trajectory.h.size)
    check_smoothing_work("time", time if n_times > 1 else 0, n_times, trajectory.h.size)
    h = trajectory.h
    q = trajectory.h * trajectory.u
    if space:
        h = _binomial_passes(h, space, axis=1, odd=False)
        q = _binomial_passes(q, space, axis=1, odd=True)
    if time and trajectory.n_times > 1:
        h = _binomial_passes(h, time, axis=0, odd=False)
        q = _binomial_passes(q, time, axis=0, odd=False)
    h = np.maximum(h, 0.0)  # the weights are non-negative: round-off only
    u = np.divide(q, h, out=np.zeros_like(q), where=h > _DRY)
    interval = float(np.mean(np.diff(trajectory.t))) if trajectory.n_times > 1 else 0.0
    settings = dict(trajectory.settings)
    settings["denoise"] = {
        "space": space,
        "time": time,
        "kernel": "binomial [1, 2, 1] / 4, one application per pass; ends mirrored",
        "space_std_samples": math.sqrt(space / 2),
        "time_std_samples": math.sqrt(time / 2),
        "space_std": math.sqrt(space / 2) * trajectory.dx,
        "time_std": math.sqrt(time / 2) * interval,
        "previous": trajectory.settings.get("denoise"),
    }
    return CollapseTrajectory(
        t=trajectory.t.copy(),
        x=trajectory.x.copy(),
        h=h,
        u=u,
        column_width=trajectory.column_width,
        aspect_ratio=trajectory.aspect_ratio,
        settings=settings,
        t_rest=trajectory.t_rest,
    )
