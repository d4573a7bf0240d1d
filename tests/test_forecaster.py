"""CollapseForecaster: rollout, guards, scoring and grid search."""

import warnings

import joblib
import numpy as np
import pytest
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.decomposition import PCA
from sklearn.model_selection import GridSearchCV, KFold, PredefinedSplit
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    EulerianStencilTransformer,
    IllConditionedWarning,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    RolloutError,
    RolloutWarning,
    simulate_collapse,
)
from skgranular.metrics import (
    FAILED_ROLLOUT_ERROR,
    mass_drift,
    mass_drift_scorer,
    rmse_scorer,
    rollout_rmse,
    runout_error,
    runout_scorer,
)

pytestmark = pytest.mark.filterwarnings("ignore::skgranular.IllConditionedWarning")


def small_pipeline(stencil=EulerianStencilTransformer, **stencil_kwargs):
    kwargs = {"dx": 0.04, "dt": 0.01, "targets": "absolute", **stencil_kwargs}
    return make_pipeline(
        stencil(**kwargs),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=100.0, n_centers=1000, alpha=1e-4, random_state=0),
    )


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    forecaster = CollapseForecaster(small_pipeline(), solver_dx=0.01, memory=cache)
    return forecaster.fit([0.5, 1.5])


def test_fit_collects_rows_and_rollouts_span_the_collapse(fitted):
    trajs = fitted.training_trajectories_
    assert [t.aspect_ratio for t in trajs] == [0.5, 1.5]
    assert fitted.t_end_ == max(t.t_rest for t in trajs)
    X, _, _ = EulerianStencilTransformer(dx=0.04, dt=0.01).collect(trajs)
    assert fitted.n_training_rows_ == X.shape[0]
    [pred] = fitted.predict([1.0])
    assert isinstance(pred, CollapseTrajectory)
    np.testing.assert_allclose(np.diff(pred.t), 0.01, atol=1e-9)
    assert pred.t[-1] == pytest.approx(fitted.t_end_, abs=0.01)
    assert pred.dx == pytest.approx(0.04)
    assert pred.h.min() >= 0.0
    assert pred.settings["rollout_status"] == "ok"
    # the forecast is a collapse: the column spreads and slumps
    assert pred.front_position()[-1] > pred.front_position()[0] + 1.0
    assert pred.h[-1].max() < 0.9


def test_score_is_minus_eq18_rmse_by_hand(fitted):
    """Eq. 18 by hand: heights of the solver remapped onto the forecast grid (block
    averages of 4 cells of 0.01), every step after the first, points of the footprint."""
    truth = simulate_collapse(1.0, dx=0.01, output_interval=0.01)
    [pred] = fitted.predict([truth])
    n_steps = pred.n_times
    ref = truth.h[np.minimum(np.arange(n_steps), truth.n_times - 1)]
    n_pts = pred.x.size
    ref = np.pad(ref, ((0, 0), (0, max(0, 4 * n_pts - ref.shape[1]))))[:, : 4 * n_pts]
    ref = ref.reshape(n_steps, n_pts, 4).mean(axis=2)
    # wet: above the round-off of 1e-12 (metrics.WET_HEIGHT) that rollouts leave behind
    foot = (ref > 1e-12).any(axis=0) | (pred.h > 1e-12).any(axis=0)
    by_hand = np.sqrt(np.mean((pred.h[1:] - ref[1:])[:, foot] ** 2))
    assert rollout_rmse(truth, pred) == pytest.approx(by_hand, rel=1e-10)
    assert fitted.score([truth]) == pytest.approx(-by_hand, rel=1e-10)
    assert 0 < by_hand < 0.1


def test_metrics_on_known_differences():
    truth = simulate_collapse(column_width=0.5, dx=0.02)
    assert rollout_rmse(truth, truth) == 0.0
    shifted = CollapseTrajectory(
        t=truth.t, x=truth.x, h=truth.h + 0.01, u=truth.u, column_width=0.5
    )
    assert rollout_rmse(truth, shifted) == pytest.approx(0.01, rel=1e-9)
    assert mass_drift(truth) < 1e-12
    assert runout_error(truth, truth) == 0.0


def test_wrapping_a_fitted_pipeline_needs_no_refit(fitted):
    pipe = small_pipeline()
    stencil = pipe[0]
    X, y, _ = stencil.collect(fitted.training_trajectories_)
    pipe.fit(X, y)
    wrapped = CollapseForecaster(pipe, t_end=fitted.t_end_)
    [a] = wrapped.predict([1.2])
    [b] = fitted.predict([1.2])
    np.testing.assert_array_equal(a.h, b.h)


def test_unfitted_forecaster_with_unfitted_pipeline_says_so():
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError, match="not fitted"):
        CollapseForecaster(small_pipeline()).predict([1.0])


def test_lagrangian_rollout_returns_material_points(tmp_path):
    forecaster = CollapseForecaster(
        small_pipeline(LagrangianStencilTransformer, dx=0.02),
        solver_dx=0.01,
        memory=tmp_path,
        on_failure="flag",
    )
    forecaster.fit([0.5, 1.5])
    [pred] = forecaster.predict([1.0])
    assert pred.material_x.shape == (pred.n_times, 25)  # L = 0.501, seeds every 0.02
    assert np.all(np.diff(pred.material_x, axis=1) >= 0)  # material points never cross
    assert pred.material_x[-1, -1] > pred.material_x[0, -1] + 0.2  # the edge runs out
    assert pred.h.shape[1] == pred.x.size


class BadModel(RegressorMixin, BaseEstimator):
    """Deliberately broken 'models' for the rollout guards (absolute targets)."""

    def __init__(self, kind="nan"):
        self.kind = kind

    def fit(self, X, y):
        self.fitted_ = True
        return self

    def predict(self, rows):
        h, u = rows[:, 1], rows[:, 4]
        if self.kind == "nan":
            return np.column_stack((np.full_like(h, np.nan), u))
        if self.kind == "negative":
            return np.column_stack((np.where(h > 0.5, -0.5, h), u))
        if self.kind == "growth":
            return np.column_stack((1.5 * h, u))
        if self.kind == "leak":
            return np.column_stack((0.9 * h, u))
        raise AssertionError(self.kind)


def bad_forecaster(kind, **kwargs):
    pipe = Pipeline(
        [
            ("stencil", EulerianStencilTransformer(dx=0.02, dt=0.01, targets="absolute")),
            ("model", BadModel(kind)),
        ]
    )
    pipe.fit(np.zeros((3, 6)), np.zeros((3, 2)))
    return CollapseForecaster(pipe, t_end=0.5, **kwargs)


@pytest.mark.parametrize(
    ("kind", "kwargs", "step", "cause"),
    [
        ("nan", {}, 1, "non-finite heights or velocities"),
        ("negative", {}, 1, "a predicted height of -0.5"),
        ("growth", {"mass_tolerance": 10.0}, 2, "runaway growth: height 2.25"),  # 1.5^2 > 2
        ("growth", {}, 1, "mass drifted by 50"),
        ("leak", {}, 3, "mass drifted by 27"),  # 0.9^3 = 0.729: a drift beyond 20 %
    ],
)
def test_rollout_guards_name_the_step_and_the_cause(kind, kwargs, step, cause):
    with pytest.raises(RolloutError, match=rf"failed at step {step} \(t=.*\): {cause}"):
        bad_forecaster(kind, **kwargs).predict([1.0])


def test_flagged_rollout_returns_the_good_steps_and_scores_the_failure_penalty():
    forecaster = bad_forecaster("leak", on_failure="flag")
    with pytest.warns(RolloutWarning, match="failed at step 3"):
        [pred] = forecaster.predict([1.0])
    assert pred.n_times == 3  # t = 0 and the two good steps
    assert pred.settings["rollout_status"].startswith("mass drifted")
    assert pred.settings["rollout_failed_step"] == 3
    with pytest.warns(RolloutWarning, match="failed at step 3"):
        assert forecaster.score([1.0]) == -FAILED_ROLLOUT_ERROR
    with pytest.warns(RolloutWarning):  # one failed configuration of two
        score = forecaster.score([1.0, simulate_collapse(1.0, dx=0.02, output_interval=0.01)])
    assert score == -FAILED_ROLLOUT_ERROR


@pytest.mark.parametrize(
    ("X", "error", "match"),
    [
        ([-1.0], ValueError, r"X\[0\] must be a positive finite aspect ratio, got -1.0"),
        ([1.0, float("nan")], ValueError, r"X\[1\] must be a positive finite aspect ratio"),
        ([], ValueError, "at least one configuration"),
        ("1.0", TypeError, "X must be a list"),
        (
            [1.0, "a"],
            TypeError,
            r"X\[1\] must be a CollapseTrajectory, a PhysicalColumn or an aspect ratio",
        ),
        (np.ones((3, 2)), ValueError, "requires y to be passed"),
        # a 0-d array was taken for site rows: "requires y to be passed", even in predict
        (np.array(1.0), TypeError, r"got a 0-d array \(array\(1\.\)\); give a list of one"),
    ],
)
def test_bad_configurations_are_named(X, error, match):
    with pytest.raises(error, match=match):
        CollapseForecaster(small_pipeline()).fit(X)


def test_bad_parameters_are_named():
    with pytest.raises(TypeError, match="pipeline must be a sklearn Pipeline"):
        CollapseForecaster(MultiquadricRBFRegressor()).fit([1.0])
    with pytest.raises(TypeError, match="first step must be a framework"):
        CollapseForecaster(make_pipeline(StandardScaler(), MultiquadricRBFRegressor())).fit([1.0])
    with pytest.raises(ValueError, match="on_failure must be 'raise' or 'flag', got 'ignore'"):
        CollapseForecaster(on_failure="ignore").fit([1.0])
    with pytest.raises(ValueError, match="mass_tolerance == -1"):
        CollapseForecaster(mass_tolerance=-1).fit([1.0])


def test_grid_search_over_epsilon_dx_and_dt(tmp_path):
    """GridSearchCV works as it is: nested parameters, folds of whole trajectories,
    parallel workers giving the same scores as one."""
    forecaster = CollapseForecaster(
        small_pipeline(), solver_dx=0.01, memory=tmp_path, on_failure="flag"
    )
    grid = {
        "pipeline__multiquadricrbfregressor__epsilon": [10.0, 100.0],
        "pipeline__eulerianstenciltransformer__dx": [0.04],
        "pipeline__eulerianstenciltransformer__dt": [0.01, 0.02],
    }
    aspect_ratios = [0.5, 0.75, 1.25, 1.5]
    results = []
    for n_jobs in [1, 2]:
        search = GridSearchCV(
            forecaster,
            grid,
            cv=KFold(2, shuffle=True, random_state=0),
            n_jobs=n_jobs,
            error_score="raise",
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IllConditionedWarning)
            warnings.simplefilter("ignore", RolloutWarning)
            search.fit(aspect_ratios)
        results.append(search.cv_results_["mean_test_score"])
        assert np.all(search.cv_results_["mean_test_score"] <= 0)
    np.testing.assert_array_equal(results[0], results[1])
    assert np.all(np.isfinite(results[0]))


def test_extra_metrics_as_scorers(fitted):
    for scorer in [rmse_scorer, runout_scorer, mass_drift_scorer]:
        value = scorer(fitted, [1.0])
        assert np.isfinite(value) and value <= 0
    assert rmse_scorer(fitted, [1.0]) == pytest.approx(fitted.score([1.0]))


def test_joblib_round_trip_gives_identical_forecasts(fitted, tmp_path):
    path = tmp_path / "forecaster.joblib"
    joblib.dump(fitted, path)
    back = joblib.load(path)
    np.testing.assert_array_equal(back.predict([1.1])[0].h, fitted.predict([1.1])[0].h)


def test_rollout_predictor_is_the_pipeline_to_the_bit(fitted, rng):
    """The rollout's unchecked twin of pipeline.predict gives exactly the same numbers."""
    from skgranular.rollout import UncheckedPipeline, unchecked_predictor

    pipe = fitted.pipeline_
    fast = unchecked_predictor(pipe)
    assert isinstance(fast, UncheckedPipeline)
    rows = np.abs(rng.normal(size=(300, 6)))
    np.testing.assert_array_equal(fast.predict(rows), pipe.predict(rows))
    odd = make_pipeline(EulerianStencilTransformer(), PCA(), MultiquadricRBFRegressor())
    assert unchecked_predictor(odd) is odd  # unknown steps: the pipeline itself


def test_forecasting_contract_list_in_trajectories_out_minus_rmse(fitted):
    """Configurations in (any mix of aspect ratios and trajectories), one forecast per
    configuration out in the same order, and a score of minus the mean eq. 18 RMSE
    against independently solved references."""
    truth = simulate_collapse(1.2, dx=0.01, output_interval=0.01)
    configs = [0.8, truth, 1.4]
    preds = fitted.predict(configs)
    assert [p.aspect_ratio for p in preds] == [0.8, 1.2, 1.4]
    assert all(isinstance(p, CollapseTrajectory) for p in preds)
    refs = [simulate_collapse(a, dx=0.01, output_interval=0.01) for a in (0.8, 1.4)]
    refs.insert(1, truth)
    expected = -np.mean([rollout_rmse(r, p) for r, p in zip(refs, preds, strict=True)])
    assert fitted.score(configs) == pytest.approx(expected, rel=1e-12)
    forecasts, references = fitted.forecast_with_reference(configs)
    assert references[1] is truth
    np.testing.assert_array_equal(references[0].h, refs[0].h)


def test_a_guard_of_ones_own_stops_the_rollout_where_it_says(fitted):
    """extra_guards run after the built-in ones at every step."""
    [free] = fitted.predict([1.0])
    reach = int(np.searchsorted(free.x, 1.5))

    def past_x_1_5(step):
        return "front passed x = 1.5" if step.profiles[0][reach:].any() else None

    first = int(np.argmax(free.h[:, reach:].any(axis=1)))  # first step beyond 1.5
    assert first > 0
    guarded = CollapseForecaster(fitted.pipeline_, t_end=fitted.t_end_, extra_guards=[past_x_1_5])
    with pytest.raises(RolloutError, match=rf"failed at step {first} .*: front passed x = 1.5"):
        guarded.predict([1.0])
    with pytest.raises(TypeError, match=r"extra_guards\[0\] must be callable"):
        CollapseForecaster(fitted.pipeline_, extra_guards=["no"]).predict([1.0])


def test_a_search_with_a_diverging_candidate_picks_a_working_one(tmp_path):
    """Default settings (on_failure="raise"): the failing candidate scores the finite
    penalty, ranks last, is named in a RolloutWarning, and nothing prints a numpy
    RuntimeWarning or turns the table into NaN."""
    pipe = Pipeline(
        [
            ("stencil", EulerianStencilTransformer(dx=0.04, dt=0.01)),
            ("scaler", StandardScaler()),
            ("model", MultiquadricRBFRegressor(epsilon=100.0, n_centers=1000, alpha=1e-4)),
        ]
    )
    working = MultiquadricRBFRegressor(epsilon=100.0, n_centers=1000, alpha=1e-4, random_state=0)
    grid = {"pipeline__model": [BadModel("nan"), working]}
    search = GridSearchCV(
        CollapseForecaster(pipe, solver_dx=0.01, memory=tmp_path),
        grid,
        cv=PredefinedSplit([-1, -1, 0, 1]),  # learn 0.5 and 1.5, score 1.0, then 0.75
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        search.fit([0.5, 1.5, 1.0, 0.75])
    scores = search.cv_results_["mean_test_score"]
    assert np.all(np.isfinite(scores))
    assert scores[0] == -FAILED_ROLLOUT_ERROR and -0.1 < scores[1] < 0
    assert search.best_params_["pipeline__model"] is working
    assert list(search.cv_results_["rank_test_score"]) == [2, 1]
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    failures = [str(w.message) for w in caught if issubclass(w.category, RolloutWarning)]
    assert len(failures) == 2 and all("non-finite" in m for m in failures)  # one per fold


def test_a_rollout_past_the_datas_rest_holds_the_deposit(fitted):
    """Asked to run past the time the training data came to rest, the forecast holds
    its deposit at rest instead of predicting states the model never saw."""
    rest = fitted.rest_time_
    assert rest == max(t.t_rest for t in fitted.training_trajectories_)
    late = CollapseForecaster(small_pipeline(), solver_dx=0.01, t_end=rest + 0.5)
    [held] = late.fit([0.5, 1.5]).predict([1.0])
    assert late.rest_time_ == rest
    [normal] = fitted.predict([1.0])
    after = held.t > rest + 0.01 + 1e-9
    assert held.settings["held_from"] is not None and after.any()
    np.testing.assert_array_equal(
        held.h[after], np.broadcast_to(held.h[after][0], held.h[after].shape)
    )
    assert np.all(held.u[after] == 0.0)
    n = normal.n_times
    np.testing.assert_array_equal(held.h[:n], normal.h)  # identical up to the default end
    assert normal.settings["held_from"] is None


def test_flagged_rollouts_warn_in_the_caller_also_with_two_jobs():
    """The RolloutWarning of a rollout run in a joblib worker reaches the caller, so
    ``simplefilter("error", RolloutWarning)`` makes flagged rollouts fatal there too."""
    forecaster = bad_forecaster("leak", on_failure="flag", n_jobs=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RolloutWarning)
        with pytest.raises(RolloutWarning, match=r"configuration 0 \(A=1\) failed at step 3"):
            forecaster.predict([1.0, 1.2])
    with pytest.warns(RolloutWarning) as record:
        preds = forecaster.predict([1.0, 1.2])
    assert len([w for w in record if issubclass(w.category, RolloutWarning)]) == 2
    assert [p.settings["rollout_failed_step"] for p in preds] == [3, 3]


def test_a_solver_dx_too_coarse_for_the_column_is_named():
    """The reference solver runs at min(solver_dx, dx): a column it cannot resolve is
    refused naming solver_dx, the parameter the user set, and its bound."""
    from skgranular.scaling import column_width_from_aspect_ratio

    bound = column_width_from_aspect_ratio(10.0) / 8
    forecaster = CollapseForecaster(small_pipeline(), solver_dx=0.02)
    with pytest.raises(ValueError, match=rf"solver_dx=0.02 .*A=10.*solver_dx <= {bound:.6g}"):
        forecaster.fit([10.0])


def test_the_default_forecaster_is_the_accurate_configuration():
    # CollapseForecaster()'s pipeline: conservative r3 correcting a Rusanov flux, 1000
    # farthest-point centres; measured RMSE/h0 0.0019 on the unseen A = 1 (the paper's
    # Eulerian pipeline: 0.0119), against the solver at dx = 0.005
    from skgranular.core.defaults import PIPELINE_DEFAULTS

    forecaster = CollapseForecaster(extrapolation_share=None).fit([0.5, 1.5])
    stencil, regressor = forecaster.pipeline_[0], forecaster.pipeline_[-1]
    assert type(stencil).__name__ == "ConservativeStencilTransformer"
    assert stencil.radius == 3 and stencil.flux_baseline == "rusanov"
    assert regressor.n_centers_ == PIPELINE_DEFAULTS["n_centers"] == 1000
    assert -forecaster.score([1.0]) < 0.003


@pytest.mark.parametrize("start", [-0.1, -0.005, 0.3])
def test_a_trajectory_starting_at_any_time_is_forecast_in_steps_of_dt(fitted, start):
    """A trajectory's clock may start anywhere, before t = 0 too: the forecast starts at
    its first time and advances by dt (the start was clamped to 0, which shortened the
    first step of a start at -0.005 to 0.005 and refused one at -0.1 as not increasing),
    and the map, which does not read the time, gives the same profiles."""
    run = simulate_collapse(1.0, dx=0.01, output_interval=0.01)
    late = CollapseTrajectory(
        t=run.t + start, x=run.x, h=run.h, u=run.u, column_width=run.column_width
    )
    [forecast] = fitted.predict([late])
    [reference] = fitted.predict([run])
    assert forecast.t[0] == start
    np.testing.assert_allclose(np.diff(forecast.t), 0.01, rtol=0, atol=1e-9)
    n = 100  # both before the training data's rest, where the hold begins
    np.testing.assert_array_equal(forecast.h[:n], reference.h[:n])


def test_a_start_at_or_after_the_end_warns_and_forecasts_one_step(fitted):
    run = simulate_collapse(1.0, dx=0.01, output_interval=0.01)
    end = fitted.t_end_
    late = CollapseTrajectory(
        t=run.t + end + 1.0, x=run.x, h=run.h, u=run.u, column_width=run.column_width
    )
    with pytest.warns(UserWarning, match=r"starts at t=.*before the forecast's end .*or after it"):
        [forecast] = fitted.predict([late])
    assert forecast.n_times == 2 and forecast.t[-1] - forecast.t[0] == pytest.approx(0.01)
    with warnings.catch_warnings():
        # a start before the end: no warning of it
        warnings.filterwarnings("error", message=".*or after it: one step is forecast")
        early = CollapseTrajectory(
            t=run.t + end - 0.02, x=run.x, h=run.h, u=run.u, column_width=run.column_width
        )
        [two] = fitted.predict([early])
    assert two.n_times == 3


def test_the_default_pipelines_steps_are_searched_as_an_explicit_one():
    """``pipeline=None`` (the default pipeline) has no steps for scikit-learn to set: a
    search over ``pipeline__...`` failed in ``set_params`` with "'NoneType' object has no
    attribute 'set_params'"; the default is now made explicit first, and the same holds
    for the ensemble's, the average's and the two-grid model's default parts."""
    from skgranular import AveragedForecaster, CollapseEnsemble, TwoGridForecaster
    from skgranular.forecasting.forecaster import default_pipeline, rbf_pipeline

    key = "multiquadricrbfregressor__epsilon"
    made = CollapseForecaster().set_params(**{f"pipeline__{key}": 3.0})
    explicit = CollapseForecaster(default_pipeline()).set_params(**{f"pipeline__{key}": 3.0})
    assert repr(made.pipeline) == repr(explicit.pipeline) and made.pipeline[-1].epsilon == 3.0
    assert CollapseForecaster().set_params(t_end=1.0).pipeline is None  # untouched otherwise
    ensemble = CollapseEnsemble().set_params(**{f"forecaster__pipeline__{key}": 3.0})
    assert repr(ensemble.forecaster.pipeline[0]) == repr(rbf_pipeline()[0])
    average = AveragedForecaster().set_params(**{f"forecaster__pipeline__{key}": 3.0})
    two = TwoGridForecaster().set_params(**{f"narrow__pipeline__{key}": 3.0})
    for part in (ensemble.forecaster, average.forecaster, two.narrow):
        assert part.pipeline[-1].epsilon == 3.0
    assert two.wide is None
    step = "pipeline__conservativestenciltransformer"
    search = GridSearchCV(
        CollapseForecaster(solver_dx=0.02, on_failure="flag"),
        {f"{step}__dx": [0.04], f"{step}__dt": [0.02], f"pipeline__{key}": [1.0, 3.0]},
        cv=[([0, 2], [1])],
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        search.fit([0.5, 1.0, 1.5])
    assert np.isfinite(search.cv_results_["mean_test_score"]).all()
    assert search.best_estimator_.pipeline_[0].dx == 0.04
    # a call set_params refuses leaves the default as it was
    untouched = CollapseForecaster()
    with pytest.raises(ValueError, match="Invalid parameter 'bogus'"):
        untouched.set_params(bogus=1, **{f"pipeline__{key}": 3.0})
    assert untouched.pipeline is None


def test_configurations_given_with_targets_are_named_not_read_as_rows():
    """fit(X, y) reads X as site rows: configurations given with targets failed deep in
    scikit-learn ("Expected 2D array ... reshape your data", "float() argument must be a
    string or a real number, not 'CollapseTrajectory'"), and so did a forecaster fitted
    in row mode asked for aspect ratios, or scored without targets."""
    from skgranular import CollapseEnsemble

    run = simulate_collapse(1.0, dx=0.02, output_interval=0.01)
    X, y, _ = EulerianStencilTransformer(dx=0.04, dt=0.01).collect([run])
    for X_bad, error, match in [
        ([0.5, 1.5], ValueError, r"^fit\(X, y\) with targets y reads X as site rows.*X is 1-D"),
        (np.array([0.5, 1.5]), ValueError, "X is 1-D"),
        ([run], TypeError, r"^fit\(X, y\) with targets y .* not configurations"),
    ]:
        for estimator in (CollapseForecaster(small_pipeline()), CollapseEnsemble(n_members=2)):
            with pytest.raises(error, match=match):
                estimator.fit(X_bad, y[:2])
    rows = CollapseForecaster(small_pipeline()).fit(X, y)
    with pytest.raises(ValueError, match=r"fitted in row mode.*X is 1-D.*fit\(X\) without y"):
        rows.predict([1.0])
    with pytest.raises(ValueError, match=r"score in row mode .*give y"):
        rows.score(X)
    assert rows.score(X, y) > 0.99  # rows with their targets: as before
