"""The Eulerian framework (paper eqs. 9-11): stencils at fixed points."""

from __future__ import annotations

import numpy as np

from skgranular.core._resample import (
    check_not_finer,
    clip_dry,
    column_profile,
    material_to_fixed,
    remap_profiles,
    resample_times,
)
from skgranular.core.trajectory import CollapseTrajectory, sample_profiles
from skgranular.learning.frameworks.base import StencilFramework, framework_docstring, points_on
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache, StepResult

__all__ = ["EulerianStencilTransformer", "eulerian_rows"]


def padded_stencil(H: np.ndarray, U: np.ndarray, radius: int):
    """Profiles (n_profiles, n_points) padded by ``radius`` ghost points either side: the
    wall at ``x = 0`` is a mirror (point ``-1-k`` is point ``k``, heights even and
    velocities odd), and beyond the last point the bed is dry."""
    n, m = H.shape
    if m < radius:  # the mirror reflects more than once: numpy's general padding
        pad = ((0, 0), (radius, 0))
        Hp = np.pad(np.pad(H, pad, mode="symmetric"), ((0, 0), (0, radius)))
        Up = np.pad(U, pad, mode="symmetric")
        Up[:, :radius] *= -1.0
        return Hp, np.pad(Up, ((0, 0), (0, radius)))
    # one reflection: the same ghosts assembled directly (np.pad cost the rollout a
    # quarter of its time)
    Hp = np.zeros((n, m + 2 * radius))
    Up = np.zeros((n, m + 2 * radius))
    Hp[:, radius : radius + m] = H
    Up[:, radius : radius + m] = U
    if radius:
        Hp[:, :radius] = H[:, radius - 1 :: -1]
        Up[:, :radius] = -U[:, radius - 1 :: -1]
    return Hp, Up


def eulerian_rows(H: np.ndarray, U: np.ndarray, radius: int = 1) -> np.ndarray:
    """Site rows ``[H_{i-r} .. H_{i+r}, U_{i-r} .. U_{i+r}]`` for every row of profiles
    H, U (n_profiles, n_points), stacked profile by profile; ghosts as in
    :func:`padded_stencil`."""
    n, m = H.shape
    Hp, Up = padded_stencil(H, U, radius)
    width = 2 * radius + 1
    columns = [a[:, k : k + m] for a in (Hp, Up) for k in range(width)]
    return np.stack(columns, axis=-1).reshape(n * m, 2 * width)


def offsets(radius: int) -> list[str]:
    """``["-r", ..., "-1", "", "+1", ..., "+r"]``: the stencil's index offsets as text."""
    return [f"{k:+d}" if k else "" for k in range(-radius, radius + 1)]


@framework_docstring
class EulerianStencilTransformer(StencilFramework):
    """Eulerian framework (paper eqs. 9-11): stencils at fixed points.

    Site rows are ``[H_{i-1}, H_i, H_{i+1}, U_{i-1}, U_i, U_{i+1}]`` (``radius=1``;
    ``H`` and ``U`` at ``i - radius .. i + radius`` in general) at the fixed
    points ``X_i = (i + 1/2) dx``, sampled every ``dt``; the targets are the height
    and velocity of the material point that sat at ``X_i`` at step n, found at
    ``x_i^{n+1} = X_i + U_i^n dt`` by linear interpolation of the next profiles.
    The regression features are the stencil values themselves (eqs. 9-10), so
    :meth:`transform` passes rows of any width through unchanged.

    The wall at ``x = 0`` is a mirror: the left neighbour of the first point is its
    own mirror image (height even, velocity odd); beyond the last fixed point the
    bed is dry.  Profiles are remapped conservatively onto ``dx`` (cell averages of
    mass and momentum) and interpolated linearly in time onto multiples of ``dt``;
    a ``dx`` or ``dt`` finer than the data would invent data and is refused.

    Parameters
    ----------
    dx : float, default=0.01
        Spacing of the fixed points, in the scaled units of eq. 3.
    dt : float, default=0.005
        Time increment between collected steps.
    {shared_parameters}

    {shared_attributes}

    See Also
    --------
    LagrangianStencilTransformer : the framework of material points.
    skgranular.learning.frameworks.StencilFramework : what every framework provides.

    Examples
    --------
    >>> from skgranular import EulerianStencilTransformer, simulate_collapse
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.01)
    >>> stencil = EulerianStencilTransformer(dx=0.02, dt=0.02)
    >>> X, y, groups = stencil.collect([traj])
    >>> X.shape[1], y.shape[1], int(groups.max())
    (6, 2, 0)
    >>> stencil.fit(X).get_feature_names_out()[:3].tolist()
    ['H[i-1]', 'H[i]', 'H[i+1]']
    """

    def _site_columns_of(self, radius: int) -> tuple[str, ...]:
        """``H`` and ``U`` at ``i-r .. i+r``."""
        return tuple(f"{v}[i{k}]" for v in "HU" for k in offsets(radius))

    def height_columns(self) -> list[int]:
        """The stencil's heights.

        Returns
        -------
        list of int
        """
        return list(range(2 * self.stencil_radius() + 1))

    def centre_columns(self) -> list[int]:
        """``H[i]`` and ``U[i]``.

        Returns
        -------
        list of int
        """
        r = self.stencil_radius()
        return [r, 3 * r + 1]

    def _grid(self, traj: CollapseTrajectory):
        check_not_finer(self.dx, traj.dx, "dx", "grid spacing")
        length = traj.x[-1] + 0.5 * traj.dx
        n_points = points_on(length, self.dx)
        if n_points < 3:
            raise ValueError(
                f"dx={self.dx!r} leaves fewer than 3 fixed points on the trajectory's "
                f"domain of length {length:g}."
            )
        return (np.arange(n_points) + 0.5) * self.dx, n_points

    def _collect_one(self, traj: CollapseTrajectory):
        X, n_points = self._grid(traj)
        _, h, u = resample_times(traj, self.dt)
        H, U = remap_profiles(traj.x, h, u, self.dx, n_points)
        rows = eulerian_rows(H[:-1], U[:-1], self.stencil_radius())
        x_next = X[None, :] + U[:-1] * self.dt
        h_next = sample_profiles(X, H[1:], x_next)
        u_next = sample_profiles(X, U[1:], x_next, odd=True)
        targets = np.stack((h_next.ravel(), u_next.ravel()), axis=1)
        return rows, targets

    def _trajectory_state(self, trajectory, domain_length):
        if domain_length is None:
            _, n_points = self._grid(trajectory)
        else:
            n_points = points_on(domain_length, self.dx)
        H, U = remap_profiles(trajectory.x, trajectory.h[:1], trajectory.u[:1], self.dx, n_points)
        X = (np.arange(n_points) + 0.5) * self.dx
        return FrameworkState(float(trajectory.t[0]), X, H[0], U[0])

    def _column_state(self, column_width, domain_length):
        if domain_length is None:
            domain_length = self.default_domain_length(column_width)
        count = self._point_count(domain_length, "fixed points", "a domain")
        n_points = int(np.floor(count + 1e-6))
        X = (np.arange(n_points) + 0.5) * self.dx
        H = column_profile(column_width, self.dx, n_points)
        return FrameworkState(0.0, X, H, np.zeros_like(H))

    def advance(
        self, state: FrameworkState, predictor, cache: PredictionCache | None = None
    ) -> StepResult:
        """Advance a state by one ``dt`` with a fitted model (paper Fig. 2b).

        The model maps site rows to ``(h, u)`` of the material points at
        ``X_i + U_i dt``; those are interpolated back onto the fixed points.
        Dry sites stay dry; predicted heights at most ``dry_depth`` are dry.

        Parameters
        ----------
        state : FrameworkState
            The current state.
        predictor : estimator
            Fitted; its ``predict`` takes site rows and returns ``(h, u)`` or their
            increments per row.
        cache : PredictionCache, optional
            Predictions of the previous step of the same rollout, reused where a
            site's stencil has not changed.

        Returns
        -------
        StepResult
            The new state, the predicted heights and the wet sites.
        """
        rows = eulerian_rows(state.h[None, :], state.u[None, :], self.stencil_radius())
        pred, wet = self.site_predictions(predictor, rows, cache)
        h_mat, u_mat = clip_dry(pred[:, 0], pred[:, 1], self.dry_depth)
        x_mat = state.x + state.u * self.dt
        h_new, u_new = material_to_fixed(x_mat, h_mat, u_mat, state.x)
        new = FrameworkState(state.t + self.dt, state.x, h_new, u_new)
        return StepResult(new, pred[:, 0], wet)
