"""The trajectory type: a sequence of depth profiles h(x, t), u(x, t) of one collapse.

Every part of skgranular speaks this type: the bundled solver returns it, the
data-collection frameworks read it, and the forecaster's rollouts are returned
as it, so plots and metrics work on solved and predicted collapses alike.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skgranular._atomic import atomic_path
from skgranular._validation import check_not_bool, check_positive, check_real
from skgranular._version import __version__
from skgranular.core._npz import (  # noqa: F401 (the limits are documented here, on the type)
    ARRAY_NAMES,
    MAX_ABS_VALUE,
    MAX_ARRAY_VALUES,
    MAX_FILE_VALUES,
    MAX_GRID_VALUES,
    TRAJECTORY_FORMAT,
    check_material_shapes,
    check_parts,
    check_values,
    read_meta,
    read_npz_arrays,
)
from skgranular.core.base import RolloutStatus
from skgranular.core.defaults import FRONT_THRESHOLD
from skgranular.core.physical import (
    SETTINGS_KEY,
    PhysicalColumn,
    PhysicalTrajectory,
    physical_column_of,
)

__all__ = ["CollapseTrajectory", "material_point_positions", "sample_profiles"]


def _check_profiles(x: np.ndarray, values: np.ndarray, name: str, min_cells: int = 2) -> None:
    """Refuse positions that are not a uniform increasing grid, and profiles whose last
    axis is not one value per position: the interpolation would run on, silently."""
    if x.ndim != 1 or x.size < min_cells:
        raise ValueError(
            f"x must be a 1-D array of at least {min_cells} positions, got shape {x.shape}."
        )
    if x.size > 1:
        spacing = np.diff(x)
        if not (
            np.all(np.isfinite(x))
            and np.all(spacing > 0)
            and np.allclose(spacing, spacing[0], rtol=1e-6, atol=0)
        ):
            raise ValueError(
                "x must be finite, uniformly spaced and increasing, got spacings from "
                f"{float(np.min(spacing))!r} to {float(np.max(spacing))!r}."
            )
    if values.ndim not in (1, 2) or values.shape[-1] != x.size:
        raise ValueError(
            f"{name} must have shape (n_cells,) or (n_rows, n_cells) with n_cells = len(x) = "
            f"{x.size}, got shape {values.shape}."
        )


def _check_finite(name: str, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        bad = np.unravel_index(int(np.flatnonzero(~np.isfinite(values))[0]), values.shape)
        where = ", ".join(str(int(i)) for i in bad)
        raise ValueError(f"{name} must be finite, got {name}[{where}]={float(values[bad])!r}.")


def material_point_mass(x: np.ndarray, h: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Cumulative mass between the wall and each of ``positions`` for one cell-averaged
    profile ``h`` on cell centres ``x``: the inverse of :func:`material_point_positions`."""
    dx = x[1] - x[0]
    faces = np.concatenate(([x[0] - 0.5 * dx], x + 0.5 * dx))
    cum = np.concatenate(([0.0], np.cumsum(h * dx)))
    return np.interp(positions, faces, cum)


def material_point_positions(
    x: np.ndarray, h: np.ndarray, mass_coordinate: np.ndarray
) -> np.ndarray:
    """Positions of material points given by their cumulative-mass coordinate.

    In a depth-averaged flow, a vertical material column moving with the
    depth-averaged velocity keeps the mass between itself and the wall,
    ``m = int_0^x h dx``, constant.  Inverting the cumulative mass of each
    profile therefore tracks material points exactly as far as the profile is
    exact, with no time integration and no drift.

    Parameters
    ----------
    x : ndarray of shape (n_cells,)
        Uniformly spaced cell centres, the first at ``dx / 2`` from the wall.
    h : ndarray of shape (n_times, n_cells) or (n_cells,)
        Cell-averaged heights.
    mass_coordinate : ndarray of shape (n_points,)
        The mass between each material point and the wall.

    Returns
    -------
    ndarray of shape (n_times, n_points) or (n_points,)
        Positions; where several positions hold the same mass (a dry gap),
        the leftmost is returned, so the last material point sits at the front.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import material_point_positions
    >>> x = np.array([0.25, 0.75, 1.25, 1.75])
    >>> material_point_positions(x, np.array([1.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.25, 1.0]))
    array([0.  , 0.25, 1.  ])
    """
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    m = np.asarray(mass_coordinate, dtype=float)
    _check_profiles(x, h, "h", min_cells=1)
    _check_finite("h", h)
    if np.any(h < 0):
        raise ValueError(f"h must be non-negative, its minimum is {float(h.min())!r}.")
    _check_finite("mass_coordinate", m)
    if m.ndim != 1:
        raise ValueError(f"mass_coordinate must be 1-D, got shape {m.shape}.")
    squeeze = h.ndim == 1
    h2 = np.atleast_2d(h)
    dx = x[1] - x[0] if x.size > 1 else 2.0 * x[0]
    faces = np.concatenate(([x[0] - 0.5 * dx], x + 0.5 * dx))
    cum = np.zeros((h2.shape[0], h2.shape[1] + 1))
    np.cumsum(h2 * dx, axis=1, out=cum[:, 1:])
    total = cum[:, -1:]
    target = np.minimum(m[None, :], total)
    # One searchsorted over all rows at once: shift row n by n * (max mass + 1)
    # so the concatenated cumulative masses stay sorted.
    shift = (np.arange(h2.shape[0]) * (float(total.max()) + 1.0))[:, None]
    flat = (cum + shift).ravel()
    j = np.searchsorted(flat, (target + shift).ravel(), side="left").reshape(target.shape)
    j = j - np.arange(h2.shape[0])[:, None] * cum.shape[1]
    # first face whose cumulative mass reaches the target: the leftmost inverse
    j = np.clip(j, 1, cum.shape[1] - 1)
    lo = np.take_along_axis(cum, j - 1, axis=1)
    hi = np.take_along_axis(cum, j, axis=1)
    span = hi - lo
    frac = np.divide(target - lo, span, out=np.zeros_like(target), where=span > 0)
    out = faces[j - 1] + np.clip(frac, 0.0, 1.0) * dx
    out = np.where(target <= 0.0, faces[0], out)
    return out[0] if squeeze else out


def sample_profiles(
    x: np.ndarray, values: np.ndarray, positions: np.ndarray, *, odd: bool = False
) -> np.ndarray:
    """Linear interpolation of cell-centred profiles at arbitrary positions.

    The wall at ``x = 0`` is a mirror: heights are even (``odd=False``) and
    velocities odd (``odd=True``) about it, so a velocity falls linearly to zero at
    the wall.  Beyond the last sample the field is zero (dry).

    Parameters
    ----------
    x : ndarray of shape (n_cells,)
        Uniform sample positions, the first at ``dx / 2`` from the wall.
    values : ndarray of shape (n_rows, n_cells) or (n_cells,)
        Field samples, one profile per row.
    positions : ndarray of shape (n_rows, n_points) or (n_points,)
        Where to sample each row's profile.
    odd : bool, default=False
        Whether the field changes sign under reflection in the wall.

    Returns
    -------
    ndarray of shape (n_rows, n_points) or (n_points,)
        The samples, one row per profile; 1-D when ``values`` and ``positions`` both
        are.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import sample_profiles
    >>> x = np.array([0.5, 1.5, 2.5])
    >>> sample_profiles(x, np.array([1.0, 2.0, 3.0]), np.array([0.0, 1.0, 3.0, 9.0]), odd=True)
    array([0. , 1.5, 1.5, 0. ])
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(values, dtype=float)
    p = np.asarray(positions, dtype=float)
    _check_profiles(x, v, "values")
    v = np.atleast_2d(v)
    _check_finite("positions", p)
    squeeze = np.ndim(values) == 1 and p.ndim == 1
    p = np.atleast_2d(p)
    if p.ndim != 2 or p.shape[0] not in (1, v.shape[0]):
        raise ValueError(
            f"positions must have shape (n_points,) or (n_rows, n_points) with n_rows = "
            f"{v.shape[0]} rows of values, got shape {np.shape(positions)}."
        )
    p = np.broadcast_to(p, (v.shape[0], p.shape[1]))
    dx = x[1] - x[0]
    sign = np.where(p < 0, -1.0 if odd else 1.0, 1.0)
    pa = np.abs(p)
    # padded: mirror ghost at -x[0], the samples, a dry ghost one spacing beyond the end
    ghost = v[:, :1] * (-1.0 if odd else 1.0)
    vp = np.concatenate((ghost, v, np.zeros((v.shape[0], 1))), axis=1)
    s = (pa - (x[0] - dx)) / dx
    j = np.clip(np.floor(s).astype(np.int64), 0, vp.shape[1] - 2)
    w = np.clip(s - j, 0.0, 1.0)
    out = np.take_along_axis(vp, j, 1) * (1.0 - w) + np.take_along_axis(vp, j + 1, 1) * w
    out = sign * out
    return out[0] if squeeze else out


@dataclass(eq=False)
class CollapseTrajectory:
    """Profiles of one granular column collapse in the scaled units of eq. 3.

    Parameters
    ----------
    t : ndarray of shape (n_times,)
        Output times, increasing.
    x : ndarray of shape (n_cells,)
        Uniformly spaced sample positions (cell centres), wall at ``x = 0``.
    h : ndarray of shape (n_times, n_cells)
        Heights; non-negative.
    u : ndarray of shape (n_times, n_cells)
        Depth-averaged velocities.
    column_width : float
        Initial width L of the column.
    aspect_ratio : float or None, default=None
        Initial aspect ratio A, when known.
    settings : dict, optional
        Everything used to make the trajectory (solver settings, source); empty by
        default.
    material_x0 : ndarray of shape (n_points,), optional
        Initial positions of the tracked material points.
    material_x, material_h, material_u : ndarray of shape (n_times, n_points), optional
        Position, height and velocity along each material point's path.
    t_rest : float or None, default=None
        Time at which the deposit came to rest, when it did.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import CollapseTrajectory
    >>> x = np.linspace(0.05, 1.95, 20)
    >>> h = np.where(x < 1.0, 1.0, 0.0)[None, :]
    >>> traj = CollapseTrajectory(t=np.array([0.0]), x=x, h=h, u=0 * h, column_width=1.0)
    >>> round(float(traj.mass()[0]), 12)
    1.0
    """

    t: np.ndarray
    x: np.ndarray
    h: np.ndarray
    u: np.ndarray
    column_width: float
    aspect_ratio: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    material_x0: np.ndarray | None = None
    material_x: np.ndarray | None = None
    material_h: np.ndarray | None = None
    material_u: np.ndarray | None = None
    t_rest: float | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.x = np.asarray(self.x, dtype=float)
        self.h = np.asarray(self.h, dtype=float)
        self.u = np.asarray(self.u, dtype=float)
        if self.t.ndim != 1 or self.t.size == 0:
            raise ValueError(f"t must be a non-empty 1-D array, got shape {self.t.shape}.")
        if self.x.ndim != 1 or self.x.size < 2:
            raise ValueError(
                f"x must be a 1-D array of at least 2 positions, got shape {self.x.shape}."
            )
        expected = (self.t.size, self.x.size)
        for name in ("h", "u"):
            arr = getattr(self, name)
            if arr.shape != expected:
                raise ValueError(
                    f"{name} must have shape (len(t), len(x)) = {expected}, got {arr.shape}."
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite; it holds NaN or inf.")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) <= 0):
            raise ValueError("t must be finite and strictly increasing.")
        spacing = np.diff(self.x)
        if np.any(spacing <= 0) or not np.allclose(spacing, spacing[0], rtol=1e-6, atol=0):
            raise ValueError("x must be uniformly spaced and increasing.")
        if np.any(self.h < 0):
            raise ValueError(f"h must be non-negative, its minimum is {self.h.min()!r}.")
        # bools and strings are refused, not converted; a negative or NaN aspect ratio
        # would label forecasts and training ranges with it
        self.column_width = check_positive("column_width", self.column_width)
        if self.aspect_ratio is not None:
            self.aspect_ratio = check_positive("aspect_ratio", self.aspect_ratio)
        if self.t_rest is not None:
            # a forecaster fitted on this trajectory rolls out to its rest time: one
            # beyond the stored profiles would ask for work without bound
            check_not_bool("t_rest", self.t_rest)
            try:
                t_rest = float(self.t_rest)
            except (TypeError, ValueError):
                raise ValueError(f"t_rest must be a number, got {self.t_rest!r}.") from None
            if not (self.t[0] <= t_rest <= self.t[-1] + 1e-12 * abs(self.t[-1])):
                raise ValueError(
                    f"t_rest={self.t_rest!r} is outside the stored times [{float(self.t[0])!r}, "
                    f"{float(self.t[-1])!r}]; a deposit comes to rest at a stored time."
                )
            self.t_rest = t_rest
        for name in ("material_x0", "material_x", "material_h", "material_u"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, np.asarray(value, dtype=float))

    # -- derived quantities -------------------------------------------------
    @property
    def dx(self) -> float:
        """Spacing of the sample positions."""
        return float(self.x[1] - self.x[0])

    @property
    def n_times(self) -> int:
        """Number of output times."""
        return int(self.t.size)

    def mass(self) -> np.ndarray:
        """Mass ``sum(h) dx`` at every output time.

        Returns
        -------
        ndarray of shape (n_times,)

        Examples
        --------
        >>> from skgranular import simulate_collapse
        >>> traj = simulate_collapse(column_width=0.5, dx=0.02)
        >>> bool(abs(traj.mass()[0] - 0.5) < 1e-12), traj.mass().shape == traj.t.shape
        (True, True)
        """
        return self.h.sum(axis=1) * self.dx

    def front_position(self, threshold: float = FRONT_THRESHOLD) -> np.ndarray:
        """Position of the front at every output time.

        Parameters
        ----------
        threshold : float, default=1e-2
            The front is the right face of the last sample whose height exceeds this (a
            fraction of the column's height h0 = 1;
            :data:`~skgranular.core.defaults.FRONT_THRESHOLD`).

        Returns
        -------
        ndarray of shape (n_times,)
            0 where no sample exceeds ``threshold``.

        Examples
        --------
        >>> from skgranular import simulate_collapse
        >>> traj = simulate_collapse(column_width=0.5, dx=0.02)
        >>> front = traj.front_position()
        >>> round(float(front[0]), 12), bool(front[-1] > 1.5)
        (0.5, True)
        """
        # a NaN threshold would put every front at the wall, a negative one at the end
        check_real(threshold, "threshold")
        wet = self.h > threshold
        last = np.where(wet.any(axis=1), self.x.size - 1 - np.argmax(wet[:, ::-1], axis=1), -1)
        return np.where(last >= 0, self.x[np.maximum(last, 0)] + 0.5 * self.dx, 0.0)

    def to_physical(self, column: PhysicalColumn | None = None) -> PhysicalTrajectory:
        """This trajectory in metres, seconds and metres per second (eq. 3).

        Parameters
        ----------
        column : PhysicalColumn, optional
            The column whose scales apply; by default the one the trajectory records
            (``settings["physical_column"]``: trajectories simulated or forecast from a
            :class:`~skgranular.PhysicalColumn` record theirs).

        Returns
        -------
        PhysicalTrajectory
            The same profiles in metres and seconds, with the column's quantities.

        Raises
        ------
        ValueError
            If ``column`` is None and the trajectory records no physical column.

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column_width=0.5, dx=0.02)
        >>> column = PhysicalColumn.from_scaled(0.5, height=0.1)
        >>> round(traj.to_physical(column).runout_distance(), 3)
        0.387
        """
        if column is None:
            column = physical_column_of(self)
            if column is None:
                raise ValueError(
                    "this trajectory records no physical column: pass column=PhysicalColumn(...)"
                    " to say which column's scales apply."
                )
        return PhysicalTrajectory(self, column)

    @property
    def rollout_status(self) -> RolloutStatus:
        """How the rollout that made this trajectory ended (``ok`` for a solved one),
        as its ``settings`` record it."""
        return RolloutStatus.from_settings(self.settings)

    def at_time(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """Profiles ``(h, u)`` at the output time nearest to ``time``.

        Parameters
        ----------
        time : float
            A time in scaled units; not NaN.

        Returns
        -------
        h, u : ndarray of shape (n_points,)

        Examples
        --------
        >>> from skgranular import simulate_collapse
        >>> traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
        >>> h, u = traj.at_time(0.04)
        >>> bool((h == traj.h[0]).all()), bool((u == 0).all())
        (True, True)
        """
        # a NaN time is nearest to none: it would give the first profile
        check_real(time, "time", min_val=-math.inf)
        n = int(np.argmin(np.abs(self.t - time)))
        return self.h[n], self.u[n]

    # -- persistence --------------------------------------------------------
    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> None:
        """Write the trajectory to one ``.npz`` file, losslessly.

        The write is atomic: the file is written beside ``path`` under a temporary
        name and renamed into place when complete, so an interrupted save leaves
        either the old file or the complete new one.

        Parameters
        ----------
        path : str or path-like
            The file to write, exactly: it must end in ``.npz`` (in any case).
        overwrite : bool, default=False
            Whether to replace an existing file at ``path``; without it an existing
            file is an error.

        Raises
        ------
        ValueError
            When ``path`` does not end in ``.npz``, or the trajectory holds what
            :meth:`load` refuses (material point arrays of the wrong shape or not finite,
            a grid that does not start half a cell from the wall, a column wider than
            the domain, settings that are not a dict): nothing is written.
        TypeError
            When its ``settings`` are not JSON-serialisable.
        FileExistsError
            When ``path`` exists and ``overwrite`` is False.

        Examples
        --------
        >>> import os, tempfile
        >>> import numpy as np
        >>> from skgranular import CollapseTrajectory
        >>> x = np.linspace(0.05, 1.95, 20)
        >>> traj = CollapseTrajectory(t=[0.0], x=x, h=(x < 1)[None] * 1.0, u=np.zeros((1, 20)),
        ...                           column_width=1.0)
        >>> path = os.path.join(tempfile.mkdtemp(), "traj.npz")
        >>> traj.save(path)
        >>> bool(np.array_equal(CollapseTrajectory.load(path).h, traj.h))
        True
        """
        path = os.fsdecode(path)
        if os.path.splitext(path)[1].lower() != ".npz":
            raise ValueError(
                f"path must end in .npz (CollapseTrajectory.save writes .npz files; "
                f"skgranular.io.save_profiles also writes .csv), got {path!r}."
            )
        arrays: dict[str, np.ndarray] = {"t": self.t, "x": self.x, "h": self.h, "u": self.u}
        for name in ("material_x0", "material_x", "material_h", "material_u"):
            value = getattr(self, name)
            if value is not None:
                arrays[name] = value

        meta = {
            "format": "skgranular.CollapseTrajectory",
            "version": TRAJECTORY_FORMAT,
            "skgranular_version": __version__,
            "column_width": self.column_width,
            "aspect_ratio": self.aspect_ratio,
            "t_rest": self.t_rest,
            "settings": self.settings,
        }
        try:
            arrays["meta"] = np.array(json.dumps(meta))
        except (TypeError, ValueError) as exc:
            raise TypeError(
                f"{path!r} not written: the trajectory's settings must be JSON-serialisable "
                f"({exc})."
            ) from None
        # what load would refuse is refused here, before anything is written: a file
        # that save writes, load reads
        try:
            type(self)._from_arrays(path, arrays)
        except ValueError as exc:
            message = str(exc).removeprefix(f"{path!r}: ")
            raise ValueError(f"{path!r} not written: it would not load back: {message}") from None
        # through a file object: numpy would append ".npz" to a path lacking it
        with atomic_path(path, overwrite) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> CollapseTrajectory:
        """Read a trajectory written by :meth:`save`, checking what it reads.

        The file is read with ``allow_pickle=False``: a trajectory file holds arrays
        and a JSON string only, and loading one runs no code, as does a model file in
        the npz format (:func:`~skgranular.save_model`, ``skgranular fit``).  Model
        files that are pickles (``format="pickle"``, and those of skgranular 0.1) are
        another matter: loading one runs the code it holds, so
        :func:`~skgranular.load_model` reads one only with ``allow_pickle=True``.

        Parameters
        ----------
        path : str or path-like
            A ``.npz`` file written by :meth:`save`.

        Returns
        -------
        CollapseTrajectory

        Raises
        ------
        ValueError
            With one line naming the file and the problem: not a file, empty, not a zip
            archive, truncated or damaged; not a trajectory file (no metadata, or
            metadata that is not what :meth:`save` writes); a trajectory format newer
            than this skgranular reads (:data:`TRAJECTORY_FORMAT`); missing or
            unexpected arrays, arrays of the wrong shape or type, pickled arrays;
            values that are not finite or exceed :data:`MAX_ABS_VALUE`; arrays over
            :data:`MAX_ARRAY_VALUES` values; whatever the constructor refuses
            (``t`` not increasing, ``x`` not uniform and increasing, ``h < 0``); and
            parts that contradict each other: a grid that does not start half a cell
            from the wall, a ``column_width`` wider than the domain (``x[-1] + dx/2``),
            material points outside the domain, or an ``aspect_ratio`` other than the
            physical column's it records (``height / width``) or, without one, than its
            width's at the friction angles it records (none is checked for a file in the
            units of a similarity factor, or that records no angles).
        """
        path = os.fsdecode(path)
        return cls._from_arrays(path, read_npz_arrays(path))

    @classmethod
    def _from_arrays(cls, path: str, arrays: dict[str, np.ndarray]) -> CollapseTrajectory:
        """The trajectory from the arrays :func:`read_npz_arrays` read from ``path``."""
        arrays = dict(arrays)
        if "meta" not in arrays:
            raise ValueError(
                f"{path!r} is not a skgranular trajectory file (no 'meta'); an .npz of plain "
                "arrays t, x, h loads with skgranular.io.load_profiles."
            )
        meta = read_meta(path, arrays.pop("meta"))
        missing = sorted({"t", "x", "h", "u"} - set(arrays))
        if missing:
            raise ValueError(f"{path!r}: the trajectory file lacks the arrays {missing}.")
        unknown = sorted(set(arrays) - ARRAY_NAMES)
        if unknown:
            raise ValueError(
                f"{path!r}: unexpected arrays {unknown} in a trajectory file "
                f"(format {meta['version']} holds {sorted(ARRAY_NAMES)})."
            )
        for name, values in arrays.items():
            check_values(path, name, values)
        check_material_shapes(path, arrays)
        try:
            traj = cls(
                column_width=meta["column_width"],
                aspect_ratio=meta["aspect_ratio"],
                t_rest=meta["t_rest"],
                settings=meta["settings"],
                **arrays,
            )
        except ValueError as exc:
            raise ValueError(f"{path!r}: {exc}") from None
        if traj.settings.get(SETTINGS_KEY) is not None:
            try:
                PhysicalTrajectory(traj, physical_column_of(traj))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{path!r}: its settings' {SETTINGS_KEY!r}: {exc}") from None
        check_parts(path, traj)
        return traj

    def __repr__(self) -> str:
        a = "None" if self.aspect_ratio is None else f"{self.aspect_ratio:g}"
        return (
            f"CollapseTrajectory(aspect_ratio={a}, column_width={self.column_width:g}, "
            f"n_times={self.n_times}, n_cells={self.x.size}, t=[{self.t[0]:g}, {self.t[-1]:g}])"
        )
