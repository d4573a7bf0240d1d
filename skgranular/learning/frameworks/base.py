"""The contract of a data-collection framework, and the workflow they share.

A framework turns trajectories into one regression row per *site* (trajectory,
step n, point i) and advances a state by one step with a fitted model.  The base
class :class:`StencilFramework` owns the common workflow (validation, ``collect``
over many trajectories, dry sites, increment targets, cached predictions, the
scikit-learn transformer interface); a subclass says what is particular to it.

What a subclass provides
------------------------
``_site_columns_of(radius)``
    Names of the site-row columns of a stencil of that half-width (they are also
    the default feature names; ``site_columns()`` gives those of the framework's
    own ``radius``).
``height_columns()``, ``centre_columns()``
    Indices of the stencil's heights (a site whose heights are all at most
    ``dry_depth`` is dry) and of the site's own ``(h, u)`` (increment targets are
    changes of these).
``_collect_one(trajectory)``
    Site rows and targets ``(h, u)`` at the next step of one trajectory, at the
    framework's ``dx`` and ``dt``; dry sites are removed by the base class.
``_column_state(column_width, domain_length)``, ``_trajectory_state(trajectory, domain_length)``
    The :class:`FrameworkState` at t = 0 of a rectangular column, or of a
    trajectory's first profile.
``advance(state, predictor, cache)``
    One step: a :class:`StepResult` with the new state and what the rollout's
    guards read (the predicted heights and which sites were wet).
Optionally ``features(rows)`` and ``feature_names(names)`` (regression features
of site rows; the rows themselves by default), ``to_grid(state, grid)`` (the
state on the fixed points of the output grid; the identity by default) and the
class attribute ``tracks_material_points`` (the rollout then also records the
state's points as material paths).

A new framework is one module in this package plus one line in its ``__init__.py`` (or
a call of :func:`~skgranular.learning.frameworks.register_framework`); see the user
guide's "Writing a framework".
"""

from __future__ import annotations

import math
from abc import ABCMeta, abstractmethod
from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from skgranular._validation import check_choice, check_exactly_one, check_params, check_real
from skgranular.core._resample import as_trajectory_list
from skgranular.core.defaults import default_domain_length
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.learning.frameworks.docstrings import framework_docstring
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache, StepResult

__all__ = ["StencilFramework", "framework_docstring", "points_on"]

#: Most points a framework lays on one profile (a mistyped dx must not exhaust memory).
MAX_POINTS = 10_000_000
#: Widest stencil half-width (``radius="auto"`` stops there too).
MAX_RADIUS = 16


@framework_docstring
class StencilFramework(TransformerMixin, BaseEstimator, metaclass=ABCMeta):
    """Base of the data-collection frameworks (see the module docstring).

    As a scikit-learn transformer it is the first step of a pipeline: ``fit``
    checks site rows and ``transform`` maps them to regression features.

    Parameters
    ----------
    dx, dt : float, default=0.01, 0.005
        Spacing of the framework's points and its time step (scaled units of eq. 3).
    {shared_parameters}

    {shared_attributes}

    Examples
    --------
    >>> from skgranular.learning.frameworks import FRAMEWORKS, StencilFramework
    >>> all(issubclass(cls, StencilFramework) for cls in FRAMEWORKS.values())
    True
    >>> stencil = FRAMEWORKS["eulerian"](dx=0.125)
    >>> stencil.site_columns()[:3], stencil.stencil_radius()
    (('H[i-1]', 'H[i]', 'H[i+1]'), 1)
    """

    #: The rollout records the state's points as material paths.
    tracks_material_points: bool = False

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        radius: int | str = 1,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
    ) -> None:
        self.dx = dx
        self.dt = dt
        self.radius = radius
        self.dry_depth = dry_depth
        self.targets = targets

    # -- what a framework provides -------------------------------------------------
    def site_columns(self) -> tuple[str, ...]:
        """Names of the site-row columns at the stencil's radius.

        Returns
        -------
        tuple of str
            One name per column of a site row (``"H[i-1]"``, ...).
        """
        return self._site_columns_of(self.stencil_radius())

    @abstractmethod
    def _site_columns_of(self, radius: int) -> tuple[str, ...]:
        """Names of the site-row columns of a stencil of half-width ``radius``."""

    @abstractmethod
    def height_columns(self) -> list[int]:
        """Indices of the stencil's heights in a site row."""

    @abstractmethod
    def centre_columns(self) -> list[int]:
        """Indices of the site's own height and velocity in a site row."""

    @abstractmethod
    def _collect_one(self, traj: CollapseTrajectory) -> tuple[np.ndarray, np.ndarray]:
        """Site rows and absolute targets of one trajectory, dry sites included."""

    @abstractmethod
    def _column_state(self, column_width: float, domain_length: float | None) -> FrameworkState:
        """The state at t = 0 of a rectangular column at rest."""

    @abstractmethod
    def _trajectory_state(
        self, trajectory: CollapseTrajectory, domain_length: float | None
    ) -> FrameworkState:
        """The state of a trajectory's first profile."""

    @abstractmethod
    def advance(
        self, state: FrameworkState, predictor, cache: PredictionCache | None = None
    ) -> StepResult:
        """Advance a state by one ``dt`` with a fitted model.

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

    def features(self, rows: np.ndarray) -> np.ndarray:
        """Regression features of site rows, without input checks (the rows themselves).

        Parameters
        ----------
        rows : ndarray of shape (n_rows, n_site_columns)
            Site rows, as :meth:`collect` makes them.

        Returns
        -------
        ndarray of shape (n_rows, n_features)
            The features; this base class returns ``rows`` itself.
        """
        return rows

    def feature_names(self, names: np.ndarray) -> np.ndarray:
        """Names of :meth:`features` given the names of the site-row columns.

        Parameters
        ----------
        names : ndarray of str
            The names of the site-row columns.

        Returns
        -------
        ndarray of str
            One name per feature; this base class returns ``names`` itself.
        """
        return names

    def to_grid(self, state: FrameworkState, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights and velocities of a state at the fixed points ``grid``.

        Parameters
        ----------
        state : FrameworkState
            A state of this framework.
        grid : ndarray of shape (n_points,)
            The fixed points of the rollout's output.

        Returns
        -------
        h, u : ndarray of shape (n_points,)
            This base class returns the state's own ``h`` and ``u`` (its points are the
            fixed ones).
        """
        return state.h, state.u

    def _fixed_radius(self) -> int:
        return 1 if self.radius == "auto" else int(self.radius)

    def default_domain_length(self, column_width: float) -> float:
        """Extent of the fixed points of a rollout from a column of this width.

        Parameters
        ----------
        column_width : float
            The scaled width ``L`` of the column.

        Returns
        -------
        float
            :func:`~skgranular.core.defaults.default_domain_length` at this ``dx``.
        """
        return default_domain_length(column_width, self.dx)

    # -- the shared workflow -----------------------------------------------------------
    def _check_params(self) -> None:
        check_params(self, ("dx", "dt"))
        if self.radius != "auto":
            check_real(self.radius, "radius", min_val=1, include_min=True, integral=True)
            if self.radius > MAX_RADIUS:
                raise ValueError(f"radius must be at most {MAX_RADIUS}, got {self.radius!r}.")
        check_real(self.dry_depth, "dry_depth", include_min=True)
        check_choice("targets", self.targets, ("increment", "absolute"))

    def stencil_radius(self) -> int:
        """The stencil's half-width: ``radius``, or the one ``collect`` chose for
        ``radius="auto"`` (``radius_``).

        Returns
        -------
        int

        Raises
        ------
        NotFittedError
            For ``radius="auto"`` before :meth:`collect` (or :meth:`fit`) chose one.
        """
        if self.radius != "auto":
            return int(self.radius)
        if not hasattr(self, "radius_"):
            raise NotFittedError(
                f"radius='auto' is chosen from the data by collect(); call collect() on this "
                f"{type(self).__name__} (or fit a forecaster with it) first."
            )
        return self.radius_

    def _choose_radius(self, trajs: list[CollapseTrajectory]) -> None:
        """Record the data's Courant number and, for ``radius="auto"``, the radius."""
        speed = max(float(np.max(np.abs(t.u) + np.sqrt(np.maximum(t.h, 0.0)))) for t in trajs)
        self.courant_number_ = speed * float(self.dt) / float(self.dx)
        if self.radius == "auto":
            self.radius_ = int(min(max(math.ceil(self.courant_number_ - 1e-9), 1), MAX_RADIUS))

    def _wet_sites(self, rows: np.ndarray) -> np.ndarray:
        return rows[:, self.height_columns()].max(axis=1) > self.dry_depth

    def visited_rows(self, trajectory: CollapseTrajectory) -> np.ndarray:
        """Site rows of a trajectory's wet sites, as :meth:`collect` makes them but with
        no targets and nothing refitted (``collect`` chooses ``radius="auto"`` anew):
        the stencil states a rollout visited, for :mod:`skgranular.forecasting.extrapolation`.

        Parameters
        ----------
        trajectory : CollapseTrajectory
            A solved, measured or forecast collapse.

        Returns
        -------
        ndarray of shape (n_wet_sites, n_site_columns)
            No rows for a trajectory of one profile.
        """
        self._check_params()
        if trajectory.n_times < 2:
            return np.empty((0, len(self.site_columns())))
        rows, _ = self._collect_one(trajectory)
        return rows[self._wet_sites(rows)]

    def site_predictions(
        self, predictor, rows: np.ndarray, cache: PredictionCache | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Next ``(h, u)`` of the material point of every site (zero at dry sites),
        and the wet-site mask.

        Parameters
        ----------
        predictor : object
            Fitted; its ``predict`` takes site rows and returns ``(h, u)`` or their
            increments per row.
        rows : ndarray of shape (n_sites, n_site_columns)
            The site rows of a state.
        cache : PredictionCache, optional
            Predictions of the previous step, reused where a stencil has not changed.

        Returns
        -------
        pred : ndarray of shape (n_sites, 2)
            The next ``(h, u)`` (increments added back for ``targets="increment"``).
        wet : ndarray of bool of shape (n_sites,)
            Which sites are wet.
        """
        wet = self._wet_sites(rows)
        if cache is None:
            cache = PredictionCache()
        pred = cache.predict(predictor, rows, wet)
        if self.targets == "increment":
            pred = pred + np.where(wet[:, None], rows[:, self.centre_columns()], 0.0)
        return pred, wet

    def collect(
        self, trajectories: CollapseTrajectory | Sequence[CollapseTrajectory]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        trajs = as_trajectory_list(trajectories)
        self._choose_radius(trajs)
        Xs, ys, gs = [], [], []
        for k, traj in enumerate(trajs):
            try:
                rows, targets = self._collect_one(traj)
            except ValueError as exc:
                # a trajectory read from a file is named by its file
                raise ValueError(f"{trajectory_label(traj, k)}: {exc}") from None
            if self.targets == "increment":
                targets = targets - rows[:, self.centre_columns()]
            wet = self._wet_sites(rows)
            Xs.append(rows[wet])
            ys.append(targets[wet])
            gs.append(np.full(int(wet.sum()), k, dtype=np.int64))
        X = np.concatenate(Xs)
        if X.shape[0] == 0:
            deepest = max(float(np.max(traj.h)) for traj in trajs)
            files = [source_of(t) for t in trajs if source_of(t) is not None]
            read = f" (from {', '.join(map(repr, files))})" if files else ""
            raise ValueError(
                f"every site is dry at dry_depth={self.dry_depth!r}: the deepest height of "
                f"the trajectories{read} is {deepest:g}, so there is no row to learn from; "
                "lower dry_depth."
            )
        return X, np.concatenate(ys), np.concatenate(gs)

    def initial_state(
        self,
        column_width: float | None = None,
        *,
        trajectory: CollapseTrajectory | None = None,
        domain_length: float | None = None,
    ) -> FrameworkState:
        """The state at t = 0 of a column of width L, or of a trajectory.

        Parameters
        ----------
        column_width : float, optional
            A rectangular column ``h = 1`` on ``0 < x < L`` at rest.
        trajectory : CollapseTrajectory, optional
            Start from its first profile instead.
        domain_length : float, optional
            Extent of the fixed points, where the framework has them; by default
            the trajectory's domain, or :meth:`default_domain_length` for a column.

        Returns
        -------
        FrameworkState
        """
        self._check_params()
        check_exactly_one(column_width=column_width, trajectory=trajectory)
        if trajectory is not None:
            if not isinstance(trajectory, CollapseTrajectory):
                raise TypeError(
                    f"trajectory must be a CollapseTrajectory, got {type(trajectory).__name__}."
                )
            wet = np.flatnonzero(trajectory.h[0] > 0)
            extent = float(trajectory.x[wet[-1]] + 0.5 * trajectory.dx) if wet.size else 0.0
        else:
            check_real(column_width, "column_width")
            extent = float(column_width)
        if domain_length is not None:
            # a domain that does not hold the column would cut it off (or leave no points)
            check_real(domain_length, "domain_length")
            if domain_length < extent:
                raise ValueError(
                    f"domain_length={domain_length!r} does not hold the initial column, "
                    f"which reaches x = {extent:g}."
                )
        if trajectory is not None:
            return self._trajectory_state(trajectory, domain_length)
        return self._column_state(column_width, domain_length)

    def step(
        self, state: FrameworkState, predictor, *, cache: PredictionCache | None = None
    ) -> FrameworkState:
        """Advance a state by one ``dt`` with a fitted model (paper Fig. 2).

        Parameters
        ----------
        state : FrameworkState
            The current state.
        predictor : estimator
            Fitted; its ``predict`` takes site rows (a fitted pipeline starting
            with this transformer, or anything with ``predict``).
        cache : PredictionCache, optional
            Kept by the caller across the steps of one rollout: sites whose
            stencil has not changed reuse their previous prediction.

        Returns
        -------
        FrameworkState
            The state after the step.
        """
        if not isinstance(state, FrameworkState):
            raise TypeError(f"state must be a FrameworkState, got {type(state).__name__}.")
        if not callable(getattr(predictor, "predict", None)):
            raise TypeError(
                f"predictor must have a predict method (a fitted pipeline or regressor), "
                f"got {type(predictor).__name__}."
            )
        return self.advance(state, predictor, cache).state

    def _point_count(self, length: float, what: str, where: str) -> float:
        count = length / self.dx
        if not count < MAX_POINTS:
            raise ValueError(
                f"dx={self.dx!r} puts {count:.3g} {what} on {where} of length {length:g}; "
                f"at most {MAX_POINTS:g}."
            )
        return count

    # -- scikit-learn interface --------------------------------------------------------
    def fit(self, X, y=None) -> StencilFramework:
        """Check the site rows and remember their width; nothing is learned.

        Parameters
        ----------
        X : array-like of shape (n_sites, n_columns)
            Site rows, as made by :meth:`collect`.
        y : None, default=None
            Ignored; present for pipeline compatibility.

        Returns
        -------
        self : StencilFramework
            This framework.
        """
        self._check_params()
        validate_data(self, X, dtype=np.float64)
        # the radius collect() chose is kept while the rows are of its width; rows of
        # another width are of another radius (a refit must not keep the first one's,
        # whose features would then be computed on the wrong columns)
        known = getattr(self, "radius_", None)
        if self.radius == "auto" and (
            known is None or len(self._site_columns_of(known)) != self.n_features_in_
        ):
            self.radius_ = self._radius_of_width(self.n_features_in_)
        return self

    def _radius_of_width(self, n_columns: int) -> int:
        """The radius whose site rows have ``n_columns`` columns (for ``radius="auto"``
        fitted on rows without ``collect``)."""
        for r in range(1, MAX_RADIUS + 1):
            if len(self._site_columns_of(r)) == n_columns:
                return r
        raise ValueError(
            f"radius='auto': no stencil radius gives site rows of {n_columns} columns; "
            "collect() the rows with this framework."
        )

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
        return self.features(X)

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        """Names of the regression features.

        Parameters
        ----------
        input_features : array-like of str, optional
            Names of the site-row columns; by default those seen by :meth:`fit`,
            or the framework's own.

        Returns
        -------
        ndarray of str
        """
        return self.feature_names(self._input_names(input_features))

    def _input_names(self, input_features) -> np.ndarray:
        check_is_fitted(self, "n_features_in_")
        known = getattr(self, "feature_names_in_", None)
        if input_features is not None:
            names = np.asarray(input_features, dtype=object)
            if names.shape != (self.n_features_in_,):
                raise ValueError(
                    f"input_features must have {self.n_features_in_} names, got {len(names)}."
                )
            if known is not None and not np.array_equal(known, names):
                raise ValueError("input_features is not equal to feature_names_in_.")
            return names
        if known is not None:
            return np.asarray(known, dtype=object)
        columns = self._site_columns_of(getattr(self, "radius_", None) or self._fixed_radius())
        if self.n_features_in_ == len(columns):
            return np.asarray(columns, dtype=object)
        return np.asarray([f"x{i}" for i in range(self.n_features_in_)], dtype=object)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags


def source_of(traj: CollapseTrajectory) -> str | None:
    """Where a trajectory came from, when it says (``settings["source"]``: the file
    :func:`~skgranular.io.load_profiles` read it from, say), or None."""
    source = traj.settings.get("source")
    return source if isinstance(source, str) else None


def trajectory_label(traj: CollapseTrajectory, k: int) -> str:
    """``trajectories[k]``, with where it came from when it says."""
    source = source_of(traj)
    return f"trajectories[{k}]" + ("" if source is None else f" (from {source!r})")


def points_on(length: float, dx: float) -> int:
    """Number of points of spacing ``dx`` that fit on ``length`` (round-off forgiven)."""
    return int(math.floor(length / dx + 1e-6))
