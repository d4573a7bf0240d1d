"""CollapseForecaster: a fitted one-step pipeline rolled out with guards (paper Fig. 2).

The forecaster wraps a scikit-learn pipeline whose first step is a stencil
transformer (the framework) and whose last step is a regressor.  ``fit`` takes
*configurations* (trajectories, or aspect ratios that the bundled solver
simulates), collects their site rows at the framework's ``dx`` and ``dt`` and fits
a clone of the pipeline; ``predict`` rolls the learned map out from each new
configuration's initial column; ``score`` is minus the RMSE of eq. 18, so that
:class:`~sklearn.model_selection.GridSearchCV` tunes epsilon, the number of
centres, ``dx`` and ``dt`` as it is.

Given targets ``y``, ``fit(X, y)`` instead reads ``X`` as site rows (what
``collect`` returns) and the forecaster is the pipeline itself: ``predict`` and
``score`` then work row by row.  That is also how scikit-learn's conformance checks
exercise it.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Sequence

import numpy as np
from joblib import Memory, Parallel, delayed
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError
from sklearn.metrics import r2_score
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_scalar
from sklearn.utils.validation import check_is_fitted

from .frameworks import (
    EulerianStencilTransformer,
    FrameworkState,
    LagrangianStencilTransformer,
    _material_to_fixed,
    _StencilTransformer,
)
from .metrics import rollout_rmse
from .regressor import MultiquadricRBFRegressor
from .scaling import column_width_from_aspect_ratio
from .solver import simulate_collapse
from .trajectory import CollapseTrajectory

__all__ = ["CollapseForecaster", "RolloutError", "RolloutWarning"]

#: End time of a rollout when nothing else says: the collapse time of the model
#: (a column of any width stops at t = 2 in scaled units; Kerswell 2005).
DEFAULT_END_TIME = 2.0


class RolloutError(RuntimeError):
    """A rollout went wrong: non-finite values, negative heights, mass drift or
    runaway growth.  The message names the configuration, the step and the cause.

    Examples
    --------
    >>> from skgranular import RolloutError
    >>> issubclass(RolloutError, RuntimeError)
    True
    """


class RolloutWarning(UserWarning):
    """A rollout was stopped early and returned flagged (``on_failure="flag"``).

    Examples
    --------
    >>> import warnings
    >>> from skgranular import RolloutWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("error", RolloutWarning)  # make flagged rollouts fatal
    """


class _CheckedPipeline:
    """The prediction of a fitted pipeline of known steps, without scikit-learn's
    input checks at every step: the rollout makes the rows itself and checks the
    state once per step, and the checks would cost a third of its time.  Same
    arithmetic as the steps' own methods, so the same numbers."""

    def __init__(self, funcs):
        self.funcs = funcs

    def predict(self, rows):
        out = rows
        for func in self.funcs:
            out = func(out)
        return out


def _standardise(scaler: StandardScaler, X: np.ndarray) -> np.ndarray:
    X = X.copy()
    if scaler.with_mean:
        X -= scaler.mean_
    if scaler.with_std:
        X /= scaler.scale_
    return X


def _rollout_predictor(pipe: Pipeline):
    """A fast twin of ``pipe.predict`` if every step is of a known kind, else ``pipe``."""
    steps = [step for _, step in pipe.steps if step not in (None, "passthrough")]
    funcs = []
    for k, step in enumerate(steps):
        last = k == len(steps) - 1
        if isinstance(step, _StencilTransformer) and not last:
            funcs.append(step._features)
        elif type(step) is StandardScaler and not last and not hasattr(step, "feature_names_in_"):
            funcs.append(lambda X, s=step: _standardise(s, X))
        elif type(step) is MultiquadricRBFRegressor and last:
            funcs.append(step._predict_checked)
        else:
            return pipe
    return _CheckedPipeline(funcs)


FRAMEWORKS = {"eulerian": EulerianStencilTransformer, "lagrangian": LagrangianStencilTransformer}


def rbf_pipeline(
    framework: str = "eulerian",
    dx: float = 0.01,
    dt: float = 0.005,
    epsilon: float = 10.0,
    n_centers: int = 10_000,
    alpha: float = 1e-4,
) -> Pipeline:
    """``stencil -> StandardScaler -> MultiquadricRBFRegressor(random_state=0)``; the
    defaults are the paper's setup with epsilon and alpha from the grid search."""
    return make_pipeline(
        FRAMEWORKS[framework](dx=dx, dt=dt),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=epsilon, n_centers=n_centers, alpha=alpha, random_state=0),
    )


def _default_pipeline() -> Pipeline:
    return rbf_pipeline()


class CollapseForecaster(BaseEstimator):
    """Forecast granular column collapses with a learned one-step map.

    Parameters
    ----------
    pipeline : Pipeline, default=None
        First step a stencil transformer (:class:`EulerianStencilTransformer` or
        :class:`LagrangianStencilTransformer`), last step a regressor with two
        outputs.  ``None`` uses the paper's setup: Eulerian stencils at
        ``dx=0.01, dt=0.005``, a :class:`StandardScaler` and
        ``MultiquadricRBFRegressor(epsilon=10, n_centers=10_000, alpha=1e-4,
        random_state=0)`` (epsilon and alpha chosen by grid search, see the docs).
        A pipeline that is already fitted can be used without calling ``fit``.
    t_end : float, default=None
        End time of the rollouts.  ``None``: the time the training trajectories
        came to rest (the last of them), or 2.0, the model's collapse time, for a
        wrapped pipeline.
    solver_dx : float, default=0.005
        Cell size of the bundled solver for configurations given as aspect
        ratios (at most the framework's ``dx``).
    memory : str, path or joblib.Memory, default=None
        Cache the simulations there (``None``: no caching).
    n_jobs : int, default=None
        Simulations and rollouts of several configurations run in parallel
        through joblib (``None`` means 1 unless in a ``parallel_config`` context).
    on_failure : {"raise", "flag"}, default="raise"
        What a failed rollout does: raise :class:`RolloutError`, or return the
        trajectory up to the last good step, flagged in
        ``settings["rollout_status"]``, with a :class:`RolloutWarning`.
    mass_tolerance : float, default=0.2
        Largest relative mass drift a rollout may show.
    negative_tolerance : float, default=0.05
        Most negative predicted height accepted as regression noise (it is
        set to zero); below it the rollout fails.
    max_height : float, default=2.0
        Largest height, relative to the initial maximum, before growth counts
        as runaway.
    max_speed : float, default=5.0
        Largest speed before growth counts as runaway (the model's fastest
        front moves at 2).

    Attributes
    ----------
    pipeline_ : Pipeline
        The fitted pipeline.
    fit_mode_ : {"configurations", "rows"}
        What ``fit`` was given.
    t_end_ : float
        End time of rollouts.
    training_trajectories_ : list of CollapseTrajectory
        The trajectories learned from (configurations mode).
    n_training_rows_ : int
        Number of site rows collected.
    n_features_in_ : int
        Width of the site rows.

    Examples
    --------
    >>> import warnings
    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn.preprocessing import StandardScaler
    >>> from skgranular import (CollapseForecaster, EulerianStencilTransformer,
    ...                         MultiquadricRBFRegressor)
    >>> pipe = make_pipeline(
    ...     EulerianStencilTransformer(dx=0.04, dt=0.01), StandardScaler(),
    ...     MultiquadricRBFRegressor(epsilon=100, n_centers=1000, alpha=1e-4, random_state=0))
    >>> forecaster = CollapseForecaster(pipe, solver_dx=0.01).fit([0.5, 1.5])
    >>> [forecast] = forecaster.predict([1.0])
    >>> bool(abs(forecast.t[-1] - forecaster.t_end_) < 0.01)
    True
    >>> bool(forecaster.score([1.0]) > -0.05)   # minus the RMSE of eq. 18
    True
    """

    def __init__(
        self,
        pipeline: Pipeline | None = None,
        *,
        t_end: float | None = None,
        solver_dx: float = 0.005,
        memory=None,
        n_jobs: int | None = None,
        on_failure: str = "raise",
        mass_tolerance: float = 0.2,
        negative_tolerance: float = 0.05,
        max_height: float = 2.0,
        max_speed: float = 5.0,
    ) -> None:
        self.pipeline = pipeline
        self.t_end = t_end
        self.solver_dx = solver_dx
        self.memory = memory
        self.n_jobs = n_jobs
        self.on_failure = on_failure
        self.mass_tolerance = mass_tolerance
        self.negative_tolerance = negative_tolerance
        self.max_height = max_height
        self.max_speed = max_speed

    # -- validation --------------------------------------------------------------
    def _check_params(self) -> None:
        if self.on_failure not in ("raise", "flag"):
            raise ValueError(f"on_failure must be 'raise' or 'flag', got {self.on_failure!r}.")
        for name in (
            "solver_dx",
            "mass_tolerance",
            "negative_tolerance",
            "max_height",
            "max_speed",
        ):
            value = getattr(self, name)
            check_scalar(value, name, numbers.Real, min_val=0, include_boundaries="neither")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}.")
        if self.t_end is not None:
            check_scalar(self.t_end, "t_end", numbers.Real, min_val=0, include_boundaries="neither")

    def _template(self) -> Pipeline:
        pipe = _default_pipeline() if self.pipeline is None else self.pipeline
        if not isinstance(pipe, Pipeline):
            raise TypeError(f"pipeline must be a sklearn Pipeline, got {type(pipe).__name__}.")
        return pipe

    @staticmethod
    def _stencil_of(pipe: Pipeline) -> _StencilTransformer:
        first = pipe.steps[0][1]
        if not isinstance(first, _StencilTransformer):
            raise TypeError(
                "the pipeline's first step must be an EulerianStencilTransformer or a "
                f"LagrangianStencilTransformer, got {type(first).__name__}."
            )
        return first

    @staticmethod
    def _configurations(X) -> list:
        """Validate configurations: trajectories or positive aspect ratios."""
        if isinstance(X, CollapseTrajectory):
            return [X]
        if isinstance(X, np.ndarray):
            if X.ndim != 1:
                raise ValueError(
                    "CollapseForecaster requires y to be passed, but the target y is None: a "
                    f"{X.ndim}-D array X holds site rows, which need targets y. Give "
                    "configurations as a list of trajectories or a 1-D array of aspect ratios."
                )
            X = X.tolist()
        if isinstance(X, (str, bytes)) or not isinstance(X, Sequence):
            raise TypeError(
                "X must be a list of CollapseTrajectory or of aspect ratios, got "
                f"{type(X).__name__}."
            )
        if len(X) == 0:
            raise ValueError("X must hold at least one configuration, got none.")
        configs = []
        for k, item in enumerate(X):
            if isinstance(item, CollapseTrajectory):
                configs.append(item)
            elif isinstance(item, numbers.Real) and not isinstance(item, bool):
                if not (math.isfinite(item) and item > 0):
                    raise ValueError(
                        f"X[{k}] must be a positive finite aspect ratio, got {item!r}."
                    )
                configs.append(float(item))
            else:
                raise TypeError(
                    f"X[{k}] must be a CollapseTrajectory or an aspect ratio, got "
                    f"{type(item).__name__}."
                )
        return configs

    # -- simulation --------------------------------------------------------------
    def _simulator(self):
        if self.memory is None:
            return simulate_collapse
        memory = self.memory if isinstance(self.memory, Memory) else Memory(self.memory, verbose=0)
        return memory.cache(simulate_collapse)

    def _solve(self, configs: list, stencil: _StencilTransformer) -> list[CollapseTrajectory]:
        """Trajectories of the configurations; aspect ratios are simulated at an
        output interval equal to the framework's dt."""
        self._check_params()
        simulate = self._simulator()
        dx = min(float(self.solver_dx), float(stencil.dx))
        jobs = [c for c in configs if not isinstance(c, CollapseTrajectory)]
        solved = Parallel(n_jobs=self.n_jobs)(
            delayed(simulate)(a, dx=dx, output_interval=float(stencil.dt)) for a in jobs
        )
        it = iter(solved)
        return [c if isinstance(c, CollapseTrajectory) else next(it) for c in configs]

    # -- fitting -------------------------------------------------------------------
    def fit(self, X, y=None) -> CollapseForecaster:
        """Learn the one-step map.

        Parameters
        ----------
        X : list of CollapseTrajectory or of aspect ratios, or array of site rows
            Configurations to learn from; aspect ratios are simulated with the
            bundled solver.  With ``y``, site rows as made by ``collect``.
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows; ``None`` when X holds configurations.

        Returns
        -------
        self : CollapseForecaster
        """
        self._check_params()
        template = self._template()
        stencil = self._stencil_of(template)
        pipe = clone(template)
        if y is not None:
            pipe.fit(X, y)
            self.fit_mode_ = "rows"
            self.training_trajectories_ = []
            self.n_training_rows_ = len(y)
            self.t_end_ = float(self.t_end) if self.t_end is not None else DEFAULT_END_TIME
        else:
            trajs = self._solve(self._configurations(X), stencil)
            rows, targets, _ = stencil.collect(trajs)
            pipe.fit(rows, targets)
            self.fit_mode_ = "configurations"
            self.training_trajectories_ = trajs
            self.n_training_rows_ = int(rows.shape[0])
            if self.t_end is not None:
                self.t_end_ = float(self.t_end)
            else:
                ends = [t.t_rest if t.t_rest is not None else t.t[-1] for t in trajs]
                self.t_end_ = float(max(ends))
        self.pipeline_ = pipe
        self.n_features_in_ = pipe.n_features_in_
        if hasattr(pipe, "feature_names_in_"):
            self.feature_names_in_ = pipe.feature_names_in_
        return self

    def _fitted(self) -> tuple[Pipeline, float]:
        if hasattr(self, "pipeline_"):
            return self.pipeline_, self.t_end_
        pipe = self._template()
        try:
            check_is_fitted(pipe)
        except NotFittedError:
            raise NotFittedError(
                "This CollapseForecaster instance is not fitted yet, and its pipeline is not "
                "fitted either. Call 'fit' with appropriate arguments before using it."
            ) from None
        t_end = float(self.t_end) if self.t_end is not None else DEFAULT_END_TIME
        return pipe, t_end

    # -- rollout -------------------------------------------------------------------
    def _rollout(self, pipe, t_end, config, index) -> CollapseTrajectory:
        stencil = self._stencil_of(pipe)
        if isinstance(config, CollapseTrajectory):
            state = stencil.initial_state(trajectory=config)
            width, aspect = config.column_width, config.aspect_ratio
            domain = config.x[-1] + 0.5 * config.dx
        else:
            width = column_width_from_aspect_ratio(config)
            aspect = config
            domain = width + 2.4 + 10 * stencil.dx
            state = stencil.initial_state(width, domain_length=domain)
        lagrangian = isinstance(stencil, LagrangianStencilTransformer)
        n_grid = int(math.floor(domain / stencil.dx + 1e-6))
        grid = (np.arange(n_grid) + 0.5) * stencil.dx
        n_steps = max(int(round((t_end - state.t) / stencil.dt)), 1)
        H = np.zeros((n_steps + 1, n_grid))
        U = np.zeros_like(H)
        points = np.zeros((n_steps + 1, state.x.size)) if lagrangian else None
        ph, pu = (np.zeros_like(points), np.zeros_like(points)) if lagrangian else (None, None)

        def record(n, s: FrameworkState):
            if lagrangian:
                H[n], U[n] = _material_to_fixed(s.x, s.h, s.u, grid)
                points[n], ph[n], pu[n] = s.x, s.h, s.u
            else:
                H[n], U[n] = s.h, s.u

        record(0, state)
        mass0 = H[0].sum() * stencil.dx
        h_cap = self.max_height * max(float(H[0].max()), 1e-12)
        cache: dict = {}
        predictor = _rollout_predictor(pipe)
        status, failed_step = "ok", None
        label = f"A={aspect:g}" if aspect is not None else f"L={width:g}"
        for n in range(1, n_steps + 1):
            with np.errstate(all="ignore"):
                new = stencil.step(state, predictor, cache=cache)
            cause = self._diagnose(new, cache, H, n, record, mass0, h_cap, grid, lagrangian)
            if cause is not None:
                message = (
                    f"rollout of configuration {index} ({label}) failed at step {n} "
                    f"(t={new.t:.4g}): {cause}"
                )
                if self.on_failure == "raise":
                    raise RolloutError(message)
                warnings.warn(message + "; returning the steps before it.", RolloutWarning,
                              stacklevel=3)  # fmt: skip
                status, failed_step = cause, n
                break
            state = new
        n_done = n_steps if failed_step is None else failed_step - 1
        t = state.t - stencil.dt * np.arange(n_done, -1, -1)
        t[0] = max(t[0], 0.0)
        settings = {
            "source": "CollapseForecaster",
            "framework": type(stencil).__name__,
            "dx": float(stencil.dx),
            "dt": float(stencil.dt),
            "t_end": float(t_end),
            "rollout_status": status,
            "rollout_failed_step": failed_step,
        }
        sl = slice(0, n_done + 1)
        return CollapseTrajectory(
            t=np.round(t, 12),
            x=grid,
            h=H[sl],
            u=U[sl],
            column_width=width,
            aspect_ratio=aspect,
            settings=settings,
            material_x0=points[0] if lagrangian else None,
            material_x=points[sl] if lagrangian else None,
            material_h=ph[sl] if lagrangian else None,
            material_u=pu[sl] if lagrangian else None,
        )

    def _diagnose(self, new, cache, H, n, record, mass0, h_cap, grid, lagrangian):
        """Check one step; record it and return None if it is sound, else the cause."""
        if not (
            np.all(np.isfinite(new.h)) and np.all(np.isfinite(new.u)) and np.all(np.isfinite(new.x))
        ):
            return "non-finite heights or velocities (NaN or inf)"
        heights = cache.get("heights")
        wet = cache.get("wet")
        if heights is not None and wet is not None and wet.any():
            lowest = float(heights[wet].min())
            if lowest < -self.negative_tolerance:
                return (
                    f"a predicted height of {lowest:.3g}, below zero by more than "
                    f"negative_tolerance={self.negative_tolerance!r}"
                )
        if float(new.h.max()) > h_cap:
            return f"runaway growth: height {new.h.max():.3g} exceeds {h_cap:.3g} (max_height)"
        speed = float(np.abs(new.u).max())
        if speed > self.max_speed:
            return f"runaway growth: speed {speed:.3g} exceeds max_speed={self.max_speed!r}"
        if lagrangian and new.x[-1] > grid[-1]:
            return "material reached the end of the domain"
        record(n, new)
        if not lagrangian and H[n, -1] > 0.0:
            return "material reached the end of the domain"
        mass = H[n].sum() * (grid[1] - grid[0])
        drift = abs(mass - mass0) / mass0
        if drift > self.mass_tolerance:
            return (
                f"mass drifted by {100 * drift:.3g}%, beyond mass_tolerance={self.mass_tolerance!r}"
            )
        return None

    def forecast(self, X) -> list[CollapseTrajectory]:
        """Roll the learned map out for each configuration (paper Fig. 2).

        Parameters
        ----------
        X : list of CollapseTrajectory or of aspect ratios
            Each rollout starts from the configuration's initial column sampled
            at the framework's ``dx`` (a trajectory's first profile).

        Returns
        -------
        list of CollapseTrajectory
            One per configuration, on the framework's grid at every ``dt`` up to
            ``t_end_``; ``settings["rollout_status"]`` is ``"ok"`` or the cause
            of a failure.
        """
        self._check_params()
        pipe, t_end = self._fitted()
        configs = self._configurations(X)
        return Parallel(n_jobs=self.n_jobs)(
            delayed(self._rollout)(pipe, t_end, c, k) for k, c in enumerate(configs)
        )

    def predict(self, X):
        """Forecasts of configurations, or one-step predictions of site rows.

        Parameters
        ----------
        X : list of CollapseTrajectory or of aspect ratios, or array of site rows
            Site rows when the forecaster was fitted on rows (``fit(X, y)``).

        Returns
        -------
        list of CollapseTrajectory, or ndarray of shape (n_rows, n_outputs)
        """
        pipe, _ = self._fitted()
        if getattr(self, "fit_mode_", "configurations") == "rows":
            return pipe.predict(X)
        return self.forecast(X)

    def _forecast_and_reference(self, X):
        pipe, _ = self._fitted()
        configs = self._configurations(X)
        preds = self.forecast(configs)
        truths = self._solve(configs, self._stencil_of(pipe))
        return preds, truths

    def score(self, X, y=None) -> float:
        """Minus the RMSE of heights over the whole process (eq. 18), over h0.

        Averaged over the configurations X, each compared with its solution by
        the bundled solver (or with the trajectory given).  ``-inf`` when a rollout
        failed (with ``on_failure="flag"``).  Fitted on site rows, the R^2 of the
        one-step predictions instead.

        Parameters
        ----------
        X : list of CollapseTrajectory or of aspect ratios, or array of site rows
        y : array-like, default=None
            Targets of site rows; unused for configurations.

        Returns
        -------
        float
        """
        pipe, _ = self._fitted()
        if getattr(self, "fit_mode_", "configurations") == "rows":
            return float(r2_score(y, pipe.predict(X)))
        preds, truths = self._forecast_and_reference(X)
        if any(p.settings["rollout_status"] != "ok" for p in preds):
            return -np.inf
        return -float(np.mean([rollout_rmse(t, p) for t, p in zip(truths, preds, strict=True)]))
