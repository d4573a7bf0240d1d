"""Bring your own data: profiles from CSV or .npz files into :class:`CollapseTrajectory`.

Formats
-------
CSV (long format)
    A header line naming the columns, then one row per sample: ``t``, ``x``, ``h`` and,
    where known, ``u``.  Rows may come in any order; each distinct ``t`` is a profile.
    Profiles may be sampled at different positions.  A CSV written by
    :func:`~skgranular.io.writing.save_profiles` has a second line ``# written by skgranular ...``
    and ends with a line ``# end: <n> rows``; the reader refuses such a file when that last line is
    missing or the count is wrong (a truncated file), and reads CSVs from elsewhere,
    which have neither line, as they are.  The second line also records the
    trajectory's column (``scaled column {"column_width": ..., "aspect_ratio": ...}``,
    or in metres the physical ``column {...}``) and its grid (``grid {"dx": ...,
    "n_cells": ...}``, ``dx`` in the model's units): such a file is read back exactly,
    its samples taken as the cells they are (every one, up to the last) and its width
    and aspect ratio as recorded; a record that is missing or unreadable, or positions
    that are not the recorded cells' centres, are errors.  Older CSVs, without the
    records, are read as before.
.npz
    Arrays ``t`` (n_times,), ``x`` (n_points,), ``h`` (n_times, n_points) and
    optionally ``u``, on one grid for all times.  A file written by
    :meth:`CollapseTrajectory.save` is read as it is.

Positions need not be uniform: every profile is interpolated linearly onto the cell
centres ``(i + 1/2) dx`` of a uniform grid from the wall (``x = 0``) to the last sample,
``dx`` being the finest spacing of the data unless given (a CSV that records its grid is
taken as it is, unless another ``dx`` is given; positions of uniform bins written with
few digits, each within a tenth of a bin of a uniform grid, are taken on that grid).
The grid ends at the last cell face at or before the last sample: samples beyond it
that hold material (the last bin of data sampled at bin centres, half a bin past that
face) are left out, with a ``UserWarning`` naming the file and the largest height left
out; a dry sample one spacing beyond the last brings them in.
Where ``u`` is unknown it is estimated from mass conservation,
``u = -(1/h) d/dt int_0^x h dx`` (the wall lets nothing through), and that is recorded
in the trajectory's settings.

Dimensional data (metres, seconds) are scaled with eq. 3 when ``h0`` is given:
``x = x_hat tan(delta) / (h0 K)``, ``t = t_hat tan(delta) sqrt(g / (h0 K))``,
``h = h_hat / h0``, ``u = u_hat / sqrt(g h0 K)``.

Checks and limits
-----------------
:func:`load_profiles` refuses, with a one-line ``ValueError`` naming the file, what it
cannot read faithfully: files that are empty, not UTF-8 (a byte order mark is
allowed), not an .npz archive, truncated or damaged; a header naming a column twice;
fields that are not numbers, not finite, or beyond ``MAX_ABS_VALUE`` (1e12) in
magnitude; two rows for one ``(t, x)``, identical or not; a time that lacks positions
the fullest profile has, or a profile that does not span the grid (it would be padded
with ``h = 0``); repeated times or positions in an .npz (reversed or shuffled ones are
sorted); a grid of more than ``MAX_GRID_VALUES`` (5e6) values, ``n_times x
n_cells``, computed from the spacings before anything is allocated (pass a coarser
``dx``); a trajectory file whose parts disagree (its width, aspect ratio, grid and
material points, see :meth:`CollapseTrajectory.load`); and a CSV in metres whose
record of its column is missing or unreadable.  The limits live in
:mod:`skgranular.core.trajectory` (there too: .npz arrays of more than
``MAX_ARRAY_VALUES``, 2e7 values, are refused from their headers).
"""

from __future__ import annotations

import math
import numbers
import os
from typing import TYPE_CHECKING

import numpy as np

from skgranular.core._npz import MAX_ABS_VALUE, check_values
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalColumn
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    Scales,
    aspect_ratio_from_width,
)
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import warn
from skgranular.io._profile_files import (
    SCALED_UNITS,
    beyond_the_grid,
    check_complete,
    check_coverage,
    check_recorded_units,
    grid_size,
    read_csv,
    read_npz_profiles,
    recorded_cells,
    recorded_grid,
    recorded_rest,
    recorded_scaled_column,
    second_line,
    trajectory_file,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["load_profiles", "scale_to_model"]

#: ``h0`` and the first profile's tallest height disagree by more than this factor: a
#: warning (the DEM columns' first profiles are 1.02-1.08 h0 tall, a solver's exactly 1).
H0_SLACK = 2.0

#: Heights of the first profile at most this fraction of its largest are round-off of
#: the interpolation, not material, for the default ``column_width``.
WET_FRACTION = 1e-9


def scale_to_model(
    t: ArrayLike | None = None,
    x: ArrayLike | None = None,
    h: ArrayLike | None = None,
    u: ArrayLike | None = None,
    *,
    h0: float,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
    g: float = 9.81,
) -> dict:
    """Scale dimensional times, positions, heights and velocities to the model's units
    (paper eq. 3).

    Parameters
    ----------
    t, x, h, u : array-like, optional
        Dimensional values (seconds, metres, metres, metres per second).
    h0 : float
        Initial column height, in metres.
    internal_friction_angle, basal_friction_angle : float, default=27.4, 22.0
        Friction angles in degrees.
    g : float, default=9.81
        Gravitational acceleration.

    Returns
    -------
    dict of str to ndarray
        The scaled arrays under the keys given (``"t"``, ``"x"``, ``"h"``, ``"u"``).

    Examples
    --------
    >>> from skgranular.io import scale_to_model
    >>> out = scale_to_model(h=[0.1, 0.05], h0=0.1)
    >>> out["h"].tolist()
    [1.0, 0.5]
    """
    for name, value in (
        ("h0", h0),
        ("internal_friction_angle", internal_friction_angle),
        ("basal_friction_angle", basal_friction_angle),
        ("g", g),
    ):
        check_number(name, value)
    if not (math.isfinite(h0) and h0 > 0):
        raise ValueError(f"h0 must be a positive finite height, got {h0!r}.")
    if not (math.isfinite(g) and g > 0):
        raise ValueError(f"g must be positive and finite, got {g!r}.")
    scales = Scales.of(h0, internal_friction_angle, basal_friction_angle, g)
    k, tan_d = scales.earth_pressure, scales.tan_delta
    with np.errstate(all="ignore"):
        values = (k, tan_d, math.sqrt(g / (h0 * k)) if k > 0 else math.nan, h0 * k, g * h0 * k)
    if not all(math.isfinite(v) and v > 0 for v in values):
        raise ValueError(
            f"the scales of eq. 3 for h0={h0!r}, internal_friction_angle="
            f"{internal_friction_angle!r}, basal_friction_angle={basal_friction_angle!r} and "
            f"g={g!r} are not positive finite numbers (K = {k!r}, tan(delta) = {tan_d!r}): "
            "the values are beyond what floating point resolves."
        )
    return scales.to_model(t=t, x=x, h=h, u=u)


def check_number(name: str, value) -> None:
    """A real number, not a bool or a string (which would be converted silently)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}.")


#: Positions each within this share of a cell of a uniform grid are that grid's, rounded.
UNIFORM_SLACK = 0.1


def _uniform_spacing(profiles, finest: float) -> float:
    """The spacing of positions on a uniform grid, or ``finest`` for others.

    Positions written with round-off make the finest difference undershoot the spacing
    by the round-off of the largest one, and the centres ``(i + 1/2) dx`` then drift from
    the samples by ``i`` times that (1e-9 of a cell at 3e4 cells, and 3 % of a cell per
    cell for bins of 2.7 mm written to 0.1 mm): the fullest profile's mean spacing does
    not drift.  Its positions count as uniform when each lies within
    :data:`UNIFORM_SLACK` of a cell of the uniform grid through its first and last."""
    x = max((x for x, _, _ in profiles), key=len)
    mean = float(x[-1] - x[0]) / (x.size - 1)
    uniform = x[0] + mean * np.arange(x.size)
    if finest > 0 and np.all(np.abs(x - uniform) <= UNIFORM_SLACK * mean):
        return mean
    return finest


def load_profiles(
    path: str | os.PathLike,
    *,
    column_width: float | None = None,
    dx: float | None = None,
    h0: float | None = None,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
    g: float = 9.81,
) -> CollapseTrajectory:
    """Load measured or computed profiles h(x, t), and u where known, as a trajectory.

    What is read is checked, and every problem is a one-line ``ValueError`` naming the
    file: a file that is empty, not UTF-8 (a byte order mark is fine), not an .npz
    archive, truncated or damaged; a header naming a column twice; a value that is not
    a number, not finite or beyond :data:`~skgranular.core.trajectory.MAX_ABS_VALUE`;
    two rows for one ``(t, x)`` (identical or not); a time in a CSV that lacks rows the
    others have, or a profile that does not span the grid (it would be padded with
    ``h = 0``); repeated times or positions in an .npz (reversed or shuffled ones are
    sorted); a grid of more than :data:`~skgranular.core.trajectory.MAX_GRID_VALUES`
    values (``n_times x n_cells``), refused before anything is allocated; a trajectory
    file whose parts disagree (see :meth:`CollapseTrajectory.load`); and a CSV written
    by :func:`~skgranular.io.writing.save_profiles` whose second line's records of the column and
    grid are missing or unreadable, or disagree with its rows.

    Data files are read as text or with ``allow_pickle=False``, so loading one runs no
    code; so does a model file in the npz format (:func:`~skgranular.load_model`).
    Model files that are pickles (``format="pickle"``, and those of skgranular 0.1) are
    another matter: loading one runs the code it holds, so :func:`~skgranular.load_model`
    reads one only with ``allow_pickle=True``.

    Parameters
    ----------
    path : str or path-like
        A ``.csv`` or ``.npz`` file (see the module docstring for the layouts).
    column_width : float, optional
        Initial width of the column in the file's units; by default the extent of
        the first profile's material (h above ``1e-9`` of its largest height: the
        interpolation onto the grid leaves round-off beyond the last wet sample, which
        is not material); for a CSV written by :func:`~skgranular.io.writing.save_profiles`, the
        width it records (and then its aspect ratio too); for one in metres, the
        width of the column it records, which the trajectory then records too
        (``settings["physical_column"]``), so ``to_physical()`` works on it.
    dx : float, optional
        Spacing of the uniform grid, in the model's units; by default the finest
        spacing of the data, or the grid a CSV written by
        :func:`~skgranular.io.writing.save_profiles` records (whose samples are then
        taken as they are).
    h0 : float, optional
        Initial column height in the file's units: the data are dimensional and are
        scaled with eq. 3.  Without it they are taken as already scaled.  Dimensional
        data record their physical column (``settings["physical_column"]``: ``h0``, the
        width, the angles and ``g``), so that ``to_physical()``, the friction angles'
        calibration and :func:`~skgranular.fit_recipe`'s ``calibrate="auto"`` work on
        them (a CSV written by :func:`~skgranular.io.writing.save_profiles` in metres records its
        own).  A first profile whose tallest height is more than :data:`H0_SLACK` (2) times
        ``h0``, or less than half of it, is warned of (``UserWarning``): ``h0`` in other
        units than the file's.
    internal_friction_angle : float, default=27.4
        Internal friction angle in degrees, for the scaling.
    basal_friction_angle : float, default=22.0
        Basal friction angle in degrees, for the scaling.
    g : float, default=9.81
        Gravitational acceleration in m/s^2, for the scaling.

        A trajectory file written by :meth:`CollapseTrajectory.save` is read as it is,
        with :meth:`CollapseTrajectory.load`: ``h0``, the angles and ``g`` are refused
        for it (it is already scaled), and ``dx`` and ``column_width`` unless they
        equal the file's.

    Returns
    -------
    CollapseTrajectory
        The profiles on a uniform grid, in the scaled units of eq. 3.

    Examples
    --------
    >>> import os, tempfile
    >>> from skgranular.io import load_profiles
    >>> path = os.path.join(tempfile.mkdtemp(), "profiles.csv")
    >>> with open(path, "w") as fh:
    ...     _ = fh.write("t,x,h\\n" + "0,0.1,1\\n0,0.3,1\\n0,0.5,0\\n0,0.7,0\\n"
    ...                  + "0.1,0.1,0.9\\n0.1,0.3,0.6\\n0.1,0.5,0.2\\n0.1,0.7,0\\n")
    >>> traj = load_profiles(path)
    >>> traj.t.tolist(), round(traj.dx, 12), traj.h.shape
    ([0.0, 0.1], 0.2, (2, 3))
    """
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise TypeError(f"path must be a str or path-like, got {type(path).__name__} {path!r}.")
    path = os.fsdecode(path)
    for name, value in (
        ("column_width", column_width),
        ("dx", dx),
        ("h0", h0),
        ("internal_friction_angle", internal_friction_angle),
        ("basal_friction_angle", basal_friction_angle),
        ("g", g),
    ):
        if value is not None or name in ("internal_friction_angle", "basal_friction_angle", "g"):
            check_number(name, value)
    if not (math.isfinite(g) and g > 0):
        raise ValueError(f"g must be positive and finite, got {g!r}.")
    if h0 is not None and not (math.isfinite(h0) and h0 > 0):
        # before the file is read: a file's own records compared h0=0 with theirs
        raise ValueError(f"h0 must be a positive finite height, got {h0!r}.")
    if not os.path.exists(path):
        raise ValueError(f"path {path!r} does not exist.")
    if not os.path.isfile(path):
        raise ValueError(f"path {path!r} is not a file.")
    ext = os.path.splitext(path)[1].lower()
    t_rest = None  # a time of rest only a CSV written by skgranular records
    if ext == ".npz":
        read = read_npz_profiles(path)
        if isinstance(read, dict):
            angles = {
                "internal_friction_angle": internal_friction_angle,
                "basal_friction_angle": basal_friction_angle,
                "g": g,
            }
            return trajectory_file(path, read, column_width, dx, h0, angles)
    elif ext == ".csv":
        read = read_csv(path)
        second = second_line(path)
        own = recorded_scaled_column(path, second)
        t_rest = recorded_rest(path, second)
        if own is not None and h0 is not None:
            raise ValueError(
                f"h0={h0!r} is for dimensional profiles, and {path!r} is in the model's units "
                f"(its second line says {SCALED_UNITS}): load it without h0 (--h0 on the "
                "command line)."
            )
        recorded = check_recorded_units(
            path,
            {
                "height": h0,
                "internal_friction_angle": internal_friction_angle,
                "basal_friction_angle": basal_friction_angle,
                "g": g,
            },
        )
    else:
        raise ValueError(f"path must end in .csv or .npz, got {path!r}.")
    # a CSV written by skgranular records its column and grid; others, and older
    # ones, record neither
    own = own if ext == ".csv" else None
    grid = None
    if own is not None:
        grid = own["grid"]
    elif ext == ".csv" and recorded is not None:
        grid = recorded_grid(path, second)
    aspect_ratio, aspect_known = None, False
    width_source = "column_width"
    if own is not None and (
        column_width is None or math.isclose(column_width, own["column_width"], rel_tol=1e-9)
    ):
        if column_width is None:
            width_source = "the column_width its second line records,"
        column_width = own["column_width"]
        aspect_ratio, aspect_known = own["aspect_ratio"], True
    column = None
    if ext == ".csv" and recorded is not None and "width" in recorded:
        # a CSV in metres records its column: its width, not the wet extent of the
        # first profile on the grid (up to a cell wider), is the column's
        try:
            column = PhysicalColumn(
                h0, recorded["width"], internal_friction_angle, basal_friction_angle, g
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path!r}: the column its second line records: {exc}") from None
        if column_width is None:
            column_width = column.width
        elif not math.isclose(column_width, column.width, rel_tol=1e-9):
            column = None  # a width of the caller's own: the recorded column is not this one
    times, profiles = read
    if times.size < 2:
        raise ValueError(f"{path!r} holds {times.size} profile(s); a trajectory needs at least 2.")
    if times[0] < 0:
        raise ValueError(
            f"{path!r}: its first time is t={float(times[0])!r}, before the release at t = 0 "
            "(the collapse, the solver and the forecasts start there): shift the times so "
            "that the column is released at t = 0."
        )
    for time, (x, h, _) in zip(times, profiles, strict=True):
        if np.any(h < 0):
            raise ValueError(
                f"{path!r}: heights must be non-negative, found {float(h.min())!r} at "
                f"t={float(time)!r}."
            )
        if np.any(x < 0):
            raise ValueError(
                f"{path!r}: positions must be at or beyond the wall x = 0, found "
                f"{float(x.min())!r}."
            )
    check_complete(path, times, profiles)
    given_width = column_width
    units = ""
    if h0 is not None:
        scales = {
            "h0": h0,
            "internal_friction_angle": internal_friction_angle,
            "basal_friction_angle": basal_friction_angle,
            "g": g,
        }

        def scale(**kw):
            return scale_to_model(**scales, **kw)

        with np.errstate(over="ignore"):
            times = scale(t=times)["t"]
            if t_rest is not None:
                t_rest = float(scale(t=np.array([t_rest]))["t"][0])
            profiles = [
                (scale(x=x)["x"], scale(h=h)["h"], None if u is None else scale(u=u)["u"])
                for x, h, u in profiles
            ]
            if column is not None:
                column_width = column.column_width  # exactly the recorded column's
                aspect_ratio, aspect_known = column.aspect_ratio, True
            elif column_width is not None:
                column_width = float(scale(x=[column_width])["x"][0])
        label = f"scaled with h0={h0!r}"
        check_values(path, "t", times, lambda i: f"t={float(times[i])!r} ({label})")
        for x, h, u in profiles:
            for name, values in (("x", x), ("h", h), ("u", u)):
                if values is not None:
                    check_values(
                        path, name, values, lambda i, n=name, v=values: f"{n}={v[i]!r} ({label})"
                    )
        units = " (in the model's units)"
        tallest = float(np.max(profiles[0][1]))
        if not 1.0 / H0_SLACK <= tallest <= H0_SLACK:
            # h0 in other units than the file's (cm for a file in m) scales every value by
            # that factor, in silence, and the model then learns columns 100 h0 tall
            warn(
                f"{path!r}: the first profile's tallest height is {tallest * h0:.6g}, "
                f"{tallest:.3g} times h0={h0!r}, the column's initial height: are they in "
                f"the same units? The profiles are scaled with h0={h0!r} as given.",
                UserWarning,
            )
    extent = max(float(x[-1]) for x, _, _ in profiles)
    given = dx is not None
    if given and (
        isinstance(dx, bool) or not (isinstance(dx, numbers.Real) and math.isfinite(dx) and dx > 0)
    ):
        raise ValueError(f"dx must be positive and finite, got {dx!r}.")
    known_u = all(u is not None for _, _, u in profiles)
    if grid is not None and (not given or math.isclose(dx, grid["dx"], rel_tol=1e-9)):
        # the file's samples are the centres of the cells it records: taken as they are
        centres, H, U = recorded_cells(path, times, profiles, grid, positions=h0 is None)
        dx, n_cells = grid["dx"], grid["n_cells"]
        if not known_u:
            U = None
    else:
        if not given:
            spacings = [np.diff(x) for x, _, _ in profiles if x.size > 1]
            if not spacings:
                raise ValueError(f"{path!r}: every profile has a single position.")
            dx = _uniform_spacing(profiles, float(np.min(np.concatenate(spacings))))
        n_cells = grid_size(path, times, profiles, extent, dx, given)
        if n_cells < 3:
            raise ValueError(
                f"{path!r}: dx={dx!r} leaves fewer than 3 cells on the data's extent {extent:g}."
            )
        centres = (np.arange(n_cells) + 0.5) * dx
        check_coverage(path, times, profiles, centres, dx, units)
        left_out = beyond_the_grid(path, times, profiles, n_cells * dx, units)
        if left_out is not None:
            warn(left_out, UserWarning)
        H = np.stack([np.interp(centres, x, h, right=0.0) for x, h, _ in profiles])
        U = None
        if known_u:
            U = np.stack([np.interp(centres, x, u, right=0.0) for x, _, u in profiles])
            U = np.where(H > 0, U, 0.0)
    if U is None:
        # mass between the wall and x changes only by the flux through x
        with np.errstate(all="ignore"):
            cum = np.cumsum(H, axis=1) * dx
            flux = -np.gradient(cum, times, axis=0)
            U = np.divide(flux, H, out=np.zeros_like(H), where=H > 1e-6)
        with np.errstate(invalid="ignore"):
            fastest = float(np.max(np.abs(U)))
        if not fastest <= MAX_ABS_VALUE:
            n = int(np.argmin(np.diff(times)))
            size = "overflows" if not math.isfinite(fastest) else f"reaches {fastest:.3g}"
            raise ValueError(
                f"{path!r}: the velocity estimated from mass conservation {size}, beyond the "
                f"limit {MAX_ABS_VALUE:g} of values skgranular reads; the times "
                f"t={float(times[n])!r} and t={float(times[n + 1])!r} are too close for it."
            )
        U = np.where(H > 0, U, 0.0)
    if column_width is not None and not (0 < column_width <= n_cells * dx * (1 + 1e-9)):
        scaled = "" if h0 is None else f", L = {column_width:.6g} in the model's units,"
        why = (
            "not positive"
            if not column_width > 0
            else f"beyond the data's extent x = {extent:.6g}{units}: a column lies where the "
            "first profile is sampled"
        )
        shown = f"column_width={given_width!r}"
        if width_source != "column_width":
            shown = f"{width_source} {given_width!r},"
        raise ValueError(f"{path!r}: {shown}{scaled} is {why}.")
    if column_width is None:
        # centres a hair left of a dry sample get round-off from its wet neighbour
        # (1e-12 for the solver's own profiles), which would widen the column by a cell
        wet = np.flatnonzero(H[0] > WET_FRACTION * H[0].max())
        if wet.size == 0:
            raise ValueError(f"{path!r}: the first profile holds no material.")
        column_width = float((wet[-1] + 1) * dx)
    if column is None and h0 is not None:
        # dimensional data from elsewhere: their column is the height, the width and
        # the angles they were scaled with (without it, calibrate="auto" skipped them)
        angles = (internal_friction_angle, basal_friction_angle, g)
        try:
            column = (
                PhysicalColumn.from_scaled(column_width, h0, *angles)
                if given_width is None
                else PhysicalColumn(h0, given_width, *angles)  # the caller's, in metres
            )
        except (TypeError, ValueError):
            column = None  # angles eq. 3 scales with but a column refuses: none recorded
    try:
        return CollapseTrajectory(
            t=times,
            x=centres,
            h=H,
            u=U,
            column_width=column_width,
            aspect_ratio=aspect_ratio
            if aspect_known
            else aspect_ratio_from_width(
                column_width, internal_friction_angle, basal_friction_angle
            ),
            t_rest=t_rest,
            settings={
                "source": path,
                "velocity": "measured" if known_u else "estimated from mass conservation",
                "dimensional_h0": h0,
                "dx": dx,
                **({} if column is None else {PHYSICAL_KEY: column.to_dict()}),
            },
        )
    except ValueError as exc:
        raise ValueError(f"{path!r}: {exc}") from None
