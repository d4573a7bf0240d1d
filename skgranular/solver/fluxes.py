"""Face fluxes of the scaled equations over one step, shared by the solver and the frameworks.

Pure functions of the states beside a face, in the units of height (mass over ``dx``)
that the conservative framework (:class:`~skgranular.ConservativeStencilTransformer`)
learns corrections to: first-order Rusanov and HLL fluxes, a sub-stepped Rusanov flux,
one step of the bundled solver itself (:func:`solver_step`), the fluxes between two
profiles, and the positivity limiter a conservative rollout applies.  The compiled
scheme of :func:`~skgranular.simulate_collapse` keeps its own HLL flux inline in its
kernel (``_finite_volume.py``), where it must be compiled with the rest of the step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from skgranular.solver._finite_volume import ENGINES
from skgranular.solver._limiter import limit_fluxes_compiled
from skgranular.solver._limits import check_inertial_friction

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "face_fluxes",
    "hll_flux",
    "limit_fluxes",
    "rusanov_flux",
    "solver_step",
    "substepped_rusanov_flux",
]

#: Heights below this carry no velocity after a conservative step.
VELOCITY_DEPTH = 1e-12


def rusanov_flux(
    hl: ArrayLike, ul: ArrayLike, hr: ArrayLike, ur: ArrayLike, ratio: float
) -> np.ndarray:
    """Rusanov (local Lax-Friedrichs) mass flux over one step, in units of height.

    ``ratio * (0.5 (h_l u_l + h_r u_r) - 0.5 a (h_r - h_l))`` with ``a`` the larger
    of ``|u| + sqrt(h)`` on the two sides (the scaled equations' wave speed) and
    ``ratio = dt / dx``.

    Parameters
    ----------
    hl, ul : float or ndarray
        Height and velocity left of the face.
    hr, ur : float or ndarray
        Height and velocity right of the face (broadcast against ``hl``).
    ratio : float
        ``dt / dx``.

    Returns
    -------
    ndarray
        The mass through the face over the step, over ``dx``.

    Examples
    --------
    >>> from skgranular.solver.fluxes import rusanov_flux
    >>> float(rusanov_flux(1.0, 0.0, 0.0, 0.0, ratio=0.5))  # dam break: a = 1
    0.25
    """
    hl, hr = np.maximum(hl, 0.0), np.maximum(hr, 0.0)
    speed = np.maximum(np.abs(ul) + np.sqrt(hl), np.abs(ur) + np.sqrt(hr))
    return ratio * (0.5 * (hl * ul + hr * ur) - 0.5 * speed * (hr - hl))


def hll_flux(
    hl: ArrayLike, ul: ArrayLike, hr: ArrayLike, ur: ArrayLike, ratio: float
) -> np.ndarray:
    """HLL mass flux over one step (Einfeldt's bounds, dry-bed speeds), in units of height.

    The first-order flux of the bundled solver's scheme, times ``ratio = dt / dx``.

    Parameters
    ----------
    hl, ul : float or ndarray
        Height and velocity left of the face.
    hr, ur : float or ndarray
        Height and velocity right of the face (broadcast against ``hl``).
    ratio : float
        ``dt / dx``.

    Returns
    -------
    ndarray
        The mass through the face over the step, over ``dx``.

    Examples
    --------
    >>> from skgranular.solver.fluxes import hll_flux
    >>> float(hll_flux(1.0, 0.0, 0.0, 0.0, ratio=0.5))  # waves at -1 and +2
    0.3333333333333333
    """
    hl, hr = np.maximum(hl, 0.0), np.maximum(hr, 0.0)
    cl, cr = np.sqrt(hl), np.sqrt(hr)
    sl = np.where(hl <= VELOCITY_DEPTH, ur - 2.0 * cr, np.minimum(ul - cl, ur - cr))
    sr = np.where(hr <= VELOCITY_DEPTH, ul + 2.0 * cl, np.maximum(ul + cl, ur + cr))
    sl, sr = np.minimum(sl, 0.0), np.maximum(sr, 0.0)
    span = sr - sl
    flux = (sr * hl * ul - sl * hr * ur + sl * sr * (hr - hl)) / np.where(span > 0, span, 1.0)
    return ratio * np.where(span > 0, flux, 0.0)


def substepped_rusanov_flux(
    H: np.ndarray, U: np.ndarray, ratio: float, substeps: int
) -> np.ndarray:
    """Mass through the middle face of stencil windows over ``substeps`` Rusanov steps.

    ``H`` and ``U`` (n_rows, 2r + 1) are windows of cells ``i - r .. i + r``; the
    frictionless shallow-water equations of the scaled variables (flux ``(hu, hu^2 +
    h^2/2)``) advance ``substeps`` steps of ``ratio / substeps`` within each window
    (its end cells held), and the mass through the face between cells ``i`` and
    ``i + 1`` is summed over them, in units of height.  One substep is
    :func:`rusanov_flux`; ``substeps`` of at least the Courant number keep every
    substep within the explicit scheme's limit, as long as ``substeps <= r`` keeps
    the window's ends out of the face's domain of dependence.

    Parameters
    ----------
    H, U : ndarray of shape (n_rows, 2r + 1)
        Heights and velocities of the windows.
    ratio : float
        ``dt / dx`` of the whole step.
    substeps : int
        Rusanov steps it is cut in.

    Returns
    -------
    ndarray of shape (n_rows,)
        The mass through each window's middle face, over ``dx``.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.solver.fluxes import substepped_rusanov_flux
    >>> H, U = np.array([[1.0, 1.0, 0.0]]), np.zeros((1, 3))
    >>> substepped_rusanov_flux(H, U, ratio=0.5, substeps=1)  # the two-cell flux
    array([0.25])
    """
    r = H.shape[1] // 2
    h = np.maximum(np.array(H, dtype=float), 0.0)
    q = h * U
    step = ratio / substeps
    total = np.zeros(h.shape[0])
    for _ in range(substeps):
        wet = h > VELOCITY_DEPTH
        u = np.where(wet, q / np.where(wet, h, 1.0), 0.0)
        speed = np.abs(u) + np.sqrt(h)
        a = np.maximum(speed[:, :-1], speed[:, 1:])
        f_h = 0.5 * (q[:, :-1] + q[:, 1:]) - 0.5 * a * (h[:, 1:] - h[:, :-1])
        p = q * u + 0.5 * h * h
        f_q = 0.5 * (p[:, :-1] + p[:, 1:]) - 0.5 * a * (q[:, 1:] - q[:, :-1])
        total += step * f_h[:, r]
        h[:, 1:-1] -= step * np.diff(f_h, axis=1)
        q[:, 1:-1] -= step * np.diff(f_q, axis=1)
        dry = h <= 0.0
        h[dry] = 0.0
        q[dry] = 0.0
    return total


#: Dry cells added beyond the last point while the solver takes a baseline step, so that
#: the scheme's far wall stays out of reach.
SOLVER_MARGIN = 8
#: Most substeps of one baseline step; a state that needs more (a runaway speed) comes
#: back as NaN, which the rollout's guards report.
SOLVER_SUBSTEPS = 100_000


def solver_step(
    H: np.ndarray,
    U: np.ndarray,
    dx: float,
    dt: float,
    *,
    cfl: float = 0.45,
    inertial_friction: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One ``dt`` of the bundled solver from every profile: face fluxes and velocities.

    Each row of ``H`` and ``U`` (n_profiles, n_points) is a state on cells of width
    ``dx`` with the wall at ``x = 0``; it is advanced by the scheme of
    :func:`~skgranular.simulate_collapse` (HLL, MUSCL, Heun, Coulomb friction and
    locked resting interfaces) in as many substeps of at most ``cfl`` as it takes.
    Returned are the mass that crossed every cell's right face over the step (over
    ``dx``, as :func:`face_fluxes`) and the new velocities.  The state beyond the
    last point is dry, and the scheme's far wall is kept out of reach.  A profile
    that would take more than ``SOLVER_SUBSTEPS`` substeps (a runaway speed) comes
    back as NaN, so that a rollout's guards report it instead of a partial step.  Material
    that reaches the end of the ``SOLVER_MARGIN`` dry cells within the step ends the
    step there, and what crossed the last face is left in the last cell (no flux leaves
    it), where a rollout's domain-end guard sees it.
    ``inertial_friction`` is the solver's rate-dependent friction coefficient (see
    :func:`~skgranular.simulate_collapse`; 0, Coulomb's alone, by default).

    Parameters
    ----------
    H, U : ndarray of shape (n_profiles, n_points)
        Heights and velocities, one state per row.
    dx : float
        Cell width.
    dt : float
        The step.
    cfl : float, default=0.45
        Courant number of the substeps.
    inertial_friction : float, default=0.0
        The rate-dependent friction coefficient.

    Returns
    -------
    F : ndarray of shape (n_profiles, n_points)
        Mass through every cell's right face over the step, over ``dx``.
    U_next : ndarray of shape (n_profiles, n_points)
        The velocities after the step (NaN, with ``F``, for a runaway profile).

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.solver.fluxes import solver_step
    >>> H = np.array([[1.0, 1.0, 0.0, 0.0]])
    >>> F, U_next = solver_step(H, np.zeros_like(H), dx=0.1, dt=0.01)
    >>> bool(F[0, 1] > 0), bool(abs(F[0, -1]) < 1e-15), bool(U_next[0, 2] > 0)
    (True, True, True)
    """
    inertial_friction = check_inertial_friction(inertial_friction, True)
    H = np.atleast_2d(np.asarray(H, dtype=float))
    U = np.atleast_2d(np.asarray(U, dtype=float))
    advance = ENGINES["compiled"]
    n = H.shape[1]
    h = np.zeros(n + SOLVER_MARGIN)
    q = np.zeros(n + SOLVER_MARGIN)
    H_next = np.empty_like(H)
    U_next = np.empty_like(U)
    for k in range(H.shape[0]):
        h[:n] = np.maximum(H[k], 0.0)
        h[n:] = 0.0
        q[:n] = h[:n] * U[k]
        q[n:] = 0.0
        t, taken = 0.0, 0
        while t < dt and taken < SOLVER_SUBSTEPS:
            t, steps, at_rest, reached_end = advance(
                h,
                q,
                float(dx),
                cfl,
                True,
                inertial_friction,
                t,
                float(dt),
                SOLVER_SUBSTEPS - taken,
            )
            taken += steps
            if at_rest or reached_end:
                break
        if t < dt and taken >= SOLVER_SUBSTEPS:
            # a runaway speed: report it through the rollout's guards, not a partial step
            H_next[k], U_next[k] = np.nan, np.nan
            continue
        H_next[k] = h[:n]
        wet = h[:n] > VELOCITY_DEPTH
        U_next[k] = np.where(wet, q[:n] / np.where(wet, h[:n], 1.0), 0.0)
    flux = face_fluxes(H, H_next)
    # beyond the last cell wet before or after the step nothing moved: no rounding there
    wet = (H > 0.0) | (H_next > 0.0)
    last = n - 1 - np.argmax(wet[:, ::-1], axis=1)
    flux[np.arange(n)[None, :] >= last[:, None]] = 0.0
    return flux, U_next


def face_fluxes(H: np.ndarray, H_next: np.ndarray) -> np.ndarray:
    """Mass (over ``dx``) crossing the right face of every cell between two profiles.

    ``F_{i+1/2} = -sum_{j <= i} (H_next_j - H_j)``; rows are profiles.

    Parameters
    ----------
    H, H_next : ndarray of shape (n_profiles, n_cells)
        Heights before and after.

    Returns
    -------
    ndarray of shape (n_profiles, n_cells)

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.solver.fluxes import face_fluxes
    >>> face_fluxes(np.array([[1.0, 0.0, 0.0]]), np.array([[0.5, 0.3, 0.2]]))
    array([[0.5, 0.2, 0. ]])
    """
    return np.cumsum(H - H_next, axis=-1)


#: Passes of :func:`limit_fluxes` before it falls back to its strict rule.
LIMIT_PASSES = 50
#: Negative heights :func:`limit_fluxes` leaves, relative to the largest height: rounding.
ROUND_OFF = 1e-14


def limit_fluxes(H: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Scale face fluxes so that no cell ends a step with a negative height.

    ``F[i]`` is the flux through the right face of cell ``i`` (positive to the
    right); the wall face left of cell 0 carries none, nor does the right face of
    the last cell.  Where a cell would end below zero (``H - F_right + F_left <
    0``), its outflow through both faces is scaled down to what it holds plus
    what flows in; that lowers the inflow of its neighbours, so the pass repeats
    until every cell ends at or above zero.  Material may thus pass through a cell
    within one step, as it does when the step is longer than a cell's crossing
    time (Courant numbers above 1).  Should the passes not settle, every cell's
    outflow is capped at what it holds, which is positive whatever flows in.  The
    fluxes stay one number per face, so mass is conserved.

    Parameters
    ----------
    H : ndarray of shape (n_cells,)
        Heights at the start of the step.
    F : ndarray of shape (n_cells,)
        Face fluxes, over ``dx``.

    Returns
    -------
    ndarray of shape (n_cells,)
        The limited fluxes.

    Raises
    ------
    ValueError
        If ``H`` and ``F`` are not 1-D of one shape.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.solver.fluxes import limit_fluxes
    >>> limit_fluxes(np.array([0.1, 0.0, 0.0]), np.array([0.4, 0.0, 0.0]))
    array([0.1, 0. , 0. ])
    >>> limit_fluxes(np.array([0.3, 0.0, 0.0]), np.array([0.3, 0.3, 0.0]))  # passes through
    array([0.3, 0.3, 0. ])
    """
    H = np.ascontiguousarray(H, dtype=float)
    F = np.ascontiguousarray(F, dtype=float)
    if H.shape != F.shape or H.ndim != 1:
        raise ValueError(f"H and F must be 1-D of one shape, got {H.shape} and {F.shape}.")
    return limit_fluxes_compiled(H, F, LIMIT_PASSES, ROUND_OFF)
