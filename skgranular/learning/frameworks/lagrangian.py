"""The Lagrangian framework (paper eqs. 6-8): stencils of material points."""

from __future__ import annotations

import math

import numpy as np

from skgranular.core._resample import check_not_finer, clip_dry, material_to_fixed, resample_times
from skgranular.core.trajectory import (
    CollapseTrajectory,
    material_point_mass,
    material_point_positions,
    sample_profiles,
)
from skgranular.learning.frameworks.base import MAX_POINTS, StencilFramework, framework_docstring
from skgranular.learning.frameworks.eulerian import offsets
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache, StepResult

__all__ = ["LagrangianStencilTransformer", "lagrangian_rows"]


def lagrangian_rows(x: np.ndarray, h: np.ndarray, u: np.ndarray, radius: int = 1) -> np.ndarray:
    """Site rows ``[x, h, u]`` at ``i-r .. i+r`` for material points (n_profiles, n_points).

    The wall is a mirror (point ``-1-k`` is point ``k``: positions and velocities
    odd, heights even); beyond the last point lie dry ghosts (``h = 0``), one
    spacing apart, moving with the last point's velocity."""
    n, m = x.shape
    last = x[:, -1:]
    step = last - x[:, -2:-1] if m >= 2 else np.abs(last) + 1.0
    k = np.arange(1, radius + 1)
    # (k + 1) x_m - k x_{m-1}: for k = 1 exactly 2 x_m - x_{m-1}
    x_end = (k + 1) * last - k * x[:, -2:-1] if m >= 2 else last + k * step
    pad = ((0, 0), (radius, 0))
    xp = np.concatenate((-np.pad(x, pad, mode="symmetric")[:, :radius], x, x_end), axis=1)
    hp = np.pad(np.pad(h, pad, mode="symmetric"), ((0, 0), (0, radius)))
    up = np.concatenate(
        (-np.pad(u, pad, mode="symmetric")[:, :radius], u, np.repeat(u[:, -1:], radius, axis=1)),
        axis=1,
    )
    width = 2 * radius + 1
    columns = [a[:, j : j + m] for a in (xp, hp, up) for j in range(width)]
    return np.stack(columns, axis=-1).reshape(n * m, 3 * width)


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
    relative_positions : bool, default=True
        Replace positions by the offsets to the centre point; ``False`` keeps
        the nine inputs of eqs. 7-8.
    {shared_parameters}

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
        radius: int | str = 1,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
    ) -> None:
        super().__init__(dx=dx, dt=dt, radius=radius, dry_depth=dry_depth, targets=targets)
        self.relative_positions = relative_positions

    def _site_columns_of(self, radius: int) -> tuple[str, ...]:
        """``x``, ``h`` and ``u`` at ``i-r .. i+r``."""
        return tuple(f"{v}[i{k}]" for v in "xhu" for k in offsets(radius))

    def height_columns(self) -> list[int]:
        """The stencil's heights.

        Returns
        -------
        list of int
        """
        width = 2 * self.stencil_radius() + 1
        return list(range(width, 2 * width))

    def centre_columns(self) -> list[int]:
        """``h[i]`` and ``u[i]``.

        Returns
        -------
        list of int
        """
        r = self.stencil_radius()
        return [3 * r + 1, 5 * r + 2]

    def _position_width(self, n_columns: int) -> int:
        """Number of leading position columns in rows of this width (0: none)."""
        width = 2 * (getattr(self, "radius_", None) or self._fixed_radius()) + 1
        return width if n_columns >= width else 0

    def features(self, rows: np.ndarray) -> np.ndarray:
        """Offsets ``x[i+k] - x[i]`` (k = -r .. r, k != 0), then the other columns.

        Parameters
        ----------
        rows : ndarray of shape (n_rows, n_site_columns)
            Site rows; rows too narrow to hold a position stencil, or any rows with
            ``relative_positions=False``, are returned as they are.

        Returns
        -------
        ndarray of shape (n_rows, n_features)
            One column fewer than ``rows`` (the centre position is dropped).

        Examples
        --------
        >>> import numpy as np
        >>> from skgranular import LagrangianStencilTransformer
        >>> rows = np.array([[0.1, 0.3, 0.5, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]])
        >>> LagrangianStencilTransformer().features(rows)[0, :2].round(12).tolist()
        [-0.2, 0.2]
        """
        width = self._position_width(rows.shape[1])
        if not self.relative_positions or width == 0:
            return rows
        r = width // 2
        centre = rows[:, r : r + 1]
        others = np.concatenate((rows[:, :r], rows[:, r + 1 : width]), axis=1)
        return np.concatenate((others - centre, rows[:, width:]), axis=1)

    def feature_names(self, names: np.ndarray) -> np.ndarray:
        """The offsets' names, then the other columns'.

        Parameters
        ----------
        names : ndarray of str
            The names of the site-row columns.

        Returns
        -------
        ndarray of str
            The names of :meth:`features`.
        """
        width = self._position_width(names.size)
        if not self.relative_positions or width == 0:
            return names
        r = width // 2
        head = [f"{names[j]} - {names[r]}" for j in range(width) if j != r]
        return np.asarray(head + list(names[width:]), dtype=object)

    def to_grid(self, state: FrameworkState, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The material points' values interpolated onto the fixed points ``grid``.

        Parameters
        ----------
        state : FrameworkState
            Material points: their positions ``x``, heights ``h`` and velocities ``u``.
        grid : ndarray of shape (n_points,)
            The fixed points.

        Returns
        -------
        h, u : ndarray of shape (n_points,)
            Mirrored at the wall, dry beyond the last material point.
        """
        return material_to_fixed(state.x, state.h, state.u, grid)

    def seeds(self, column_width: float) -> np.ndarray:
        """Initial positions ``(i + 1/2) dx`` of the material points in a column.

        A column narrower than two points (``column_width < 1.5 dx``) still gets two,
        at the spacing ``column_width / 2``: a single point has no neighbours to form
        a stencil with.

        Parameters
        ----------
        column_width : float
            The scaled width ``L`` of the column.

        Returns
        -------
        ndarray of shape (n_points,)

        Examples
        --------
        >>> from skgranular import LagrangianStencilTransformer
        >>> LagrangianStencilTransformer(dx=0.1).seeds(0.5)
        array([0.05, 0.15, 0.25, 0.35, 0.45])
        >>> LagrangianStencilTransformer(dx=10.0).seeds(0.5)
        array([0.125, 0.375])
        """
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
        rows = lagrangian_rows(px[:-1], ph[:-1], pu[:-1], self.stencil_radius())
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
        r = self.stencil_radius()
        rows = lagrangian_rows(state.x[None, :], state.h[None, :], state.u[None, :], r)
        pred, wet = self.site_predictions(predictor, rows, cache)
        h_new, u_new = clip_dry(pred[:, 0], pred[:, 1], self.dry_depth)
        x_new = np.maximum.accumulate(np.abs(state.x + state.u * self.dt))
        new = FrameworkState(state.t + self.dt, x_new, h_new, u_new)
        return StepResult(new, pred[:, 0], wet)
