"""AveragedForecaster: the mean of forecasters that differ in their centres."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from skgranular import (
    AveragedForecaster,
    CollapseForecaster,
    CollapseTrajectory,
    RolloutError,
    RolloutWarning,
    fit_recipe,
    load_model,
    save_model,
    simulate_collapse,
)
from skgranular.core.base import RolloutStatus
from skgranular.exceptions import ExtrapolationWarning
from skgranular.forecasting.forecaster import rbf_pipeline

TRAIN = [0.5, 1.0, 2.0]


def _member():
    pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, n_centers=150, epsilon=3.0)
    return CollapseForecaster(pipe, extrapolation_share=1.0)


@pytest.fixture(scope="module")
def averaged():
    return AveragedForecaster(_member(), n_members=3, random_state=0).fit(TRAIN)


def test_the_forecast_is_the_mean_of_the_members_forecasts(averaged):
    [forecast] = averaged.predict([1.5])
    own = [m.predict([1.5])[0] for m in averaged.members_]
    # the members differ (their centres do), so the mean is not any one of them
    assert not np.array_equal(own[0].h, own[1].h)
    np.testing.assert_allclose(forecast.h, np.mean([f.h for f in own], axis=0), rtol=0, atol=0)
    np.testing.assert_allclose(forecast.u, np.mean([f.u for f in own], axis=0), rtol=0, atol=0)
    assert forecast.settings["n_members"] == 3
    # every member keeps the mass, so the mean does
    mass = forecast.mass()
    np.testing.assert_allclose(mass, mass[0], rtol=1e-12)
    # the members' seeds are their own
    seeds = [s["pipeline__multiquadricrbfregressor__random_state"] for s in averaged.member_seeds_]
    assert len(set(seeds)) == 3


def test_score_is_minus_the_mean_rmse_of_the_mean_forecasts(averaged):
    from skgranular.metrics import rollout_rmse

    [forecast] = averaged.predict([1.5])
    first = averaged.members_[0]  # the reference: the solver at the members' settings
    [truth] = first._references([1.5], first.pipeline_)
    assert averaged.score([1.5]) == pytest.approx(-rollout_rmse(truth, forecast), rel=1e-12)


def test_row_mode_predicts_the_mean_of_the_members():
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(80, 4)), rng.normal(size=(80, 2))
    model = AveragedForecaster(n_members=3, random_state=1).fit(X, y)
    expected = np.mean([m.predict(X) for m in model.members_], axis=0)
    np.testing.assert_array_equal(model.predict(X), expected)


def test_a_warning_of_every_member_is_raised_once(averaged):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        averaged.predict([4.0])  # outside the training widths: every member warns
    outside = [w for w in caught if "outside the training range" in str(w.message)]
    assert len(outside) == 1 and issubclass(outside[0].category, ExtrapolationWarning)


class _Stub:
    """A fitted member whose forecasts are given."""

    n_features_in_ = 4

    def __init__(self, h, cause="ok"):
        self.h, self.cause = h, cause

    def predict(self, configs, on_failure=None):
        status = RolloutStatus(self.cause, None if self.cause == "ok" else 1)
        return [
            CollapseTrajectory(
                t=[0.0, 1.0], x=[0.25, 0.75], h=self.h, u=np.zeros((2, 2)), column_width=0.5,
                settings=status.to_settings(),
            )
            for _ in configs
        ]  # fmt: skip


def _stubbed(*members):
    return AveragedForecaster()._with_members(list(members), [{}] * len(members), "configurations")


def test_a_failed_member_is_left_out_and_said():
    good = [[1.0, 0.0], [0.5, 0.5]]
    model = _stubbed(_Stub(good), _Stub([[1.0, 0.0], [0.7, 0.3]]), _Stub(good, "h < 0"))
    with pytest.warns(RolloutWarning, match=r"1 of the 3 members failed.*h < 0.*mean of the 2"):
        [forecast] = model.predict([1.0])
    np.testing.assert_allclose(forecast.h[1], [0.6, 0.4])
    assert forecast.settings["n_members"] == 2


def test_when_every_member_fails_it_raises_or_flags():
    model = _stubbed(_Stub([[1.0, 0.0], [0.5, 0.5]], "h < 0"), _Stub([[1.0, 0.0]] * 2, "nan"))
    with pytest.raises(RolloutError, match="every member.*h < 0"):
        model.predict([1.0])
    with pytest.warns(RolloutWarning, match="every member.*h < 0.*first member's, flagged"):
        [flagged] = model.predict([1.0], on_failure="flag")
    assert flagged.rollout_status.cause == "h < 0"


@pytest.mark.parametrize("n", [0, 1.5, True, 101, "8"])
def test_bad_n_members_is_named(n):
    with pytest.raises(ValueError, match=f"n_members.*{n!r}"):
        AveragedForecaster(n_members=n).fit(TRAIN)


@pytest.mark.parametrize("seed", [-1, 2**40, 1.5])
def test_a_bad_random_state_is_named(seed):
    # numpy's "Seed must be between 0 and 2**32 - 1" named neither the argument nor -1
    with pytest.raises(ValueError, match=rf"random_state must be .*got \w+ {seed!r} "):
        AveragedForecaster(_member(), n_members=2, random_state=seed).fit(TRAIN)


def test_a_forecaster_of_another_kind_is_refused():
    with pytest.raises(TypeError, match="forecaster must be a CollapseForecaster.*str"):
        AveragedForecaster("model").fit(TRAIN)


def test_a_model_file_round_trips(averaged, tmp_path):
    save_model(averaged, tmp_path / "averaged.npz")
    loaded = load_model(tmp_path / "averaged.npz")
    [a], [b] = averaged.predict([1.5]), loaded.predict([1.5])
    np.testing.assert_array_equal(a.h, b.h)


@pytest.fixture(scope="module")
def runs():
    return [
        simulate_collapse(column_width=w, dx=0.02, output_interval=0.02) for w in (0.3, 0.5, 0.8)
    ]


# 150 centres on three columns: a toy, whose forecasts leave the training data
@pytest.mark.filterwarnings("ignore::skgranular.exceptions.ExtrapolationWarning")
def test_the_recipe_averages_when_its_folds_say_so(runs):
    """The first member is the model the search scored (its fold score is the
    candidate's), the others differ in their centres; the mean is used exactly when it
    scores below the members' mean; with one member the recipe returns that model."""
    kwargs = {"search_space": {}, "n_rounds": 1, "n_centers": 150, "calibrate": False}
    model = fit_recipe(runs, n_members=4, **kwargs)
    averaging = model.recipe_["averaging"]
    assert averaging["n_members"] == 4 and len(averaging["member_scores"]) == 4
    assert averaging["member_scores"][0] == pytest.approx(model.recipe_["score"], rel=1e-12)
    assert averaging["members_score"] == pytest.approx(np.mean(averaging["member_scores"]))
    assert averaging["used"] == (averaging["score"] < averaging["members_score"] * (1 - 1e-6))
    alone = fit_recipe(runs, n_members=1, **kwargs)
    assert isinstance(alone, CollapseForecaster) and alone.recipe_["averaging"] is None
    if averaging["used"]:
        assert isinstance(model, AveragedForecaster) and len(model.members_) == 4
        [first] = model.members_[0].predict([runs[1]])
        [single] = alone.predict([runs[1]])
        np.testing.assert_array_equal(first.h, single.h)
        [mean] = model.predict([runs[1]])
        expected = np.mean([m.predict([runs[1]])[0].h for m in model.members_], axis=0)
        np.testing.assert_allclose(mean.h, expected, rtol=0, atol=0)
    else:
        assert isinstance(model, CollapseForecaster)


def test_the_recipe_names_a_bad_n_members(runs):
    with pytest.raises(ValueError, match="n_members must be an integer from 1 to 100, got 0"):
        fit_recipe(runs, n_members=0)


def test_the_members_fits_warn_once_for_each_kind():
    """Every member's ridge smooths the data away (alpha = 10 on a flat kernel): one
    PoorFitWarning for the four fits, which differ in their numbers alone, saying how many
    were alike."""
    from skgranular.exceptions import PoorFitWarning

    pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, n_centers=100, epsilon=0.01, alpha=10.0)
    member = CollapseForecaster(pipe, extrapolation_share=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        AveragedForecaster(member, n_members=4, random_state=0).fit([0.5, 1.0])
    poor = [w for w in caught if issubclass(w.category, PoorFitWarning)]
    assert len(poor) == 1
    assert "(member 0's numbers; 4 of the 4 members warn alike)" in str(poor[0].message)


def test_an_ensemble_of_an_average_names_what_to_pass_instead(averaged):
    from skgranular import CollapseEnsemble

    with pytest.raises(TypeError, match=r"got AveragedForecaster \(of an average, pass a member"):
        CollapseEnsemble(averaged).fit(TRAIN)


def test_an_average_of_two_grid_models_routes_and_scores_as_its_members():
    from skgranular import TwoGridForecaster
    from skgranular.core.scaling import column_width_from_aspect_ratio
    from skgranular.metrics import rollout_rmse

    def part(dx):
        pipe = rbf_pipeline("conservative", dx=dx, dt=0.02, n_centers=400, epsilon=3.0)
        return CollapseForecaster(pipe, extrapolation_share=1.0)

    template = TwoGridForecaster(
        part(0.04), part(0.02),
        narrow_width=float(column_width_from_aspect_ratio(1.25)),
        narrow_training_width=float(column_width_from_aspect_ratio(1.0)),
    )  # fmt: skip
    model = AveragedForecaster(template, n_members=2, random_state=0).fit([0.5, 1.0, 2.0])
    # both parts of every member draw centres of their own
    names = sorted(model.member_seeds_[0])
    assert names == [
        "narrow__pipeline__multiquadricrbfregressor__random_state",
        "wide__pipeline__multiquadricrbfregressor__random_state",
    ]
    assert len({v for seeds in model.member_seeds_ for v in seeds.values()}) == 4
    assert model.models_for([0.75, 1.5]) == ["wide", "narrow"]
    forecasts = model.predict([0.75, 1.5])
    assert [round(f.dx, 3) for f in forecasts] == [0.04, 0.02]
    first = model.members_[0]
    truths = [first.wide_._references([0.75], first.wide_.pipeline_)[0],
              first.narrow_._references([1.5], first.narrow_.pipeline_)[0]]  # fmt: skip
    expected = -np.mean([rollout_rmse(t, f) for t, f in zip(truths, forecasts, strict=True)])
    assert model.score([0.75, 1.5]) == pytest.approx(expected, rel=1e-12)


# found by an adversarial review of the first version


def _quiet_fit(model, X, y=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model.fit(X, y)


def test_the_default_forecaster_s_members_draw_centres_of_their_own():
    """forecaster=None (a CollapseForecaster without a pipeline) had no random_state
    parameter to seed: every member was the same model."""
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(1500, 4)), rng.normal(size=(1500, 2))
    model = _quiet_fit(AveragedForecaster(n_members=2, random_state=0), X, y)
    [a], [b] = (list(seeds.values()) for seeds in model.member_seeds_)
    assert a != b
    assert not np.array_equal(model.members_[0].predict(X), model.members_[1].predict(X))


def test_every_member_failing_with_flag_warns_as_one_member_does():
    slow = CollapseForecaster(_member().pipeline, max_speed=1e-3, on_failure="flag")
    model = _quiet_fit(AveragedForecaster(slow, n_members=2, random_state=0), TRAIN)
    with pytest.warns(RolloutWarning, match="every member of the averaged forecaster failed"):
        [flagged] = model.predict([1.5])
    assert not flagged.rollout_status.ok and flagged.settings["n_members"] == 0


def test_warnings_of_different_configurations_are_not_merged(averaged):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        averaged.predict([4.0, 6.0])
    outside = [str(w.message) for w in caught if "outside the training range" in str(w.message)]
    assert len(outside) == 2
    assert "A=4" in outside[0] and "A=6" in outside[1]


def test_the_fit_warnings_of_a_two_grid_member_s_two_parts_stay_apart():
    from skgranular import TwoGridForecaster
    from skgranular.core.scaling import column_width_from_aspect_ratio
    from skgranular.exceptions import PoorFitWarning

    def part(dx, eps):
        pipe = rbf_pipeline("conservative", dx=dx, dt=0.02, n_centers=100, epsilon=eps, alpha=10.0)
        return CollapseForecaster(pipe, extrapolation_share=1.0)

    template = TwoGridForecaster(
        part(0.04, 0.01), part(0.02, 0.03),
        narrow_width=float(column_width_from_aspect_ratio(1.25)),
        narrow_training_width=float(column_width_from_aspect_ratio(1.0)),
    )  # fmt: skip
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        AveragedForecaster(template, n_members=2, random_state=0).fit(TRAIN)
    poor = [str(w.message) for w in caught if issubclass(w.category, PoorFitWarning)]
    assert len(poor) == 2
    assert "epsilon=0.01" in poor[0] and "epsilon=0.03" in poor[1]


@pytest.mark.filterwarnings("ignore::skgranular.exceptions.ExtrapolationWarning")
def test_the_scorers_take_an_average(runs):
    from skgranular.metrics import rmse_scorer

    model = fit_recipe(
        runs, search_space={}, n_rounds=1, n_centers=150, calibrate=False, n_members=3
    )
    assert isinstance(model, AveragedForecaster)
    assert rmse_scorer(model, [runs[1]]) == pytest.approx(model.score([runs[1]]), rel=1e-12)
    assert model.score([runs[1]]) < 0


def test_an_average_of_two_grid_members_flags_as_they_do():
    from skgranular import TwoGridForecaster
    from skgranular.core.scaling import column_width_from_aspect_ratio

    slow = CollapseForecaster(_member().pipeline, max_speed=1e-3, on_failure="flag")
    template = TwoGridForecaster(
        slow, clone_of(slow),
        narrow_width=float(column_width_from_aspect_ratio(1.25)),
        narrow_training_width=float(column_width_from_aspect_ratio(1.0)),
    )  # fmt: skip
    model = _quiet_fit(AveragedForecaster(template, n_members=2, random_state=0), TRAIN)
    with pytest.warns(RolloutWarning):
        [flagged] = model.predict([0.75])
    assert not flagged.rollout_status.ok


def clone_of(estimator):
    from sklearn.base import clone

    return clone(estimator)


def test_the_mean_keeps_the_settings_its_members_share(averaged):
    [forecast] = averaged.predict([1.5])
    own = [m.predict([1.5])[0] for m in averaged.members_]
    shared = {k for k, v in own[0].settings.items() if all(o.settings.get(k) == v for o in own)}
    assert shared - {"source"} <= set(forecast.settings)


@pytest.mark.filterwarnings("ignore::skgranular.exceptions.ExtrapolationWarning")
def test_a_recipe_s_members_share_their_training_data_in_memory_and_in_the_file(runs, tmp_path):
    import os

    kwargs = {"search_space": {}, "n_rounds": 1, "n_centers": 150, "calibrate": False}
    model = fit_recipe(runs, n_members=4, **kwargs)
    assert isinstance(model, AveragedForecaster)
    first, second = (m.training_trajectories_ for m in model.members_[:2])
    assert all(a is b for a, b in zip(first, second, strict=True))
    save_model(model, tmp_path / "averaged.npz")
    save_model(fit_recipe(runs, n_members=1, **kwargs), tmp_path / "single.npz")
    # four members cost less than two copies of the single model (0.99 and 3.96 MB when
    # each member held its own copy of the data)
    size = os.path.getsize
    assert size(tmp_path / "averaged.npz") < 2 * size(tmp_path / "single.npz")
