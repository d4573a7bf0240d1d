"""The Lagrangian framework (paper eqs. 6-8): stencils of material points."""

from __future__ import annotations

import math

import numpy as np

from .._resample import check_not_finer, clip_dry, material_to_fixed, resample_times
from ..trajectory import (
    CollapseTrajectory,
    material_point_mass,
    material_point_positions,
    sample_profiles,
)
from .base import MAX_POINTS, StencilFramework, framework_docstring
from .state import FrameworkState, PredictionCache, StepResult

__all__ = ["LagrangianStencilTransformer", "lagrangian_rows"]


def lagrangian_rows(x: np.ndarray, h: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Site rows ``[x, h, u]`` at ``i-1, i, i+1`` for material points (n_profiles, n_points).

    The wall is a mirror (positions and velocities odd, heights even); the right
    neighbour of the last point is a dry ghost (``h = 0``) one spacing further on,
    moving with the last point's velocity."""
    n, m = x.shape
    if m >= 2:
        x_end = 2 * x[:, -1:] - x[:, -2:-1]
    else:
        x_end = x[:, -1:] + np.abs(x[:, -1:]) + 1.0
    xp = np.concatenate((-x[:, :1], x, x_end), axis=1)
    hp = np.concatenate((h[:, :1], h, np.zeros((n, 1))), axis=1)
    up = np.concatenate((-u[:, :1], u, u[:, -1:]), axis=1)
    columns = [a[:, k : k + m] for a in (xp, hp, up) for k in range(3)]
    return np.stack(columns, axis=-1).reshape(n * m, 9)


@framework_docstring
class LagrangianStencilTransformer(StencilFramework):
    """Lagrangian framework (paper eqs. 6-8): stencils of material points.

    Material points are seeded at the cell centres ``(i + 1/2) dx`` of the initial
    column and followed every ``dt`` (by their cumulative-mass coordinate, see
    :func:`~skgranular.material_point_positions`).  Site rows are ``[x_{i-1}, x_i,
    x_{i+1}, h_{i-1}, h_i, h_{i+1}, u_{i-1}, u_i, u_{i+1}]``.  As the paper
    suggests, the features replace the three positions by the two offsets
    ``x_{i-1} - x_i`` and ``x_{i+1} - x_i`` (``relative_positions=True``), so the
    map does not depend on where the stencil sits; the wall enters through the
    mirrored neighbour of the first point.  The right neighbour of the last point
    is a dry ghost one spacing further on, moving with the last point's velocity.
    Generic rows are read the same way: the first three columns are positions;
    rows of fewer than three columns hold no position stencil and pass through
    unchanged.

    Parameters
    ----------
    dx : float, default=0.01
        Initial spacing of the material points, in the scaled units of eq. 3.
    dt : float, default=0.005
        Time increment between collected steps.
    {shared_parameters}
    relative_positions : bool, default=True
        Replace positions by the offsets to the centre point; ``False`` keeps
        the nine inputs of eqs. 7-8.

    {shared_attributes}

    See Also
    --------
    EulerianStencilTransformer : the framework of fixed points.

    Examples
    --------
    >>> from skgranular import LagrangianStencilTransformer, simulate_collapse
    >>> stencil = LagrangianStencilTransformer(dx=0.02, dt=0.02)
    >>> X, y, groups = stencil.collect(simulate_collapse(1.0, dx=0.01, output_interval=0.02))
    >>> X.shape[1], stencil.fit(X).transform(X).shape[1]
    (9, 8)
    >>> stencil.get_feature_names_out()[:2].tolist()
    ['x[i-1] - x[i]', 'x[i+1] - x[i]']
    """

    tracks_material_points = True

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        relative_positions: bool = True,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
    ) -> None:
        super().__init__(dx=dx, dt=dt, dry_depth=dry_depth, targets=targets)
        self.relative_positions = relative_positions

    def site_columns(self) -> tuple[str, ...]:
        """``x``, ``h`` and ``u`` at ``i-1, i, i+1``."""
        return tuple(f"{v}[i{k}]" for v in "xhu" for k in ("-1", "", "+1"))

    def height_columns(self) -> list[int]:
        """The three heights."""
        return [3, 4, 5]

    def centre_columns(self) -> list[int]:
        """``h[i]`` and ``u[i]``."""
        return [4, 7]

    def features(self, rows: np.ndarray) -> np.ndarray:
        """Offsets ``x[i-1] - x[i]``, ``x[i+1] - x[i]``, then the other columns."""
        if not self.relative_positions or rows.shape[1] < 3:
            return rows
        offsets = np.stack((rows[:, 0] - rows[:, 1], rows[:, 2] - rows[:, 1]), axis=1)
        return np.concatenate((offsets, rows[:, 3:]), axis=1)

    def feature_names(self, names: np.ndarray) -> np.ndarray:
        """The offsets' names, then the other columns'."""
        if not self.relative_positions or names.size < 3:
            return names
        head = [f"{names[0]} - {names[1]}", f"{names[2]} - {names[1]}"]
        return np.asarray(head + list(names[3:]), dtype=object)

    def to_grid(self, state: FrameworkState, grid: np.ndarray):
        """The material points' values interpolated onto the fixed points ``grid``."""
        return material_to_fixed(state.x, state.h, state.u, grid)

    def seeds(self, column_width: float) -> np.ndarray:
        """Initial positions ``(i + 1/2) dx`` of the material points in a column."""
        count = column_width / self.dx + 0.5
        if not count < MAX_POINTS:
            raise ValueError(
                f"dx={self.dx!r} puts {count:.3g} material points in a column of width "
                f"{column_width:g}; at most {MAX_POINTS:g}."
            )
        n = max(int(math.floor(count)), 2)
        return (np.arange(n) + 0.5) * min(self.dx, column_width / n)

    def _paths(self, traj: CollapseTrajectory):
        check_not_finer(
            self.dx,
            traj.dx,
            "dx",
            "grid spacing",
            ": material points closer than the data's samples would be interpolated, "
            "not observed; use dx >= the spacing of the data.",
        )
        times, h, u = resample_times(traj, self.dt)
        mass = material_point_mass(traj.x, traj.h[0], self.seeds(traj.column_width))
        px = material_point_positions(traj.x, h, mass)
        ph = sample_profiles(traj.x, h, px)
        pu = sample_profiles(traj.x, u, px, odd=True)
        return times, px, ph, pu

    def _collect_one(self, traj: CollapseTrajectory):
        _, px, ph, pu = self._paths(traj)
        rows = lagrangian_rows(px[:-1], ph[:-1], pu[:-1])
        targets = np.stack((ph[1:].ravel(), pu[1:].ravel()), axis=1)
        return rows, targets

    def _trajectory_state(self, trajectory, domain_length):
        # material points are seeded in the initial column: the domain plays no part
        x0 = self.seeds(trajectory.column_width)
        h0 = sample_profiles(trajectory.x, trajectory.h[0], x0)
        u0 = sample_profiles(trajectory.x, trajectory.u[0], x0, odd=True)
        return FrameworkState(float(trajectory.t[0]), x0, h0, u0)

    def _column_state(self, column_width, domain_length):
        x0 = self.seeds(column_width)
        return FrameworkState(0.0, x0, np.ones_like(x0), np.zeros_like(x0))

    def advance(
        self, state: FrameworkState, predictor, cache: PredictionCache | None = None
    ) -> StepResult:
        """Advance the material points by one ``dt`` with a fitted model (Fig. 2a).

        Heights and velocities come from the model; positions from eq. 6,
        ``x^{n+1} = x^n + u^n dt``, kept off the far side of the wall and in order.

        Takes and returns what :meth:`StencilFramework.advance
        <skgranular.frameworks.StencilFramework.advance>` does.
        """
        rows = lagrangian_rows(state.x[None, :], state.h[None, :], state.u[None, :])
        pred, wet = self.site_predictions(predictor, rows, cache)
        h_new, u_new = clip_dry(pred[:, 0], pred[:, 1], self.dry_depth)
        x_new = np.maximum.accumulate(np.abs(state.x + state.u * self.dt))
        new = FrameworkState(state.t + self.dt, x_new, h_new, u_new)
        return StepResult(new, pred[:, 0], wet)
