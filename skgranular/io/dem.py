"""Discrete-element (DEM) columns: particles reduced to depth-averaged profiles, and a dataset.

A collapse computed with discs (here with LAMMPS, ``benchmarks/dem/run_dem.py``) is
reduced to the profiles the depth-averaged model speaks, on bins of width ``b`` from the
wall (bin ``k`` covers ``k b <= x < (k + 1) b``):

* the area of every disc is split *exactly* across the bins it overlaps (the area of a
  disc between two vertical lines is that of two circular segments), so no disc is
  counted whole in one bin when it straddles an edge; the part of a disc against the
  wall that lies beyond it goes to the first bin, so every disc gives all its area, and
  a disc reaching beyond the last bin is refused (choose ``n_bins`` to hold every disc,
  or leave it out);
* the height of a bin is its disc area over ``b`` and over the column's packing
  fraction ``phi`` (the settled column's disc area over ``h0 l0``), so a column packed
  as the settled one has its height, and ``sum(h) b phi`` is the total disc area
  exactly (to round-off) at every time;
* the velocity of a bin is the area-weighted (for discs of one density,
  momentum-weighted) mean of the discs' horizontal velocities, ``sum(a vx) / sum(a)``
  over the parts ``a`` of discs in the bin, and zero in an empty bin.

Only positions, radii and horizontal velocities enter: the vertical positions do not
(a depth-averaged profile holds the material above each point of the bed, wherever it
is).

The package ships such a dataset, six columns of aspect ratios 0.5 to 2 collapsed in
2D DEM (:func:`load_dem_collapses`; the model and its parameters are stated in
``benchmarks/dem/README.md`` and in each record of :func:`load_dem_metadata`).

Examples
--------
>>> import numpy as np
>>> from skgranular.io.dem import particles_to_profiles
>>> centres, h, u = particles_to_profiles([0.5, 1.0], [0.25, 0.25], [1.0, 3.0],
...                                       bin_width=1.0, n_bins=2, packing_fraction=1.0)
>>> centres.tolist(), bool(np.isclose(h.sum() * 1.0, 2 * np.pi * 0.25**2))
([0.5, 1.5], True)
"""

from __future__ import annotations

import json
import math
import numbers
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core._npz import MAX_ARRAY_VALUES
from skgranular.core.physical import SETTINGS_KEY, PhysicalColumn
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    Scales,
)
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.io.profiles import load_profiles

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "DEM_ASPECT_RATIOS",
    "dem_data_dir",
    "load_dem_collapses",
    "load_dem_metadata",
    "particles_to_profiles",
]

#: Nominal aspect ratios ``h0 / l0`` of the shipped DEM columns.
DEM_ASPECT_RATIOS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)

_METADATA = "metadata.json"

#: Most bins over all frames (``n_frames x n_bins``) the reduction lays out, and most
#: disc-bin visits it makes (``(span + 1) x n_frames x (n_discs + n_bins)``, span the
#: bins a disc covers), checked before anything is allocated: a bin width in the wrong
#: units must be refused, not exhaust memory or run for hours.  The shipped columns
#: need 1.4e4 values and 7e5 visits.
MAX_BIN_VALUES = MAX_ARRAY_VALUES
MAX_BIN_VISITS = 1e9


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}.")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}.")
    return value


def _segment_area(s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Area of a disc of radius ``r`` left of the line at signed distance ``s`` from its
    centre: ``s sqrt(r^2 - s^2) + r^2 asin(s / r) + pi r^2 / 2``, with ``s`` clipped to
    ``[-r, r]``."""
    s = np.clip(s, -r, r)
    return s * np.sqrt(np.maximum(r * r - s * s, 0.0)) + r * r * (np.arcsin(s / r) + 0.5 * np.pi)


def _as_frames(name: str, value, n_discs: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise ValueError(
            f"{name} must have shape (n_discs,) or (n_frames, n_discs) with n_discs >= 1, "
            f"got shape {np.shape(value)}."
        )
    if n_discs is not None and arr.shape[1] != n_discs:
        raise ValueError(f"{name} holds {arr.shape[1]} discs per frame, radius {n_discs}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, found {arr[~np.isfinite(arr)][0]!r}.")
    return arr


def check_within_bins(X: np.ndarray, r: np.ndarray, n_bins: int, bin_width: float) -> None:
    """Refuse discs (frames x discs ``X``, radii ``r``) that reach beyond the last of
    ``n_bins`` bins: their area would be moved into it without a word."""
    end = n_bins * bin_width
    right = X + r
    beyond = right > end
    if not beyond.any():
        return
    frame, disc = (int(i[0]) for i in np.nonzero(beyond))
    count = int(beyond.sum())
    reach = right[beyond]
    needed = math.floor(float(reach.max()) / bin_width) + 1
    raise ValueError(
        f"{count} disc position(s) reach beyond the binned domain [0, {end:g}] (n_bins="
        f"{n_bins} of bin_width={bin_width!r}): their right edges x + radius lie from "
        f"{float(reach.min()):g} to {float(reach.max()):g} (first: disc {disc} in frame "
        f"{frame}, x={float(X[frame, disc])!r}); give n_bins >= {needed:g}, or leave n_bins "
        "out to bin every disc."
    )


def particles_to_profiles(
    x: ArrayLike,
    radius: ArrayLike,
    vx: ArrayLike,
    *,
    bin_width: float,
    packing_fraction: float,
    n_bins: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth-averaged profiles ``h(x)``, ``u(x)`` of discs, frame by frame.

    Each disc's area is split exactly across the bins ``[k b, (k + 1) b)`` it
    overlaps (the part of a disc against the wall that lies beyond it goes to the first
    bin; a disc reaching beyond the last bin's edge is an error, not moved into it);
    ``h = (disc area in the bin) / (b phi)`` and ``u = sum(a vx) / sum(a)`` over the
    parts ``a`` of discs in the bin (0 where the bin is empty).  So
    ``sum(h) b phi`` is the total disc area, exactly to round-off, at every frame.

    Parameters
    ----------
    x : array-like of shape (n_discs,) or (n_frames, n_discs)
        Horizontal positions of the disc centres, the wall at ``x = 0``.
    radius : array-like of shape (n_discs,)
        Disc radii, positive (the same discs in every frame).
    vx : array-like of the shape of ``x``
        Horizontal velocities of the discs.
    bin_width : float
        Width ``b`` of the bins, in the units of ``x``.
    packing_fraction : float
        Area fraction ``phi`` of discs in the settled column (disc area over
        ``h0 l0``), in (0, 1].
    n_bins : int, optional
        Number of bins, the binned domain ``[0, n_bins b]``; by default enough to hold
        the rightmost disc of any frame.  Every disc must lie within it.

    Returns
    -------
    centres : ndarray of shape (n_bins,)
        Bin centres ``(k + 1/2) b``.
    h : ndarray of shape (n_frames, n_bins)
        Heights (``(n_bins,)`` for one frame given as 1-D ``x``).
    u : ndarray of the shape of ``h``
        Area-weighted mean horizontal velocities.

    Raises
    ------
    ValueError
        Naming the argument: shapes that disagree, non-finite values, radii that are
        not positive, a disc centre left of the wall, a non-positive ``bin_width``, a
        ``packing_fraction`` outside (0, 1], an ``n_bins`` that is not a positive
        integer, or discs that reach beyond the last bin (naming how many, and how far).

    Examples
    --------
    A disc of radius 0.5 centred on the edge between two bins gives each half its area:

    >>> import numpy as np
    >>> from skgranular.io.dem import particles_to_profiles
    >>> centres, h, u = particles_to_profiles([1.0], [0.5], [2.0], bin_width=1.0,
    ...                                       packing_fraction=0.5, n_bins=3)
    >>> np.round(h / (np.pi * 0.25), 12).tolist(), u.tolist()
    ([1.0, 1.0, 0.0], [2.0, 2.0, 0.0])
    """
    bin_width = _positive("bin_width", bin_width)
    phi = _positive("packing_fraction", packing_fraction)
    if phi > 1.0:
        raise ValueError(f"packing_fraction must be in (0, 1], got {packing_fraction!r}.")
    r = np.asarray(radius, dtype=float)
    if r.ndim != 1 or r.size == 0:
        raise ValueError(f"radius must have shape (n_discs,), got shape {np.shape(radius)}.")
    bad = ~(np.isfinite(r) & (r > 0))
    if bad.any():
        raise ValueError(f"radius must be positive and finite, found {float(r[bad][0])!r}.")
    squeeze = np.ndim(x) == 1
    X = _as_frames("x", x, r.size)
    V = _as_frames("vx", vx, r.size)
    if V.shape != X.shape:
        raise ValueError(f"vx must have the shape of x {np.shape(x)}, got {np.shape(vx)}.")
    if np.any(X < 0):
        raise ValueError(f"x must be at or beyond the wall x = 0, found {float(X.min())!r}.")
    edge = float(np.max(X + r))
    if n_bins is None:
        n_bins = math.floor(edge / bin_width) + 1 if edge / bin_width < 2**62 else math.inf
    elif isinstance(n_bins, bool) or not isinstance(n_bins, numbers.Integral) or n_bins < 1:
        raise ValueError(f"n_bins must be a positive integer, got {n_bins!r}.")
    n_frames, n_discs = X.shape
    if n_frames * n_bins > MAX_BIN_VALUES:
        raise ValueError(
            f"bin_width={bin_width!r} gives {n_frames} frame(s) of {float(n_bins):.3g} bins "
            f"(the rightmost disc reaches x = {edge:g}), more than {MAX_BIN_VALUES:g} values; "
            "use wider bins or fewer n_bins."
        )
    n_bins = int(n_bins)
    check_within_bins(X, r, n_bins, bin_width)
    # the bins a disc overlaps, k0 .. k0 + span, clipped to the grid
    span = int(math.ceil(2.0 * float(r.max()) / bin_width)) + 1
    visits = (span + 1) * n_frames * (n_discs + n_bins)
    if visits > MAX_BIN_VISITS:
        raise ValueError(
            f"bin_width={bin_width!r} is {2.0 * float(r.max()) / bin_width:.3g} times narrower "
            f"than the largest disc (radius {float(r.max()):g}): splitting {n_discs} discs "
            f"over {n_bins} bins in {n_frames} frame(s) would take {visits:.3g} steps, more "
            f"than {MAX_BIN_VISITS:g}; use wider bins."
        )
    # in float, then to integers (every disc lies within the bins, checked above)
    k0 = np.clip(np.floor((X - r) / bin_width), 0, n_bins - 1).astype(np.int64)
    area = np.zeros((n_frames, n_bins))
    mom = np.zeros((n_frames, n_bins))
    row = (np.arange(n_frames) * n_bins)[:, None]
    below = np.zeros_like(X)  # area of each disc left of the current bin's left edge
    for j in range(span + 1):
        k = k0 + j
        last = k >= n_bins - 1
        right = np.where(last, np.inf, (k + 1) * bin_width)
        upto = _segment_area(right - X, r)
        part = np.where(k <= n_bins - 1, upto - below, 0.0)
        below = np.where(k <= n_bins - 1, upto, below)
        idx = (row + np.minimum(k, n_bins - 1)).ravel()
        area += np.bincount(idx, part.ravel(), n_frames * n_bins).reshape(area.shape)
        mom += np.bincount(idx, (part * V).ravel(), n_frames * n_bins).reshape(area.shape)
    h = area / (bin_width * phi)
    u = np.divide(mom, area, out=np.zeros_like(mom), where=area > 0)
    centres = (np.arange(n_bins) + 0.5) * bin_width
    if squeeze:
        return centres, h[0], u[0]
    return centres, h, u


def dem_data_dir() -> str:
    """The folder of the shipped DEM dataset (``skgranular/datasets/dem``).

    Returns
    -------
    str
        An absolute path.

    Examples
    --------
    >>> import os
    >>> from skgranular.io.dem import dem_data_dir
    >>> os.path.isfile(os.path.join(dem_data_dir(), "metadata.json"))
    True
    """
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.join(package, "datasets", "dem")


def load_dem_metadata() -> dict:
    """What the shipped DEM dataset holds: the model's parameters and one record per column.

    Returns
    -------
    dict
        ``"parameters"`` (the DEM model, SI units), ``"lammps_version"`` and
        ``"columns"``, a list of records with the column's ``h0``, ``l0`` (m),
        ``packing_fraction``, ``aspect_ratio`` (measured ``h0 / l0``),
        ``aspect_ratio_nominal``, ``n_discs``, ``file`` and the run's times.

    Examples
    --------
    >>> from skgranular.io.dem import DEM_ASPECT_RATIOS, load_dem_metadata
    >>> meta = load_dem_metadata()
    >>> tuple(c["aspect_ratio_nominal"] for c in meta["columns"]) == DEM_ASPECT_RATIOS
    True
    """
    with open(os.path.join(dem_data_dir(), _METADATA), encoding="utf-8") as fh:
        return json.load(fh)


def check_ratio(k: int, value) -> None:
    """Refuse a bool among the aspect ratios asked for: ``True`` would be read as 1."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(
            f"aspect_ratios[{k}] must be a number, got bool {value!r} (which would be read as 1)."
        )


def record_scaling(
    traj: CollapseTrajectory,
    h0: float,
    l0: float,
    internal_friction_angle: float,
    basal_friction_angle: float,
    g: float,
) -> None:
    """Record in ``traj.settings`` how a DEM run was scaled: the angles and the scales of
    eq. 3 (``"scaling"``) and the physical column (``"physical_column"``).  Angles that
    :class:`~skgranular.PhysicalColumn` refuses (``delta >= phi``) are refused here,
    rather than a trajectory without its column, which ``calibrate="auto"`` would skip
    in silence."""
    scales = Scales.of(h0, internal_friction_angle, basal_friction_angle, g)
    traj.settings["scaling"] = {
        "internal_friction_angle": internal_friction_angle,
        "basal_friction_angle": basal_friction_angle,
        "g": g,
        "length_m": scales.length,
        "time_s": scales.time,
        "velocity_m_s": scales.velocity,
    }
    column = PhysicalColumn(h0, l0, internal_friction_angle, basal_friction_angle, g)
    traj.settings[SETTINGS_KEY] = column.to_dict()


def load_dem_collapses(
    aspect_ratios: Sequence[float] | None = None,
    *,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
    g: float = 9.81,
) -> list[CollapseTrajectory]:
    """The shipped 2D DEM collapses, scaled with eq. 3 through :func:`~skgranular.load_profiles`.

    Each file holds dimensional profiles (s, m, m/s); it is read with
    ``load_profiles(path, h0=h0, column_width=l0, ...)`` and the column's measured
    ``h0`` and ``l0``, so the trajectory is in the model's units for the friction
    angles given.  Its ``settings["dem"]`` holds the column's record (see
    :func:`load_dem_metadata`) and ``settings["scaling"]`` the angles, ``g`` and the
    scales of eq. 3 (``"length_m"``, ``"time_s"``, ``"velocity_m_s"``: metres, seconds
    and metres per second per scaled unit); it also records its
    :class:`~skgranular.PhysicalColumn` (``basal_friction_angle`` must be below
    ``internal_friction_angle``), so ``traj.to_physical()`` gives the profiles back in
    metres and seconds.  Every run
    ended once its discs were at rest (``benchmarks/dem/README.md``), so ``t_rest`` is
    the last output time.

    Parameters
    ----------
    aspect_ratios : sequence of float, optional
        Nominal aspect ratios to load, from :data:`DEM_ASPECT_RATIOS`; all by default.
    internal_friction_angle, basal_friction_angle : float, default=27.4, 22.0
        Friction angles in degrees for the scaling.
    g : float, default=9.81
        Gravitational acceleration of the runs.

    Returns
    -------
    list of CollapseTrajectory
        In the order of ``aspect_ratios``.

    Examples
    --------
    >>> from skgranular.io.dem import load_dem_collapses
    >>> [traj] = load_dem_collapses([1.0])
    >>> round(traj.aspect_ratio, 1), bool(abs(traj.h[0, 2:5].mean() - 1) < 0.1)
    (1.0, True)
    >>> scales = traj.settings["scaling"]
    >>> round(float(traj.dx * scales["length_m"]), 9)   # the 5 mm bins, in metres
    0.005
    >>> round(float(traj.to_physical().dx), 9)
    0.005
    """
    meta = load_dem_metadata()
    columns = {float(c["aspect_ratio_nominal"]): c for c in meta["columns"]}
    if aspect_ratios is None:
        aspect_ratios = sorted(columns)
    elif np.ndim(aspect_ratios) == 0:
        raise ValueError(f"aspect_ratios must be a sequence of numbers, got {aspect_ratios!r}.")
    out = []
    for k, a in enumerate(aspect_ratios):
        check_ratio(k, a)
        record = columns.get(float(a)) if isinstance(a, numbers.Real) else None
        if record is None:
            raise ValueError(
                f"aspect_ratios: no DEM column of nominal aspect ratio {a!r}; the dataset holds "
                f"{sorted(columns)}."
            )
        h0 = record["h0"]
        traj = load_profiles(
            os.path.join(dem_data_dir(), record["file"]),
            h0=h0,
            column_width=record["l0"],
            internal_friction_angle=internal_friction_angle,
            basal_friction_angle=basal_friction_angle,
            g=g,
        )
        traj.settings["dem"] = dict(record)
        record_scaling(traj, h0, record["l0"], internal_friction_angle, basal_friction_angle, g)
        traj.t_rest = float(traj.t[-1])  # every run ended once its discs were at rest
        out.append(traj)
    return out
