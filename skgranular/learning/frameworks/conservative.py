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

import numpy as np

from skgranular._validation import check_choice
from skgranular.core._resample import remap_profiles, resample_times
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import warn
from skgranular.learning.frameworks.base import framework_docstring
from skgranular.learning.frameworks.eulerian import EulerianStencilTransformer, eulerian_rows
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache, StepResult
from skgranular.solver.fluxes import (
    VELOCITY_DEPTH,
    face_fluxes,
    hll_flux,
    limit_fluxes,
    rusanov_flux,
    solver_step,
    substepped_rusanov_flux,
)

# the flux numerics live in skgranular.solver.fluxes; imported here, they keep their
# skgranular 0.1 paths (skgranular.frameworks.conservative.limit_fluxes, ...)
__all__ = ["FLUX_BASELINES", "ConservativeStencilTransformer"]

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
    {shared_parameters_absolute_targets}
    flux_baseline : {"rusanov", "rusanov_substepped", "hll", "solver", "solver_flux", \
"none"}, default="rusanov"
        The first-order flux of the face's two cells that the model corrects
        (:func:`~skgranular.solver.fluxes.rusanov_flux`,
        :func:`~skgranular.solver.fluxes.hll_flux`): the flux target is the exact face
        flux minus the baseline, and a rollout adds the baseline back before
        limiting.  ``"rusanov_substepped"`` advances the Rusanov scheme within the
        stencil in as many substeps as the data's Courant number (at most
        ``radius``; :func:`~skgranular.solver.fluxes.substepped_rusanov_flux`),
        for steps longer than a cell's crossing time, where one Rusanov step moves
        more than a cell can give.  ``"solver"`` steps the whole profile by the
        bundled solver on the framework's grid (:func:`~skgranular.solver.fluxes.solver_step`,
        friction included); the model then learns the corrections to both its face
        fluxes and its velocities, so a model that predicts zeros rolls out the
        coarse solver itself.  ``"solver_flux"`` corrects the solver's face fluxes
        only: the velocities are the solver's (the velocity target is zero), which
        kept rollouts stable where correcting both made a thin layer run on
        (docs/what_we_tried.rst, "Sensitivity sweeps beyond the paper").  ``"none"``:
        the model learns the whole flux.  On the paper's generalisation setup the
        Rusanov baseline cut the error (eq. 18) by a factor of 3.1 at radius 1, 4.8 at
        radius 2 and 18 at radius 3 (docs/what_we_tried.rst, "Rollout levers").

    {shared_attributes}

    See Also
    --------
    EulerianStencilTransformer : the paper's framework of fixed points.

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

        Parameters
        ----------
        rows : ndarray of shape (n_rows, n_site_columns)
            Site rows: ``H`` then ``U`` at ``i - radius .. i + radius``.

        Returns
        -------
        ndarray of shape (n_rows,)
            The baseline flux, in units of height (over ``dx``).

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
                "see skgranular.solver.fluxes.solver_step."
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
            warn(
                f"flux_baseline='rusanov_substepped' takes {needed} substeps at the data's "
                f"Courant number {self.courant_number_:.3g}, but a stencil of radius "
                f"{self.stencil_radius()} holds only {self.stencil_radius()}: each substep "
                "exceeds the explicit scheme's limit; use radius='auto' or a radius of at "
                f"least {needed}.",
                UserWarning,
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

        Parameters
        ----------
        state : FrameworkState
            The current state.
        predictor : estimator
            Fitted; its ``predict`` takes site rows and returns the face flux
            (less ``flux_baseline``'s) and the velocity targets per row.
        cache : PredictionCache, optional
            Predictions of the previous step of the same rollout, reused where a
            site's stencil has not changed.

        Returns
        -------
        StepResult
            The new state, the predicted heights (here the new heights) and the wet
            sites.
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
