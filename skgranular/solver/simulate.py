"""The bundled solver of the dimensionless depth-averaged collapse equations.

It produces the paper's "precomputed solutions".  The equations (paper eqs. 4-5,
Kerswell 2005) in conservative form are the shallow-water equations with a
Coulomb basal friction source::

    h_t + (h u)_x = 0
    (h u)_t + (h u^2 + h^2 / 2)_x = -h sgn(u) (1 + c |u| / h^(3/2))   while moving,

with material at rest staying at rest where ``|h_x| <= 1``.  The basal friction is
Coulomb's (1 in these units) plus, with ``inertial_friction=c > 0``, the linearised
rate dependence of the mu(I) rheology: ``mu = mu_s + b I`` with the depth-averaged
inertial number of a Bagnold profile ``I = 5 d |u| / (2 sqrt(phi_v g) h^(3/2))``
(``d`` the grain diameter, ``phi_v`` the solid fraction; Forterre & Pouliquen 2008),
which in the units of eq. 3 is ``c = 5 b d sqrt(K) / (2 sqrt(phi_v) h0 tan(delta))``.

Method
------
* Finite volumes on a uniform grid, wall at ``x = 0`` (ghost cells mirror ``h``
  and negate ``u``) and a wall at the far end of a domain long enough to hold
  the runout; the solver raises if material ever reaches it.
* HLL fluxes with Einfeldt's wave-speed bounds and dry-state speeds
  ``u -/+ 2 sqrt(h)``, MUSCL reconstruction of ``h`` and ``u`` with the minmod
  limiter, and the two-stage SSP Runge-Kutta (Heun) method.  Each stage is a
  positivity-preserving forward-Euler step for a CFL number at most 1/2, so
  ``h >= 0`` holds to round-off.
* Friction as a Lie split step after the flux step, ``|u| <- max(|u| - dt, 0)``
  with the sign kept, which brings material truly to rest.  With the inertial drag
  the step integrates ``d|u|/dt = -(1 + a |u|)``, ``a = c / h^(3/2)``, exactly for the
  cell's height: ``|u| <- max((|u| + 1/a) exp(-a dt) - 1/a, 0)``, unconditionally
  stable however thin the layer (``c = 0`` is the Coulomb step, bit for bit).
* Static interfaces: HLL diffuses mass across an interface even when both
  neighbours are at rest, which would make a stable heap creep forever.  An
  interface between two resting cells whose height difference is at most
  ``dx`` (slope at most 1, so the Coulomb yield condition holds there) is
  therefore *locked* for the step: no mass crosses it and only the pressure
  ``h^2 / 2`` of the neighbouring cell averages acts.  A resting heap whose slope
  is below one everywhere stays exactly as it is, and a deposit stops to the last
  bit.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from skgranular._validation import check_exactly_one, check_positive
from skgranular.core._resample import column_profile
from skgranular.core.defaults import COLLAPSE_TIME, default_domain_length
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalColumn
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
)
from skgranular.core.trajectory import (
    CollapseTrajectory,
    material_point_mass,
    material_point_positions,
    sample_profiles,
)
from skgranular.exceptions import DomainTooShortError
from skgranular.solver._finite_volume import DRY_DEPTH, ENGINES
from skgranular.solver._limits import (
    MAX_CELLS,
    MAX_STEPS,
    MAX_STORED_BYTES,
    STEP_CHUNK,
    check_common,
    check_inertial_friction,
    check_resolved,
    check_work,
    peak_memory,
)

__all__ = ["DomainTooShortError", "front_position_exact", "simulate_collapse", "simulate_flow"]


def front_position_exact(t: np.ndarray | float, column_width: float) -> np.ndarray:
    """Front of a collapsing column with Coulomb friction on a horizontal bed.

    ``x_f(t) = L + 2 t - t^2 / 2`` for ``t <= 2``, then ``L + 2`` (Mangeney et
    al. 2000; Kerswell 2005), whatever the width L: the wave reflected from the
    wall never catches the front.

    Parameters
    ----------
    t : float or array-like
        Times.
    column_width : float
        The initial column width L.

    Returns
    -------
    ndarray
        Front positions.

    Raises
    ------
    ValueError
        For a time that is negative or not finite (the front of ``t < 0`` is not
        defined: the formula would put it behind the gate).

    Examples
    --------
    >>> from skgranular import front_position_exact
    >>> float(front_position_exact(1.0, 0.5)), float(front_position_exact(5.0, 0.5))
    (2.0, 2.5)
    """
    column_width = check_positive("column_width", column_width)
    if isinstance(t, (str, bytes)) or np.asarray(t).dtype.kind not in "iuf":
        raise TypeError(f"t must be a time or an array of times, got {t!r}.")
    t = np.asarray(t, dtype=float)
    bad = ~(np.isfinite(t) & (t >= 0.0))
    if bad.any():
        raise ValueError(
            f"t must hold finite times >= 0, got t={float(t[bad].flat[0])!r}"
            + (f" at index {int(np.flatnonzero(bad.ravel())[0])}." if t.ndim else ".")
        )
    t = np.minimum(t, COLLAPSE_TIME)
    return column_width + 2.0 * t - 0.5 * t**2


def _run(
    h0,
    q0,
    dx,
    *,
    t_end,
    output_interval,
    friction,
    inertial_friction,
    cfl,
    max_time,
    engine,
    remedy="give a larger domain_length",
):
    """Time loop: store the state at every output time; stop at t_end or at rest.
    ``remedy`` is what the error of material at the far end advises."""
    advance = ENGINES[engine]
    h = h0.astype(float).copy()
    q = q0.astype(float).copy()
    n_cells = h.size
    times, hs, qs = [0.0], [h.copy()], [q.copy()]
    t = 0.0
    k_next = 1
    t_rest = None
    n_steps = 0
    wall_start = _time.perf_counter()
    while True:
        t_target = k_next * output_interval
        if t_end is not None and t_target > t_end * (1 + 1e-12):
            t_target = t_end
        # run to rest: the steps stop at max_time, even short of an output time beyond it
        # (a deposit at rest is a fixed point of the step: it is the state stored then)
        past_max = t_end is None and t_target > max_time * (1 + 1e-12)
        limit = max_time if past_max else t_target
        while t_rest is None and t < limit:
            # chunks of steps: Python regains control between them (Ctrl-C, the step limit)
            t, steps, at_rest, reached_end = advance(
                h, q, dx, cfl, friction, inertial_friction, t, limit, STEP_CHUNK
            )
            n_steps += steps
            if reached_end:
                raise DomainTooShortError(
                    f"material reached the end of the domain (length {n_cells * dx:g}) at "
                    f"t={t:.4g}; {remedy}."
                )
            if at_rest:
                # the state is a fixed point of the step: nothing changes from here on
                t_rest = t
            if n_steps > MAX_STEPS:
                raise RuntimeError(
                    f"the solver took more than {MAX_STEPS:g} steps by t={t:.4g}; "
                    "raise cfl or dx, or give a shorter t_end."
                )
        if past_max and t_rest is None:
            raise RuntimeError(
                f"the deposit did not come to rest by max_time={max_time!r}; "
                "raise max_time or give t_end."
            )
        t = t_target
        times.append(t)
        hs.append(h.copy())
        qs.append(q.copy())
        if (t_end is None and t_rest is not None) or (t_end is not None and t >= t_end):
            break
        k_next += 1
    wall_time = _time.perf_counter() - wall_start
    h_out = np.array(hs)
    q_out = np.array(qs)
    u_out = np.divide(q_out, h_out, out=np.zeros_like(q_out), where=h_out > DRY_DEPTH)
    return np.array(times), h_out, u_out, t_rest, n_steps, wall_time


def _settings(
    dx,
    cfl,
    friction,
    output_interval,
    t_end,
    n_cells,
    n_material_points,
    run,
    engine,
    *,
    inertial_friction,
    **extra,
) -> dict:
    """Every setting a run used, stored with its trajectory; ``run`` is
    ``(max_time, n_steps, wall_time)``."""
    max_time, n_steps, wall_time = run
    return {
        "solver": "HLL-MUSCL-SSPRK2",
        "dx": dx,
        "cfl": cfl,
        "friction": bool(friction),
        "inertial_friction": inertial_friction,
        "output_interval": output_interval,
        "t_end": t_end,
        "domain_length": n_cells * dx,
        "n_cells": int(n_cells),
        "n_material_points": n_material_points,
        **extra,
        "max_time": max_time,
        "n_steps": n_steps,
        "wall_time": wall_time,
        "engine": engine,
    }


def _trajectory(x, t, h, u, column_width, aspect_ratio, settings, t_rest, n_material_points):
    """Assemble the trajectory, with material points seeded uniformly on [0, column_width]."""
    x0 = np.linspace(0.0, column_width, n_material_points)
    m0 = material_point_mass(x, h[0], x0)
    mx = material_point_positions(x, h, m0)
    mh = sample_profiles(x, h, mx)
    mu = sample_profiles(x, u, mx, odd=True)
    material = {"material_x0": x0, "material_x": mx, "material_h": mh, "material_u": mu}
    return CollapseTrajectory(
        t, x, h, u, column_width, aspect_ratio, settings, **material, t_rest=t_rest
    )


def simulate_flow(
    initial_height: np.ndarray,
    *,
    dx: float,
    initial_velocity: np.ndarray | None = None,
    t_end: float | None = None,
    output_interval: float = 0.005,
    friction: bool = True,
    inertial_friction: float = 0.0,
    cfl: float = 0.45,
    n_material_points: int = 101,
    max_time: float = 20.0,
    engine: str = "compiled",
) -> CollapseTrajectory:
    """Solve the depth-averaged equations from any initial profile.

    The general form behind :func:`simulate_collapse`: cells of size ``dx``
    with centres at ``(i + 1/2) dx``, a wall at ``x = 0`` and another at the far
    end, which material must not reach.

    Parameters
    ----------
    initial_height : array-like of shape (n_cells,)
        Cell-averaged initial heights, non-negative; the last three cells dry.
    dx : float
        Cell size.
    initial_velocity : array-like of shape (n_cells,), optional
        Initial depth-averaged velocity; zero by default.
    t_end : float, optional
        Final time; ``None`` runs until the deposit is at rest (friction only), as in
        :func:`simulate_collapse`.
    output_interval : float, default=0.005
        Interval between stored profiles.
    friction : bool, default=True
        Coulomb basal friction.
    inertial_friction : float, default=0.0
        The rate-dependent part of the basal friction (see :func:`simulate_collapse`).
    cfl : float, default=0.45
        Courant number, in (0, 0.5].
    n_material_points : int, default=101
        Material points, seeded across the wet extent of the initial profile.
    max_time : float, default=20.0
        With ``t_end=None``, give up (``RuntimeError``) if the deposit has not come to
        rest by this time.
    engine : {"compiled", "numpy"}, default="compiled"
        The compiled (numba) kernel or its plain-numpy twin.

    Returns
    -------
    CollapseTrajectory
        Its ``column_width`` is the wet extent of the initial profile.

    Examples
    --------
    A heap whose flanks are steeper than the yield slope slumps until they are not:

    >>> import numpy as np
    >>> from skgranular import simulate_flow
    >>> x = (np.arange(200) + 0.5) * 0.01
    >>> heap = np.clip(0.5 - 2.0 * np.abs(x - 1.0), 0.0, None)
    >>> traj = simulate_flow(heap, dx=0.01)
    >>> bool(np.abs(np.diff(traj.h[-1])).max() <= 0.01), bool((traj.u[-1] == 0).all())
    (True, True)
    """
    dx, output_interval, max_time, t_end, cfl, n_material_points = check_common(
        dx, output_interval, max_time, t_end, friction, cfl, n_material_points, engine
    )
    inertial_friction = check_inertial_friction(inertial_friction, friction)
    h0 = np.asarray(initial_height, dtype=float)
    if h0.ndim != 1 or h0.size < 8:
        raise ValueError(f"initial_height must be 1-D with at least 8 cells, got shape {h0.shape}.")
    if not np.all(np.isfinite(h0)) or np.any(h0 < 0):
        bad = int(np.flatnonzero(~(h0 >= 0) | ~np.isfinite(h0))[0])
        raise ValueError(
            f"initial_height must be finite and non-negative, got initial_height[{bad}]="
            f"{float(h0[bad])!r}."
        )
    if not np.any(h0 > 0):
        raise ValueError("initial_height must hold some material (all cells are dry).")
    if np.any(h0[-3:] > 0):
        raise ValueError("initial_height must leave its last three cells dry (the far wall).")
    if initial_velocity is None:
        u0 = np.zeros_like(h0)
    else:
        u0 = np.asarray(initial_velocity, dtype=float)
        if u0.shape != h0.shape:
            raise ValueError(
                f"initial_velocity must have the shape of initial_height {h0.shape}, "
                f"got shape {u0.shape}."
            )
        if not np.all(np.isfinite(u0)):
            bad = int(np.flatnonzero(~np.isfinite(u0))[0])
            raise ValueError(
                f"initial_velocity must be finite, got initial_velocity[{bad}]={float(u0[bad])!r}."
            )
    q0 = np.where(h0 > DRY_DEPTH, h0 * u0, 0.0)
    check_work(dx, cfl, COLLAPSE_TIME if t_end is None else t_end, h0, u0)
    needed = peak_memory(h0.size, t_end, output_interval, n_material_points)
    if needed > MAX_STORED_BYTES:
        raise ValueError(
            f"the run would need about {needed / 2**30:.3g} GiB of memory for {h0.size} cells "
            f"and {n_material_points} material points; raise output_interval or track fewer "
            "material points."
        )
    options = {"t_end": t_end, "output_interval": output_interval, "friction": friction}
    options.update(inertial_friction=inertial_friction, cfl=cfl, max_time=max_time, engine=engine)
    # the domain is the profile given: simulate_flow takes no domain_length
    remedy = "pad initial_height with dry cells to hold the runout"
    t, h, u, t_rest, n_steps, wall_time = _run(h0, q0, dx, remedy=remedy, **options)
    x = (np.arange(h0.size) + 0.5) * dx
    wet_extent = float((np.flatnonzero(h0 > 0)[-1] + 1) * dx)
    run = (max_time, n_steps, wall_time)
    settings = _settings(
        dx,
        cfl,
        friction,
        output_interval,
        t_end,
        h0.size,
        n_material_points,
        run,
        engine,
        inertial_friction=inertial_friction,
    )
    return _trajectory(x, t, h, u, wet_extent, None, settings, t_rest, n_material_points)


def simulate_collapse(
    aspect_ratio: float | None = None,
    *,
    column_width: float | None = None,
    column: PhysicalColumn | None = None,
    dx: float = 0.005,
    t_end: float | None = None,
    output_interval: float = 0.005,
    friction: bool = True,
    inertial_friction: float = 0.0,
    cfl: float = 0.45,
    domain_length: float | None = None,
    n_material_points: int = 101,
    internal_friction_angle: float | None = None,
    basal_friction_angle: float | None = None,
    max_time: float = 20.0,
    engine: str = "compiled",
) -> CollapseTrajectory:
    """Simulate the collapse of a granular column released next to a wall.

    Solves the dimensionless depth-averaged equations (paper eqs. 4-5) for an
    initial rectangular column ``h = 1`` on ``0 < x < L``, at rest.

    Parameters
    ----------
    aspect_ratio : float, optional
        Initial aspect ratio ``A = h0 / l0``, mapped to the scaled width
        ``L = tan(delta) / (K A)`` (see :mod:`skgranular.core.scaling`).  Give exactly
        one of ``aspect_ratio``, ``column_width`` and ``column``.
    column_width : float, optional
        Initial width L of the column in scaled units.
    column : PhysicalColumn, optional
        A column in metres with its own friction angles: the run is that of its
        scaled width, and the trajectory records the column, so that
        ``traj.to_physical()`` gives it in metres and seconds.
    dx : float, default=0.005
        Cell size in scaled units.  The column must span at least 8 cells.
    t_end : float, optional
        Final time.  ``None`` runs until the deposit is at rest (friction only);
        the last profile is then stored at the first output time after rest.
    output_interval : float, default=0.005
        Interval between stored profiles; the solver lands on every output time.
    friction : bool, default=True
        Coulomb basal friction.  ``False`` gives the frictionless dam break.
    inertial_friction : float, default=0.0
        The rate-dependent part ``c`` of the basal friction, which becomes
        ``1 + c |u| / h**1.5`` in scaled units: the linearised mu(I) rheology,
        ``mu = mu_s + b I``, with the depth-averaged inertial number (module notes;
        ``c = 5 b d sqrt(K) / (2 sqrt(phi_v) h0 tan(delta))`` for grains of diameter
        ``d`` at solid fraction ``phi_v``, so ``c`` falls as ``1 / h0`` for taller
        columns of one material).  It brakes thin fast layers most, the front
        first.  A finite number >= 0; 0 is the Coulomb friction alone (the same
        profiles bit for bit), and a positive one needs ``friction=True``.  With
        ``c > 0`` a deposit ends in a creep that the drag slows without ending it, and
        the step stops a cell once its speed is about ``dt``: the deposit converges with
        ``dx``, its time of rest does not (``c = 1``, ``L = 0.5``, output every 0.01:
        ``t_rest`` 8.4, 13.3 and 20.3 at ``dx`` 0.02, 0.01 and 0.005, the wall height
        0.941, 0.943 and 0.943), so compare deposits and runouts, not stop times; a
        large ``c`` (10) does not come to rest by ``max_time``.
    cfl : float, default=0.45
        Courant number, in (0, 0.5] for positivity.
    domain_length : float, optional
        Length of the computational domain; by default the runout plus a margin
        (``L + 1.15 x_advance + 0.1 + 10 dx``, the advance being 2 with friction
        and ``2 t_end`` without).
    n_material_points : int, default=101
        Material points seeded uniformly across the initial column (wall and edge
        included) and tracked with the flow.
    internal_friction_angle, basal_friction_angle : float, optional
        Friction angles in degrees (default 27.4 and 22.0), used only to relate
        ``aspect_ratio`` and ``column_width``; a ``column`` carries its own.
    max_time : float, default=20.0
        With ``t_end=None``, give up (``RuntimeError``) if the deposit has not
        come to rest by this time; a deposit at rest by then is stored at the next
        output time, even one beyond it.
    engine : {"compiled", "numpy"}, default="compiled"
        The compiled (numba) kernel, or its plain-numpy twin kept as a reference
        implementation; both give the same profiles to round-off.

    Returns
    -------
    CollapseTrajectory
        Profiles at every output time, material-point paths, and the settings.

    Raises
    ------
    ValueError
        For invalid arguments, naming the argument and its value.
    DomainTooShortError
        If material reaches the far end of the domain.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01)
    >>> round(float(traj.t_rest), 1), round(float(traj.front_position(1e-6)[-1]), 1)
    (1.9, 2.2)
    >>> bool(abs(traj.mass()[-1] / traj.mass()[0] - 1) < 1e-12)
    True
    """
    check_exactly_one(aspect_ratio=aspect_ratio, column_width=column_width, column=column)
    if column is not None:
        if not isinstance(column, PhysicalColumn):
            raise TypeError(f"column must be a PhysicalColumn, got {type(column).__name__}.")
        for name, value in (
            ("internal_friction_angle", internal_friction_angle),
            ("basal_friction_angle", basal_friction_angle),
        ):
            if value is not None:
                raise ValueError(
                    f"{name}={value!r} was given with a column, which has its own "
                    f"{name}={getattr(column, name)!r}: give the angles on the column."
                )
        internal_friction_angle = column.internal_friction_angle
        basal_friction_angle = column.basal_friction_angle
    if internal_friction_angle is None:
        internal_friction_angle = DEFAULT_INTERNAL_FRICTION_ANGLE
    if basal_friction_angle is None:
        basal_friction_angle = DEFAULT_BASAL_FRICTION_ANGLE
    if column is not None:
        aspect_ratio, column_width = column.aspect_ratio, column.column_width
    elif aspect_ratio is not None:
        aspect_ratio = check_positive("aspect_ratio", aspect_ratio)
        column_width = column_width_from_aspect_ratio(
            aspect_ratio, internal_friction_angle, basal_friction_angle
        )
    else:
        column_width = check_positive("column_width", column_width)
        aspect_ratio = aspect_ratio_from_width(
            column_width, internal_friction_angle, basal_friction_angle
        )
    dx, output_interval, max_time, t_end, cfl, n_material_points = check_common(
        dx, output_interval, max_time, t_end, friction, cfl, n_material_points, engine
    )
    inertial_friction = check_inertial_friction(inertial_friction, friction)
    check_resolved(column_width, dx)
    horizon = COLLAPSE_TIME if t_end is None else t_end
    if domain_length is None:
        # the Coulomb front's advance by the horizon (the runout, at rest), or the
        # frictionless front's 2 t
        tt = min(horizon, COLLAPSE_TIME)
        advance = (2.0 * tt - 0.5 * tt**2) if friction else 2.0 * horizon
        domain_length = default_domain_length(column_width, dx, advance)
    else:
        domain_length = check_positive("domain_length", domain_length)
        if domain_length <= column_width + 4 * dx:
            raise ValueError(
                f"domain_length={domain_length!r} must exceed the column width "
                f"{column_width:g} by at least 4 cells."
            )
    n_cells_f = domain_length / dx
    n_cells_f = math.ceil(n_cells_f - 1e-9) if math.isfinite(n_cells_f) else math.inf
    needed = peak_memory(n_cells_f, t_end, output_interval, n_material_points)
    if n_cells_f > MAX_CELLS or needed > MAX_STORED_BYTES:
        raise ValueError(
            f"the grid is too large: a column of width {column_width:g} (aspect_ratio="
            f"{aspect_ratio:g}) on dx={dx!r} needs {n_cells_f:.3g} cells and about "
            f"{needed / 2**30:.3g} GiB of memory for its {n_material_points} material points "
            "and profiles; raise dx or output_interval, or track fewer material points."
        )
    n_cells = int(n_cells_f)
    x = (np.arange(n_cells) + 0.5) * dx
    h0 = column_profile(column_width, dx, n_cells)
    check_work(dx, cfl, horizon, h0, np.zeros(1))
    options = {"t_end": t_end, "output_interval": output_interval, "friction": friction}
    options.update(inertial_friction=inertial_friction, cfl=cfl, max_time=max_time, engine=engine)
    t, h, u, t_rest, n_steps, wall_time = _run(h0, np.zeros_like(h0), dx, **options)
    angles = {
        "internal_friction_angle": internal_friction_angle,
        "basal_friction_angle": basal_friction_angle,
    }
    run = (max_time, n_steps, wall_time)
    settings = _settings(
        dx,
        cfl,
        friction,
        output_interval,
        t_end,
        n_cells,
        n_material_points,
        run,
        engine,
        inertial_friction=inertial_friction,
        **angles,
    )
    if column is not None:
        settings[PHYSICAL_KEY] = column.to_dict()
    return _trajectory(x, t, h, u, column_width, aspect_ratio, settings, t_rest, n_material_points)
