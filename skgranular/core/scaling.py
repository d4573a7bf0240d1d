"""Scaling between a physical column and the dimensionless model (paper eq. 3).

The depth-averaged equations of Kerswell (2005) are made dimensionless with

    x_hat = (h0 K / tan(delta)) x,   t_hat = sqrt(h0 K / g) / tan(delta) t,
    u_hat = sqrt(g h0 K) u,          h_hat = h0 h,

where ``delta`` is the basal friction angle (called theta in the paper) and
``K`` the Savage-Hutter earth-pressure coefficient.  A column of aspect ratio
``A = h0 / l0`` therefore has the scaled width ``L = tan(delta) / (K A)`` and a
scaled height of one.

The paper gives neither the friction angles nor ``K``.  The defaults here are
the glass beads of Lajeunesse, Mangeney-Castelnau & Vilotte (2004, Phys.
Fluids 16, 2371): avalanche angle 27.4 degrees taken as the internal friction
angle and repose angle 22 degrees as the basal friction angle, which gives
``K = 0.806`` on the active branch and ``L = 0.501 / A``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from skgranular._validation import check_not_bool, check_positive

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

DEFAULT_INTERNAL_FRICTION_ANGLE = 27.4
"""Internal friction angle phi in degrees (Lajeunesse et al. 2004, avalanche angle)."""

DEFAULT_BASAL_FRICTION_ANGLE = 22.0
"""Basal friction angle delta in degrees (Lajeunesse et al. 2004, repose angle)."""

__all__ = [
    "DEFAULT_BASAL_FRICTION_ANGLE",
    "DEFAULT_INTERNAL_FRICTION_ANGLE",
    "Scales",
    "aspect_ratio_from_width",
    "column_width_from_aspect_ratio",
    "earth_pressure_coefficient",
]


def _check_angles(internal_friction_angle: float, basal_friction_angle: float) -> None:
    for name, value in (
        ("internal_friction_angle", internal_friction_angle),
        ("basal_friction_angle", basal_friction_angle),
    ):
        check_not_bool(name, value)
        if not isinstance(value, numbers.Real):
            raise TypeError(
                f"{name} must be a real number of degrees, got {type(value).__name__} {value!r}."
            )
        if not (math.isfinite(value) and 0.0 < value < 90.0):
            raise ValueError(
                f"{name} must be an angle in degrees strictly between 0 and 90, got {value!r}."
            )
    if basal_friction_angle > internal_friction_angle:
        raise ValueError(
            "basal_friction_angle must not exceed internal_friction_angle "
            f"(Savage & Hutter 1989), got basal_friction_angle={basal_friction_angle!r} > "
            f"internal_friction_angle={internal_friction_angle!r}."
        )


def earth_pressure_coefficient(
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
    *,
    branch: str = "active",
) -> float:
    """Savage-Hutter earth-pressure coefficient K.

    ``K = 2 sec^2(phi) [1 -/+ sqrt(1 - cos^2(phi) sec^2(delta))] - 1``, with the
    minus sign on the active branch (spreading flow, the collapse) and the plus
    sign on the passive branch (Savage & Hutter 1989, J. Fluid Mech. 199).

    Parameters
    ----------
    internal_friction_angle : float, default=27.4
        Internal friction angle phi in degrees.
    basal_friction_angle : float, default=22.0
        Basal friction angle delta in degrees, at most phi.
    branch : {"active", "passive"}, default="active"
        Which branch of the coefficient to return.

    Returns
    -------
    float
        The coefficient K.

    Examples
    --------
    >>> from skgranular import earth_pressure_coefficient
    >>> round(earth_pressure_coefficient(30.0, 30.0), 4)
    1.6667
    """
    _check_angles(internal_friction_angle, basal_friction_angle)
    if branch not in ("active", "passive"):
        raise ValueError(f"branch must be 'active' or 'passive', got {branch!r}.")
    phi = math.radians(internal_friction_angle)
    delta = math.radians(basal_friction_angle)
    ratio = math.cos(phi) ** 2 / math.cos(delta) ** 2
    root = math.sqrt(max(0.0, 1.0 - ratio))
    if branch == "passive":
        return 2.0 * (1.0 + root) / math.cos(phi) ** 2 - 1.0
    # the active branch, 2 sec^2(phi) (1 - root) - 1, with 1 - root = ratio / (1 + root):
    # the difference cancels catastrophically as phi -> 90 deg, the quotient does not
    return 2.0 / (math.cos(delta) ** 2 * (1.0 + root)) - 1.0


def column_width_from_aspect_ratio(
    aspect_ratio: float,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
) -> float:
    """Scaled column width ``L = tan(delta) / (K A)`` of a column of aspect ratio A.

    Parameters
    ----------
    aspect_ratio : float
        Initial height over initial width, ``A = h0 / l0``; positive.
    internal_friction_angle : float, default=27.4
        Internal friction angle phi in degrees.
    basal_friction_angle : float, default=22.0
        Basal friction angle delta in degrees.

    Returns
    -------
    float
        The width of the column in the scaled units of eq. 3.

    Examples
    --------
    >>> from skgranular import column_width_from_aspect_ratio
    >>> round(column_width_from_aspect_ratio(1.0), 3)
    0.501
    """
    a = check_positive("aspect_ratio", aspect_ratio)
    k = earth_pressure_coefficient(internal_friction_angle, basal_friction_angle)
    return _finite_ratio(math.tan(math.radians(basal_friction_angle)), k * a, "aspect_ratio", a)


def aspect_ratio_from_width(
    column_width: float,
    internal_friction_angle: float = DEFAULT_INTERNAL_FRICTION_ANGLE,
    basal_friction_angle: float = DEFAULT_BASAL_FRICTION_ANGLE,
) -> float:
    """Aspect ratio of a column of scaled width L; the inverse of
    :func:`column_width_from_aspect_ratio`.

    Parameters
    ----------
    column_width : float
        Scaled width L of the column; positive.
    internal_friction_angle, basal_friction_angle : float, default=27.4, 22.0
        Friction angles phi and delta in degrees, as for
        :func:`column_width_from_aspect_ratio`.

    Returns
    -------
    float
        The aspect ratio ``A = tan(delta) / (K L)``.

    Examples
    --------
    >>> from skgranular import aspect_ratio_from_width, column_width_from_aspect_ratio
    >>> round(aspect_ratio_from_width(column_width_from_aspect_ratio(1.5)), 12)
    1.5
    """
    w = check_positive("column_width", column_width)
    k = earth_pressure_coefficient(internal_friction_angle, basal_friction_angle)
    return _finite_ratio(math.tan(math.radians(basal_friction_angle)), k * w, "column_width", w)


def _finite_ratio(numerator: float, denominator: float, name: str, value: float) -> float:
    """``numerator / denominator``, refused when it is not a positive finite number (an
    aspect ratio of 1e-320 has no finite width)."""
    try:
        ratio = numerator / denominator
    except ZeroDivisionError:
        ratio = math.inf
    if not (math.isfinite(ratio) and ratio > 0):
        raise ValueError(
            f"{name}={value!r} maps to {ratio!r} in eq. 3, not a positive finite number: "
            "it is beyond what floating point resolves."
        )
    return ratio


@dataclass(frozen=True)
class Scales:
    """The scales of eq. 3 for one column height, material and gravity, written once.

    ``x = x_hat h0 K / tan(delta)``, ``t = t_hat sqrt(h0 K / g) / tan(delta)``,
    ``h = h_hat h0`` and ``u = u_hat sqrt(g h0 K)``.  Physical columns
    (:class:`~skgranular.PhysicalColumn`) scale back with :attr:`length`, :attr:`time`
    and :attr:`velocity`; readers of measured profiles scale in with :meth:`to_model`.

    Parameters
    ----------
    earth_pressure : float
        The active earth-pressure coefficient K (:func:`earth_pressure_coefficient`).
    tan_delta : float
        The tangent of the basal friction angle.
    height : float
        The initial column height h0, in metres.
    g : float
        Gravitational acceleration, in metres per second squared.

    Examples
    --------
    >>> from skgranular.core.scaling import Scales
    >>> s = Scales.of(0.1, 27.4, 22.0, 9.81)  # 0.1 m of the default glass beads
    >>> round(s.length, 4), round(s.time, 4), round(s.velocity, 4)
    (0.1995, 0.2243, 0.8891)
    >>> s.to_model(x=[s.length], t=[s.time], u=[s.velocity])  # one scaled unit each
    {'t': array([1.]), 'x': array([1.]), 'u': array([1.])}
    """

    earth_pressure: float
    tan_delta: float
    height: float
    g: float

    @classmethod
    def of(
        cls,
        height: float,
        internal_friction_angle: float,
        basal_friction_angle: float,
        g: float,
    ) -> Scales:
        """The scales of a column ``height`` m high of the given friction angles.

        Parameters
        ----------
        height : float
            The column's initial height h0, in metres.
        internal_friction_angle, basal_friction_angle : float
            Friction angles in degrees.
        g : float
            Gravitational acceleration, in m/s^2.

        Returns
        -------
        Scales

        Examples
        --------
        >>> from skgranular.core.scaling import Scales
        >>> round(Scales.of(0.1, 27.4, 22.0, 9.81).length, 4)
        0.1995
        """
        k = earth_pressure_coefficient(internal_friction_angle, basal_friction_angle)
        return cls(k, math.tan(math.radians(basal_friction_angle)), height, g)

    @property
    def length(self) -> float:
        """Metres per scaled unit of length, ``h0 K / tan(delta)``."""
        return self.height * self.earth_pressure / self.tan_delta

    @property
    def time(self) -> float:
        """Seconds per scaled unit of time, ``sqrt(h0 K / g) / tan(delta)``."""
        return math.sqrt(self.height * self.earth_pressure / self.g) / self.tan_delta

    @property
    def velocity(self) -> float:
        """Metres per second per scaled unit of velocity, ``sqrt(g h0 K)``."""
        return math.sqrt(self.g * self.height * self.earth_pressure)

    def to_model(
        self,
        t: ArrayLike | None = None,
        x: ArrayLike | None = None,
        h: ArrayLike | None = None,
        u: ArrayLike | None = None,
    ) -> dict[str, np.ndarray]:
        """Physical ``t``, ``x``, ``h``, ``u`` (any given) in the scaled units, by key.

        Parameters
        ----------
        t, x, h, u : array-like, optional
            Seconds, metres, metres and metres per second.

        Returns
        -------
        dict of str to ndarray
            The scaled arrays under the keys given.

        Examples
        --------
        >>> from skgranular.core.scaling import Scales
        >>> Scales.of(0.1, 27.4, 22.0, 9.81).to_model(h=[0.1, 0.05])["h"].tolist()
        [1.0, 0.5]
        """
        k, tan_d, h0, g = self.earth_pressure, self.tan_delta, self.height, self.g
        out = {}
        if t is not None:
            out["t"] = np.asarray(t, dtype=float) * tan_d * math.sqrt(g / (h0 * k))
        if x is not None:
            out["x"] = np.asarray(x, dtype=float) * tan_d / (h0 * k)
        if h is not None:
            out["h"] = np.asarray(h, dtype=float) / h0
        if u is not None:
            out["u"] = np.asarray(u, dtype=float) / math.sqrt(g * h0 * k)
        return out
