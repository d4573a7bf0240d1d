"""Profiles out: a trajectory written as a CSV that :func:`~skgranular.io.load_profiles`
reads back, or losslessly as ``.npz``; every write atomic."""

from __future__ import annotations

import json
import os

import numpy as np

from skgranular._atomic import atomic_path
from skgranular._validation import check_choice
from skgranular._version import __version__
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalTrajectory
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.io._profile_files import CSV_MARKER, PHYSICAL_UNITS, SCALED_UNITS

__all__ = ["save_profiles"]


def cell_width(trajectory: CollapseTrajectory) -> float:
    """The cell width ``dx`` whose centres ``(i + 1/2) dx`` are the trajectory's positions
    exactly, when one of the candidates is (the solver's ``dx`` is, while ``x[1] - x[0]``
    differs from it by round-off); else ``x[1] - x[0]``."""
    x = trajectory.x
    n = np.arange(x.size) + 0.5
    candidates = (
        trajectory.settings.get("dx"),
        trajectory.dx,
        float(x[-1] - x[0]) / (x.size - 1),
        2.0 * float(x[0]),
    )
    for dx in candidates:
        if isinstance(dx, float) and dx > 0 and np.array_equal(n * dx, x):
            return dx
    return trajectory.dx


def save_profiles(
    trajectory: CollapseTrajectory,
    path: str | os.PathLike,
    *,
    overwrite: bool = False,
    units: str = "scaled",
) -> None:
    """Write a trajectory's profiles as a long-format CSV (``t,x,h,u``) or, for a
    ``.npz`` path, losslessly with :meth:`CollapseTrajectory.save`.

    :func:`load_profiles` reads either back exactly: the CSV's second line records
    the trajectory's column (its ``column_width`` and ``aspect_ratio``, or for
    ``units="physical"`` its :class:`~skgranular.PhysicalColumn`) and its grid (``dx``
    and the number of cells, whose centres the samples are) and its time of rest (in
    the file's units of time), so the reader takes the width, the aspect ratio, every
    cell and ``t_rest`` as they were.  The write is atomic (the file is written
    under a temporary name beside ``path`` and renamed into place when complete), and
    a CSV ends with a line ``# end: <n> rows`` by which the reader tells a complete
    file from a truncated one.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        The profiles to write.
    path : str or path-like
        The file to write, exactly: it must end in ``.csv`` or ``.npz`` (in any case).
    overwrite : bool, default=False
        Whether to replace an existing file at ``path``; without it an existing file
        is an error.
    units : {"scaled", "physical"}, default="scaled"
        For a CSV: the scaled units of eq. 3, or seconds, metres and metres per second
        through the trajectory's :class:`~skgranular.PhysicalColumn` (a trajectory
        simulated or forecast from one records it); the second line then names the
        column, and ``load_profiles(path, h0=..., internal_friction_angle=...,
        basal_friction_angle=...)`` with its values reads the file back.  An ``.npz``
        is always the scaled trajectory, which keeps its column.

    Raises
    ------
    ValueError
        When ``path`` ends in neither ``.csv`` nor ``.npz``, or ``units="physical"``
        for a trajectory that records no physical column.
    FileExistsError
        When ``path`` exists and ``overwrite`` is False.

    Examples
    --------
    >>> import os, tempfile
    >>> from skgranular import simulate_collapse
    >>> from skgranular.io import load_profiles, save_profiles
    >>> traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.5)
    >>> path = os.path.join(tempfile.mkdtemp(), "c.csv")
    >>> save_profiles(traj, path)
    >>> back = load_profiles(path, dx=traj.dx)
    >>> bool(abs(back.h - traj.h[:, : back.x.size]).max() < 1e-12)
    True
    >>> from pathlib import Path
    >>> Path(path).read_text().splitlines()[-1]
    '# end: 775 rows'
    """
    if isinstance(trajectory, PhysicalTrajectory):
        raise TypeError(
            "trajectory must be a CollapseTrajectory, got a PhysicalTrajectory: pass its "
            ".to_scaled() with units='physical' to write it in s, m and m/s."
        )
    if not isinstance(trajectory, CollapseTrajectory):
        raise TypeError(
            f"trajectory must be a CollapseTrajectory, got {type(trajectory).__name__}."
        )
    path = os.fsdecode(path)
    check_choice("units", units, ("scaled", "physical"))
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".csv", ".npz"):
        raise ValueError(f"path must end in .csv or .npz (in any case), got {path!r}.")
    view = trajectory
    column = {"column_width": trajectory.column_width, "aspect_ratio": trajectory.aspect_ratio}
    note = f"; {SCALED_UNITS}; scaled column {json.dumps(column)}"
    if units == "physical":
        if trajectory.settings.get(PHYSICAL_KEY) is None:
            raise ValueError(
                "units='physical' needs a trajectory that records its physical column (one "
                "simulated or forecast from a PhysicalColumn), and this one records none; "
                "write it with units='scaled'."
            )
        view = trajectory.to_physical()
        record = json.dumps(view.column.to_dict())
        note = f"; {PHYSICAL_UNITS}; {view.column}; column {record}"
    if ext == ".npz":
        trajectory.save(path, overwrite=overwrite)
        return

    n_t, n_x = trajectory.h.shape
    # the samples are the centres of these cells (dx in the model's units): the reader
    # takes them as they are, up to the last cell
    note += f"; grid {json.dumps({'dx': cell_width(trajectory), 'n_cells': n_x})}"
    # the time of rest, in the file's units of time (None for a run that never came to rest)
    t_rest = trajectory.t_rest
    if t_rest is not None and units == "physical":
        t_rest = float(t_rest) * view.column.time_scale
    note += f"; rest {json.dumps({'t_rest': t_rest})}"
    table = np.column_stack(
        (np.repeat(view.t, n_x), np.tile(view.x, n_t), view.h.ravel(), view.u.ravel())
    )
    marker = f"{CSV_MARKER} {__version__}{note}; a complete file ends with an end line"
    with atomic_path(path, overwrite) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(f"t,x,h,u\n{marker}\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")
        fh.write(f"# end: {table.shape[0]} rows\n")
