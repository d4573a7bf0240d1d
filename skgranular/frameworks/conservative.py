"""A conservative (flux-form) Eulerian framework: the model learns face fluxes.

The Eulerian framework of the paper predicts the next height of every fixed point,
so nothing ties the predicted heights to the mass that was there: a rollout drifts
by 1-3 %.  Here the model predicts, for every cell ``i``, the mass ``F_{i+1/2}``
that crosses its right face over one step (in units of height times ``dx``) and
its next velocity; the heights follow from flux differences,

    H_i^{n+1} = H_i^n - (F_{i+1/2} - F_{i-1/2}),

so mass is conserved to round-off whatever the model predicts.  The flux target
follows exactly from two consecutive profiles: zero at the wall, and at face
``i+1/2`` minus the running sum of the height changes of cells ``0..i``.

The model need not learn the flux from nothing: with ``flux_baseline="rusanov"``
(the default) it learns the correction to a first-order finite-volume flux of the
two cells beside the face (:func:`rusanov_flux`), which already moves the dam
break at about the right rate; the correction is what the coarse grid, friction
and the sub-cell structure add.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._finite_volume import ENGINES
from .._resample import remap_profiles, resample_times
from .._validation import check_choice
from ..trajectory import CollapseTrajectory
from .base import framework_docstring
from .eulerian import EulerianStencilTransformer, eulerian_rows
from .state import FrameworkState, PredictionCache, StepResult

__all__ = [
    "FLUX_BASELINES",
    "ConservativeStencilTransformer",
    "face_fluxes",
    "hll_flux",
    "limit_fluxes",
    "rusanov_flux",
    "solver_step",
    "substepped_rusanov_flux",
]

#: Heights below this carry no velocity after a conservative step.
VELOCITY_DEPTH = 1e-12


def rusanov_flux(hl, ul, hr, ur, ratio: float) -> np.ndarray:
    """Rusanov (local Lax-Friedrichs) mass flux over one step, in units of height.

    ``ratio * (0.5 (h_l u_l + h_r u_r) - 0.5 a (h_r - h_l))`` with ``a`` the larger
    of ``|u| + sqrt(h)`` on the two sides (the scaled equations' wave speed) and
    ``ratio = dt / dx``.

    Examples
    --------
    >>> from skgranular.frameworks import rusanov_flux
    >>> float(rusanov_flux(1.0, 0.0, 0.0, 0.0, ratio=0.5))  # dam break: a = 1
    0.25
    """
    hl, hr = np.maximum(hl, 0.0), np.maximum(hr, 0.0)
    speed = np.maximum(np.abs(ul) + np.sqrt(hl), np.abs(ur) + np.sqrt(hr))
    return ratio * (0.5 * (hl * ul + hr * ur) - 0.5 * speed * (hr - hl))


def hll_flux(hl, ul, hr, ur, ratio: float) -> np.ndarray:
    """HLL mass flux over one step (Einfeldt's bounds, dry-bed speeds), in units of height.

    The first-order flux of the bundled solver's scheme, times ``ratio = dt / dx``.

    Examples
    --------
    >>> from skgranular.frameworks import hll_flux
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


def substepped_rusanov_flux(H, U, ratio: float, substeps: int) -> np.ndarray:
    """Mass through the middle face of stencil windows over ``substeps`` Rusanov steps.

    ``H`` and ``U`` (n_rows, 2r + 1) are windows of cells ``i - r .. i + r``; the
    frictionless shallow-water equations of the scaled variables (flux ``(hu, hu^2 +
    h^2/2)``) advance ``substeps`` steps of ``ratio / substeps`` within each window
    (its end cells held), and the mass through the face between cells ``i`` and
    ``i + 1`` is summed over them, in units of height.  One substep is
    :func:`rusanov_flux`; ``substeps`` of at least the Courant number keep every
    substep within the explicit scheme's limit, as long as ``substeps <= r`` keeps
    the window's ends out of the face's domain of dependence.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.frameworks import substepped_rusanov_flux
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
    H: np.ndarray, U: np.ndarray, dx: float, dt: float, *, cfl: float = 0.45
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
    back as NaN, so that a rollout's guards report it instead of a partial step.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.frameworks import solver_step
    >>> H = np.array([[1.0, 1.0, 0.0, 0.0]])
    >>> F, U_next = solver_step(H, np.zeros_like(H), dx=0.1, dt=0.01)
    >>> bool(F[0, 1] > 0), bool(abs(F[0, -1]) < 1e-15), bool(U_next[0, 2] > 0)
    (True, True, True)
    """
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
                h, q, float(dx), cfl, True, t, float(dt), SOLVER_SUBSTEPS - taken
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


#: ``flux_baseline`` name -> the flux the model corrects (None: it learns the flux itself;
#: "rusanov_substepped" is :func:`substepped_rusanov_flux`, called by the framework).
FLUX_BASELINES = {
    "none": None,
    "rusanov": rusanov_flux,
    "hll": hll_flux,
    "rusanov_substepped": substepped_rusanov_flux,
    "solver": solver_step,
    "solver_flux": solver_step,
}
#: The baselines that step whole profiles with the bundled solver; with "solver_flux" the
#: velocities are the solver's, uncorrected.
SOLVER_BASELINES = ("solver", "solver_flux")


def face_fluxes(H: np.ndarray, H_next: np.ndarray) -> np.ndarray:
    """Mass (over ``dx``) crossing the right face of every cell between two profiles.

    ``F_{i+1/2} = -sum_{j <= i} (H_next_j - H_j)``; rows are profiles.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.frameworks.conservative import face_fluxes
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

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular.frameworks.conservative import limit_fluxes
    >>> limit_fluxes(np.array([0.1, 0.0, 0.0]), np.array([0.4, 0.0, 0.0]))
    array([0.1, 0. , 0. ])
    >>> limit_fluxes(np.array([0.3, 0.0, 0.0]), np.array([0.3, 0.3, 0.0]))  # passes through
    array([0.3, 0.3, 0. ])
    """
    F = np.array(F, dtype=float)
    F[-1] = 0.0
    cells = np.arange(F.size)
    donor = np.where(F > 0.0, cells, np.minimum(cells + 1, F.size - 1))
    slack = ROUND_OFF * max(1.0, float(np.max(H, initial=0.0)))  # the scaling's own rounding
    for _ in range(LIMIT_PASSES):
        left = np.concatenate(([0.0], F[:-1]))
        out = np.maximum(F, 0.0) + np.maximum(-left, 0.0)
        held = H + np.maximum(left, 0.0) + np.maximum(-F, 0.0)
        over = out > held + slack
        if not over.any():
            return F
        scale = np.ones_like(H)
        scale[over] = held[over] / out[over]
        F = F * scale[donor]
    left = np.concatenate(([0.0], F[:-1]))
    out = np.maximum(F, 0.0) + np.maximum(-left, 0.0)
    scale = np.ones_like(H)
    over = out > H
    scale[over] = H[over] / out[over]
    return F * scale[donor]


@framework_docstring
class ConservativeStencilTransformer(EulerianStencilTransformer):
    """Conservative Eulerian framework: stencils at fixed points, face fluxes as targets.

    Site rows are the Eulerian stencils (``H`` and ``U`` at ``i - radius .. i +
    radius`` of the fixed points ``X_i = (i + 1/2) dx``).  The two targets are the
    mass ``F_{i+1/2}`` that crosses the cell's right face over one step (over
    ``dx``, so in units of height), less the ``flux_baseline`` flux of cells ``i``
    and ``i + 1``, and the next velocity ``U_i^{n+1}`` at the cell (less the
    solver's with ``flux_baseline="solver"``, and zero, the velocity being the
    solver's, with ``"solver_flux"``).  In a rollout
    the baseline is added back and the fluxes are limited so that no cell ends the step
    below zero (:func:`limit_fluxes`), the wall face and the far end carry none, and
    the heights are updated by flux differences: mass is conserved to round-off and
    heights stay non-negative by construction.  Sites whose stencil is dry carry no
    flux; velocities are kept wherever the new height is positive.

    Parameters
    ----------
    dx, dt : float, default=0.01, 0.005
        Cell size and time increment, in the scaled units of eq. 3.
    {shared_parameters}
    flux_baseline : {"rusanov", "rusanov_substepped", "hll", "solver", "solver_flux", \
"none"}, default="rusanov"
        The first-order flux of the face's two cells that the model corrects
        (:func:`~skgranular.frameworks.rusanov_flux`,
        :func:`~skgranular.frameworks.hll_flux`): the flux target is the exact face
        flux minus the baseline, and a rollout adds the baseline back before
        limiting.  ``"rusanov_substepped"`` advances the Rusanov scheme within the
        stencil in as many substeps as the data's Courant number (at most
        ``radius``; :func:`~skgranular.frameworks.substepped_rusanov_flux`),
        for steps longer than a cell's crossing time, where one Rusanov step moves
        more than a cell can give.  ``"solver"`` steps the whole profile by the
        bundled solver on the framework's grid (:func:`~skgranular.frameworks.solver_step`,
        friction included); the model then learns the corrections to both its face
        fluxes and its velocities, so a model that predicts zeros rolls out the
        coarse solver itself.  ``"solver_flux"`` corrects the solver's face fluxes
        only: the velocities are the solver's (the velocity target is zero), which
        kept rollouts stable where correcting both made a thin layer run on
        (docs/reproduction.rst, "Sensitivity").  ``"none"``: the model learns the
        whole flux.  On the paper's generalisation setup the Rusanov baseline cut the
        error (eq. 18) by a factor of 3.1 at radius 1, 4.8 at radius 2 and 18 at radius 3
        (docs/reproduction.rst, "Rollout levers").

    {shared_attributes}

    See Also
    --------
    EulerianStencilTransformer : the paper's framework of fixed points.

    Notes
    -----
    ``targets`` must be ``"absolute"``: a flux is already a change over one step.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import ConservativeStencilTransformer, simulate_collapse
    >>> stencil = ConservativeStencilTransformer(dx=0.02, dt=0.02, radius=2)
    >>> X, y, groups = stencil.collect(simulate_collapse(column_width=0.5, dx=0.01))
    >>> X.shape[1], y.shape[1]
    (10, 2)
    >>> class Fluxes:  # a 'model' that moves a tenth of every cell to the right
    ...     def predict(self, rows):
    ...         return np.column_stack((0.1 * rows[:, 2], rows[:, 7]))
    >>> state = stencil.initial_state(0.5)
    >>> new = stencil.step(state, Fluxes())
    >>> bool(abs(new.h.sum() - state.h.sum()) < 1e-12), bool(new.h.min() >= 0)
    (True, True)
    """

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        radius: int | str = 1,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
        flux_baseline: str = "rusanov",
    ) -> None:
        super().__init__(dx, dt, radius=radius, dry_depth=dry_depth, targets=targets)
        self.flux_baseline = flux_baseline

    def __setstate__(self, state: dict) -> None:
        # a model file written before flux_baseline existed learned the whole flux
        state.setdefault("flux_baseline", "none")
        super().__setstate__(state)

    def _check_params(self) -> None:
        super()._check_params()
        check_choice("targets", self.targets, ("absolute",))
        check_choice("flux_baseline", self.flux_baseline, tuple(FLUX_BASELINES))

    def baseline_fluxes(self, rows: np.ndarray) -> np.ndarray:
        """The ``flux_baseline`` flux through the right face of every site row's cell
        (zeros for ``"none"``), from the heights and velocities of cells ``i`` and
        ``i + 1``.

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import ConservativeStencilTransformer
        >>> rows = np.array([[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]])  # H, U at i-1, i, i+1
        >>> ConservativeStencilTransformer(dx=0.01, dt=0.005).baseline_fluxes(rows)
        array([0.25])
        """
        flux = FLUX_BASELINES[self.flux_baseline]
        if flux is None:
            return np.zeros(rows.shape[0])
        if flux is solver_step:
            raise ValueError(
                f"flux_baseline={self.flux_baseline!r} steps whole profiles, not site rows; "
                "see skgranular.frameworks.solver_step."
            )
        r = self.stencil_radius()
        if flux is substepped_rusanov_flux:
            return flux(rows[:, : 2 * r + 1], rows[:, 2 * r + 1 :], *self._substepping())
        hl, hr, ul, ur = (rows[:, k] for k in (r, r + 1, 3 * r + 1, 3 * r + 2))
        return flux(hl, ul, hr, ur, float(self.dt) / float(self.dx))

    def _choose_radius(self, trajs) -> None:
        super()._choose_radius(trajs)
        needed = math.ceil(self.courant_number_ - 1e-9)
        if self.flux_baseline == "rusanov_substepped" and needed > self.stencil_radius():
            warnings.warn(
                f"flux_baseline='rusanov_substepped' takes {needed} substeps at the data's "
                f"Courant number {self.courant_number_:.3g}, but a stencil of radius "
                f"{self.stencil_radius()} holds only {self.stencil_radius()}: each substep "
                "exceeds the explicit scheme's limit; use radius='auto' or a radius of at "
                f"least {needed}.",
                UserWarning,
                stacklevel=3,
            )

    def _substepping(self) -> tuple[float, int]:
        """``dt / dx`` and the substeps of ``"rusanov_substepped"``: the data's Courant
        number rounded up (``courant_number_``, 1 before ``collect``), at most the
        radius."""
        courant = getattr(self, "courant_number_", 1.0)
        substeps = min(max(math.ceil(courant - 1e-9), 1), self.stencil_radius())
        return float(self.dt) / float(self.dx), substeps

    def _collect_one(self, traj: CollapseTrajectory):
        _, n_points = self._grid(traj)
        _, h, u = resample_times(traj, self.dt)
        H, U = remap_profiles(traj.x, h, u, self.dx, n_points)
        rows = eulerian_rows(H[:-1], U[:-1], self.stencil_radius())
        flux_base, u_base = self._baselines(H[:-1], U[:-1], rows)
        flux = face_fluxes(H[:-1], H[1:]).ravel() - flux_base
        velocity = U[1:].ravel() - u_base
        if self.flux_baseline == "solver_flux":
            velocity = np.zeros_like(velocity)  # the solver's velocity stands
        return rows, np.stack((flux, velocity), axis=1)

    def _baselines(self, H: np.ndarray, U: np.ndarray, rows: np.ndarray):
        """The baseline face fluxes and velocities of the site rows of profiles ``H``,
        ``U`` (zero velocities but for the solver's baselines)."""
        if self.flux_baseline in SOLVER_BASELINES:
            flux, u_next = solver_step(H, U, float(self.dx), float(self.dt))
            return flux.ravel(), u_next.ravel()
        return self.baseline_fluxes(rows), np.zeros(rows.shape[0])

    def advance(
        self, state: FrameworkState, predictor, cache: PredictionCache | None = None
    ) -> StepResult:
        """Advance a state by one ``dt``: predicted face fluxes, limited, move the mass.

        Takes and returns what :meth:`StencilFramework.advance
        <skgranular.frameworks.StencilFramework.advance>` does; the result's
        ``predicted_heights`` are the new heights.
        """
        rows = eulerian_rows(state.h[None, :], state.u[None, :], self.stencil_radius())
        pred, wet = self.site_predictions(predictor, rows, cache)
        flux_base, u_base = self._baselines(state.h[None, :], state.u[None, :], rows)
        # dry stencils carry no learned correction; the solver still moves their thin layers
        dry_flux = flux_base if self.flux_baseline in SOLVER_BASELINES else 0.0
        flux = np.where(wet, pred[:, 0] + flux_base, dry_flux)
        flux = limit_fluxes(state.h, flux)
        h_new = state.h - (flux - np.concatenate(([0.0], flux[:-1])))
        np.maximum(h_new, 0.0, out=h_new)  # round-off only
        u_fix = 0.0 if self.flux_baseline == "solver_flux" else pred[:, 1]
        u_new = np.where(h_new > VELOCITY_DEPTH, u_fix + u_base, 0.0)
        new = FrameworkState(state.t + self.dt, state.x, h_new, u_new)
        return StepResult(new, h_new, wet)
