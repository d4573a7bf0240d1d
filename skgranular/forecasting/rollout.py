"""The rollout controller: a learned one-step map applied step by step (paper Fig. 2).

:func:`roll_out` owns the loop and the output frames: it starts a framework's state
from a configuration, advances it with the fitted pipeline, runs the guards
(:mod:`skgranular.forecasting.guards`) after every step, records the state on the output grid
and returns a :class:`~skgranular.CollapseTrajectory`.  The estimator around it is
:class:`~skgranular.CollapseForecaster`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Generator, Sequence
from typing import TYPE_CHECKING

import numpy as np
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from skgranular.core.base import RolloutStatus
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalColumn
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import RolloutError, RolloutWarning, warn
from skgranular.forecasting.configurations import configuration_label
from skgranular.forecasting.guards import (
    DEFAULT_GUARDS,
    GuardLimits,
    RolloutStep,
    end_allowance,
)
from skgranular.learning._conservative_rollout import MASS_MARGIN, compiled_rollout, run_together
from skgranular.learning.frameworks.base import StencilFramework, points_on
from skgranular.learning.frameworks.state import FrameworkState, PredictionCache
from skgranular.learning.regressor import MultiquadricRBFRegressor

if TYPE_CHECKING:
    from skgranular.learning._conservative_rollout import CompiledRollout

__all__ = [
    "RolloutError",
    "RolloutWarning",
    "UncheckedPipeline",
    "framework_of",
    "roll_out",
    "roll_out_steps",
    "roll_out_together",
    "unchecked_predictor",
]


class UncheckedPipeline:
    """``pipeline.predict`` of a fitted pipeline of known steps without scikit-learn's
    input checks at every step.  The rollout makes the rows itself and checks the
    state once per step, and the checks would cost a third of its time.  Same
    arithmetic as the steps' own methods, so the same numbers.

    Parameters
    ----------
    funcs : sequence of callable
        The steps, each ``f(rows) -> rows``: features, scalings, the regressor's
        prediction last.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.preprocessing import StandardScaler
    >>> from skgranular.forecasting.rollout import UncheckedPipeline
    >>> scaler = StandardScaler().fit([[0.0], [2.0]])
    >>> UncheckedPipeline([lambda X: X - scaler.mean_]).predict(np.array([[3.0]]))
    array([[2.]])
    """

    def __init__(self, funcs: Sequence[Callable[[np.ndarray], np.ndarray]]) -> None:
        self.funcs = funcs

    def predict(self, rows: np.ndarray) -> np.ndarray:
        """Apply the steps in order.

        Parameters
        ----------
        rows : ndarray of shape (n_rows, n_site_columns)
            Site rows.

        Returns
        -------
        ndarray
            What the last step returns: the predictions.
        """
        out = rows
        for func in self.funcs:
            out = func(out)
        return out


#: Whether :func:`roll_out` advances the pipelines that
#: :func:`~skgranular.learning._conservative_rollout.compiled_rollout` covers in compiled
#: calls of many steps (the same forecast); False takes every framework's ``advance``.
COMPILED_STEPS = True


def _standardise(scaler: StandardScaler, X: np.ndarray) -> np.ndarray:
    X = X.copy()
    if scaler.with_mean:
        X -= scaler.mean_
    if scaler.with_std:
        X /= scaler.scale_
    return X


def unchecked_predictor(pipe: Pipeline) -> UncheckedPipeline | Pipeline:
    """An :class:`UncheckedPipeline` twin of ``pipe.predict`` if every step is of a known
    kind (a framework, a plain :class:`~sklearn.preprocessing.StandardScaler`, a
    :class:`~skgranular.MultiquadricRBFRegressor` last), else ``pipe`` itself.

    Parameters
    ----------
    pipe : Pipeline
        Fitted.

    Returns
    -------
    UncheckedPipeline or Pipeline
        Either predicts as ``pipe.predict`` does.

    Examples
    --------
    >>> from sklearn.decomposition import PCA
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgranular import EulerianStencilTransformer, MultiquadricRBFRegressor
    >>> from skgranular.forecasting.rollout import unchecked_predictor
    >>> odd = make_pipeline(EulerianStencilTransformer(), PCA(), MultiquadricRBFRegressor())
    >>> unchecked_predictor(odd) is odd
    True
    """
    steps = [step for _, step in pipe.steps if step not in (None, "passthrough")]
    funcs = []
    for k, step in enumerate(steps):
        last = k == len(steps) - 1
        if isinstance(step, StencilFramework) and not last:
            funcs.append(step.features)
        elif type(step) is StandardScaler and not last and not hasattr(step, "feature_names_in_"):
            funcs.append(lambda X, s=step: _standardise(s, X))
        elif type(step) is MultiquadricRBFRegressor and last:
            funcs.append(step._prepared())
        else:
            return pipe
    return UncheckedPipeline(funcs)


def framework_of(pipe: Pipeline) -> StencilFramework:
    """The framework of a pipeline: its first step, checked.

    Parameters
    ----------
    pipe : Pipeline
        A forecaster's pipeline.

    Returns
    -------
    StencilFramework

    Raises
    ------
    TypeError
        If the first step is not a :class:`~skgranular.learning.frameworks.StencilFramework`.

    Examples
    --------
    >>> from skgranular.forecasting.forecaster import default_pipeline
    >>> from skgranular.forecasting.rollout import framework_of
    >>> type(framework_of(default_pipeline())).__name__
    'ConservativeStencilTransformer'
    """
    first = pipe.steps[0][1]
    if not isinstance(first, StencilFramework):
        raise TypeError(
            "the pipeline's first step must be a framework (a StencilFramework such as "
            "EulerianStencilTransformer or LagrangianStencilTransformer), got "
            f"{type(first).__name__}."
        )
    return first


def _start(framework: StencilFramework, config):
    """Initial state, column width, aspect ratio and domain length of a configuration."""
    if isinstance(config, CollapseTrajectory):
        state = framework.initial_state(trajectory=config)
        return state, config.column_width, config.aspect_ratio, config.x[-1] + 0.5 * config.dx
    if isinstance(config, PhysicalColumn):
        width, aspect = config.column_width, config.aspect_ratio
    else:
        width, aspect = column_width_from_aspect_ratio(config), config
    domain = framework.default_domain_length(width)
    return framework.initial_state(width, domain_length=domain), width, aspect, domain


def column_record(config) -> dict:
    """The physical column a forecast of ``config`` records, if the configuration has one."""
    if isinstance(config, PhysicalColumn):
        return {PHYSICAL_KEY: config.to_dict()}
    if isinstance(config, CollapseTrajectory) and PHYSICAL_KEY in config.settings:
        return {PHYSICAL_KEY: dict(config.settings[PHYSICAL_KEY])}
    return {}


def _guard_name(guard) -> str:
    return getattr(guard, "__name__", None) or repr(guard)


def _cause(guards, step: RolloutStep) -> tuple[str | None, Exception | None]:
    """The cause the first guard to name one gives, or None, and what a guard raised.

    A guard of your own that raises, or returns anything but a string or None, fails the
    rollout it checks (only that one) with a cause that says so: a bug in a guard is not
    a silent pass, and does not take the other configurations' forecasts with it."""
    for guard in guards:
        try:
            cause = guard(step)
        except Exception as exc:  # a guard of the user's: whatever it raises
            problem = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
            return f"the guard {_guard_name(guard)} raised {problem}", exc
        if cause is None:
            continue
        if not isinstance(cause, str):
            return (
                f"the guard {_guard_name(guard)} returned {cause!r} ({type(cause).__name__}), "
                "not a cause (a string) or None"
            ), None
        return cause or f"the guard {_guard_name(guard)} returned an empty cause", None
    return None, None


def roll_out(
    pipe: Pipeline,
    config: CollapseTrajectory | PhysicalColumn | float,
    *,
    t_end: float,
    limits: GuardLimits | None = None,
    guards: Sequence[Callable[[RolloutStep], str | None]] = DEFAULT_GUARDS,
    on_failure: str = "raise",
    index: int = 0,
    rest_time: float | None = None,
) -> CollapseTrajectory:
    """Roll a fitted pipeline out from a configuration's initial column to ``t_end``.

    Parameters
    ----------
    pipe : Pipeline
        Fitted; its first step is the framework.
    config : CollapseTrajectory, PhysicalColumn or float
        A trajectory (the rollout starts from its first profile, on its domain),
        or a physical column or an aspect ratio (a column at rest, on the
        framework's default domain).  A physical column is recorded in the
        forecast's settings, so ``forecast.to_physical()`` works.
    t_end : float
        End time.
    limits : GuardLimits, optional
        Thresholds of the guards; their defaults if None.
    guards : sequence of callables, default=DEFAULT_GUARDS
        Run in order after every step; the first cause they return stops the rollout.
        A guard that raises, or returns anything but a string or None, stops it too,
        with a cause naming the guard and what it did.
    on_failure : {"raise", "flag"}, default="raise"
        Raise :class:`RolloutError`, or warn with :class:`RolloutWarning` and return
        the steps before the failure with the cause in ``rollout_status``.
    index : int, default=0
        Position of the configuration in the caller's list, for messages.
    rest_time : float, optional
        The time by which the training data had come to rest.  Steps from a state
        beyond it are not predicted: the deposit is held as it is, at rest (the
        learned map has seen no state after rest, and a thin layer left to it can
        creep on).
        ``settings["held_from"]`` records the first held time.

    Returns
    -------
    CollapseTrajectory
        On the framework's grid at every ``dt``; material paths too when the
        framework tracks material points.

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgranular import (EulerianStencilTransformer, MultiquadricRBFRegressor,
    ...                         simulate_collapse)
    >>> from skgranular.forecasting.rollout import roll_out
    >>> stencil = EulerianStencilTransformer(dx=0.04, dt=0.02)
    >>> X, y, _ = stencil.collect([simulate_collapse(a, dx=0.02) for a in (0.5, 1.5)])
    >>> pipe = make_pipeline(stencil, MultiquadricRBFRegressor(
    ...     epsilon=30, n_centers=300, alpha=1e-2, random_state=0)).fit(X, y)
    >>> forecast = roll_out(pipe, 1.0, t_end=1.0, on_failure="flag")
    >>> float(forecast.t[-1]), forecast.settings["framework"]
    (1.0, 'EulerianStencilTransformer')
    """
    steps = roll_out_steps(
        pipe,
        config,
        t_end=t_end,
        limits=limits,
        guards=guards,
        on_failure=on_failure,
        index=index,
        rest_time=rest_time,
    )
    outcome = None
    try:
        while True:
            outcome = steps.send(outcome).run_pending()
    except StopIteration as stop:
        return stop.value


def roll_out_together(jobs: Sequence[tuple], contexts: Sequence | None = None) -> list:
    """:func:`roll_out` of many ``(pipe, config, kwargs)`` jobs, their compiled steps run
    together: whenever every rollout waits for compiled steps, those of like shapes go
    in one compiled call of a thread per rollout
    (:func:`~skgranular.learning._conservative_rollout.run_together`).  Each rollout does
    the same arithmetic as alone, so the same forecast.

    Parameters
    ----------
    jobs : sequence of (Pipeline, configuration, dict)
        What :func:`roll_out` takes: the pipeline, the configuration and its keywords.
    contexts : sequence of context managers, optional
        One per job, entered around each part of its rollout that runs in Python (so
        that, say, its warnings are recorded apart); each is entered several times.

    Returns
    -------
    list of CollapseTrajectory
        The forecasts, in the order of ``jobs``.  What a rollout raises is raised.

    Examples
    --------
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgranular import (EulerianStencilTransformer, MultiquadricRBFRegressor,
    ...                         simulate_collapse)
    >>> stencil = EulerianStencilTransformer(dx=0.04, dt=0.02)
    >>> X, y, _ = stencil.collect([simulate_collapse(a, dx=0.02) for a in (0.5, 1.5)])
    >>> pipe = make_pipeline(stencil, MultiquadricRBFRegressor(
    ...     epsilon=30, n_centers=300, alpha=1e-2, random_state=0)).fit(X, y)
    >>> from skgranular.forecasting.rollout import roll_out, roll_out_together
    >>> jobs = [(pipe, a, {"t_end": 0.5, "on_failure": "flag"}) for a in (0.75, 1.25)]
    >>> together = roll_out_together(jobs)
    >>> alone = roll_out(pipe, 1.25, t_end=0.5, on_failure="flag")
    >>> len(together), bool((together[1].h == alone.h).all())
    (2, True)
    """
    rollouts = [roll_out_steps(pipe, config, **kwargs) for pipe, config, kwargs in jobs]
    contexts = [contextlib.nullcontext()] * len(jobs) if contexts is None else contexts
    forecasts = [None] * len(jobs)
    waiting = {}

    def resume(k, outcome):
        with contexts[k]:
            try:
                waiting[k] = rollouts[k].send(outcome)
            except StopIteration as stop:
                forecasts[k] = stop.value

    for k in range(len(jobs)):
        resume(k, None)
    while waiting:
        ready = sorted(waiting)
        outcomes = run_together([waiting.pop(k) for k in ready])
        for k, outcome in zip(ready, outcomes, strict=True):
            resume(k, outcome)
    return forecasts


def roll_out_steps(
    pipe: Pipeline,
    config: CollapseTrajectory | PhysicalColumn | float,
    *,
    t_end: float,
    limits: GuardLimits | None = None,
    guards: Sequence[Callable[[RolloutStep], str | None]] = DEFAULT_GUARDS,
    on_failure: str = "raise",
    index: int = 0,
    rest_time: float | None = None,
) -> Generator[CompiledRollout, object, CollapseTrajectory]:
    """:func:`roll_out` as a generator, for a driver that runs the compiled steps of
    many rollouts together (:func:`roll_out_together`).

    Parameters
    ----------
    pipe : Pipeline
        As :func:`roll_out`.
    config : CollapseTrajectory, PhysicalColumn or float
        As :func:`roll_out`.
    t_end : float
        As :func:`roll_out`.
    limits : GuardLimits, optional
        As :func:`roll_out`.
    guards : sequence of callables, default=DEFAULT_GUARDS
        As :func:`roll_out`.
    on_failure : {"raise", "flag"}, default="raise"
        As :func:`roll_out`.
    index : int, default=0
        As :func:`roll_out`.
    rest_time : float, optional
        As :func:`roll_out`.

    Yields
    ------
    CompiledRollout
        Whenever the rollout wants compiled steps run: the driver runs them
        (``run_pending()``, or with others through
        :func:`~skgranular.learning._conservative_rollout.run_together`) and sends back
        the outcome.  A rollout of the framework's own steps yields nothing.

    Returns
    -------
    CollapseTrajectory
        The forecast, as the value of the generator's ``StopIteration``.

    Examples
    --------
    >>> from skgranular.forecasting.forecaster import default_pipeline
    >>> from skgranular.forecasting.rollout import roll_out_steps
    >>> steps = roll_out_steps(default_pipeline(), 1.0, t_end=0.1)  # nothing runs yet
    >>> type(steps).__name__
    'generator'
    """
    framework = framework_of(pipe)
    limits = GuardLimits() if limits is None else limits
    state, width, aspect, domain = _start(framework, config)
    dx, dt = framework.dx, framework.dt
    grid = (np.arange(points_on(domain, dx)) + 0.5) * dx
    n_steps = int(round((t_end - state.t) / dt))
    if n_steps < 1:
        warn(
            f"{configuration_label(config)} starts at t={float(state.t):.6g}, less than half "
            f"a step of dt={float(dt):.6g} before the forecast's end t_end={float(t_end):.6g} "
            "(scaled), or after it: one step is forecast; give a t_end later than the start.",
            UserWarning,
        )
        n_steps = 1
    H = np.zeros((n_steps + 1, grid.size))
    U = np.zeros_like(H)
    paths = None
    if framework.tracks_material_points:
        paths = [np.zeros((n_steps + 1, state.x.size)) for _ in range(3)]

    def record(n, s, profiles):
        H[n], U[n] = profiles
        if paths is not None:
            paths[0][n], paths[1][n], paths[2][n] = s.x, s.h, s.u

    record(0, state, framework.to_grid(state, grid))
    t_start = float(state.t)
    mass0 = H[0].sum() * dx
    h_max0 = float(H[0].max())
    h_end0 = float(H[0][-1])
    status, failed_step = "ok", None
    held_from = None

    def failure(n, result):
        """The cause the guards find in step ``n``, raised or warned about, or None."""
        step = RolloutStep(n, result, framework, grid, mass0, h_max0, limits, h_end0)
        cause, raised = _cause(guards, step)
        if cause is not None:
            message = (
                f"rollout of configuration {index} ({configuration_label(config)}) failed "
                f"at step {n} (t={result.state.t:.4g}): {cause}"
            )
            if on_failure == "raise":
                raise RolloutError(message) from raised  # the guard's own traceback below
            warn(message + "; returning the steps before it.", RolloutWarning)
        return cause, step

    fast = compiled_rollout(pipe, framework, state) if COMPILED_STEPS else None
    if fast is not None:
        # many steps per compiled call; a step the screen hands back goes to the guards
        hold_after = np.inf if rest_time is None else rest_time + 1e-9 * max(1.0, rest_time)
        screened = all(any(g is d for d in DEFAULT_GUARDS) for g in guards)
        screened = screened and mass0 > 0 and not state.x[-1] > grid[-1]
        screen = (
            limits.max_height * max(h_max0, 1e-12),
            limits.max_speed,
            limits.negative_tolerance,
            end_allowance(h_max0, h_end0),
            mass0,
            limits.mass_tolerance - MASS_MARGIN,
            grid[1] - grid[0] if grid.size > 1 else 0.0,
        )
        n, t_end_state = 1, state.t
        while n <= n_steps:
            n, back, held = yield fast.pending(n, n_steps, H, U, hold_after, screened, screen)
            if held is not None and held_from is None:
                held_from = held
            t_end_state = fast.t
            if back:
                cause, _ = failure(n, fast.result())
                if cause is not None:
                    status, failed_step, t_end_state = cause, n, fast.t_before
                    break
            n += 1
        state = FrameworkState(t_end_state, state.x, fast.h, fast.u)
    else:
        cache = PredictionCache()
        predictor = unchecked_predictor(pipe)
        for n in range(1, n_steps + 1):
            if rest_time is not None and state.t > rest_time + 1e-9 * max(1.0, rest_time):
                # the current state already lies beyond the data's rest: hold it
                if held_from is None:
                    held_from = state.t + dt
                state = FrameworkState(state.t + dt, state.x, state.h, np.zeros_like(state.u))
                record(n, state, framework.to_grid(state, grid))
                continue
            with np.errstate(all="ignore"):
                result = framework.advance(state, predictor, cache)
            cause, step = failure(n, result)
            if cause is not None:
                status, failed_step = cause, n
                break
            state = result.state
            record(n, state, step.profiles)
    n_done = n_steps if failed_step is None else failed_step - 1
    t = state.t - dt * np.arange(n_done, -1, -1)
    # the start time itself, free of the steps' round-off (a trajectory may start at any
    # time, before t = 0 too: clamping it to 0 shortened or reversed the first step)
    t[0] = t_start
    settings = {
        "source": "CollapseForecaster",
        "framework": type(framework).__name__,
        "dx": float(dx),
        "dt": float(dt),
        "t_end": float(t_end),
        **RolloutStatus(status, failed_step).to_settings(),
        "radius": framework.stencil_radius(),
        "held_from": None if held_from is None else float(held_from),
        **column_record(config),
    }
    sl = slice(0, n_done + 1)
    material = {}
    if paths is not None:
        material = {
            "material_x0": paths[0][0],
            "material_x": paths[0][sl],
            "material_h": paths[1][sl],
            "material_u": paths[2][sl],
        }
    return CollapseTrajectory(
        t=np.round(t, 12),
        x=grid,
        h=H[sl],
        u=U[sl],
        column_width=width,
        aspect_ratio=aspect,
        settings=settings,
        **material,
    )
