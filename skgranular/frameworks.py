"""The two data-collection frameworks of the paper (eqs. 6-11).

Both turn trajectories into one row per *site* (trajectory, step n, point i): the
stencil of the point at step n, and as targets the height and velocity of the
*material point* there at step n + 1.

Lagrangian (eqs. 6-8)
    Material points seeded at the cell centres ``(i + 1/2) dx`` of the initial
    column are tracked through the trajectory (by their cumulative-mass
    coordinate, see :func:`~skgranular.material_point_positions`) and sampled
    every ``dt``.  Site row: ``x, h, u`` at ``i-1, i, i+1`` (9 columns).
Eulerian (eqs. 9-11)
    Fixed points ``X_i = (i + 1/2) dx`` sampled every ``dt``.  Site row: ``H, U``
    at ``i-1, i, i+1`` (6 columns).  Targets: ``H^{n+1}`` and ``U^{n+1}``
    interpolated linearly at ``x_i^{n+1} = X_i + U_i^n dt``.

Boundary rules
    * The wall at ``x = 0`` is a mirror: heights even, velocities and positions
      odd.  The left neighbour of the first point is its own mirror image.
    * Eulerian: beyond the last fixed point the bed is dry (``H = U = 0``).
    * Lagrangian: the right neighbour of the last material point is a dry ghost
      (``h = 0``) one spacing further on, moving with the last point's velocity.
Dry sites
    A site whose three stencil heights are all at most ``dry_depth`` (default
    1e-3 of the column height) carries no information and would give duplicate
    RBF centres: ``collect`` leaves it out and the rollout keeps it dry
    (``h = u = 0``) without asking the model.  A predicted height below
    ``dry_depth`` is also dry: regression noise at the front must not wet a
    new site each step.
Resampling
    Profiles are remapped conservatively onto the framework's ``dx`` (cell
    averages of mass and momentum) and interpolated linearly in time onto
    multiples of ``dt``.  A ``dx`` finer than the trajectory's grid, or a ``dt``
    finer than its output interval, would invent data and is refused.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils import check_scalar
from sklearn.utils.validation import check_is_fitted, validate_data

from .trajectory import (
    CollapseTrajectory,
    material_point_mass,
    material_point_positions,
    sample_profiles,
)

__all__ = ["EulerianStencilTransformer", "FrameworkState", "LagrangianStencilTransformer"]

#: Most points a framework lays on one profile (a mistyped dx must not exhaust memory).
MAX_POINTS = 10_000_000


@dataclass
class FrameworkState:
    """The state a framework advances: points, their heights and velocities.

    Parameters
    ----------
    t : float
        Time of the state.
    x : ndarray of shape (n_points,)
        Positions: the fixed points ``X_i`` (Eulerian) or the material points
        (Lagrangian).
    h, u : ndarray of shape (n_points,)
        Height and velocity at the points.

    Examples
    --------
    >>> from skgranular import EulerianStencilTransformer
    >>> state = EulerianStencilTransformer(dx=0.125).initial_state(0.5)
    >>> state.t, state.h[:5].tolist()
    (0.0, [1.0, 1.0, 1.0, 1.0, 0.0])
    """

    t: float
    x: np.ndarray
    h: np.ndarray
    u: np.ndarray

    def copy(self) -> FrameworkState:
        """A deep copy."""
        return FrameworkState(self.t, self.x.copy(), self.h.copy(), self.u.copy())


# ---------------------------------------------------------------------------
# resampling (pure functions)
# ---------------------------------------------------------------------------
def _as_trajectory_list(trajectories) -> list[CollapseTrajectory]:
    if isinstance(trajectories, CollapseTrajectory):
        return [trajectories]
    if isinstance(trajectories, (str, bytes)) or not isinstance(trajectories, Sequence):
        raise TypeError(
            "trajectories must be a CollapseTrajectory or a sequence of them, got "
            f"{type(trajectories).__name__}."
        )
    out = list(trajectories)
    if not out:
        raise ValueError("trajectories must hold at least one trajectory, got an empty sequence.")
    for k, traj in enumerate(out):
        if not isinstance(traj, CollapseTrajectory):
            raise TypeError(
                f"trajectories[{k}] must be a CollapseTrajectory, got {type(traj).__name__}."
            )
    return out


def resample_times(traj: CollapseTrajectory, dt: float):
    """Sample times ``t0 + n dt`` and profiles linearly interpolated there.

    Returns ``(t, h, u)`` with ``t`` of shape (n_samples,).
    """
    spacing = float(np.max(np.diff(traj.t))) if traj.n_times > 1 else math.inf
    if dt < spacing * (1.0 - 1e-2):  # 1 %: rounding of measured times is not invention
        raise ValueError(
            f"dt={dt!r} is finer than the trajectory's output interval {spacing:g}: "
            "resampling would invent states between outputs; use dt >= the interval."
        )
    duration = traj.t[-1] - traj.t[0]
    n = int(math.floor(duration / dt + 1e-9))
    if n < 1:
        raise ValueError(
            f"dt={dt!r} is longer than the trajectory ({duration:g}): no step to learn from."
        )
    times = traj.t[0] + dt * np.arange(n + 1)
    times[-1] = min(times[-1], traj.t[-1])
    k = np.clip(np.searchsorted(traj.t, times, side="right") - 1, 0, traj.n_times - 2)
    span = traj.t[k + 1] - traj.t[k]
    w = np.clip((times - traj.t[k]) / span, 0.0, 1.0)[:, None]
    h = traj.h[k] * (1 - w) + traj.h[k + 1] * w
    u = traj.u[k] * (1 - w) + traj.u[k + 1] * w
    # an exact hit takes the stored profile itself, without round-off
    for hit, idx in ((w[:, 0] < 1e-9, k), (w[:, 0] > 1 - 1e-9, k + 1)):
        h[hit], u[hit] = traj.h[idx[hit]], traj.u[idx[hit]]
    return times, h, u


def remap_profiles(x: np.ndarray, h: np.ndarray, u: np.ndarray, dx: float, n_points: int):
    """Conservative remap of cell-averaged profiles onto cells of size ``dx``.

    Mass and momentum of every new cell are the integrals of the piecewise-constant
    source profiles over it, so total mass is kept exactly where the new grid
    covers the old one; ``U`` is momentum over mass (zero where dry).
    """
    src_dx = x[1] - x[0]
    if dx < src_dx * (1.0 - 1e-2):  # 1 %, as for dt
        raise ValueError(
            f"dx={dx!r} is finer than the trajectory's grid spacing {src_dx:g}; "
            "use dx >= the spacing of the data."
        )
    ratio = dx / src_dx
    k = int(round(ratio))
    if abs(ratio - k) < 1e-9 and abs(x[0] - 0.5 * src_dx) < 1e-9 * src_dx:
        # whole source cells per new cell: block sums, free of cumsum round-off
        n_src = k * n_points
        pad = max(0, n_src - x.size)
        hp = np.pad(h, ((0, 0), (0, pad)))[:, :n_src]
        up = np.pad(u, ((0, 0), (0, pad)))[:, :n_src]
        if k == 1:
            return hp.copy(), up.copy()
        mass = hp.reshape(h.shape[0], n_points, k).sum(axis=2)
        mom = (hp * up).reshape(h.shape[0], n_points, k).sum(axis=2)
        H = mass / k
        U = np.divide(mom, mass, out=np.zeros_like(mom), where=H > 1e-12)
        return H, U
    faces = x[0] - 0.5 * src_dx + src_dx * np.arange(x.size + 1)
    cum_h = np.zeros((h.shape[0], x.size + 1))
    cum_q = np.zeros_like(cum_h)
    np.cumsum(h * src_dx, axis=1, out=cum_h[:, 1:])
    np.cumsum(h * u * src_dx, axis=1, out=cum_q[:, 1:])
    new_faces = dx * np.arange(n_points + 1)
    s = np.clip((new_faces - faces[0]) / src_dx, 0.0, x.size)
    j = np.minimum(np.floor(s).astype(np.int64), x.size - 1)
    w = s - j
    big_h = cum_h[:, j] * (1 - w) + cum_h[:, j + 1] * w
    big_q = cum_q[:, j] * (1 - w) + cum_q[:, j + 1] * w
    H = np.maximum(np.diff(big_h, axis=1) / dx, 0.0)
    Q = np.diff(big_q, axis=1) / dx
    U = np.divide(Q, H, out=np.zeros_like(Q), where=H > 1e-12)
    return H, U


def _eulerian_rows(H: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Site rows ``[H_{i-1}, H_i, H_{i+1}, U_{i-1}, U_i, U_{i+1}]`` for every row of
    profiles H, U (n_profiles, n_points), stacked profile by profile."""
    n, m = H.shape
    Hp = np.concatenate((H[:, :1], H, np.zeros((n, 1))), axis=1)  # mirror | dry
    Up = np.concatenate((-U[:, :1], U, np.zeros((n, 1))), axis=1)
    rows = np.stack(
        (Hp[:, :-2], Hp[:, 1:-1], Hp[:, 2:], Up[:, :-2], Up[:, 1:-1], Up[:, 2:]), axis=-1
    )
    return rows.reshape(n * m, 6)


def _lagrangian_rows(x: np.ndarray, h: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Site rows ``[x, h, u]`` at ``i-1, i, i+1`` for material points (n_profiles, n_points)."""
    n, m = x.shape
    if m >= 2:
        x_end = 2 * x[:, -1:] - x[:, -2:-1]
    else:
        x_end = x[:, -1:] + np.abs(x[:, -1:]) + 1.0
    xp = np.concatenate((-x[:, :1], x, x_end), axis=1)  # mirror | one spacing on
    hp = np.concatenate((h[:, :1], h, np.zeros((n, 1))), axis=1)  # mirror | dry ghost
    up = np.concatenate((-u[:, :1], u, u[:, -1:]), axis=1)  # mirror | moves with the last
    rows = np.stack(
        (
            xp[:, :-2], xp[:, 1:-1], xp[:, 2:],
            hp[:, :-2], hp[:, 1:-1], hp[:, 2:],
            up[:, :-2], up[:, 1:-1], up[:, 2:],
        ),
        axis=-1,
    )  # fmt: skip
    return rows.reshape(n * m, 9)


def _predict_sites(predictor, rows: np.ndarray, wet: np.ndarray, cache: dict | None) -> np.ndarray:
    """Predictions ``(h, u)`` of the wet sites, zero at dry ones.

    With a ``cache`` (a dict kept across the steps of one rollout), a site whose
    stencil is exactly what it was at the previous step reuses its previous
    prediction: the model is deterministic, so the answer is the same, and
    resting material costs nothing."""
    pred = np.zeros((rows.shape[0], 2))
    todo = wet.copy()
    if cache is not None:
        prev = cache.get("rows")
        if prev is not None and prev.shape == rows.shape:
            same = wet & cache["wet"] & np.all(rows == prev, axis=1)
            pred[same] = cache["pred"][same]
            todo &= ~same
    if todo.any():
        pred[todo] = _predict_targets(predictor, rows[todo])
    if cache is not None:
        cache.update(rows=rows, wet=wet, pred=pred)
    return pred


def _predict_targets(predictor, rows: np.ndarray) -> np.ndarray:
    pred = np.asarray(predictor.predict(rows), dtype=float)
    if pred.ndim != 2 or pred.shape != (rows.shape[0], 2):
        raise ValueError(
            "the model must predict two targets (h_next, u_next) per site row, "
            f"got predictions of shape {pred.shape} for {rows.shape[0]} rows."
        )
    return pred


# ---------------------------------------------------------------------------
# the transformers
# ---------------------------------------------------------------------------
class _StencilTransformer(TransformerMixin, BaseEstimator):
    """Common workflow of the frameworks.

    Subclasses define the site-row layout (``_site_columns``), ``_collect_one``
    (rows and targets of one trajectory), ``_features`` (site rows to regression
    features), ``initial_state`` and ``step``.
    """

    _site_columns: tuple[str, ...] = ()

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
    ) -> None:
        self.dx = dx
        self.dt = dt
        self.dry_depth = dry_depth
        self.targets = targets

    def _check_params(self) -> None:
        for name in ("dx", "dt"):
            value = getattr(self, name)
            check_scalar(value, name, numbers.Real, min_val=0, include_boundaries="neither")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}.")
        check_scalar(self.dry_depth, "dry_depth", numbers.Real, min_val=0)
        if self.targets not in ("increment", "absolute"):
            raise ValueError(f"targets must be 'increment' or 'absolute', got {self.targets!r}.")

    def _site_predictions(self, predictor, rows: np.ndarray, cache: dict | None) -> np.ndarray:
        """Next ``(h, u)`` of the material point of every site; zero at dry sites."""
        wet = self._wet_sites(rows)
        pred = _predict_sites(predictor, rows, wet, cache)
        if self.targets == "increment":
            pred = pred + np.where(wet[:, None], rows[:, self._centre_columns], 0.0)
        if cache is not None:
            cache["heights"] = pred[:, 0]
        return pred

    # -- scikit-learn interface ----------------------------------------------
    def fit(self, X, y=None):
        """Check the site rows and remember their width; nothing is learned.

        Parameters
        ----------
        X : array-like of shape (n_sites, n_columns)
            Site rows, as made by :meth:`collect`.
        y : ignored
            Present for pipeline compatibility.

        Returns
        -------
        self
        """
        self._check_params()
        validate_data(self, X, dtype=np.float64)
        return self

    def transform(self, X) -> np.ndarray:
        """Site rows to regression features, row by row.

        Parameters
        ----------
        X : array-like of shape (n_sites, n_columns)
            Site rows.

        Returns
        -------
        ndarray of shape (n_sites, n_features_out)
        """
        check_is_fitted(self, "n_features_in_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        return self._features(X)

    def _input_names(self, input_features) -> np.ndarray:
        check_is_fitted(self, "n_features_in_")
        if input_features is not None:
            names = np.asarray(input_features, dtype=object)
            if names.shape != (self.n_features_in_,):
                raise ValueError(
                    f"input_features must have {self.n_features_in_} names, got {len(names)}."
                )
            known = getattr(self, "feature_names_in_", None)
            if known is not None and not np.array_equal(known, names):
                raise ValueError("input_features is not equal to feature_names_in_.")
            return names
        known = getattr(self, "feature_names_in_", None)
        if known is not None:
            return np.asarray(known, dtype=object)
        if self.n_features_in_ == len(self._site_columns):
            return np.asarray(self._site_columns, dtype=object)
        return np.asarray([f"x{i}" for i in range(self.n_features_in_)], dtype=object)

    # -- data collection -------------------------------------------------------
    def collect(self, trajectories):
        """Collect the site rows and targets of trajectories at this ``dx`` and ``dt``.

        Parameters
        ----------
        trajectories : CollapseTrajectory or sequence of CollapseTrajectory
            Solved or measured collapses, on any grid and output interval no
            finer than ``dx`` and ``dt``.

        Returns
        -------
        X : ndarray of shape (n_sites, n_site_columns)
            Site rows (the stencils), dry sites left out.
        y : ndarray of shape (n_sites, 2)
            Targets: the changes ``h_i^{n+1} - h_i^n, u_i^{n+1} - u_i^n`` over one
            step (``targets="increment"``), or ``h_i^{n+1}, u_i^{n+1}`` themselves
            (``"absolute"``, the paper's eqs. 7-10).
        groups : ndarray of shape (n_sites,)
            Index of the trajectory each row comes from, for group-wise
            cross-validation.
        """
        self._check_params()
        trajs = _as_trajectory_list(trajectories)
        Xs, ys, gs = [], [], []
        for k, traj in enumerate(trajs):
            rows, targets = self._collect_one(traj)
            if self.targets == "increment":
                targets = targets - rows[:, self._centre_columns]
            wet = self._wet_sites(rows)
            Xs.append(rows[wet])
            ys.append(targets[wet])
            gs.append(np.full(int(wet.sum()), k, dtype=np.int64))
        return np.concatenate(Xs), np.concatenate(ys), np.concatenate(gs)

    def _wet_sites(self, rows: np.ndarray) -> np.ndarray:
        return rows[:, self._height_columns].max(axis=1) > self.dry_depth

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags


class EulerianStencilTransformer(_StencilTransformer):
    """Eulerian framework (paper eqs. 9-11): stencils at fixed points.

    Site rows are ``[H_{i-1}, H_i, H_{i+1}, U_{i-1}, U_i, U_{i+1}]`` at the fixed
    points ``X_i = (i + 1/2) dx``, sampled every ``dt``; the targets are the height
    and velocity of the material point that sat at ``X_i`` at step n, found at
    ``x_i^{n+1} = X_i + U_i^n dt`` by linear interpolation of the next profiles.
    The regression features are the stencil values themselves (eqs. 9-10), so
    :meth:`transform` passes rows of any width through unchanged.

    Parameters
    ----------
    dx : float, default=0.01
        Spacing of the fixed points, in the scaled units of eq. 3.
    dt : float, default=0.005
        Time increment between collected steps.
    dry_depth : float, default=1e-3
        Sites whose stencil heights are all at most this are dry: left out of
        the collected rows, and kept dry in rollout.  Predicted heights below it
        count as dry too, so that regression noise cannot creep ahead of the
        front.
    targets : {"absolute", "increment"}, default="absolute"
        What the regressor learns: the next values themselves, as in the paper,
        or the change of ``h`` and ``u`` over one step (the step adds it back;
        resting material then has increments of exactly zero).  In this
        project's experiments the paper's absolute targets gave the steadier
        rollouts.

    Attributes
    ----------
    n_features_in_ : int
        Number of columns of the site rows seen by :meth:`fit`.
    feature_names_in_ : ndarray of shape (`n_features_in_`,)
        Column names seen by :meth:`fit`, when it got a DataFrame.

    See Also
    --------
    LagrangianStencilTransformer : the framework of material points.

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

    _site_columns = ("H[i-1]", "H[i]", "H[i+1]", "U[i-1]", "U[i]", "U[i+1]")
    _height_columns = [0, 1, 2]
    _centre_columns = [1, 4]

    def _features(self, X: np.ndarray) -> np.ndarray:
        return X

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        """Names of the regression features: the stencil's own names."""
        return self._input_names(input_features)

    def _grid(self, traj: CollapseTrajectory):
        if self.dx < traj.dx * (1.0 - 1e-2):
            raise ValueError(
                f"dx={self.dx!r} is finer than the trajectory's grid spacing {traj.dx:g}; "
                "use dx >= the spacing of the data."
            )
        n_points = int(math.floor((traj.x[-1] + 0.5 * traj.dx) / self.dx + 1e-6))
        if n_points < 3:
            raise ValueError(
                f"dx={self.dx!r} leaves fewer than 3 fixed points on the trajectory's "
                f"domain of length {traj.x[-1] + 0.5 * traj.dx:g}."
            )
        return (np.arange(n_points) + 0.5) * self.dx, n_points

    def _collect_one(self, traj: CollapseTrajectory):
        X, n_points = self._grid(traj)
        _, h, u = resample_times(traj, self.dt)
        H, U = remap_profiles(traj.x, h, u, self.dx, n_points)
        rows = _eulerian_rows(H[:-1], U[:-1])
        x_next = X[None, :] + U[:-1] * self.dt
        h_next = sample_profiles(X, H[1:], x_next)
        u_next = sample_profiles(X, U[1:], x_next, odd=True)
        targets = np.stack((h_next.ravel(), u_next.ravel()), axis=1)
        return rows, targets

    # -- rollout -----------------------------------------------------------------
    def initial_state(
        self, column_width: float | None = None, *, trajectory=None, domain_length=None
    ) -> FrameworkState:
        """The state at t = 0 of a column of width L, or of a trajectory.

        Parameters
        ----------
        column_width : float, optional
            A rectangular column ``h = 1`` on ``0 < x < L`` at rest.
        trajectory : CollapseTrajectory, optional
            Start from its first profile instead (remapped onto ``dx``).
        domain_length : float, optional
            Extent of the fixed points; by default the trajectory's domain, or
            ``L + 2.4 + 10 dx`` for a column (its runout is 2 beyond the gate).

        Returns
        -------
        FrameworkState
        """
        self._check_params()
        if (column_width is None) == (trajectory is None):
            raise ValueError("give exactly one of column_width and trajectory.")
        if trajectory is not None:
            if domain_length is None:
                _, n_points = self._grid(trajectory)
            else:
                n_points = int(math.floor(domain_length / self.dx + 1e-6))
            H, U = remap_profiles(
                trajectory.x, trajectory.h[:1], trajectory.u[:1], self.dx, n_points
            )
            X = (np.arange(n_points) + 0.5) * self.dx
            return FrameworkState(float(trajectory.t[0]), X, H[0], U[0])
        check_scalar(column_width, "column_width", numbers.Real, min_val=0,
                     include_boundaries="neither")  # fmt: skip
        if domain_length is None:
            domain_length = column_width + 2.4 + 10 * self.dx
        count = domain_length / self.dx
        if not count < MAX_POINTS:
            raise ValueError(
                f"dx={self.dx!r} puts {count:.3g} fixed points on a domain of length "
                f"{domain_length:g}; at most {MAX_POINTS:g}."
            )
        n_points = int(math.floor(count + 1e-6))
        X = (np.arange(n_points) + 0.5) * self.dx
        H = np.clip((column_width - (X - 0.5 * self.dx)) / self.dx, 0.0, 1.0)
        return FrameworkState(0.0, X, H, np.zeros_like(H))

    def step(
        self, state: FrameworkState, predictor, *, cache: dict | None = None
    ) -> FrameworkState:
        """Advance a state by one ``dt`` with a fitted model (paper Fig. 2b).

        The model (a fitted pipeline starting with this transformer, or anything
        with ``predict``) maps site rows to ``(h, u)`` of the material points at
        ``X_i + U_i dt``; those are interpolated back onto the fixed points.
        Dry sites stay dry; heights are clipped at zero.

        Parameters
        ----------
        state : FrameworkState
            Current heights and velocities at the fixed points.
        predictor : estimator
            Fitted; its ``predict`` takes site rows.
        cache : dict, optional
            Kept by the caller across the steps of one rollout: sites whose
            stencil has not changed reuse their previous prediction.

        Returns
        -------
        FrameworkState
        """
        rows = _eulerian_rows(state.h[None, :], state.u[None, :])
        pred = self._site_predictions(predictor, rows, cache)
        # heights below the dry depth are regression noise, not material; NaN stays
        # NaN, for the caller to see
        h_mat = pred[:, 0].copy()
        h_mat[h_mat <= self.dry_depth] = 0.0
        u_mat = np.where(h_mat != 0.0, pred[:, 1], 0.0)
        x_mat = state.x + state.u * self.dt
        h_new, u_new = _material_to_fixed(x_mat, h_mat, u_mat, state.x)
        return FrameworkState(state.t + self.dt, state.x, h_new, u_new)


def _material_to_fixed(x_mat, h_mat, u_mat, X):
    """Interpolate material-point values back onto the fixed points X (Fig. 2b),
    with the wall mirror on the left and dry beyond the last point."""
    # material points cannot overtake each other; where rounding or a large step
    # makes them, the later one is held level with the earlier
    x_mat = np.maximum.accumulate(x_mat)
    xs = np.concatenate((-x_mat[:1], x_mat))
    hs = np.concatenate((h_mat[:1], h_mat))
    us = np.concatenate((-u_mat[:1], u_mat))
    if xs[0] == xs[1]:  # the first point sits on the wall: no mirror needed
        xs, hs, us = xs[1:], hs[1:], us[1:]
    h_new = np.interp(X, xs, hs, right=0.0)
    u_new = np.interp(X, xs, us, right=0.0)
    u_new = np.where(h_new > 0.0, u_new, 0.0)
    return h_new, u_new


class LagrangianStencilTransformer(_StencilTransformer):
    """Lagrangian framework (paper eqs. 6-8): stencils of material points.

    Material points are seeded at the cell centres ``(i + 1/2) dx`` of the initial
    column and followed every ``dt``.  Site rows are ``[x_{i-1}, x_i, x_{i+1},
    h_{i-1}, h_i, h_{i+1}, u_{i-1}, u_i, u_{i+1}]``.  As the paper suggests, the
    features replace the three positions by the two offsets ``x_{i-1} - x_i`` and
    ``x_{i+1} - x_i`` (``relative_positions=True``), so the map does not depend on
    where the stencil sits; the wall enters through the mirrored neighbour of the
    first point.  Generic rows are read the same way: the first three columns are
    positions; rows of fewer than three columns hold no position stencil and
    pass through unchanged.

    Parameters
    ----------
    dx : float, default=0.01
        Initial spacing of the material points, in the scaled units of eq. 3.
    dt : float, default=0.005
        Time increment between collected steps.
    dry_depth : float, default=1e-3
        Sites whose stencil heights are all at most this are dry: left out of
        the collected rows, and kept dry in rollout.  Predicted heights below it
        count as dry too, so that regression noise cannot creep ahead of the
        front.
    targets : {"absolute", "increment"}, default="absolute"
        What the regressor learns: the next values themselves, as in the paper,
        or the change of ``h`` and ``u`` over one step (the step adds it back;
        resting material then has increments of exactly zero).  In this
        project's experiments the paper's absolute targets gave the steadier
        rollouts.
    relative_positions : bool, default=True
        Replace positions by the offsets to the centre point; ``False`` keeps
        the nine inputs of eqs. 7-8.

    Attributes
    ----------
    n_features_in_ : int
        Number of columns of the site rows seen by :meth:`fit`.
    feature_names_in_ : ndarray of shape (`n_features_in_`,)
        Column names seen by :meth:`fit`, when it got a DataFrame.

    See Also
    --------
    EulerianStencilTransformer : the framework of fixed points.

    Examples
    --------
    >>> from skgranular import LagrangianStencilTransformer, simulate_collapse
    >>> traj = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.01)
    >>> stencil = LagrangianStencilTransformer(dx=0.02, dt=0.02)
    >>> X, y, groups = stencil.collect(traj)
    >>> X.shape[1], stencil.fit(X).transform(X).shape[1]
    (9, 8)
    >>> stencil.get_feature_names_out()[:2].tolist()
    ['x[i-1] - x[i]', 'x[i+1] - x[i]']
    """

    _site_columns = (
        "x[i-1]", "x[i]", "x[i+1]", "h[i-1]", "h[i]", "h[i+1]", "u[i-1]", "u[i]", "u[i+1]",
    )  # fmt: skip
    _height_columns = [3, 4, 5]
    _centre_columns = [4, 7]

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
        relative_positions: bool = True,
    ) -> None:
        super().__init__(dx=dx, dt=dt, dry_depth=dry_depth, targets=targets)
        self.relative_positions = relative_positions

    def _features(self, X: np.ndarray) -> np.ndarray:
        if not self.relative_positions or X.shape[1] < 3:
            return X
        offsets = np.stack((X[:, 0] - X[:, 1], X[:, 2] - X[:, 1]), axis=1)
        return np.concatenate((offsets, X[:, 3:]), axis=1)

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        """Names of the regression features: offsets, then the other columns."""
        names = self._input_names(input_features)
        if not self.relative_positions or names.size < 3:
            return names
        head = [f"{names[0]} - {names[1]}", f"{names[2]} - {names[1]}"]
        return np.asarray(head + list(names[3:]), dtype=object)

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
        if self.dx < traj.dx * (1.0 - 1e-2):
            raise ValueError(
                f"dx={self.dx!r} is finer than the trajectory's grid spacing {traj.dx:g}: "
                "material points closer than the data's samples would be interpolated, "
                "not observed; use dx >= the spacing of the data."
            )
        times, h, u = resample_times(traj, self.dt)
        mass = material_point_mass(traj.x, traj.h[0], self.seeds(traj.column_width))
        px = material_point_positions(traj.x, h, mass)
        ph = sample_profiles(traj.x, h, px)
        pu = sample_profiles(traj.x, u, px, odd=True)
        return times, px, ph, pu

    def _collect_one(self, traj: CollapseTrajectory):
        _, px, ph, pu = self._paths(traj)
        rows = _lagrangian_rows(px[:-1], ph[:-1], pu[:-1])
        targets = np.stack((ph[1:].ravel(), pu[1:].ravel()), axis=1)
        return rows, targets

    # -- rollout -----------------------------------------------------------------
    def initial_state(
        self, column_width: float | None = None, *, trajectory=None, domain_length=None
    ) -> FrameworkState:
        """Material points of a column of width L (``h = 1``, at rest), or seeded in
        a trajectory's initial column and sampled from its first profile.

        Parameters
        ----------
        column_width : float, optional
            Width of a rectangular column.
        trajectory : CollapseTrajectory, optional
            Start from its first profile instead.
        domain_length : ignored
            Accepted for symmetry with the Eulerian framework.

        Returns
        -------
        FrameworkState
        """
        self._check_params()
        if (column_width is None) == (trajectory is None):
            raise ValueError("give exactly one of column_width and trajectory.")
        if trajectory is not None:
            x0 = self.seeds(trajectory.column_width)
            h0 = sample_profiles(trajectory.x, trajectory.h[0], x0)
            u0 = sample_profiles(trajectory.x, trajectory.u[0], x0, odd=True)
            return FrameworkState(float(trajectory.t[0]), x0, h0, u0)
        check_scalar(column_width, "column_width", numbers.Real, min_val=0,
                     include_boundaries="neither")  # fmt: skip
        x0 = self.seeds(column_width)
        return FrameworkState(0.0, x0, np.ones_like(x0), np.zeros_like(x0))

    def step(
        self, state: FrameworkState, predictor, *, cache: dict | None = None
    ) -> FrameworkState:
        """Advance the material points by one ``dt`` with a fitted model (Fig. 2a).

        Heights and velocities come from the model; positions from eq. 6,
        ``x^{n+1} = x^n + u^n dt``, kept off the far side of the wall and in order.

        Parameters
        ----------
        state : FrameworkState
            Current material points.
        predictor : estimator
            Fitted; its ``predict`` takes site rows.
        cache : dict, optional
            Kept by the caller across the steps of one rollout: sites whose
            stencil has not changed reuse their previous prediction.

        Returns
        -------
        FrameworkState
        """
        rows = _lagrangian_rows(state.x[None, :], state.h[None, :], state.u[None, :])
        pred = self._site_predictions(predictor, rows, cache)
        # heights below the dry depth are regression noise, not material; NaN stays
        # NaN, for the caller to see
        h_new = pred[:, 0].copy()
        h_new[h_new <= self.dry_depth] = 0.0
        u_new = np.where(h_new != 0.0, pred[:, 1], 0.0)
        x_new = np.maximum.accumulate(np.abs(state.x + state.u * self.dt))
        return FrameworkState(state.t + self.dt, x_new, h_new, u_new)
