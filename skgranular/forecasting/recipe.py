"""One call from measured trajectories to a fitted forecaster, chosen on them alone.

:func:`fit_recipe` takes the trajectories a user has (the bundled DEM data, CSVs in
metres read by :func:`~skgranular.load_profiles`, a solver's runs) and returns a fitted
:class:`~skgranular.CollapseForecaster`.  Every choice a noisy data set asks for, the
framework, the stencil radius, the grid, the denoising, the dry depth, the rest hold,
the flux the model corrects, the grid's following of narrow columns, epsilon and
alpha, is made by *leave-one-column-out* validation on the given trajectories: each
candidate is fitted on all columns but one (and its replicas, the columns of its width)
and rolled out for the one left out, from its first profile, and scored against that
column's data on its own bins and frames, the data's deposit held until the forecast
ends (:func:`~skgranular.metrics.data_rmse`): eq. 18 times one plus the relative error
of the runout (the front with 99 % of the mass behind it; eq. 18 alone does not see a
thin layer running on).  By default the columns left out
are those inside the others' range of widths, where the forecaster is meant to be used.
Nothing else informs a choice: no held-out column, no default tuned elsewhere beyond the
starting point of the search.

The search is a coordinate descent over :data:`SEARCH_SPACE`: starting from
:data:`START`, each parameter in turn takes the value whose validation score is lowest
with the others held, for as many rounds as change something (at most ``n_rounds``).
A candidate with a failed rollout in any fold loses to every candidate without one.
Each candidate's mean error, its folds' errors and its time are in the fitted
forecaster's ``recipe_["candidates"]``: the ablation comes with the model.

The fitted forecaster starts a forecast of a trajectory from its first profile smoothed
as the training data were (``start_smoothing``), runs to the time the training columns
came to rest (at the chosen speed; the end of the longest without a rest hold), forecasts
narrow columns on a grid that follows their width where that validated better
(``min_column_cells``), warns when the data given to it move unlike the training
material (``material_tolerance``: :data:`MATERIAL_FACTOR` times the largest one-step
error on a left-out column, or on a training column when larger), warns when its
forecast of a trajectory given with its frames errs against them more than the validated
forecasts did (``error_tolerance``: :data:`ERROR_FACTOR` times the largest eq. 18 error
of a left-out column's forecast, compared up to each time, so that a partial record is
held to what the folds erred on as much of theirs), warns that a forecast
left the training data when more of the stencil states it visited are novel than the
forecasts of the left-out columns showed (``extrapolation_share``: :data:`NOVELTY_FACTOR`
times the largest share among them and the training columns' own forecasts, at least
the default 0.1 and at most :data:`NOVELTY_CEILING`), and keeps mass to round-off (the
conservative framework).
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
from joblib import Parallel, delayed
from sklearn.base import clone
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_random_state

from skgranular._progress import Progress
from skgranular._validation import check_choice, check_not_bool, check_real, check_seed
from skgranular.core._resample import as_trajectory_list
from skgranular.core.physical import physical_column_of
from skgranular.core.quantities import mass_fronts, stopping_time
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import UnresolvedColumnError, warn
from skgranular.forecasting.averaging import (
    MAX_AVERAGED,
    AveragedForecaster,
    fit_alike,
    mean_forecast,
)
from skgranular.forecasting.calibration import calibrate_friction_angles, with_friction_angles
from skgranular.forecasting.extrapolation import NOVELTY_KEY, error_curve
from skgranular.forecasting.forecaster import CollapseForecaster, model_width
from skgranular.forecasting.regimes import TwoGridForecaster
from skgranular.io.denoise import smooth_profiles
from skgranular.learning.frameworks import FRAMEWORKS
from skgranular.learning.frameworks.conservative import FLUX_BASELINES
from skgranular.learning.regressor import MultiquadricRBFRegressor
from skgranular.metrics import data_rmse

__all__ = [
    "ERROR_FACTOR",
    "MATERIAL_FACTOR",
    "NARROW_SPACING",
    "NOVELTY_CEILING",
    "NOVELTY_FACTOR",
    "REPLICA_WIDTH",
    "RUNOUT_SHARE",
    "SEARCH_SPACE",
    "START",
    "TIE",
    "RecipeChoice",
    "fit_recipe",
    "recipe_pipeline",
    "runout_error",
]

#: Heights above which the rest hold judges motion (scaled: 0.05 h0, above a lone disc).
REST_THRESHOLD = 0.05
#: The share of the mass behind the runout front the criterion compares.
RUNOUT_SHARE = 0.99
#: A candidate replaces the search's best only when it scores lower by more than this
#: share: two candidates that differ in round-off alone (a flux that ignores the units,
#: say) keep the one found first.
TIE = 1e-6
#: Columns whose scaled widths lie within this share of each other are runs of one
#: column (replicas, each scaled through its own measured h0: on the DEM benchmark they
#: differ by up to 2 %, its columns by 25 % or more), left out together by a fold.
REPLICA_WIDTH = 0.05
#: A second grid is tried only when the narrowest columns' coarsest spacing is at most
#: this share of every column's: a grid at least a tenth finer.
NARROW_SPACING = 0.9
#: The fitted forecaster's ``material_tolerance``: this many times the largest relative
#: one-step error of the chosen candidate on the columns it left out (unseen columns of
#: the training material), or of the fitted forecaster on its training columns when
#: that is larger.
MATERIAL_FACTOR = 2.0
#: The fitted forecaster's ``error_tolerance``: this many times the largest eq. 18 error
#: of its forecasts of the columns it left out, compared up to each time (a curve);
#: fixed, as :data:`MATERIAL_FACTOR`, before any material but the training one was
#: forecast.
ERROR_FACTOR = 2.0
#: The fitted forecaster's ``extrapolation_share``: this many times the largest share of
#: novel stencil states in the forecasts of the columns it left out (each by the model
#: fitted on the others), or in the fitted forecaster's own forecasts of its training
#: columns when that is larger; never below the forecaster's default (0.1), nor above
#: :data:`NOVELTY_CEILING`.
NOVELTY_FACTOR = 1.5
#: The most the recipe sets ``extrapolation_share`` to: a model whose forecasts of the
#: columns it was validated or trained on visit more novel states than this drifts off
#: the data everywhere, and its forecasts keep saying so (on solver data of new materials,
#: the models of a reduced search, 0.1-0.4 off in RMSE/h0, visited 57-90 % novel states
#: on their own training columns, where runs of the calibrated solver visited 0.1-4 %;
#: ``benchmarks/studies/new_material.py``).
NOVELTY_CEILING = 0.5


@dataclass(frozen=True)
class RecipeChoice:
    """One configuration the recipe can choose.

    Parameters
    ----------
    framework : str, default="conservative"
        A registered framework's name (:func:`~skgranular.learning.frameworks.register_framework`).
    dx_bins, dt_bins : float, default=2.0
        The framework's cell and step, in multiples of the coarsest grid spacing and
        output interval among the training trajectories.
    radius : int, default=2
        The stencil's radius.
    dry_depth : float, default=0.02
        Heights below this are dry to the framework (scaled, h0 = 1).
    smoothing : int, default=2
        Passes of the binomial filter in space and in time over the training data
        (:func:`~skgranular.smooth_profiles`); a forecast's first profile gets the same
        passes in space.
    rest_tolerance : float or None, default=0.02
        The training columns' rest: the first time from which they move slower than this
        wherever h > 0.05 (:func:`~skgranular.core.quantities.stopping_time`), from
        which forecasts are held; None: no hold.
    flux_baseline : str, default="none"
        The conservative framework's ``flux_baseline``, a key of
        :data:`~skgranular.learning.frameworks.conservative.FLUX_BASELINES` (ignored by the
        others).
        ``"solver"`` and ``"solver_flux"`` make the model a correction of the bundled
        solver's step, at the friction angles the trajectories are scaled with: scaled
        with angles fitted to the same columns, that is a hybrid of the calibrated
        solver and a learned correction (:doc:`/dem`).
    epsilon : float, default=10.0
        The multiquadric's shape parameter.
    alpha : float, default=1e-3
        The multiquadric's ridge.
    min_column_cells : float or None, default=None
        Columns narrower than this many cells are learned and forecast in the units
        where they are that wide (``CollapseForecaster(min_column_cells=...)``, the
        similarity of :mod:`skgranular.forecasting.similarity`); None: none is.
    friction_angles : (float, float) or None, default=None
        Learn and forecast in the units of these friction angles
        (``CollapseForecaster(friction_angles=...)``); with ``fit_recipe(calibrate=True)``
        the search tries the angles fitted to the columns.  None: the data's own units.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from skgranular.forecasting.recipe import START, RecipeChoice
    >>> RecipeChoice() == START, replace(START, epsilon=30.0).epsilon
    (True, 30.0)
    """

    framework: str = "conservative"
    dx_bins: float = 2.0
    dt_bins: float = 2.0
    radius: int = 2
    dry_depth: float = 0.02
    smoothing: int = 2
    rest_tolerance: float | None = 0.02
    flux_baseline: str = "none"
    epsilon: float = 10.0
    alpha: float = 1e-3
    min_column_cells: float | None = None
    friction_angles: tuple[float, float] | None = None


#: Where the search starts: the configuration of the DEM example before the recipe.
START = RecipeChoice()

#: The values each parameter may take, searched in this order.
SEARCH_SPACE: dict[str, tuple] = {
    "min_column_cells": (None, 3.0, 4.0, 6.0),
    "smoothing": (0, 1, 2, 4),
    "dx_bins": (1.25, 2.0, 3.0),
    "dt_bins": (1.0, 2.0, 3.0),
    "radius": (1, 2, 3),
    "flux_baseline": ("none", "rusanov", "hll", "solver", "solver_flux"),
    "dry_depth": (0.005, 0.02, 0.05),
    "rest_tolerance": (None, 0.002, 0.005, 0.01, 0.02, 0.05),
    "epsilon": (3.0, 10.0, 30.0, 100.0),
    "alpha": (1e-4, 1e-3, 1e-2),
}


def recipe_pipeline(
    choice: RecipeChoice,
    dx: float,
    dt: float,
    n_centers: int = 2000,
    random_state: int | np.random.RandomState | None = 0,
) -> Pipeline:
    """The pipeline of a choice, with the framework at ``dx`` and ``dt`` (scaled units).

    Parameters
    ----------
    choice : RecipeChoice
        The framework, its radius and dry depth, the flux baseline, epsilon and alpha.
    dx, dt : float
        The framework's cell and step, in scaled units.
    n_centers : int, default=2000
        Centres of the multiquadric.
    random_state : int, RandomState or None, default=0
        Seeds the choice of centres.

    Returns
    -------
    Pipeline
        The framework, a :class:`~sklearn.preprocessing.StandardScaler` and a
        :class:`~skgranular.MultiquadricRBFRegressor`, unfitted.

    Examples
    --------
    >>> from skgranular.forecasting.recipe import START, recipe_pipeline
    >>> pipe = recipe_pipeline(START, dx=0.06, dt=0.04)
    >>> type(pipe[0]).__name__, pipe[0].radius, pipe[-1].epsilon
    ('ConservativeStencilTransformer', 2, 10.0)
    """
    check_choice("framework", choice.framework, tuple(FRAMEWORKS))
    cls = FRAMEWORKS[choice.framework]
    kwargs = {"radius": int(choice.radius), "dry_depth": float(choice.dry_depth)}
    if choice.framework == "conservative":
        kwargs["flux_baseline"] = choice.flux_baseline
    return make_pipeline(
        cls(dx=dx, dt=dt, **kwargs),
        StandardScaler(),
        MultiquadricRBFRegressor(
            epsilon=float(choice.epsilon),
            n_centers=int(n_centers),
            alpha=float(choice.alpha),
            random_state=random_state,
        ),
    )


def _prepared(trajs: list[CollapseTrajectory], choice: RecipeChoice) -> list[CollapseTrajectory]:
    """The training data of a choice: denoised, with the rest time it says."""
    out = []
    for traj in trajs:
        ready = smooth_profiles(traj, space=choice.smoothing, time=choice.smoothing)
        if choice.rest_tolerance is None:
            ready.t_rest = None
        else:
            ready.t_rest = stopping_time(ready, choice.rest_tolerance, REST_THRESHOLD)
        out.append(ready)
    return out


def _spacing(trajs: list[CollapseTrajectory], angles=None) -> tuple[float, float]:
    """The coarsest grid spacing and output interval among the trajectories, in the
    units of the friction angles ``angles`` (their own for None)."""
    if angles is not None:
        trajs = [with_friction_angles(t, *angles) for t in trajs]
    dx = max(float(t.dx) for t in trajs)
    dt = max(float(np.max(np.diff(t.t))) for t in trajs)
    return dx, dt


def _forecaster(
    choice: RecipeChoice,
    trajs: list[CollapseTrajectory],
    spacing: tuple[float, float],
    n_centers: int,
    random_state,
    ready: list[CollapseTrajectory] | None = None,
    **params,
) -> CollapseForecaster:
    """A forecaster of ``choice`` fitted on ``trajs`` (raw; prepared here, unless
    ``ready`` holds them prepared, which the members of an average share)."""
    dx, dt = spacing
    if ready is None:
        ready = _prepared(trajs, choice)
    pipe = recipe_pipeline(
        choice, choice.dx_bins * dx, choice.dt_bins * dt, n_centers, random_state
    )
    forecaster = CollapseForecaster(
        pipe,
        start_smoothing=choice.smoothing,
        min_column_cells=choice.min_column_cells,
        friction_angles=choice.friction_angles,
        **params,
    )
    return forecaster.fit(ready)


def runout_error(forecast: CollapseTrajectory, data: CollapseTrajectory) -> float:
    """Relative error of the final runout ``L - l0`` of the front with
    :data:`RUNOUT_SHARE` of the mass behind it (robust to lone grains), forecast
    against data.

    Parameters
    ----------
    forecast : CollapseTrajectory
        The forecast.
    data : CollapseTrajectory
        The trajectory it forecasts; its ``column_width`` is ``l0``.

    Returns
    -------
    float
        ``|runout(forecast) - runout(data)| / runout(data)`` (the divisor at least
        ``data.dx``).

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.recipe import runout_error
    >>> fine = simulate_collapse(column_width=0.5, dx=0.01)
    >>> coarse = simulate_collapse(column_width=0.5, dx=0.02)
    >>> runout_error(fine, fine), bool(0 < runout_error(coarse, fine) < 0.05)
    (0.0, True)
    """
    l0 = data.column_width
    truth = float(mass_fronts(data, RUNOUT_SHARE)[-1]) - l0
    guess = float(mass_fronts(forecast, RUNOUT_SHARE)[-1]) - l0
    return abs(guess - truth) / max(truth, data.dx)


def _width_groups(trajs) -> list[int]:
    """Each trajectory's column, as an index in order of width: widths within
    :data:`REPLICA_WIDTH` of the narrowest of their group are runs of one column.
    Replicas scaled through their own measured h0 (the DEM benchmark's, a repeated
    experiment's) differ in scaled width by that h0's scatter, not by round-off."""
    group = [0] * len(trajs)
    at, first = -1, None
    for k in sorted(range(len(trajs)), key=lambda j: float(trajs[j].column_width)):
        width = float(trajs[k].column_width)
        if first is None or width > first * (1.0 + REPLICA_WIDTH):
            at, first = at + 1, width
        group[k] = at
    return group


def _fold_training(trajs, k) -> list[int]:
    """The columns a fold that leaves out column ``k`` learns from: every column of
    another width (:func:`_width_groups`).  Replicas of ``k``'s width (runs of one
    column with other seeds, or repeats of an experiment) are left out with it, or its
    fold would be forecast by a model fitted on its twin."""
    group = _width_groups(trajs)
    return [j for j in range(len(trajs)) if group[j] != group[k]]


def _distinct_widths(trajs) -> list[float]:
    """The columns' widths, each once (the narrowest of each of :func:`_width_groups`)."""
    group = _width_groups(trajs)
    out = [math.inf] * (max(group) + 1)
    for g, t in zip(group, trajs, strict=True):
        out[g] = min(out[g], float(t.column_width))
    return out


def _fold_run(choice, trajs, k, spacing, n_centers, random_state):
    """The forecaster of ``choice`` fitted on every column of another width than ``k``'s
    (:func:`_fold_training`), and its forecast of column ``k`` (which records its share
    of novel states; no share warns, at 1); ``(None, None, error)`` when the fit or the
    rollout raises.  Warnings are silenced: a left-out column may lie outside the
    others' range, by design."""
    train = [trajs[j] for j in _fold_training(trajs, k)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            forecaster = _forecaster(
                choice,
                train,
                spacing,
                n_centers,
                random_state,
                on_failure="flag",
                extrapolation_share=1.0,
            )
            [forecast] = forecaster.predict([trajs[k]])
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            return None, None, exc
    return forecaster, forecast, None


def _fold(choice, trajs, k, spacing, n_centers, random_state) -> tuple:
    """Eq. 18 error, runout error, one-step error (relative, on its own steps), share of
    novel stencil states and eq. 18 error curve
    (:func:`~skgranular.forecasting.extrapolation.error_curve`) of the column ``k``
    forecast by a model fitted on the others (``inf``, and no curve, for a failed
    rollout or a configuration that cannot be fitted)."""
    left_out = trajs[k]
    forecaster, forecast, error = _fold_run(choice, trajs, k, spacing, n_centers, random_state)
    if error is not None or not forecast.rollout_status.ok:
        return math.inf, math.inf, math.inf, math.inf, None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one_step = forecaster._material_error(left_out, forecaster.pipeline_)
    rmse = data_rmse(forecast, left_out)
    novel = forecast.settings.get(NOVELTY_KEY)
    return (
        rmse,
        runout_error(forecast, left_out),
        math.inf if one_step is None else one_step,
        0.0 if novel is None else float(novel),  # none visited: none novel
        error_curve(forecast, left_out),
    )


def _failure(choice, trajs, k, spacing, n_centers, random_state) -> str:
    """Why the fold of ``choice`` leaving out column ``k`` fails (:func:`_fold` scores it
    ``inf`` in silence): the error of its fit or rollout, or its rollout's status."""
    _, forecast, error = _fold_run(choice, trajs, k, spacing, n_centers, random_state)
    if error is not None:
        return f"{type(error).__name__}: {error}"
    status = forecast.rollout_status
    if status.ok:
        return "its one-step error is not finite."
    return f"its rollout failed at step {status.failed_step}: {status.cause}."


def _score(folds: list[tuple[float, ...]], criterion: str) -> float:
    """The candidate's validation score: the mean over folds of eq. 18, times one plus
    the relative runout error for ``criterion="rmse_runout"``."""
    values = [r if criterion == "rmse" else r * (1.0 + e) for r, e, *_ in folds]
    return float(np.mean(values)) if all(map(math.isfinite, values)) else math.inf


def _without_curves(record: dict) -> dict:
    """A candidate's record without its folds' error curves (the chosen one's set the
    tolerance and are kept with it; every candidate's would swell the record)."""
    return {k: v for k, v in record.items() if k != "fold_error_curve"}


def _key(choice: RecipeChoice) -> tuple:
    return tuple(asdict(choice).values())


def _check_space(space: Mapping[str, Sequence], start: RecipeChoice) -> dict[str, tuple]:
    """The search space as a dict of tuples, every value a valid one for its field (a
    value that cannot be fitted would otherwise score as a failed fold, in silence)."""
    if not isinstance(space, Mapping):
        raise TypeError(
            "search_space must be a mapping of RecipeChoice fields to sequences of values, "
            f"got {type(space).__name__} {space!r}."
        )
    names = {f.name for f in fields(RecipeChoice)}
    out = {}
    for name, values in space.items():
        check_choice("search_space key", name, tuple(sorted(names)))
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise TypeError(
                f"search_space[{name!r}] must be a sequence of values (a tuple or a list), "
                f"got {type(values).__name__} {values!r}."
            )
        values = tuple(values)
        if not values:
            raise ValueError(f"search_space[{name!r}] must hold at least one value, got none.")
        for value in values:
            _check_choice_fields(replace(start, **{name: value}), f"search_space[{name!r}]")
        out[name] = values
    return out


def _check_choice_fields(choice: RecipeChoice, where: str) -> None:
    """A ValueError or TypeError starting with ``where`` unless every field of ``choice``
    is one its pipeline and forecaster accept."""
    try:
        for name in ("dx_bins", "dt_bins", "radius", "dry_depth", "epsilon", "alpha"):
            check_not_bool(name, getattr(choice, name))  # recipe_pipeline would convert "3"
        pipe = recipe_pipeline(choice, 1.0, 1.0)
        pipe[0]._check_params()
        pipe[-1]._check_params()
        check_choice("flux_baseline", choice.flux_baseline, tuple(FLUX_BASELINES))
        check_real(choice.dx_bins, "dx_bins")
        check_real(choice.dt_bins, "dt_bins")
        if choice.rest_tolerance is not None:
            check_real(choice.rest_tolerance, "rest_tolerance")
        CollapseForecaster(
            pipe,
            start_smoothing=choice.smoothing,
            min_column_cells=choice.min_column_cells,
            friction_angles=choice.friction_angles,
        )._check_params()
    except (TypeError, ValueError) as exc:
        message = str(exc).replace("start_smoothing", "smoothing")
        raise type(exc)(f"{where}: {message}") from None


class _Search:
    """The coordinate descent, its scored candidates kept across searches: a candidate
    is keyed by its choice and the columns left out."""

    def __init__(self, trajs, criterion, n_centers, random_state, n_jobs, progress, start):
        self.trajs, self.criterion = trajs, criterion
        self.n_centers, self.random_state, self.n_jobs = n_centers, random_state, n_jobs
        self.progress, self.start = progress, start
        self.results: dict[tuple, dict] = {}

    def evaluate(self, choice, left_out, spacing, among, label: str = "") -> float:
        key = (_key(choice), tuple(left_out), tuple(among))
        if key not in self.results:
            t1 = time.perf_counter()
            pool = [self.trajs[k] for k in among]
            folds = Parallel(n_jobs=self.n_jobs)(
                delayed(_fold)(
                    choice, pool, among.index(k), spacing(choice), self.n_centers,
                    self.random_state,
                )
                for k in left_out
            )  # fmt: skip
            rmse = [float(fold[0]) for fold in folds]
            self.results[key] = {
                "choice": asdict(choice),
                "score": _score(folds, self.criterion),
                "validation_rmse": float(np.mean(rmse)),
                "fold_rmse": rmse,
                "fold_runout_error": [float(fold[1]) for fold in folds],
                "fold_one_step_error": [float(fold[2]) for fold in folds],
                "fold_novel_share": [float(fold[3]) for fold in folds],
                "fold_error_curve": [fold[4] for fold in folds],
                "seconds": time.perf_counter() - t1,
            }
            again = ""
        else:
            again = " (scored before)"
        differs = {k: v for k, v in asdict(choice).items() if v != asdict(self.start)[k]}
        tried = ", ".join(f"{k}={v}" for k, v in differs.items()) or "the start"
        score = self.results[key]["score"]
        self.progress.update(what=f"{label}{tried}: score {score:.4f}{again}")
        return self.results[key]["score"]

    def run(self, start, coordinates, left_out, spacing, n_rounds, among=None, label=""):
        """The best choice from ``start`` and its score, leaving out ``left_out`` (indices
        into the trajectories) of the columns ``among`` (all by default); ``label`` starts
        each candidate's line of progress."""
        among = tuple(range(len(self.trajs))) if among is None else tuple(among)
        per_round = sum(len(values) for _, values in coordinates)
        best = start
        best_score = self.evaluate(best, left_out, spacing, among, label)
        for round_ in range(n_rounds):
            if round_:
                self.progress.extend(per_round)
            changed = False
            for names, values in coordinates:
                for value in values:
                    candidate = replace(best, **dict(zip(names, value, strict=True)))
                    score = self.evaluate(candidate, left_out, spacing, among, label)
                    if score < best_score * (1.0 - TIE):
                        best, best_score, changed = candidate, score, True
            if not changed:
                break
        return best, best_score


def _set_material_tolerance(forecasters, trajs, fold_errors) -> list[float | None]:
    """Set the fitted forecasters' ``material_tolerance`` to :data:`MATERIAL_FACTOR` times
    the largest one-step error of the chosen candidate on a left-out column, or of a
    forecaster itself on one of its training columns when that is larger (fitted on all
    the columns with the same centres, it may fit each less closely than a fold fitted
    its fewer rows: its training material would then warn); none when a left-out
    column's error is not finite.  ``forecasters``: one, or the members of an average,
    which share the tolerance.  Returns the errors on the training columns (the largest
    over the members)."""
    own = [_largest([f._material_error(t, f.pipeline_) for f in forecasters]) for t in trajs]
    tolerance = None
    if all(map(math.isfinite, fold_errors)):
        finite = [e for e in own if e is not None and math.isfinite(e)]
        tolerance = MATERIAL_FACTOR * max([*fold_errors, *finite])
    for forecaster in forecasters:
        forecaster.set_params(material_tolerance=tolerance)
    return own


def _largest(values: list) -> float | None:
    """The largest of values (None: unknown), None when every one is."""
    known = [float(v) for v in values if v is not None]
    return max(known) if known else None


def _own_forecasts(forecaster, trajs) -> list:
    """The forecaster's forecasts of its training columns, their warnings silenced (None
    for a column narrower than one of its cells, which it cannot forecast: a two-grid
    recipe forecasts it on its second grid)."""
    own = []
    for t in trajs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                [forecast] = forecaster.predict([t], on_failure="flag")
            except UnresolvedColumnError:
                own.append(None)
                continue
        own.append(forecast)
    return own


def _error_tolerance(curves, fold_columns, counted, n_points: int = 48):
    """:data:`ERROR_FACTOR` times the largest eq. 18 error of the forecasts of the columns
    the folds left out (each by the model fitted on the others), compared up to each
    time: a curve ``(times, tolerances)`` for ``error_tolerance``.  ``curves``: each
    fold's :func:`~skgranular.forecasting.extrapolation.error_curve` (a fold per index
    of ``fold_columns``), of which those of the columns ``counted`` count (those the
    part forecasts: a two-grid model's wide part leaves the narrowest to the other;
    every fold when none is counted); a fold's error beyond its curve's last time is its
    whole record's.  None when a counted fold failed.  The folds alone: they are the
    forecasts the recipe validated (a model's forecast of a column it was fitted on is
    no measure of its error on another; the widest and narrowest training columns, which
    no fold left out, may then warn)."""
    mine = [c for c, k in zip(curves, fold_columns, strict=True) if k in counted] or curves
    if not mine or any(c is None or not all(map(math.isfinite, c[1])) for c in mine):
        return None
    times = np.unique(np.concatenate([np.asarray(c[0], dtype=float) for c in mine]))
    if times.size > n_points:
        times = np.unique(np.quantile(times, np.linspace(0.0, 1.0, n_points)))
    worst = np.max([np.interp(times, c[0], c[1]) for c in mine], axis=0)
    # a fold forecast without error (a model of exact data) would make any error warn,
    # and a zero tolerance is none: the least positive one instead
    worst = np.maximum(ERROR_FACTOR * worst, np.finfo(float).tiny)
    return tuple(float(t) for t in times), tuple(float(e) for e in worst)


def _set_extrapolation_share(forecasters, trajs, fold_shares, own_forecasts) -> list[float | None]:
    """Set each fitted forecaster's ``extrapolation_share`` to :data:`NOVELTY_FACTOR` times
    the largest share of novel states in its forecasts of the columns its folds left out
    (each by its model fitted on the others), or in its own forecasts of its training
    columns when that is larger (a rollout drifts off the states of its one-step rows
    even on them, the more the less accurate the model: at the default share such a
    model warned on every column it was trained on); never below the default, nor above
    :data:`NOVELTY_CEILING`.  ``forecasters``: one, or the members of an average, each
    with its own folds' shares (``fold_shares``: one list per forecaster), so that each
    warns by what it did on its own folds and columns.  Returns the shares of the
    training columns' forecasts (the largest over the members; None for a column
    narrower than one of the model's cells, which it cannot forecast: a two-grid recipe
    forecasts it on its second grid)."""
    default = CollapseForecaster().extrapolation_share
    own_by_member = []
    for forecaster, folds, forecasts in zip(forecasters, fold_shares, own_forecasts, strict=True):
        own = [None if f is None else f.settings.get(NOVELTY_KEY) for f in forecasts]
        shares = [s for s in (*folds, *own) if s is not None and math.isfinite(s)]
        share = min(NOVELTY_CEILING, max(default, NOVELTY_FACTOR * max(shares, default=0.0)))
        forecaster.set_params(extrapolation_share=share)
        own_by_member.append(own)
    return [_largest(list(column)) for column in zip(*own_by_member, strict=True)]


def _fit_members(choice, trajs, spacing, n_centers, seeds, folds: dict, counted=None):
    """The members of one part (one per seed) fitted on one prepared copy of ``trajs``,
    which they share, each kind of their fits' warnings raised once; their material
    tolerance, extrapolation shares and error tolerance set from ``folds``: the columns
    its folds left out (``"columns"``, indices into ``trajs``), their one-step errors
    (``"one_step"``) and eq. 18 error curves (``"curves"``, of the search's model or of
    an average's mean), and per member their shares of novel states (``"novelty"``);
    ``counted``: the columns the part forecasts (every one by default).  Returns the
    members and their training columns' one-step errors, novel shares and the first
    member's eq. 18 errors."""
    ready = _prepared(trajs, choice)
    members = fit_alike(
        [lambda s=s: _forecaster(choice, trajs, spacing, n_centers, s, ready=ready) for s in seeds]
    )
    own_error = _set_material_tolerance(members, trajs, folds["one_step"])
    own = [_own_forecasts(member, trajs) for member in members]
    own_novelty = _set_extrapolation_share(members, trajs, folds["novelty"], own)
    # an average's members share the tolerance of its mean, which it checks itself
    counted = set(range(len(trajs)) if counted is None else counted)
    tolerance = _error_tolerance(folds["curves"], folds["columns"], counted)
    for member in members:
        member.set_params(error_tolerance=tolerance)
    own_rmse = [
        None if f is None or not f.rollout_status.ok else data_rmse(f, t)
        for f, t in zip(own[0], trajs, strict=True)
    ]
    return members, own_error, own_novelty, own_rmse


def _member_folds(chosen: dict, averaging, part: int, columns, n_members: int) -> dict:
    """What :func:`_fit_members` sets its members' checks from: the folds of the search's
    model (``chosen``) or, for an average, each member's own (``averaging``'s ``part``),
    which left out ``columns``."""
    folds = {
        "columns": list(columns),
        "one_step": chosen["fold_one_step_error"],
        "novelty": [chosen["fold_novel_share"]],
        "curves": chosen["fold_error_curve"],
    }
    if n_members > 1:
        folds["novelty"] = averaging["member_fold_novel_share"][part]
        folds["curves"] = averaging["mean_fold_error_curve"][part]
    return folds


def _averaged(models: list, seeds: list):
    """The model the recipe returns: the one model, or the average of the members."""
    if len(models) == 1:
        return models[0]
    model = AveragedForecaster(clone(models[0]), n_members=len(models))
    return model._with_members(models, [{"random_state": s} for s in seeds], "configurations")


def _member_seeds(random_state, n_members: int) -> list:
    """The seeds of an average's members: ``random_state`` itself (the single model's),
    then integers drawn from it."""
    if n_members == 1:
        return [random_state]
    base = (
        int(random_state)
        if isinstance(random_state, numbers.Integral)
        else int(check_random_state(random_state).randint(np.iinfo(np.int32).max))
    )
    rng = np.random.RandomState(base)
    draws = rng.randint(np.iinfo(np.int32).max, size=n_members - 1)
    return [random_state, *(int(v) for v in draws)]


def _fold_forecast(choice, trajs, k, spacing, n_centers, random_state):
    """The forecast of column ``k`` by the model of ``choice`` fitted on the others, None
    when the fit or the rollout fails."""
    _, forecast, error = _fold_run(choice, trajs, k, spacing, n_centers, random_state)
    return None if error is not None or not forecast.rollout_status.ok else forecast


def _averaging(parts, seeds, n_centers, criterion, n_jobs) -> dict:
    """Score the mean of the members' fold forecasts against the members' own.

    ``parts`` lists ``(choice, columns, left out, spacing)``: the main choice on its
    folds and, with a second grid, the second grid's on its own.  Each left-out column
    is forecast by one model per seed fitted on the others; a member's score is the
    criterion over every fold (infinite when it fails one), the mean's the criterion of
    the mean forecast (of the members that did not fail)."""
    jobs = [
        (part, choice, pool, k, spacing, seed)
        for part, (choice, pool, left_out, spacing) in enumerate(parts)
        for k in left_out
        for seed in seeds
    ]
    forecasts = Parallel(n_jobs=n_jobs)(
        delayed(_fold_forecast)(choice, pool, k, spacing, n_centers, seed)
        for _, choice, pool, k, spacing, seed in jobs
    )
    n = len(seeds)
    member_folds: list[list] = [[] for _ in seeds]
    # per part, per member, the share of novel states in each of its fold forecasts
    novel: list[list[list]] = [[[] for _ in seeds] for _ in parts]
    # per part, the eq. 18 error curve of the mean forecast of each of its folds
    mean_curves: list[list] = [[] for _ in parts]
    mean_folds = []
    for at in range(0, len(jobs), n):
        part, _, pool, k, _, _ = jobs[at]
        runs = forecasts[at : at + n]
        for m, run in enumerate(runs):
            share = None if run is None else run.settings.get(NOVELTY_KEY)
            novel[part][m].append(math.inf if run is None else float(share or 0.0))
            member_folds[m].append(
                (math.inf, math.inf)
                if run is None
                else (data_rmse(run, pool[k]), runout_error(run, pool[k]))
            )
        ok = [run for run in runs if run is not None]
        mean_folds.append(
            (math.inf, math.inf)
            if not ok
            else (
                data_rmse(mean := mean_forecast(ok), pool[k]),
                runout_error(mean, pool[k]),
            )
        )
        mean_curves[part].append(error_curve(mean, pool[k]) if ok else None)
    member_scores = [_score(folds, criterion) for folds in member_folds]
    score = _score(mean_folds, criterion)
    members_score = float(np.mean(member_scores))
    return {
        "n_members": n,
        "score": score,
        "members_score": members_score,
        "member_scores": member_scores,
        "fold_rmse": [float(r) for r, _ in mean_folds],
        "fold_runout_error": [float(e) for _, e in mean_folds],
        "member_fold_novel_share": novel,
        "mean_fold_error_curve": mean_curves,
        "used": bool(score < members_score * (1.0 - TIE)),
    }


def _narrow_columns(trajs, widths, narrow_grid) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
    """The columns of the second grid (the three narrowest, each with its replicas) and
    those of them its search leaves out (the narrower two), or None when ``narrow_grid``
    asks for none or cannot have one: fewer than five columns or four widths, or narrow
    columns whose coarsest spacing is more than :data:`NARROW_SPACING` of every
    column's (the same grid, on fewer columns)."""
    if narrow_grid is False:
        return None
    # by column (:func:`_width_groups`): a column's replicas go together
    group = _width_groups(trajs)
    among = tuple(k for k in range(len(trajs)) if group[k] < 3)
    scored = tuple(k for k in range(len(trajs)) if group[k] < 2)
    why = None
    if len(widths) < 5 or max(group) < 3:
        why = f"at least five columns, of four widths or more; the widths are {sorted(widths)}"
    else:
        fine, coarse = _spacing([trajs[k] for k in among])[0], _spacing(trajs)[0]
        if fine > NARROW_SPACING * coarse:
            why = (
                f"the three narrowest columns on finer bins than the others (at most "
                f"{NARROW_SPACING:g} of the coarsest spacing, {coarse:.4g}); theirs is "
                f"{fine:.4g}, so a second grid would be the same grid on fewer columns"
            )
    if why is not None and narrow_grid is True:
        raise ValueError(f"narrow_grid=True needs {why}.")
    return (among, scored) if why is None else None


def _material_of(traj: CollapseTrajectory) -> str | None:
    """The material a trajectory names (the DEM benchmark's columns and runs do), if any."""
    name = traj.settings.get("material")
    if name is None and isinstance(traj.settings.get("dem"), Mapping):
        name = traj.settings["dem"].get("material")
    return name if isinstance(name, str) else None


def _warn_unlike(trajs: list[CollapseTrajectory]) -> None:
    """Warn when the trajectories name different materials, or record physical columns
    scaled with different friction angles or ``g`` (eq. 3 in other units): the recipe
    learns one material in one set of units from them all, and its material tolerance,
    set from their folds, then accepts any of them."""
    materials: dict[str, list[int]] = {}
    units: dict[tuple, list[int]] = {}
    for k, traj in enumerate(trajs):
        name = _material_of(traj)
        if name is not None:
            materials.setdefault(name, []).append(k)
        column = physical_column_of(traj)
        if column is not None:
            key = (column.internal_friction_angle, column.basal_friction_angle, column.g)
            units.setdefault(key, []).append(k)
    if len(materials) > 1:
        named = "; ".join(f"{name!r}: trajectories {ks}" for name, ks in materials.items())
        warn(
            f"trajectories name {len(materials)} materials ({named}): the recipe learns one "
            "material from them all, and the fitted forecaster will not tell them apart "
            "(its material_tolerance is set from their folds); fit one material at a time.",
            UserWarning,
        )
    if len(units) > 1:
        named = "; ".join(
            f"phi={phi:g}, delta={delta:g}, g={g:g}: trajectories {ks}"
            for (phi, delta, g), ks in units.items()
        )
        warn(
            f"trajectories are scaled with {len(units)} sets of friction angles and g "
            f"({named}): their scaled units (eq. 3) differ, and the recipe learns from them "
            "as they are where it does not choose angles of its own; load them with the "
            "same angles.",
            UserWarning,
        )


def _duplicates(trajs: list[CollapseTrajectory]) -> list[tuple[int, int]]:
    """The pairs of indices of trajectories with the same times, positions and profiles."""
    return [
        (j, k)
        for k, b in enumerate(trajs)
        for j, a in enumerate(trajs[:k])
        if all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ("t", "x", "h", "u"))
    ]


def fit_recipe(
    trajectories: Sequence[CollapseTrajectory],
    *,
    start: RecipeChoice = START,
    search_space: Mapping[str, Sequence] | None = None,
    n_rounds: int = 2,
    folds: str = "interior",
    criterion: str = "rmse_runout",
    calibrate: bool | str = "auto",
    n_centers: int = 2000,
    random_state: int | np.random.RandomState | None = 0,
    narrow_grid: bool | str = "auto",
    n_members: int = 8,
    n_jobs: int | None = None,
    verbose: int = 0,
) -> CollapseForecaster | TwoGridForecaster | AveragedForecaster:
    """Fit a forecaster to trajectories, every choice made by leave-one-column-out.

    Parameters
    ----------
    trajectories : sequence of CollapseTrajectory
        At least three columns, in the scaled units of eq. 3 (each through its own h0,
        as :func:`~skgranular.load_profiles` and the DEM loaders scale them), of at
        least three widths.  Replicas of a column (runs of one width) are welcome: a
        fold leaves out every run of the width it scores, and the final model learns
        from them all.  Runs whose scaled widths lie within :data:`REPLICA_WIDTH` (5 %)
        of each other count as one width: replicas scaled through their own measured h0
        (the DEM benchmark's ``column.replicas``) differ by its scatter.  They are the
        only data any choice sees.
    start : RecipeChoice, default=START
        Where the coordinate descent starts.
    search_space : mapping of str to sequence, optional
        The values each :class:`RecipeChoice` field may take, searched in the mapping's
        order; :data:`SEARCH_SPACE` by default.  A field not named keeps ``start``'s value.
    n_rounds : int, default=2
        Most passes over the parameters; the search stops after a pass that changes
        nothing.  A candidate replaces the best only when it scores lower by more than
        :data:`TIE` (a millionth): round-off ties keep the earlier choice.
    folds : {"interior", "all"}, default="interior"
        Which columns are left out in turn: those whose width lies strictly inside the
        others' range, or every one.  The forecaster warns outside its training range;
        leaving out the narrowest or the widest column scores an extrapolation.
    criterion : {"rmse_runout", "rmse"}, default="rmse_runout"
        A candidate's score: the mean over the folds of eq. 18 times one plus the
        relative error of the runout (:func:`runout_error`), or of eq. 18 alone.  Eq. 18
        is blind to a thin layer running on past the deposit, which the runout sees.
    calibrate : bool or "auto", default="auto"
        Fit the solver's friction angles to the trajectories first
        (:func:`~skgranular.forecasting.calibration.calibrate_friction_angles`; they must
        record their physical column) and let the search try learning in their units
        (``friction_angles``, searched jointly with the flux baseline), where correcting the
        solver's step corrects the calibrated solver: a hybrid.  The calibration sees
        every column, the left-out ones of the folds included.  ``"auto"``: when every
        trajectory records its physical column (DEM data, CSVs in metres); the folds
        still choose whether the angles are used.  On the three DEM benchmark materials
        the widened search scored at or below the narrower one on the training folds
        (:doc:`/dem`).
    n_centers : int, default=2000
        Centres of the multiquadric (all rows when there are fewer).
    random_state : int, RandomState or None, default=0
        Seeds the choice of centres.
    narrow_grid : bool or "auto", default="auto"
        Try a second grid for the narrowest columns: a search of its own, from the
        chosen configuration (its angles kept), on the three narrowest columns alone,
        whose cell is then a multiple of *their* coarsest spacing (finer, in the scaled
        units, than the wide columns').  Its folds leave out the two narrowest in turn,
        each forecast by the other two; the main choice is scored on the same two
        columns (each forecast by all the others), and the second grid is used when it
        scores lower (by more than :data:`TIE`).  The recipe then returns a
        :class:`~skgranular.forecasting.regimes.TwoGridForecaster` whose narrow part
        forecasts the columns at most as wide as the wider of the two (where it was
        shown the better; between that one and the widest of the three only the main
        choice was validated).  ``"auto"``: tried when there are at least five columns
        and the three narrowest are recorded on bins at most :data:`NARROW_SPACING` of
        the coarsest (in the scaled units; columns all on one grid, as a solver's runs
        are, have no finer grid to offer); True: the same, and an error when it cannot
        be tried; False: one grid.
    n_members : int, default=8
        After the search, models of the chosen configuration that differ only in their
        centres (``random_state`` and integers drawn from it) forecast each left-out
        column, and the mean of their forecasts is scored against the members' own
        scores (their mean: the first member is the model the search scored, for an
        integer ``random_state``, and the search's choice flatters its score).  Where
        the mean scores lower (by more than :data:`TIE`), the recipe returns an
        :class:`~skgranular.forecasting.averaging.AveragedForecaster` of that many members,
        each fitted on every trajectory; else the single model.  On the DEM benchmark
        the members' runouts of one held-out column spanned 17-41 % of the DEM's
        (:doc:`/dem`).  1: the single model, as before.
    n_jobs : int or None, default=None
        Folds run in parallel through joblib.
    verbose : int, default=0
        Above 0, each candidate is counted on standard error as it is scored, with its
        score and an estimate of the time left: a bar on a terminal, a line per
        candidate elsewhere (:mod:`skgranular._progress`).  The total is the most
        candidates a round can take; a later round is added as it starts.

    Returns
    -------
    CollapseForecaster, TwoGridForecaster or AveragedForecaster
        Fitted on every trajectory with the chosen configuration (a
        :class:`~skgranular.forecasting.regimes.TwoGridForecaster` when the second grid
        was chosen, whose ``wide_`` part is that forecaster; an
        :class:`~skgranular.forecasting.averaging.AveragedForecaster` of such models
        when the folds chose the mean of ``n_members``, its ``"averaging"`` entry in
        ``recipe_`` the scores: the mean's ``"score"``, the ``"member_scores"``, their
        mean ``"members_score"`` and whether it was ``"used"``; None with one member).
        Its ``recipe_`` dict holds the ``"choice"`` (a dict of :class:`RecipeChoice`
        fields), the chosen candidate's ``"score"``, its ``"validation_rmse"`` (the mean of
        eq. 18 over the folds), ``"fold_rmse"`` and ``"fold_runout_error"`` (one per column
        of ``"left_out"``, indices into ``trajectories``), every ``"candidates"`` entry
        (choice, score, mean error, folds, seconds), the ``"criterion"`` and ``"folds"``
        used, the training columns' widths, ``"narrow"`` (the second grid's search: its
        ``"columns"``, ``"choice"``, ``"score"`` against the main choice's ``"wide_score"``
        on the same column, whether it is ``"used"`` and its ``"candidates"``, and when used
        its part's ``"training_novel_share"`` and ``"extrapolation_share"``; None when not
        tried) and ``"seconds"``, the search's wall time. The chosen candidate's
        ``"fold_one_step_error"`` and ``"fold_novel_share"`` (the share of novel stencil
        states in each fold's forecast), and the fitted model's
        ``"training_one_step_error"`` and ``"training_novel_share"`` on its training
        columns, set its ``material_tolerance`` and its ``"extrapolation_share"``.  The
        members of an average share the tolerance (the largest over them) and each has
        the share of its own folds and training columns (``"extrapolation_shares"``, the
        first member's being ``"extrapolation_share"``; per member and part, the folds'
        shares are ``recipe_["averaging"]["member_fold_novel_share"]``).  The folds'
        ``"fold_error_curve"`` (each fold's eq. 18 error compared up to each time,
        :func:`~skgranular.forecasting.extrapolation.error_curve`) set its
        ``error_tolerance`` curve (``"error_tolerance"``; for an average, the curves of
        the mean forecasts, ``recipe_["averaging"]["mean_fold_error_curve"]`` per part,
        which its members share: the average checks its mean); ``"training_rmse"`` is
        the first member's error on each training column, for reference (it sets
        nothing).

    Raises
    ------
    ValueError
        For fewer than three trajectories, the same profiles given twice, an unknown
        field in ``search_space``, or when every candidate fails a fold.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.recipe import fit_recipe
    >>> runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.02)
    ...         for w in (0.3, 0.5, 0.8)]
    >>> forecaster = fit_recipe(runs, search_space={"epsilon": (3.0, 30.0)},
    ...                         n_centers=300, n_rounds=1)
    >>> forecaster.recipe_["choice"]["epsilon"] in (3.0, 30.0)
    True
    >>> len(forecaster.recipe_["candidates"])   # the start, epsilon=10, and the two
    3
    """
    trajs = as_trajectory_list(trajectories)
    if len(trajs) < 3:
        raise ValueError(
            f"trajectories must hold at least three columns for leave-one-column-out "
            f"validation, got {len(trajs)}."
        )
    if not isinstance(start, RecipeChoice):
        raise TypeError(f"start must be a RecipeChoice, got {type(start).__name__}.")
    _check_choice_fields(start, "start")
    space = _check_space(SEARCH_SPACE if search_space is None else search_space, start)
    check_real(n_centers, "n_centers", min_val=1, include_min=True, integral=True)
    check_seed("random_state", random_state)
    check_not_bool("verbose", verbose)
    if not isinstance(verbose, numbers.Integral):
        raise TypeError(f"verbose must be an integer, got {type(verbose).__name__} {verbose!r}.")
    if n_jobs is not None and (
        isinstance(n_jobs, (bool, np.bool_)) or not isinstance(n_jobs, numbers.Integral)
    ):
        raise TypeError(
            f"n_jobs must be None or an integer, got {type(n_jobs).__name__} {n_jobs!r}."
        )
    if isinstance(n_rounds, bool) or not isinstance(n_rounds, numbers.Integral) or n_rounds < 1:
        raise ValueError(f"n_rounds must be a positive integer, got {n_rounds!r}.")
    if (
        isinstance(n_members, bool)
        or not isinstance(n_members, numbers.Integral)
        or not 1 <= n_members <= MAX_AVERAGED
    ):
        raise ValueError(
            f"n_members must be an integer from 1 to {MAX_AVERAGED}, got {n_members!r}."
        )
    check_choice("folds", folds, ("interior", "all"))
    check_choice("criterion", criterion, ("rmse_runout", "rmse"))
    distinct = _distinct_widths(trajs)
    if len(distinct) < 3:
        raise ValueError(
            "trajectories must hold columns of at least three widths for leave-one-column-"
            "out validation (the replicas of a width, the columns within "
            f"{REPLICA_WIDTH:.0%} of it, are left out together), got widths {distinct}."
        )
    widths = [float(t.column_width) for t in trajs]
    # interior: the columns whose width (with its replicas', :func:`_width_groups`) lies
    # strictly inside the other columns' range
    group = _width_groups(trajs)
    left_out = [k for k in range(len(trajs)) if folds == "all" or 0 < group[k] < max(group)]
    # three widths or more (checked above): the middle one lies inside the others' range
    for j, k in _duplicates(trajs):
        # a column given twice is left out with its twin in the training columns: its
        # fold forecasts data the model was fitted on, and flatters the candidates
        raise ValueError(
            f"trajectories[{j}] and trajectories[{k}] are the same profiles: each column's "
            "fold would be forecast by a model trained on its copy; give every column once."
        )
    _warn_unlike(trajs)
    t0 = time.perf_counter()
    calibration = None
    if not (narrow_grid is True or narrow_grid is False or narrow_grid == "auto"):
        raise ValueError(f"narrow_grid must be True, False or 'auto', got {narrow_grid!r}.")
    narrow = _narrow_columns(trajs, widths, narrow_grid)
    if not (calibrate is True or calibrate is False or calibrate == "auto"):
        raise ValueError(f"calibrate must be True, False or 'auto', got {calibrate!r}.")
    if calibrate == "auto":
        calibrate = all(physical_column_of(t) is not None for t in trajs)
    if calibrate:
        calibration = calibrate_friction_angles(trajs)
        angles = (calibration.internal_friction_angle, calibration.basal_friction_angle)
        space.pop("friction_angles", None)
    # the search's coordinates: one field each, but the angles go with the flux baseline,
    # with whose solver step they interact (with a flux blind to the units the two
    # angles tie, and tried one after the other a tie would decide)
    coordinates = [((name,), tuple((v,) for v in values)) for name, values in space.items()]
    if calibrate:
        angles_tried = (start.friction_angles, angles)
        names = [names for names, _ in coordinates]
        if ("flux_baseline",) in names:
            at = names.index(("flux_baseline",))
            coordinates[at] = (
                ("flux_baseline", "friction_angles"),
                tuple((f, a) for f in space["flux_baseline"] for a in angles_tried),
            )
        else:
            coordinates.insert(0, (("friction_angles",), tuple((a,) for a in angles_tried)))
    spacings: dict = {}

    def spacing_of(choice: RecipeChoice, among: tuple[int, ...] = tuple(range(len(trajs)))):
        key = (choice.friction_angles, among)
        if key not in spacings:
            spacings[key] = _spacing([trajs[k] for k in among], choice.friction_angles)
        return spacings[key]

    per_round = sum(len(values) for _, values in coordinates)
    with Progress(1 + per_round, "recipe", verbose=verbose, unit="candidate") as progress:
        search = _Search(trajs, criterion, n_centers, random_state, n_jobs, progress, start)
        best, best_score = search.run(start, coordinates, left_out, spacing_of, n_rounds)
        if not math.isfinite(best_score):
            k = left_out[0]
            why = _failure(best, trajs, k, spacing_of(best), n_centers, random_state)
            a = trajs[k].aspect_ratio
            column = ("" if a is None else f"A = {a:.4g}, ") + f"L = {trajs[k].column_width:.4g}"
            raise ValueError(
                "every candidate of the recipe failed a leave-one-column-out rollout; see "
                "search_space, or the trajectories' units.  The start's fold leaving out "
                f"trajectories[{k}] ({column}) failed: {why}"
            )
        everyone = tuple(range(len(trajs)))
        chosen = search.results[(_key(best), tuple(left_out), everyone)]
        narrow_search = None
        if narrow is not None:
            # the second grid: the narrowest columns alone, on their own (finer) spacing,
            # from the wide choice, its angles kept; scored on the two narrowest (each
            # forecast by the other two), and the wide choice scored on the same two
            among, scored = narrow
            narrow_coordinates = [c for c in coordinates if "friction_angles" not in c[0]]
            progress.extend(2 + sum(len(values) for _, values in narrow_coordinates))
            n_best, n_score = search.run(
                best,
                narrow_coordinates,
                list(scored),
                lambda choice: spacing_of(choice, among),
                n_rounds,
                among=among,
                label="second grid: ",
            )
            wide_score = search.evaluate(
                best, list(scored), spacing_of, everyone, "second grid's columns, main choice: "
            )
            narrow_search = {
                "columns": list(among),
                "left_out": list(scored),
                "choice": asdict(n_best),
                "score": n_score,
                "wide_score": wide_score,
                "wide_folds": search.results[(_key(best), scored, everyone)],
                "used": bool(n_score < wide_score * (1.0 - TIE)),
                "candidates": [
                    _without_curves(r)
                    for (_, _, pool), r in search.results.items()
                    if pool == among
                ],
                "grid_spacing": spacing_of(n_best, among)[0],
                "output_interval": spacing_of(n_best, among)[1],
            }
        seeds = _member_seeds(random_state, n_members)
        averaging = None
        if n_members > 1:
            # the mean of models that differ in their centres against those models, on
            # the folds of the parts the recipe returns
            parts = [(best, trajs, left_out, spacing_of(best))]
            if narrow_search is not None and narrow_search["used"]:
                among, scored = narrow
                n_choice = RecipeChoice(**narrow_search["choice"])
                pool, spacing = [trajs[k] for k in among], spacing_of(n_choice, among)
                parts.append((n_choice, pool, [among.index(k) for k in scored], spacing))
            progress.extend(1)
            averaging = _averaging(parts, seeds, n_centers, criterion, n_jobs)
            progress.update(
                what=f"the mean of {n_members} members: score {averaging['score']:.4f} "
                f"against the members' {averaging['members_score']:.4f}"
            )
            if not averaging["used"]:
                seeds = seeds[:1]
    two_grid = narrow_search is not None and narrow_search["used"]
    forecasters, own_error, own_novelty, own_rmse = _fit_members(
        best, trajs, spacing_of(best), n_centers, seeds,
        _member_folds(chosen, averaging, 0, left_out, len(seeds)),
        # a two-grid model's wide part forecasts none of the columns the narrow one scored
        counted=[k for k in everyone if not two_grid or k not in narrow[1]],
    )  # fmt: skip
    forecaster = forecasters[0]
    forecaster.recipe_ = {
        "choice": asdict(best),
        "criterion": criterion,
        "folds": folds,
        "score": best_score,
        "validation_rmse": chosen["validation_rmse"],
        "fold_rmse": chosen["fold_rmse"],
        "fold_runout_error": chosen["fold_runout_error"],
        "fold_one_step_error": chosen["fold_one_step_error"],
        "training_one_step_error": own_error,
        "fold_novel_share": chosen["fold_novel_share"],
        "training_novel_share": own_novelty,
        "extrapolation_share": forecaster.extrapolation_share,
        "extrapolation_shares": [f.extrapolation_share for f in forecasters],
        "training_rmse": own_rmse,
        "error_tolerance": forecaster.error_tolerance,
        "error_tolerances": [f.error_tolerance for f in forecasters],
        "fold_error_curve": chosen["fold_error_curve"],
        "candidates": [
            _without_curves(r)
            for (_, where, pool), r in search.results.items()
            if where == tuple(left_out) and pool == everyone
        ],
        "calibration": None if calibration is None else asdict(calibration),
        "column_widths": widths,
        "left_out": left_out,
        "grid_spacing": spacing_of(best)[0],
        "output_interval": spacing_of(best)[1],
        "narrow": narrow_search,
        "averaging": averaging,
        "seconds": time.perf_counter() - t0,
    }
    if narrow_search is None or not narrow_search["used"]:
        model = _averaged(forecasters, seeds)
        forecaster.recipe_["seconds"] = time.perf_counter() - t0
        model.recipe_ = forecaster.recipe_
        return model
    among, scored = narrow
    n_choice = RecipeChoice(**narrow_search["choice"])
    n_chosen = search.results[(_key(n_choice), scored, among)]
    narrow_folds = [among.index(k) for k in scored]
    narrow_forecasters, _, own_novelty, own_rmse = _fit_members(
        n_choice, [trajs[k] for k in among], spacing_of(n_choice, among), n_centers, seeds,
        _member_folds(n_chosen, averaging, 1, narrow_folds, len(seeds)),
    )  # fmt: skip
    narrow_search["training_novel_share"] = own_novelty
    narrow_search["training_rmse"] = own_rmse
    narrow_search["error_tolerance"] = narrow_forecasters[0].error_tolerance
    narrow_search["error_tolerances"] = [f.error_tolerance for f in narrow_forecasters]
    narrow_search["extrapolation_share"] = narrow_forecasters[0].extrapolation_share
    narrow_search["extrapolation_shares"] = [f.extrapolation_share for f in narrow_forecasters]
    # the narrow part forecasts the columns at most as wide as the one it was shown to
    # forecast better; between that one and the widest of its training columns the wide
    # part was validated (on its own folds) and the narrow one was not
    models = [
        TwoGridForecaster(
            clone(wide),
            clone(thin),
            narrow_width=max(model_width(wide, trajs[k]) for k in scored),
            narrow_training_width=max(model_width(wide, trajs[k]) for k in among),
        )._with_parts(wide, thin, among, "configurations")
        for wide, thin in zip(forecasters, narrow_forecasters, strict=True)
    ]
    model = _averaged(models, seeds)
    forecaster.recipe_["seconds"] = time.perf_counter() - t0
    model.recipe_ = forecaster.recipe_
    return model
