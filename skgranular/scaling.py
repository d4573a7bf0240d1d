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

from ._validation import check_not_bool, check_positive

DEFAULT_INTERNAL_FRICTION_ANGLE = 27.4
"""Internal friction angle phi in degrees (Lajeunesse et al. 2004, avalanche angle)."""

DEFAULT_BASAL_FRICTION_ANGLE = 22.0
"""Basal friction angle delta in degrees (Lajeunesse et al. 2004, repose angle)."""

__all__ = [
    "DEFAULT_BASAL_FRICTION_ANGLE",
    "DEFAULT_INTERNAL_FRICTION_ANGLE",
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
