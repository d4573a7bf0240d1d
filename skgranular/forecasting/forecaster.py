"""CollapseForecaster: a fitted one-step pipeline, rolled out with guards (paper Fig. 2).

The estimator is thin: parameters, ``fit``, ``predict`` and ``score``.  The rollout
loop is :func:`skgranular.forecasting.rollout.roll_out`, the guards are in
:mod:`skgranular.forecasting.guards`, the errors in :mod:`skgranular.metrics`, and
configurations are validated and solved by :mod:`skgranular.forecasting.configurations`.
"""

from __future__ import annotations

import numbers
import os
import warnings
from collections.abc import Callable, Sequence

import numpy as np
from joblib import Memory, Parallel, delayed
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError
from sklearn.metrics import r2_score
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from skgranular._validation import check_choice, check_params, check_real
from skgranular.core._resample import column_profile
from skgranular.core.defaults import COLLAPSE_TIME, PAPER_PIPELINE, PIPELINE_DEFAULTS
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalColumn, physical_column_of
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import (
    DataMismatchWarning,
    ExtrapolationWarning,
    RolloutWarning,
    UnresolvedColumnError,
    warn,
)
from skgranular.forecasting.calibration import with_friction_angles
from skgranular.forecasting.configurations import (
    check_configurations,
    check_memory,
    configuration_label,
    solve_configurations,
)
from skgranular.forecasting.extrapolation import (
    NOVELTY_KEY,
    check_error_tolerance,
    extrapolation_messages,
    forecast_error_message,
    forecast_novelty,
    one_step_error,
    training_range,
)
from skgranular.forecasting.guards import DEFAULT_GUARDS, GuardLimits
from skgranular.forecasting.rollout import (
    column_record,
    framework_of,
    roll_out,
    roll_out_together,
)
from skgranular.forecasting.similarity import FACTOR_KEY, similarity_factor, to_similar_units
from skgranular.io.denoise import check_passes, smooth_profiles
from skgranular.learning.frameworks import FRAMEWORKS
from skgranular.learning.regressor import MultiquadricRBFRegressor
from skgranular.metrics import rollout_rmse, score_forecasts
from skgranular.solver._limits import check_resolved

__all__ = ["CollapseForecaster", "default_pipeline", "rbf_pipeline"]

_D = PAPER_PIPELINE
#: Parameters added since the first model format, with the defaults that model files
#: written before them load with.
_ADDED_PARAMETERS = {
    "extrapolation_share": 0.1,
    "start_smoothing": 0,
    "min_column_cells": None,
    "material_tolerance": None,
    "friction_angles": None,
    "error_tolerance": None,
}


def rbf_pipeline(
    framework: str = _D["framework"],
    dx: float = _D["dx"],
    dt: float = _D["dt"],
    epsilon: float = _D["epsilon"],
    n_centers: int = _D["n_centers"],
    alpha: float = _D["alpha"],
    framework_params: dict | None = None,
    center_selection: str = _D["center_selection"],
) -> Pipeline:
    """``framework -> StandardScaler -> MultiquadricRBFRegressor(random_state=0)``.

    The defaults (:data:`skgranular.core.defaults.PAPER_PIPELINE`) are the paper's
    setup with epsilon and alpha from this project's grid search;
    :func:`default_pipeline` is ``CollapseForecaster()``'s.

    Parameters
    ----------
    framework : str, default="eulerian"
        A name in :data:`skgranular.learning.frameworks.FRAMEWORKS`.
    dx, dt : float, default=0.01, 0.005
        The framework's spacing and time step.
    epsilon : float, default=10.0
        The regressor's shape parameter.
    n_centers : int, default=10000
        The regressor's number of centres.
    alpha : float, default=1e-4
        The regressor's ridge term.
    framework_params : dict, optional
        Further parameters of the framework, e.g. ``{"radius": 3}``.
    center_selection : {"random", "kmeans", "farthest"}, default="random"
        How the regressor picks its centres.

    Returns
    -------
    Pipeline
        Unfitted.

    Examples
    --------
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> [name for name, _ in rbf_pipeline("lagrangian").steps]
    ['lagrangianstenciltransformer', 'standardscaler', 'multiquadricrbfregressor']
    """
    check_choice("framework", framework, tuple(FRAMEWORKS))
    regressor = MultiquadricRBFRegressor(
        epsilon=epsilon,
        n_centers=n_centers,
        alpha=alpha,
        center_selection=center_selection,
        random_state=0,
    )
    return make_pipeline(
        FRAMEWORKS[framework](dx=dx, dt=dt, **(framework_params or {})), StandardScaler(), regressor
    )


def default_pipeline() -> Pipeline:
    """``CollapseForecaster()``'s pipeline: :data:`~skgranular.core.defaults.PIPELINE_DEFAULTS`.

    The conservative framework correcting a Rusanov flux (radius 3, dx = 0.01, dt =
    0.005), a :class:`StandardScaler` and ``MultiquadricRBFRegressor(epsilon=1,
    n_centers=1000, alpha=1e-6, center_selection="farthest", random_state=0)``.

    Returns
    -------
    Pipeline
        Unfitted.

    Examples
    --------
    >>> from skgranular.forecasting.forecaster import default_pipeline
    >>> pipe = default_pipeline()
    >>> type(pipe[0]).__name__, pipe[0].radius, pipe[-1].n_centers
    ('ConservativeStencilTransformer', 3, 1000)
    """
    d = PIPELINE_DEFAULTS
    return rbf_pipeline(
        d["framework"],
        d["dx"],
        d["dt"],
        d["epsilon"],
        d["n_centers"],
        d["alpha"],
        framework_params=dict(d["framework_params"]),
        center_selection=d["center_selection"],
    )


class _Recording:
    """A context that records the warnings raised within it, RolloutWarnings always,
    into ``caught``; it may be entered again and again (around each part of a rollout
    that :func:`roll_out_together` runs in Python)."""

    def __init__(self) -> None:
        self.caught = []

    def __enter__(self):
        self._context = warnings.catch_warnings(record=True)
        self._list = self._context.__enter__()
        warnings.simplefilter("always", RolloutWarning)
        return self.caught

    def __exit__(self, *exc):
        self.caught.extend(self._list)
        return self._context.__exit__(*exc)


def _roll_out_reporting(pipe, config, *, known=None, share=None, **kwargs):
    """:func:`roll_out`, returning the messages of its RolloutWarnings and of the
    ExtrapolationWarnings it deserves (when the training range is ``known``)."""
    recording = _Recording()
    with recording:
        forecast = roll_out(pipe, config, **kwargs)
    return _reported(forecast, recording.caught, pipe, config, known, share)


def _rollouts_together(jobs) -> list:
    """The rollouts of many ``(pipe, start, keywords)`` jobs of :func:`_roll_out_reporting`,
    run together (:func:`roll_out_together`): per job, its forecast and the warnings it
    raised, for :func:`_reported` (the same forecasts as one by one)."""
    recordings = [_Recording() for _ in jobs]
    rollouts = [
        (pipe, start, {k: v for k, v in kwargs.items() if k not in ("known", "share")})
        for pipe, start, kwargs in jobs
    ]
    forecasts = roll_out_together(rollouts, recordings)
    return [(f, r.caught) for f, r in zip(forecasts, recordings, strict=True)]


def _reported(forecast, caught, pipe, config, known, share):
    """``(forecast, messages)`` of a rollout whose warnings were ``caught``: the
    RolloutWarnings' messages and those of the ExtrapolationWarnings it deserves (when
    the training range is ``known``); other warnings are raised again."""
    messages = [(str(w.message), RolloutWarning) for w in caught
                if issubclass(w.category, RolloutWarning)]  # fmt: skip
    for w in caught:  # anything else is raised again as it was
        if not issubclass(w.category, RolloutWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if known is not None and share is not None:
        label = configuration_label(config)
        framework = framework_of(pipe)
        novel = forecast_novelty(known, pipe, framework, forecast)
        forecast.settings[NOVELTY_KEY] = novel
        found = extrapolation_messages(
            known, pipe, framework, forecast.column_width, label, forecast, share, novel
        )
        messages += [(message, ExtrapolationWarning) for message in found]
    return forecast, messages


def _on_cells_of(start, pipe: Pipeline):
    """A trajectory whose bins are coarser than the framework's cells, as its first
    profile on finer bins (each of its bins split evenly, mass exact): a rollout starts
    from the first profile alone, and a framework collects only from data at least as
    fine as its grid.  Anything else is returned as it is."""
    if not isinstance(start, CollapseTrajectory):
        return start
    cell = float(framework_of(pipe).dx)
    if start.dx <= cell * (1 + 1e-9):
        return start
    split = int(np.ceil(start.dx / cell - 1e-9))
    fine = start.dx / split
    return CollapseTrajectory(
        t=start.t[:1],
        x=(np.arange(start.x.size * split) + 0.5) * fine + (start.x[0] - 0.5 * start.dx),
        h=np.repeat(start.h[:1], split, axis=1),
        u=np.repeat(start.u[:1], split, axis=1),
        column_width=start.column_width,
        aspect_ratio=start.aspect_ratio,
        settings=dict(start.settings),
    )


def _check_resolved(start, pipe: Pipeline, label: str) -> None:
    """Refuse a column narrower than one of the framework's cells, in the units its rollout
    runs in: on the grid it is a layer lower than the column, not the column, and its
    forecast would be of that layer."""
    width = (
        float(start.column_width)
        if isinstance(start, (CollapseTrajectory, PhysicalColumn))
        else float(column_width_from_aspect_ratio(start))
    )
    cell = float(framework_of(pipe).dx)
    if width < cell * (1 - 1e-9):
        raise UnresolvedColumnError(
            f"{label}: its column (scaled width L = {width:.3g}) is narrower than one of the "
            f"framework's cells (dx={cell:g}), so its rollout would start from a layer "
            f"{width / cell:.2g} high, not from the column; CollapseForecaster("
            "min_column_cells=...) forecasts it on cells that follow its width."
        )


def _in_own_units(forecast: CollapseTrajectory, factor: float, config) -> CollapseTrajectory:
    """A forecast run in units changed by ``factor``, back in the configuration's own,
    recording the factor and the configuration's physical column again."""
    if factor == 1.0:
        return forecast
    own = to_similar_units(forecast, 1.0 / factor)
    own.settings[FACTOR_KEY] = factor
    own.settings.update(column_record(config))
    return own


def _in_own_angles(forecast: CollapseTrajectory, config) -> CollapseTrajectory:
    """A forecast made in the units of other friction angles, in those of ``config``
    (itself when it records no physical column or the angles are the same)."""
    model = physical_column_of(forecast)
    own = config if isinstance(config, PhysicalColumn) else None
    if isinstance(config, CollapseTrajectory):
        own = physical_column_of(config)
    if model is None or own is None:
        return forecast
    angles = (own.internal_friction_angle, own.basal_friction_angle)
    if angles == (model.internal_friction_angle, model.basal_friction_angle):
        return forecast
    return with_friction_angles(forecast, *angles)


def model_width(forecaster, config) -> float:
    """The scaled width ``L`` of a configuration in the units of a forecaster's
    ``friction_angles`` (its own without them): what its training range is checked on."""
    config = forecaster._in_model_angles(config)
    if isinstance(config, (CollapseTrajectory, PhysicalColumn)):
        return float(config.column_width)
    return float(column_width_from_aspect_ratio(config))


def explicit_defaults(estimator, params: dict, defaults: dict) -> None:
    """Before ``set_params(**params)``: make explicit each sub-estimator parameter of
    ``estimator`` that is None (its default, made at fit) and whose own parameters
    ``params`` set (``pipeline__...``), with ``defaults[name]()``.  scikit-learn cannot
    set a parameter of None: a search over ``CollapseForecaster()``'s steps failed with
    "'NoneType' object has no attribute 'set_params'"."""
    valid = estimator.get_params(deep=False)
    if any(key.partition("__")[0] not in valid for key in params):
        return  # set_params refuses the call: leave the estimator as it was
    for name, make in defaults.items():
        nested = any(key.startswith(f"{name}__") for key in params)
        if nested and name not in params and getattr(estimator, name) is None:
            setattr(estimator, name, make())


def _copy_feature_names(estimator, fitted) -> None:
    """Give ``estimator`` the ``feature_names_in_`` of what it was fitted with, or none:
    a refit on rows without names must not keep those of an earlier fit."""
    if hasattr(fitted, "feature_names_in_"):
        estimator.feature_names_in_ = fitted.feature_names_in_
    elif hasattr(estimator, "feature_names_in_"):
        del estimator.feature_names_in_


def row_score(predict, X, y) -> float:
    """The R^2 of one-step predictions ``predict(X)`` of site rows against their targets
    ``y``: the row-mode score of every forecaster, which needs ``y``."""
    if y is None:
        raise ValueError(
            "score in row mode is the R^2 of one-step predictions against their "
            "targets: give y, the targets of the site rows X."
        )
    return float(r2_score(y, predict(X)))


def _refuse_configurations(X, *, fitting: bool = False) -> None:
    """Row mode takes site rows: a trajectory, a physical column or a 1-D list of aspect
    ratios is not one (``fitting``: X given to ``fit`` with targets y)."""
    if fitting:
        mode = "fit(X, y) with targets y reads X as site rows (row mode)"
        advice = "call fit(X) without y to learn from configurations."
    else:
        mode = (
            "this forecaster was fitted in row mode (fit(X, y) on site rows), so it "
            "predicts and scores site rows"
        )
        advice = "fit it on configurations (fit(X) without y) to forecast collapses."
    items = X if isinstance(X, (list, tuple)) else [X]
    if any(isinstance(item, (CollapseTrajectory, PhysicalColumn)) for item in items):
        raise TypeError(f"{mode}, not configurations; {advice}")
    flat = X.ndim == 1 if isinstance(X, np.ndarray) else isinstance(X, (list, tuple))
    if flat and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in X):
        # sklearn would say "Expected 2D array ... reshape your data", beside the point
        raise ValueError(
            f"{mode}, each a row of stencil values, but X is 1-D (a list of aspect "
            f"ratios?): {advice} (Reshape your data if it is site rows.)"
        )


class CollapseForecaster(BaseEstimator):
    """Forecast granular column collapses with a learned one-step map.

    ``fit`` takes *configurations* (trajectories, or aspect ratios or
    :class:`~skgranular.PhysicalColumn` columns in metres, which the bundled solver
    simulates), collects their site rows at the framework's ``dx`` and ``dt``
    and fits a clone of the pipeline; ``predict`` rolls the learned map out from
    each new configuration's initial column; ``score`` is minus the RMSE of eq. 18,
    so :class:`~sklearn.model_selection.GridSearchCV` tunes epsilon, the number of
    centres, ``dx`` and ``dt`` as it is.

    *Row mode*: given targets ``y``, ``fit(X, y)`` reads ``X`` as site rows (what
    ``collect`` returns) and the forecaster is the pipeline itself: ``predict``
    returns one-step predictions and ``score`` their R^2.  It exists so that
    scikit-learn's conformance checks, which pass arrays with targets, exercise
    the estimator, and it serves one-step evaluation.

    Parameters
    ----------
    pipeline : Pipeline, default=None
        First step a framework (:class:`EulerianStencilTransformer`,
        :class:`LagrangianStencilTransformer` or any registered
        :class:`~skgranular.learning.frameworks.StencilFramework`), last step a regressor
        with two outputs.  ``None`` uses
        :func:`~skgranular.forecasting.forecaster.default_pipeline`: the conservative
        framework correcting a Rusanov flux at ``dx=0.01, dt=0.005`` with a stencil of
        radius 3, a :class:`StandardScaler` and ``MultiquadricRBFRegressor(epsilon=1,
        n_centers=1000, alpha=1e-6, center_selection="farthest", random_state=0)``
        (the paper's Eulerian pipeline is
        :func:`~skgranular.forecasting.forecaster.rbf_pipeline`).  A pipeline that is
        already fitted can be used without calling ``fit``.
    t_end : float or None, default=None
        End time of the rollouts.  ``None``: the time the training trajectories
        came to rest (the last of them), or 2.0, the model's collapse time, for a
        wrapped pipeline or in row mode.
    solver_dx : float, default=0.005
        Cell size of the bundled solver for configurations given as aspect
        ratios (at most the framework's ``dx``).
    memory : str, path or joblib.Memory, default=None
        Cache the simulations there (``None``: no caching).  The cache holds
        pickles, which run code when read: use a folder only you write to.  A cached
        run whose settings are not the call's, or that cannot be read, is recomputed
        with a :class:`UserWarning` naming the entry
        (:mod:`skgranular.forecasting.configurations`).  A model file in the npz format
        does not restore it (:func:`~skgranular.load_model`).
    n_jobs : int or None, default=None
        Simulations and rollouts of several configurations run in parallel
        through joblib (``None`` means 1 unless in a ``parallel_config`` context).
    on_failure : {"raise", "flag"}, default="raise"
        What a failed rollout does: raise :class:`RolloutError`, or return the
        trajectory up to the last good step, flagged in
        ``rollout_status``, with a :class:`RolloutWarning`.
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
    extra_guards : sequence of callables, default=None
        Checks of your own, run after the built-in ones at every step: each takes
        a :class:`skgranular.forecasting.guards.RolloutStep` and returns the cause of a
        failure as a string, or None.
    hold_after_rest : bool, default=True
        A rollout asked to run past ``rest_time_`` (the latest time at which the
        training trajectories came to rest) holds its deposit at rest from then on
        instead of predicting states the model never saw; the trajectory's
        ``settings["held_from"]`` says from when.
    extrapolation_share : float or None, default=0.1
        Warn (:class:`~skgranular.exceptions.ExtrapolationWarning`) when a forecast
        leaves the training range: always when the column's scaled width is outside the
        training columns', and when more than this share of the stencil states the
        rollout visited are novel (see :mod:`skgranular.forecasting.extrapolation`); each
        forecast records that share in ``settings["novel_share"]``.
        :func:`~skgranular.fit_recipe` sets it from the shares of the columns it left
        out.  ``None`` checks nothing.
    start_smoothing : int, default=0
        Passes of the binomial filter in space (:func:`~skgranular.smooth_profiles`)
        over the first profile of a trajectory given to :meth:`predict`, where the
        rollout starts: a model fitted on denoised data starts from a denoised column.
        Mass is kept exactly.
    min_column_cells : float or None, default=None
        Learn and forecast every column narrower than this many of the framework's
        cells in the units where it is that wide, by the similarity of the scaled
        equations (:mod:`skgranular.forecasting.similarity`), and return each forecast
        in the column's own units (``settings["similarity_factor"]`` says by how much
        its units were changed).  A tall column is then resolved on a grid that
        follows its width.  ``None``: every column on the framework's grid as it is.
    material_tolerance : float or None, default=None
        Warn (:class:`~skgranular.exceptions.ExtrapolationWarning`) when a trajectory
        given to :meth:`predict` holds more than its first profile and the fitted map's
        relative one-step error on its steps
        (:func:`~skgranular.forecasting.extrapolation.one_step_error`, on the data
        smoothed with ``start_smoothing`` passes in space and in time) exceeds this:
        the data move unlike the material learned from.  :func:`~skgranular.fit_recipe`
        sets it from the error on the columns it left out.  Data on bins or frames coarser
        than the model's cells and steps cannot be checked, and say so with the same
        warning.  ``None`` checks nothing.
    friction_angles : (float, float) or None, default=None
        Learn and forecast in the scaled units of these friction angles (internal, basal,
        in degrees): every trajectory is rescaled with
        :func:`~skgranular.forecasting.calibration.with_friction_angles` (it must record
        its physical column) and a :class:`PhysicalColumn` takes them, and forecasts are
        returned in the units of the configuration they were asked for.  With angles
        fitted to the training columns
        (:func:`~skgranular.forecasting.calibration.calibrate_friction_angles`), a
        pipeline correcting the solver's step (``flux_baseline="solver"``) corrects the
        calibrated solver.  ``None``: the units the data come in.
    error_tolerance : float, (times, tolerances) or None, default=None
        Warn (:class:`~skgranular.exceptions.DataMismatchWarning`, an
        ``ExtrapolationWarning``) when a trajectory given to :meth:`predict` holds more
        than its first profile and the forecast differs from its frames by more than
        this RMSE/h0 (eq. 18 on the data's bins and frames, as
        :func:`~skgranular.metrics.data_rmse` scores them; see
        :func:`~skgranular.forecasting.extrapolation.forecast_error_message`): the data
        move unlike the material learned from.  A curve of two rows gives the tolerance
        against the time the compared frames end (a partial record errs otherwise than
        a whole one); data known to be at rest (``t_rest``) are a whole record, held to
        its last value.  Each such forecast records the error in
        ``settings["data_rmse"]``.  :func:`~skgranular.fit_recipe` sets a curve: twice
        the largest error of the forecasts it validated, compared up to each time.
        ``None``: the error is neither computed nor checked.

    Attributes
    ----------
    pipeline_ : Pipeline
        The fitted pipeline.
    fit_mode_ : {"configurations", "rows"}
        What ``fit`` was given.
    t_end_ : float
        End time of rollouts.
    rest_time_ : float or None
        The latest time at which a training trajectory came to rest; None when one
        of them did not, in row mode, or for a wrapped pipeline.
    training_trajectories_ : list of CollapseTrajectory
        The trajectories learned from (configurations mode), in the units they were
        learned in (see ``min_column_cells``).
    n_training_rows_ : int
        Number of site rows collected.
    n_features_in_ : int
        Width of the site rows.
    training_range_ : TrainingRange or None
        The training columns' widths and a sample of their stencil states
        (configurations mode), against which forecasts are checked.
    recipe_ : dict
        Only on a model returned by :func:`~skgranular.fit_recipe`: the choice, its
        validation scores and every candidate (see its Returns).

    See Also
    --------
    skgranular.forecasting.rollout.roll_out : the rollout loop.
    skgranular.metrics.rmse_scorer : the same score as ``score``, for ``scoring=``.

    Examples
    --------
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
        memory: str | os.PathLike | Memory | None = None,
        n_jobs: int | None = None,
        on_failure: str = "raise",
        mass_tolerance: float = 0.2,
        negative_tolerance: float = 0.05,
        max_height: float = 2.0,
        max_speed: float = 5.0,
        extra_guards: Sequence[Callable] | None = None,
        hold_after_rest: bool = True,
        extrapolation_share: float | None = 0.1,
        start_smoothing: int = 0,
        min_column_cells: float | None = None,
        material_tolerance: float | None = None,
        friction_angles: tuple[float, float] | None = None,
        error_tolerance: float | tuple | None = None,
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
        self.extra_guards = extra_guards
        self.hold_after_rest = hold_after_rest
        self.extrapolation_share = extrapolation_share
        self.start_smoothing = start_smoothing
        self.min_column_cells = min_column_cells
        self.material_tolerance = material_tolerance
        self.friction_angles = friction_angles
        self.error_tolerance = error_tolerance

    def __setstate__(self, state: dict) -> None:
        # a model file written before a parameter existed loads with its default, so
        # get_params, clone and predict work on it (it predicts as it did)
        for name, default in _ADDED_PARAMETERS.items():
            state.setdefault(name, default)
        super().__setstate__(state)

    def set_params(self, **params) -> CollapseForecaster:
        """Set parameters; those of the default pipeline's steps (``pipeline__...`` with
        ``pipeline=None``) are set on :func:`default_pipeline`, made explicit.

        Parameters
        ----------
        **params : dict
            Parameters by name, as for any scikit-learn estimator (``step__name`` for
            those of a nested estimator).

        Returns
        -------
        self : CollapseForecaster
            This estimator.
        """
        explicit_defaults(self, params, {"pipeline": default_pipeline})
        return super().set_params(**params)

    def _check_params(self) -> None:
        check_choice("on_failure", self.on_failure, ("raise", "flag"))
        check_params(
            self, ("solver_dx", "mass_tolerance", "negative_tolerance", "max_height", "max_speed")
        )
        if self.t_end is not None:
            check_real(self.t_end, "t_end")
        check_choice("hold_after_rest", self.hold_after_rest, (True, False))
        check_memory(self.memory)
        if self.extrapolation_share is not None:
            check_real(self.extrapolation_share, "extrapolation_share", include_min=True)
            if self.extrapolation_share > 1.0:
                raise ValueError(
                    "extrapolation_share must be in [0, 1] or None, got "
                    f"{self.extrapolation_share!r}."
                )
        check_passes("start_smoothing", self.start_smoothing)
        if self.friction_angles is not None:
            angles = self.friction_angles
            if not isinstance(angles, (tuple, list)) or len(angles) != 2:
                raise ValueError(
                    "friction_angles must be None or a pair (internal, basal) of angles in "
                    f"degrees, got {angles!r}."
                )
            PhysicalColumn(1.0, 1.0, *angles)  # the angles eq. 3 accepts, or its error
        if self.min_column_cells is not None:
            check_real(self.min_column_cells, "min_column_cells")
        if self.material_tolerance is not None:
            check_real(self.material_tolerance, "material_tolerance")
        check_error_tolerance(self.error_tolerance)
        if self.extra_guards is not None and not isinstance(self.extra_guards, (list, tuple)):
            raise TypeError(
                "extra_guards must be None or a list of callables, got "
                f"{type(self.extra_guards).__name__} {self.extra_guards!r}"
                + (": put the one guard in a list." if callable(self.extra_guards) else ".")
            )
        for k, guard in enumerate(self.extra_guards or ()):
            if not callable(guard):
                raise TypeError(f"extra_guards[{k}] must be callable, got {guard!r}.")

    def _template(self) -> Pipeline:
        pipe = default_pipeline() if self.pipeline is None else self.pipeline
        if not isinstance(pipe, Pipeline):
            raise TypeError(f"pipeline must be a sklearn Pipeline, got {type(pipe).__name__}.")
        framework_of(pipe)
        return pipe

    def _references(self, configs: list, pipe: Pipeline) -> list[CollapseTrajectory]:
        framework = framework_of(pipe)
        # its dx and dt set the reference solver's: checked as the framework's own, not
        # as the solver's (a ZeroDivisionError, or "output_interval" for a bad dt)
        framework._check_params()
        dx = min(float(self.solver_dx), float(framework.dx))
        for config in configs:
            if isinstance(config, CollapseTrajectory):
                continue
            # named as the user set it: the solver itself would name its own dx
            width = (
                config.column_width
                if isinstance(config, PhysicalColumn)
                else column_width_from_aspect_ratio(config)
            )
            check_resolved(
                width,
                dx,
                name="solver_dx",
                value=self.solver_dx,
                what=f"{configuration_label(config)} (scaled width {width:g})",
                where=f" in the reference solver, which runs at min(solver_dx, the "
                f"framework's dx) = {dx:g}",
            )
        return solve_configurations(
            configs,
            dx=dx,
            output_interval=float(framework.dt),
            memory=self.memory,
            n_jobs=self.n_jobs,
        )

    def fit(self, X, y=None) -> CollapseForecaster:
        """Learn the one-step map.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            Configurations to learn from; aspect ratios are simulated with the
            bundled solver.  With ``y`` (row mode), site rows as made by ``collect``.
        y : array-like of shape (n_rows, 2), default=None
            Targets of site rows; ``None`` when X holds configurations.

        Returns
        -------
        self : CollapseForecaster
            The fitted estimator.
        """
        self._check_params()
        pipe = clone(self._template())
        if y is not None:
            _refuse_configurations(X, fitting=True)
            pipe.fit(X, y)
            self.fit_mode_ = "rows"
            self.training_trajectories_ = []
            self.n_training_rows_ = len(y)
            self.t_end_ = float(self.t_end) if self.t_end is not None else COLLAPSE_TIME
            self.rest_time_ = None
            self.training_range_ = None
        else:
            trajs = self._references(check_configurations(X), pipe)
            trajs = [self._in_similar_units(self._in_model_angles(t), pipe)[0] for t in trajs]
            rows, targets, _ = framework_of(pipe).collect(trajs)
            pipe.fit(rows, targets)
            self.fit_mode_ = "configurations"
            self.training_trajectories_ = trajs
            self.n_training_rows_ = int(rows.shape[0])
            self.training_range_ = training_range(pipe, trajs, rows)
            rests = [t.t_rest for t in trajs]
            self.rest_time_ = None if None in rests else float(max(rests))
            if self.t_end is not None:
                self.t_end_ = float(self.t_end)
            else:
                ends = [t.t_rest if t.t_rest is not None else t.t[-1] for t in trajs]
                self.t_end_ = float(max(ends))
        self.pipeline_ = pipe
        self.n_features_in_ = pipe.n_features_in_
        _copy_feature_names(self, pipe)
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
        return pipe, float(self.t_end) if self.t_end is not None else COLLAPSE_TIME

    def _row_mode(self) -> bool:
        return getattr(self, "fit_mode_", "configurations") == "rows"

    def predict(self, X, *, on_failure: str | None = None) -> list[CollapseTrajectory] | np.ndarray:
        """Roll the learned map out for each configuration (paper Fig. 2).

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            Each rollout starts from the configuration's initial column sampled
            at the framework's ``dx`` (a trajectory's first profile; on bins coarser
            than the framework's cells, split evenly onto finer ones, mass exact).  In
            row mode, site rows.
        on_failure : {"raise", "flag"}, optional
            Overrides the forecaster's ``on_failure`` for this call.

        Returns
        -------
        list of CollapseTrajectory, or ndarray of shape (n_rows, 2) in row mode
            One forecast per configuration, on the framework's grid at every
            ``dt`` up to ``t_end_``; ``rollout_status.cause`` is ``"ok"`` or
            the cause of a failure.

        Raises
        ------
        UnresolvedColumnError
            (a ``ValueError``) For a column narrower than one of the framework's cells
            (in the units its rollout runs in): on that grid it is a layer lower than the
            column.
            ``min_column_cells`` forecasts it on cells that follow its width.
        """
        self._check_params()
        pipe, _ = self._fitted()
        if self._row_mode():
            _refuse_configurations(X)
            return pipe.predict(X)
        configs = check_configurations(X)
        jobs, finish = self._rollout_jobs(configs, on_failure)
        done = Parallel(n_jobs=self.n_jobs)(
            delayed(_roll_out_reporting)(pipe, start, **kwargs) for pipe, start, kwargs in jobs
        )
        forecasts = finish(done)
        if self.error_tolerance is not None:
            for forecast, config in zip(forecasts, configs, strict=True):
                label = configuration_label(config)
                message = forecast_error_message(forecast, config, self.error_tolerance, label)
                if message is not None:
                    warn(message, DataMismatchWarning)
        return forecasts

    def _rollout_jobs(self, X, on_failure: str | None):
        """What :meth:`predict` rolls out, and what it makes of the rollouts.

        Returns ``jobs``, a ``(pipeline, start, keywords)`` of
        :func:`_roll_out_reporting` per configuration, and ``finish``, which takes their
        ``(forecast, messages)`` in that order, raises the messages and returns what
        :meth:`predict` does (so that :class:`~skgranular.CollapseEnsemble` rolls the
        members out together)."""
        pipe, t_end = self._fitted()
        configs = check_configurations(X)
        if self.start_smoothing:
            configs = [
                smooth_profiles(c, space=self.start_smoothing)
                if isinstance(c, CollapseTrajectory)
                else c
                for c in configs
            ]
        model_configs = [self._in_model_angles(c) for c in configs]
        starts = [self._in_similar_units(c, pipe) for c in model_configs]
        if self.material_tolerance is not None:
            for k, (start, _) in enumerate(starts):
                self._check_material(start, pipe, configuration_label(configs[k]))
        starts = [(_on_cells_of(start, pipe), factor) for start, factor in starts]
        for (start, _), config in zip(starts, configs, strict=True):
            _check_resolved(start, pipe, configuration_label(config))
        on_failure = self.on_failure if on_failure is None else on_failure
        check_choice("on_failure", on_failure, ("raise", "flag"))
        limits = GuardLimits(
            self.mass_tolerance, self.negative_tolerance, self.max_height, self.max_speed
        )
        guards = (*DEFAULT_GUARDS, *(self.extra_guards or ()))
        rest_time = getattr(self, "rest_time_", None) if self.hold_after_rest else None
        jobs = [
            (
                pipe,
                start,
                {
                    "t_end": t_end,
                    "limits": limits,
                    "guards": guards,
                    "on_failure": on_failure,
                    "index": k,
                    "rest_time": rest_time,
                    "known": getattr(self, "training_range_", None),
                    "share": self.extrapolation_share,
                },
            )
            for k, (start, _) in enumerate(starts)
        ]

        def finish(done):
            # warnings raised in joblib's worker processes never reach this one: they
            # travel back with the results and are raised here, so filters apply as with
            # n_jobs=1
            for _, messages in done:
                for message, category in messages:
                    warn(message, category)
            return [
                _in_own_angles(_in_own_units(forecast, factor, model), config)
                for (forecast, _), (_, factor), model, config in zip(
                    done, starts, model_configs, configs, strict=True
                )
            ]

        return jobs, finish

    def _in_model_angles(self, config):
        """The configuration in the units of ``friction_angles`` (itself without them)."""
        if self.friction_angles is None:
            return config
        phi, delta = (float(a) for a in self.friction_angles)
        if isinstance(config, CollapseTrajectory):
            if physical_column_of(config) is None:
                raise ValueError(
                    f"friction_angles={self.friction_angles!r} needs trajectories that record "
                    f"their physical column; {configuration_label(config)} records none."
                )
            return with_friction_angles(config, phi, delta)
        if isinstance(config, PhysicalColumn):
            return PhysicalColumn(config.height, config.width, phi, delta, config.g)
        raise ValueError(
            f"friction_angles={self.friction_angles!r} needs configurations in metres (a "
            f"PhysicalColumn or a trajectory that records its physical column), got {config!r}."
        )

    def _check_material(self, start, pipe: Pipeline, label: str) -> None:
        """Warn when the data of a start move unlike the training material, or cannot be
        checked (bins or frames coarser than the model's cells and steps)."""
        if not isinstance(start, CollapseTrajectory) or start.n_times < 2:
            return
        error = self._material_error(start, pipe, smoothed=True)
        if error is None:
            warn(
                f"the data of {label} cannot be checked against the material learned from "
                f"(material_tolerance={self.material_tolerance:g}): their bins or frames are "
                "coarser than the model's cells and steps, or they hold no wet site.",
                ExtrapolationWarning,
            )
        elif error > self.material_tolerance:
            warn(
                f"the data of {label} move unlike the material learned from: the map's "
                f"relative one-step error on their steps is {error:.3g}, above "
                f"material_tolerance={self.material_tolerance:g}; the forecast is the "
                "training material's collapse of this column.",
                ExtrapolationWarning,
            )

    def _material_error(self, trajectory, pipe: Pipeline, *, smoothed: bool = False):
        """The fitted map's relative one-step error on a trajectory's steps, the data
        smoothed in space (already, when ``smoothed``) and in time with
        ``start_smoothing`` passes, in the units of the rollouts; None for a single
        profile or a configuration that is not a trajectory."""
        if not isinstance(trajectory, CollapseTrajectory) or trajectory.n_times < 2:
            return None
        if not smoothed:
            trajectory, _ = self._in_similar_units(self._in_model_angles(trajectory), pipe)
            trajectory = smooth_profiles(trajectory, space=self.start_smoothing)
        trajectory = smooth_profiles(trajectory, time=self.start_smoothing, space=0)
        try:
            return one_step_error(pipe, trajectory)
        except ValueError:  # a grid or an interval the framework cannot collect on
            return None

    def _min_width(self, pipe: Pipeline) -> float | None:
        if self.min_column_cells is None:
            return None
        return float(self.min_column_cells) * float(framework_of(pipe).dx)

    def _in_similar_units(self, config, pipe: Pipeline):
        """The configuration in the units its rollout runs in, and the factor ``f`` they
        differ from its own by (1: its own units)."""
        min_width = self._min_width(pipe)
        if min_width is None:
            return config, 1.0
        if isinstance(config, CollapseTrajectory):
            factor = similarity_factor(config.column_width, min_width)
            return to_similar_units(config, factor), factor
        width = (
            config.column_width
            if isinstance(config, PhysicalColumn)
            else column_width_from_aspect_ratio(config)
        )
        factor = similarity_factor(width, min_width)
        if factor == 1.0:
            return config, 1.0
        # the column as a trajectory of one profile, on cells of a tenth of the grid's
        framework = framework_of(pipe)
        dx = 0.1 * float(framework.dx) * factor
        domain = framework.default_domain_length(width)  # as the column's own rollout
        n = max(int(round(domain / dx)), 2)
        h = column_profile(width, dx, n)[None, :]
        column = CollapseTrajectory(
            t=np.zeros(1),
            x=(np.arange(n) + 0.5) * dx,
            h=h,
            u=np.zeros_like(h),
            column_width=width,
            aspect_ratio=(
                config.aspect_ratio if isinstance(config, PhysicalColumn) else float(config)
            ),
            settings={}
            if not isinstance(config, PhysicalColumn)
            else {PHYSICAL_KEY: config.to_dict()},
        )
        return to_similar_units(column, factor), factor

    def forecast_with_reference(self, X, *, on_failure: str | None = None) -> tuple[list, list]:
        """Forecasts of configurations and the trajectories to compare them with.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios
            The configurations to forecast.
        on_failure : {"raise", "flag"}, optional
            Overrides the forecaster's ``on_failure`` for this call.

        Returns
        -------
        forecasts : list of CollapseTrajectory
            As :meth:`predict` returns them.
        references : list of CollapseTrajectory
            The given trajectories, or the bundled solver's solutions of the aspect
            ratios (at ``solver_dx``, outputs every ``dt``).

        Examples
        --------
        >>> from sklearn.pipeline import make_pipeline
        >>> from skgranular import (CollapseForecaster, EulerianStencilTransformer,
        ...                         MultiquadricRBFRegressor)
        >>> pipe = make_pipeline(EulerianStencilTransformer(dx=0.04, dt=0.02),
        ...     MultiquadricRBFRegressor(epsilon=30, n_centers=300, alpha=1e-2, random_state=0))
        >>> f = CollapseForecaster(pipe, solver_dx=0.02, on_failure="flag").fit([0.5, 1.5])
        >>> [forecast], [reference] = f.forecast_with_reference([0.5])
        >>> forecast.aspect_ratio == reference.aspect_ratio == 0.5
        True
        """
        pipe, _ = self._fitted()
        configs = check_configurations(X)
        return self.predict(configs, on_failure=on_failure), self._references(configs, pipe)

    def score(self, X, y=None) -> float:
        """Minus the RMSE of heights over the whole process (eq. 18), over h0.

        Averaged over the configurations X, each compared with its solution by the
        bundled solver (or with the trajectory given) by
        :func:`skgranular.metrics.rollout_rmse`: every step after the first, the
        points wet at some time in either trajectory, heights in units of the
        initial column height.  Scoring never raises for a failed rollout: it warns
        (:class:`RolloutWarning`, naming the configuration, step and cause) and
        charges the failed configuration
        :data:`~skgranular.metrics.FAILED_ROLLOUT_ERROR` (1000), so that a search
        ranks failed candidates last with finite scores.  In row mode, the R^2 of
        the one-step predictions.

        Parameters
        ----------
        X : list of CollapseTrajectory, PhysicalColumn or aspect ratios, or array of site rows
            The configurations to score; in row mode, site rows.
        y : array-like, default=None
            Targets of site rows (row mode); unused for configurations.

        Returns
        -------
        float
        """
        pipe, _ = self._fitted()
        if self._row_mode():
            _refuse_configurations(X)
            return row_score(pipe.predict, X, y)
        return score_forecasts(rollout_rmse, *self.forecast_with_reference(X, on_failure="flag"))
