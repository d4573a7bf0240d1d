"""Physical columns: a collapse in metres and seconds, mapped to and from eq. 3.

The learned map and the bundled solver live in the scaled variables of eq. 3, in which
the material enters only through the column's scaled width ``L = tan(delta) / (K A)``:
one model, trained once, serves every material and every size.  This module is the
bridge to a laboratory column:

* :class:`PhysicalColumn` holds the column as an engineer measures it (height and
  width in metres, internal and basal friction angles in degrees, ``g``) and gives
  its scaled width and the scales of eq. 3;
* :class:`PhysicalTrajectory` is a scaled trajectory seen in metres, seconds and
  metres per second, with the engineering quantities of
  :mod:`skgranular.core.quantities` in those units.

With ``h0`` the column height, ``K`` the earth-pressure coefficient
(:func:`~skgranular.earth_pressure_coefficient`) and ``delta`` the basal angle, eq. 3
reads ``x = (h0 K / tan(delta)) x_s``, ``t = sqrt(h0 K / g) / tan(delta) t_s``,
``u = sqrt(g h0 K) u_s`` and ``h = h0 h_s`` (``_s`` for scaled).

Examples
--------
>>> from skgranular import PhysicalColumn, simulate_collapse
>>> sand = PhysicalColumn(height=0.2, width=0.1, internal_friction_angle=32,
...                       basal_friction_angle=24)
>>> round(sand.aspect_ratio, 6), round(sand.column_width, 4)
(2.0, 0.298)
>>> traj = simulate_collapse(column=sand, dx=0.01).to_physical()
>>> round(traj.runout_distance(), 3), round(traj.stopping_time(), 3)   # m, s
(0.597, 0.514)
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from skgranular._validation import check_positive
from skgranular.core import quantities
from skgranular.core.base import ScaledTrajectory
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    Scales,
    earth_pressure_coefficient,
)
from skgranular.exceptions import RolloutWarning

__all__ = ["PhysicalColumn", "PhysicalTrajectory", "physical_column_of"]

#: Key of :attr:`CollapseTrajectory.settings` under which a trajectory records its column.
SETTINGS_KEY = "physical_column"


def _check_angle(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number of degrees, got {type(value).__name__}.")
    value = float(value)
    if not (math.isfinite(value) and 0.0 < value < 90.0):
        raise ValueError(f"{name} must be in degrees strictly between 0 and 90, got {value!r}.")
    return value


@dataclass(frozen=True)
class PhysicalColumn:
    """A granular column as measured: size in metres, friction angles in degrees.

    Parameters
    ----------
    height : float
        Initial column height ``h0`` in metres.
    width : float
        Initial column width ``l0`` in metres (from the wall to the gate).
    internal_friction_angle : float, default=27.4
        Internal friction angle ``phi`` in degrees, in (0, 90).
    basal_friction_angle : float, default=22.0
        Basal friction angle ``delta`` in degrees, in (0, phi): the Savage-Hutter
        coefficient needs ``delta <= phi``, and at equality its active and passive
        branches meet, so a column must slide on a base less frictional than itself.
    g : float, default=9.81
        Gravitational acceleration in m/s^2.

    Attributes
    ----------
    aspect_ratio : float
        ``A = h0 / l0``.
    earth_pressure_coefficient : float
        ``K`` on the active branch.
    column_width : float
        The scaled width ``L = tan(delta) / (K A)`` the model sees.
    length_scale, time_scale, velocity_scale : float
        Metres, seconds and metres per second per scaled unit (eq. 3).

    Examples
    --------
    >>> from skgranular import PhysicalColumn
    >>> column = PhysicalColumn(0.2, 0.1, 32, 24)
    >>> round(column.length_scale * column.column_width, 12)   # back to the width in m
    0.1
    >>> PhysicalColumn(0.2, 0.1, 24, 32)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: basal_friction_angle must be below internal_friction_angle, got ...
    """

    height: float
    width: float
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE
    g: float = 9.81

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "height", check_positive("height", self.height))
        set_(self, "width", check_positive("width", self.width))
        set_(self, "g", check_positive("g", self.g))
        phi = _check_angle("internal_friction_angle", self.internal_friction_angle)
        delta = _check_angle("basal_friction_angle", self.basal_friction_angle)
        if delta >= phi:
            raise ValueError(
                "basal_friction_angle must be below internal_friction_angle, got "
                f"basal_friction_angle={delta!r} >= internal_friction_angle={phi!r}."
            )
        set_(self, "internal_friction_angle", phi)
        set_(self, "basal_friction_angle", delta)
        # sizes and angles that are each valid can still give scales of eq. 3 that
        # overflow, vanish or divide by zero (a subnormal delta, h0 = 1e308, phi at
        # 90 degrees to round-off): refuse the column, not its first use
        try:
            scales = {
                "K": self.earth_pressure_coefficient,
                "length_scale": self.length_scale,
                "time_scale": self.time_scale,
                "velocity_scale": self.velocity_scale,
                "aspect_ratio": self.aspect_ratio,
                "column_width": self.column_width,
            }
        except (ArithmeticError, ValueError) as exc:
            scales = {"scales": f"not computable ({type(exc).__name__}: {exc})"}
        bad = {k: v for k, v in scales.items()
               if not (isinstance(v, float) and math.isfinite(v) and v > 0)}  # fmt: skip
        if bad:
            shown = ", ".join(f"{k}={v!r}" for k, v in bad.items())
            raise ValueError(
                f"the column height={self.height!r}, width={self.width!r}, "
                f"internal_friction_angle={phi!r}, basal_friction_angle={delta!r}, "
                f"g={self.g!r} has no positive finite scales of eq. 3 ({shown}): its sizes or "
                "angles are beyond what floating point resolves."
            )

    @classmethod
    def from_scaled(
        cls,
        column_width: float,
        height: float,
        internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
        basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
        g: float = 9.81,
    ) -> PhysicalColumn:
        """The column of a material and height whose scaled width is ``column_width``.

        Parameters
        ----------
        column_width : float
            The scaled width ``L`` of eq. 3, positive.
        height : float
            Initial column height ``h0`` in metres.
        internal_friction_angle : float, default=27.4
            Internal friction angle in degrees.
        basal_friction_angle : float, default=22.0
            Basal friction angle in degrees.
        g : float, default=9.81
            Gravitational acceleration in m/s^2.

        Returns
        -------
        PhysicalColumn
            Its ``width`` is ``column_width`` times the length scale of ``height``.

        Examples
        --------
        >>> from skgranular import PhysicalColumn
        >>> column = PhysicalColumn.from_scaled(0.5, height=0.1)
        >>> round(column.column_width, 12), round(column.aspect_ratio, 4)
        (0.5, 1.0027)
        """
        column_width = check_positive("column_width", column_width)
        unit = cls(height, 1.0, internal_friction_angle, basal_friction_angle, g)
        return cls(
            height, column_width * unit.length_scale, internal_friction_angle,
            basal_friction_angle, g,
        )  # fmt: skip

    @classmethod
    def from_dict(cls, record: dict[str, Any]) -> PhysicalColumn:
        """The column recorded by :meth:`to_dict` (as trajectories store it).

        Parameters
        ----------
        record : dict
            ``height`` and ``width``, and optionally the friction angles and ``g``.

        Returns
        -------
        PhysicalColumn

        Raises
        ------
        TypeError
            If ``record`` is not a dict.
        ValueError
            If it holds unknown keys or lacks ``height`` or ``width``.

        Examples
        --------
        >>> from skgranular import PhysicalColumn
        >>> column = PhysicalColumn(0.1, 0.1)
        >>> PhysicalColumn.from_dict(column.to_dict()) == column
        True
        """
        if not isinstance(record, dict):
            raise TypeError(f"a physical column record must be a dict, got {record!r}.")
        names = ("height", "width", "internal_friction_angle", "basal_friction_angle", "g")
        unknown = sorted(set(record) - set(names), key=repr)
        if unknown:
            raise ValueError(f"unknown keys {unknown} in physical column record {record!r}.")
        missing = [n for n in ("height", "width") if n not in record]
        if missing:
            raise ValueError(f"physical column record {record!r} lacks {missing}.")
        return cls(**record)

    def to_dict(self) -> dict[str, float]:
        """The column as a dict of floats (JSON-friendly).

        Returns
        -------
        dict of str to float
            The five fields by name, as :meth:`from_dict` reads them.

        Examples
        --------
        >>> from skgranular import PhysicalColumn
        >>> PhysicalColumn(0.1, 0.2).to_dict()["width"]
        0.2
        """
        return asdict(self)

    @property
    def aspect_ratio(self) -> float:
        """``A = h0 / l0``."""
        return self.height / self.width

    @property
    def earth_pressure_coefficient(self) -> float:
        """``K`` on the active branch."""
        return earth_pressure_coefficient(self.internal_friction_angle, self.basal_friction_angle)

    @property
    def scales(self) -> Scales:
        """The scales of eq. 3 for this column."""
        return Scales.of(
            self.height, self.internal_friction_angle, self.basal_friction_angle, self.g
        )

    @property
    def length_scale(self) -> float:
        """Metres per scaled unit of length (eq. 3)."""
        return self.scales.length

    @property
    def time_scale(self) -> float:
        """Seconds per scaled unit of time (eq. 3)."""
        return self.scales.time

    @property
    def velocity_scale(self) -> float:
        """Metres per second per scaled unit of velocity (eq. 3)."""
        return self.scales.velocity

    @property
    def column_width(self) -> float:
        """The scaled width ``L = tan(delta) / (K A)`` the model sees."""
        return self.width / self.length_scale

    def __str__(self) -> str:
        return (
            f"{self.height:g} m x {self.width:g} m column (A = {self.aspect_ratio:.4g}, "
            f"phi = {self.internal_friction_angle:g} deg, delta = {self.basal_friction_angle:g} "
            "deg)"
        )


def physical_column_of(trajectory: ScaledTrajectory) -> PhysicalColumn | None:
    """The physical column a trajectory records (``settings["physical_column"]``), if any.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        Any trajectory in the scaled units of eq. 3.

    Returns
    -------
    PhysicalColumn or None
        None when it records none.

    Examples
    --------
    >>> from skgranular import PhysicalColumn, simulate_collapse
    >>> from skgranular.core.physical import physical_column_of
    >>> column = PhysicalColumn(0.1, 0.1)
    >>> physical_column_of(simulate_collapse(column=column, dx=0.02)) == column
    True
    """
    record = trajectory.settings.get(SETTINGS_KEY)
    if record is None:
        return None
    if not isinstance(record, dict):
        raise TypeError(
            f"the trajectory's settings[{SETTINGS_KEY!r}] must be a dict (a physical column "
            f"record), got {record!r}."
        )
    return PhysicalColumn.from_dict(dict(record))


@dataclass(frozen=True, eq=False)
class PhysicalTrajectory:
    """A scaled trajectory seen in physical units through its column (eq. 3).

    Made by :meth:`CollapseTrajectory.to_physical`.  The arrays are computed from
    ``scaled`` and the column's scales; :meth:`to_scaled` returns ``scaled`` itself, so
    the round trip is exact.

    Parameters
    ----------
    scaled : CollapseTrajectory
        The trajectory in the units of eq. 3.
    column : PhysicalColumn
        The column whose scales apply; its scaled width must be the trajectory's.

    Attributes
    ----------
    t : ndarray of shape (n_times,)
        Times in seconds.
    x : ndarray of shape (n_cells,)
        Positions in metres from the wall.
    h : ndarray of shape (n_times, n_cells)
        Heights in metres.
    u : ndarray of shape (n_times, n_cells)
        Depth-averaged velocities in metres per second.

    Examples
    --------
    >>> from skgranular import PhysicalColumn, simulate_collapse
    >>> column = PhysicalColumn(0.1, 0.1)
    >>> scaled = simulate_collapse(column=column, dx=0.02)
    >>> traj = scaled.to_physical()
    >>> round(float(traj.h[0].max()), 12), traj.to_scaled() is scaled
    (0.1, True)
    """

    scaled: ScaledTrajectory
    column: PhysicalColumn

    def __post_init__(self) -> None:
        if not isinstance(self.scaled, ScaledTrajectory):
            raise TypeError(
                f"scaled must be a CollapseTrajectory, got {type(self.scaled).__name__}."
            )
        if not isinstance(self.column, PhysicalColumn):
            raise TypeError(f"column must be a PhysicalColumn, got {type(self.column).__name__}.")
        if not math.isclose(self.column.column_width, self.scaled.column_width, rel_tol=1e-9):
            raise ValueError(
                f"column {self.column} has the scaled width {self.column.column_width:.6g}, "
                f"but the trajectory's column_width is {self.scaled.column_width:.6g}: they "
                "describe different collapses."
            )

    @property
    def t(self) -> np.ndarray:
        """Times in seconds."""
        return self.scaled.t * self.column.time_scale

    @property
    def x(self) -> np.ndarray:
        """Positions in metres from the wall."""
        return self.scaled.x * self.column.length_scale

    @property
    def h(self) -> np.ndarray:
        """Heights in metres."""
        return self.scaled.h * self.column.height

    @property
    def u(self) -> np.ndarray:
        """Depth-averaged velocities in metres per second."""
        return self.scaled.u * self.column.velocity_scale

    @property
    def dx(self) -> float:
        """Sample spacing in metres."""
        return self.scaled.dx * self.column.length_scale

    def to_scaled(self) -> ScaledTrajectory:
        """The trajectory in the units of eq. 3 (the very object this view was made of).

        Returns
        -------
        CollapseTrajectory
        """
        return self.scaled

    # the engineering quantities, in metres and seconds; thresholds stay fractions of h0
    def front_positions(
        self, threshold: float = quantities.FRONT_THRESHOLD, interpolate: bool = False
    ) -> np.ndarray:
        """Front position in metres at every output time (see
        :func:`skgranular.core.quantities.front_positions`).

        Parameters
        ----------
        threshold : float, default=1e-2
            The front's height threshold, a fraction of h0 (as in scaled units).
        interpolate : bool, default=False
            Interpolate the front within a cell
            (:func:`~skgranular.core.quantities.front_positions`).

        Returns
        -------
        ndarray of shape (n_times,)
            Metres from the wall.

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> front = traj.front_positions()
        >>> front.shape == traj.t.shape, bool(front[-1] > front[0] > 0.1)
        (True, True)
        """
        front = quantities.front_positions(self.scaled, threshold, interpolate)
        return front * self.column.length_scale

    def runout_distance(
        self, threshold: float = quantities.FRONT_THRESHOLD, interpolate: bool = False
    ) -> float:
        """Final front position in metres from the wall.

        Parameters
        ----------
        threshold : float, default=1e-2
            The front's height threshold, a fraction of h0 (as in scaled units).
        interpolate : bool, default=False
            Interpolate the front within a cell
            (:func:`~skgranular.core.quantities.front_positions`).

        Returns
        -------
        float

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> bool(traj.runout_distance() == traj.front_positions()[-1])
        True
        """
        runout = quantities.runout_distance(self.scaled, threshold, interpolate)
        return runout * self.column.length_scale

    def normalised_runout(
        self, threshold: float = quantities.FRONT_THRESHOLD, interpolate: bool = False
    ) -> float:
        """``(l_inf - l0) / l0``, dimensionless, the same in any units.

        Parameters
        ----------
        threshold : float, default=1e-2
            The front's height threshold, a fraction of h0 (as in scaled units).
        interpolate : bool, default=False
            Interpolate the front within a cell
            (:func:`~skgranular.core.quantities.front_positions`).

        Returns
        -------
        float

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> bool(abs(traj.normalised_runout() - (traj.runout_distance() - 0.1) / 0.1) < 1e-9)
        True
        """
        return quantities.normalised_runout(self.scaled, threshold, interpolate)

    def stopping_time(
        self,
        tolerance: float = quantities.REST_TOLERANCE,
        threshold: float = quantities.FRONT_THRESHOLD,
        interpolate: bool = False,
    ) -> float | None:
        """Stopping time in seconds, or None if never at rest.

        Parameters
        ----------
        tolerance : float, default=1e-3
            The speed below which the material is at rest, in scaled units (see
            :func:`skgranular.core.quantities.stopping_time`).
        threshold : float, default=1e-2
            Heights above this (a fraction of h0) count as material.
        interpolate : bool, default=False
            Interpolate the stopping time within an output interval.

        Returns
        -------
        float or None

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> 0.3 < traj.stopping_time() < 0.5
        True
        """
        t = quantities.stopping_time(self.scaled, tolerance, threshold, interpolate)
        return None if t is None else t * self.column.time_scale

    def final_wall_height(self) -> float:
        """Height at the wall in metres at the last output time.

        Returns
        -------
        float

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> 0.05 < traj.final_wall_height() < 0.1
        True
        """
        return quantities.final_wall_height(self.scaled) * self.column.height

    def deposit_area(self) -> float:
        """Cross-section area of the deposit in square metres (mass per unit width
        over the bulk density).

        Returns
        -------
        float

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> round(traj.deposit_area(), 12)   # the 0.1 m x 0.1 m column's
        0.01
        """
        scale = self.column.height * self.column.length_scale
        return quantities.deposit_mass(self.scaled) * scale

    def summary(self) -> str:
        """One line: runout in metres, stop time in seconds, height at the wall; for a
        forecast that failed part-way, the front and wall height where it stopped.

        Returns
        -------
        str

        Examples
        --------
        >>> from skgranular import PhysicalColumn, simulate_collapse
        >>> traj = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02).to_physical()
        >>> print(traj.summary())
        runout 0.387 m from the wall (2.87 l0 beyond the gate), stops at 0.415 s,
        0.0765 m high at the wall
        """
        note = quantities.failure_note(self.scaled)
        if note is not None:
            with warnings.catch_warnings():  # the line says it, not a warning
                warnings.simplefilter("ignore", RolloutWarning)
                front, wall = self.runout_distance(), self.final_wall_height()
                ratio = self.normalised_runout()
            return (
                f"{note}: at its last good time, {self.t[-1]:.3g} s, the front was "
                f"{front:.3g} m from the wall ({ratio:.3g} l0 beyond the gate), {wall:.3g} m "
                "high at the wall; no runout or stop time"
            )
        stop = self.stopping_time()
        stop_text = "not at rest" if stop is None else f"stops at {stop:.3g} s"
        return (
            f"runout {self.runout_distance():.3g} m from the wall "
            f"({self.normalised_runout():.3g} l0 beyond the gate), {stop_text}, "
            f"{self.final_wall_height():.3g} m high at the wall"
        )
