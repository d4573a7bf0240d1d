"""CollapseEnsemble and EnsembleForecast: seeds, bands, failures, scikit-learn composition."""

import copy
import re
import warnings

import joblib
import matplotlib
import numpy as np
import pytest
import skgranular.configurations
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import check_estimator

from skgranular import (
    CollapseEnsemble,
    CollapseForecaster,
    CollapseTrajectory,
    EnsembleForecast,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    RolloutError,
    RolloutWarning,
    simulate_collapse,
)
from skgranular.core.quantities import runout_distance
from skgranular.metrics import FAILED_ROLLOUT_ERROR, rollout_rmse

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

from skgranular.plotting import plot_band, plot_runout_distribution  # noqa: E402

SEED = "pipeline__multiquadricrbfregressor__random_state"
EPSILON = "forecaster__pipeline__multiquadricrbfregressor__epsilon"


def small_forecaster(**kwargs):
    """dx = 0.04, dt = 0.02, 300 centres, to t = 1: every seed tried rolls out."""
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=300, alpha=1e-3, random_state=0),
    )
    return CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0, **kwargs)


@pytest.fixture(scope="module")
def fitted():
    return CollapseEnsemble(small_forecaster(), n_members=4, random_state=0).fit([0.5, 1.5])


@pytest.fixture(scope="module")
def forecast_and_reference(fitted):
    [forecast], [reference] = fitted.forecast_with_reference([1.0])
    return forecast, reference


def regressor(member):
    return member.pipeline_[-1]


def test_members_draw_distinct_seeds_and_share_one_solve(fitted, monkeypatch):
    seeds = [s[SEED] for s in fitted.member_seeds_]
    assert list(fitted.member_seeds_[0]) == [SEED]
    assert len(set(seeds)) == 4
    assert [regressor(m).random_state for m in fitted.members_] == seeds
    centres = [regressor(m).centers_ for m in fitted.members_]
    assert not any(np.array_equal(centres[0], c) for c in centres[1:])
    for member in fitted.members_:
        assert member.t_end_ == fitted.t_end_ == 1.0
        for mine, shared in zip(
            member.training_trajectories_, fitted.training_trajectories_, strict=True
        ):
            assert mine is shared
    calls = []
    real = skgranular.configurations.simulate_collapse

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(skgranular.configurations, "simulate_collapse", counting)
    CollapseEnsemble(small_forecaster(), n_members=3, random_state=1).fit([0.5, 1.5])
    assert len(calls) == 2  # once per configuration, not once per member


def test_members_forecast_differently(forecast_and_reference):
    forecast, _ = forecast_and_reference
    assert forecast.n_members == 4 and forecast.member_ids == [0, 1, 2, 3]
    assert forecast.failed == {}
    h = forecast.heights
    assert h.shape == (4, forecast.t.size, forecast.x.size)
    assert all(np.abs(h[0] - h[k]).max() > 1e-4 for k in range(1, 4))
    np.testing.assert_array_equal(forecast.mean, h.mean(axis=0))


def test_same_random_state_same_members_other_state_other_members():
    kw = {"n_members": 2}
    a = CollapseEnsemble(small_forecaster(), random_state=7, **kw).fit([0.5, 1.5])
    b = CollapseEnsemble(small_forecaster(), random_state=7, **kw).fit([0.5, 1.5])
    rs = np.random.RandomState(7)
    c = CollapseEnsemble(small_forecaster(), random_state=rs, **kw).fit([0.5, 1.5])
    d = CollapseEnsemble(small_forecaster(), random_state=8, **kw).fit([0.5, 1.5])
    assert a.member_seeds_ == b.member_seeds_ == c.member_seeds_ != d.member_seeds_
    for ma, mb in zip(a.members_, b.members_, strict=True):
        np.testing.assert_array_equal(regressor(ma).dual_coef_, regressor(mb).dual_coef_)
    [fa], [fb] = a.predict([1.0]), b.predict([1.0])
    np.testing.assert_array_equal(fa.heights, fb.heights)


def test_band_holds_the_mean_and_is_the_members_quantiles(forecast_and_reference):
    forecast, _ = forecast_and_reference
    lower, upper = forecast.band(0.9)
    assert (lower <= forecast.mean + 1e-12).all() and (forecast.mean <= upper + 1e-12).all()
    assert (upper - lower).max() > 1e-3
    # by hand: 4 sorted members, quantile 0.05 sits at rank 0.15, 0.95 at rank 2.85
    s = np.sort(forecast.heights, axis=0)
    np.testing.assert_allclose(lower, s[0] + 0.15 * (s[1] - s[0]), atol=1e-12)
    np.testing.assert_allclose(upper, s[2] + 0.85 * (s[3] - s[2]), atol=1e-12)
    np.testing.assert_allclose(forecast.quantile(0.5), 0.5 * (s[1] + s[2]), atol=1e-12)


def test_bands_grow_with_level(forecast_and_reference):
    forecast, _ = forecast_and_reference
    bands = [forecast.band(level) for level in (0.2, 0.5, 0.9, 0.99)]
    for (lo_in, up_in), (lo_out, up_out) in zip(bands, bands[1:], strict=False):
        assert (lo_out <= lo_in + 1e-12).all() and (up_in <= up_out + 1e-12).all()
    widths = [float((up - lo).sum()) for lo, up in bands]
    assert widths == sorted(widths) and widths[0] < widths[-1]


def test_one_member_gives_a_zero_width_band():
    ensemble = CollapseEnsemble(small_forecaster(), n_members=1, random_state=0)
    [forecast] = ensemble.fit([0.5, 1.5]).predict([1.0])
    lower, upper = forecast.band(0.9)
    np.testing.assert_array_equal(lower, upper)
    np.testing.assert_array_equal(lower, forecast.members[0].h)
    assert forecast.quantity_band("runout_distance") == (forecast.runout_distances()[0],) * 2


def test_one_survivor_of_several_members_gives_no_band(monkeypatch):
    """A band narrows, never widens, as members fail: the one survivor of two is refused,
    as more than half failing is (its spread is none, not a certainty)."""
    import skgranular.forecasting.ensemble as ensemble_module
    from skgranular.core.base import RolloutStatus

    ensemble = CollapseEnsemble(small_forecaster(), n_members=2, random_state=0)
    ensemble.fit([0.5, 1.5])
    [before] = ensemble.predict([1.0])
    assert before.refusal is None and (np.subtract(*before.band(0.9)[::-1]) > 0).any()
    real = ensemble_module._member_forecasts
    calls = iter(range(2))

    def failing(member, configs):  # member 0 fails on every configuration
        forecasts, caught = real(member, configs)
        if next(calls) == 0:
            for f in forecasts:
                f.settings.update(RolloutStatus("mass drifted", 3).to_settings())
        return forecasts, caught

    monkeypatch.setattr(ensemble_module, "ROLL_OUT_TOGETHER", False)
    monkeypatch.setattr(ensemble_module, "_member_forecasts", failing)
    with pytest.warns(RolloutWarning):
        [after] = ensemble.predict([1.0])
    assert after.n_failed == 1 and "1 of 2 members failed on it (all but one)" in after.refusal
    lower, upper = after.band(0.9)
    assert (lower == 0).all() and np.isinf(upper).all()
    assert after.quantity_band("runout_distance", 0.9) == (-np.inf, np.inf)


def test_a_quantity_few_members_have_gives_no_band():
    x = np.array([0.25, 0.75])
    members = [
        CollapseTrajectory(
            t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]], u=np.zeros((2, 2)), column_width=0.5
        )
        for c in (0.1, 0.2, 0.3, 0.4)
    ]
    forecast = EnsembleForecast(members)

    def some(n_valued):  # the last height, for the first n_valued members only
        valued = {id(m) for m in members[:n_valued]}
        return lambda m: float(m.h[-1, 1]) if id(m) in valued else None

    assert forecast.quantity_band(some(4), 0.5) == pytest.approx((0.175, 0.325))
    assert forecast.quantity_band(some(2), 0.5) == pytest.approx((0.125, 0.175))  # half
    assert forecast.quantity_band(some(1), 0.5) == (-np.inf, np.inf)
    assert np.isnan(forecast.quantity_band(some(0), 0.5)).all()
    three = EnsembleForecast(members[:3])
    assert three.quantity_band(some(1), 0.5) == (-np.inf, np.inf)  # 2 of 3 have none


def test_a_forecast_made_by_hand_of_one_survivor_is_refused_too():
    """The rule holds however an EnsembleForecast is made: one survivor of two (the other
    in ``failed``) gives no band, and a quantity that the failed members lack counts them
    among those without a value."""
    x = np.array([0.25, 0.75])
    members = [
        CollapseTrajectory(
            t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]], u=np.zeros((2, 2)), column_width=0.5
        )
        for c in (0.1, 0.2, 0.3)
    ]
    alone = EnsembleForecast(members[:1], failed={1: "mass drifted"})
    assert alone.refusal == "1 of 2 members failed on it (all but one)"
    assert np.isinf(alone.band(0.5)[1]).all()
    # 3 ran, 2 failed, 1 of the 3 lacks a value: 3 of 5 without one, more than half
    few = EnsembleForecast(members, member_ids=[0, 1, 2], failed={3: "x", 4: "y"})
    assert few.refusal is None
    last = {id(m): float(m.h[-1, 1]) for m in members[:2]}
    assert few.quantity_band(lambda m: last.get(id(m)), 0.5) == (-np.inf, np.inf)
    assert few.quantity_band(lambda m: float(m.h[-1, 1]), 0.5) == pytest.approx((0.15, 0.25))


def test_row_mode_scores_need_targets_in_every_forecaster():
    """score(X) without y in row mode ended in r2_score's own error for the ensemble and
    the average; every forecaster now names y."""
    from sklearn.metrics import r2_score

    from skgranular import AveragedForecaster

    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(80, 4)), rng.normal(size=(80, 2))
    for model in (
        CollapseForecaster(),
        CollapseEnsemble(n_members=2, random_state=0),
        AveragedForecaster(n_members=2, random_state=0),
    ):
        model.fit(X, y)
        assert model.score(X, y) == pytest.approx(r2_score(y, model.predict(X)), rel=1e-12)
        with pytest.raises(ValueError, match="give y, the targets of the site rows X"):
            model.score(X)


def test_quantities_per_member(forecast_and_reference):
    forecast, _ = forecast_and_reference
    runouts = forecast.runout_distances()
    for member, runout in zip(forecast.members, runouts, strict=True):
        wet = np.flatnonzero(member.h[-1] > 1e-2)  # the right face of the last wet cell
        assert runout == pytest.approx(member.x[wet[-1]] + 0.02)
    assert runouts.std() > 0
    lower, upper = forecast.quantity_band("runout_distance", 0.9)
    assert runouts.min() <= lower < upper <= runouts.max()
    np.testing.assert_allclose([lower, upper], np.quantile(runouts, [0.05, 0.95]))
    walls = forecast.final_wall_heights()
    np.testing.assert_array_equal(walls, [m.h[-1, 0] for m in forecast.members])
    stops = forecast.stopping_times()
    assert stops.shape == (4,) and np.all(np.isnan(stops) | (stops <= forecast.t[-1]))
    masses = forecast.quantity(lambda m: float(m.mass()[-1]))
    np.testing.assert_allclose(masses, forecast.quantity("deposit_mass"))
    with pytest.raises(ValueError, match="name_or_callable .* got 'runout'"):
        forecast.quantity_band("runout")


def test_score_is_minus_eq18_of_the_mean_trajectory(fitted, forecast_and_reference):
    forecast, reference = forecast_and_reference
    mean = forecast.mean_trajectory()
    assert isinstance(mean, CollapseTrajectory)
    np.testing.assert_array_equal(mean.h, forecast.mean)
    np.testing.assert_array_equal(mean.u, np.mean([m.u for m in forecast.members], axis=0))
    assert mean.settings["rollout_status"] == "ok" and mean.settings["n_members"] == 4
    assert fitted.score([1.0]) == pytest.approx(-rollout_rmse(reference, mean), rel=1e-12)
    # on one mask the error of the mean is at most the members' mean error (triangle ineq.)
    ref = reference.h[:: round(forecast.t[1] / reference.t[1])][: forecast.t.size]
    n = min(forecast.x.size, ref.shape[1] // 2)
    ref = ref[:, : 2 * n].reshape(ref.shape[0], n, 2).mean(axis=2)  # cells of 0.02 -> 0.04
    rms = [np.sqrt(np.mean((h[:, :n] - ref) ** 2)) for h in forecast.heights]
    assert np.sqrt(np.mean((forecast.mean[:, :n] - ref) ** 2)) <= np.mean(rms) + 1e-15


def test_failed_members_are_left_out_with_a_warning_even_in_parallel(
    fitted, forecast_and_reference
):
    ensemble = copy.deepcopy(fitted).set_params(n_jobs=2)
    ensemble.members_[1].set_params(max_height=0.5)  # fails its first step
    with pytest.warns(
        RolloutWarning,
        match=r"ensemble member 1 failed on configuration 0 "
        r"\(A=1\) at step 1: .*max_height.*3 of 4 members remain",
    ):
        [forecast] = ensemble.predict([1.0])
    assert forecast.member_ids == [0, 2, 3] and list(forecast.failed) == [1]
    assert "max_height" in forecast.failed[1]
    expected, _ = forecast_and_reference
    np.testing.assert_array_equal(forecast.heights, expected.heights[[0, 2, 3]])
    for member in ensemble.members_:
        member.set_params(max_height=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(RolloutError, match="every member .* configuration 0"):
            ensemble.predict([1.0])
        assert ensemble.score([1.0]) == -FAILED_ROLLOUT_ERROR
    assert sum(issubclass(w.category, RolloutWarning) for w in caught) == 8


def test_members_on_different_grids_are_refused():
    a = simulate_collapse(column_width=0.5, dx=0.02, t_end=0.5, domain_length=3.0)
    b = simulate_collapse(column_width=0.5, dx=0.04, t_end=0.5, domain_length=3.0)
    with pytest.raises(ValueError, match="share one grid: member 0 has 150 points of dx=0.02"):
        EnsembleForecast([a, b])
    with pytest.raises(ValueError, match="members must hold at least one"):
        EnsembleForecast([])


def test_bootstrap_fits_members_on_resamples():
    ensemble = CollapseEnsemble(small_forecaster(), n_members=3, bootstrap=True, random_state=0)
    ensemble.fit([0.5, 1.0, 1.5])
    trajs = ensemble.training_trajectories_
    assert len(ensemble.bootstrap_indices_) == 3
    assert any(len(set(idx)) < 3 for idx in ensemble.bootstrap_indices_)
    for member, idx in zip(ensemble.members_, ensemble.bootstrap_indices_, strict=True):
        assert len(idx) == 3 and all(0 <= i < 3 for i in idx)
        assert all(m is trajs[i] for m, i in zip(member.training_trajectories_, idx, strict=True))
        rows = EulerianStencilTransformer(dx=0.04, dt=0.02).collect([trajs[i] for i in idx])[0]
        assert member.n_training_rows_ == rows.shape[0]
    [forecast] = ensemble.predict([0.75])
    assert forecast.t[-1] == pytest.approx(1.0)


def test_clone_params_and_grid_search():
    ensemble = CollapseEnsemble(small_forecaster(), n_members=2, random_state=0)
    params = ensemble.get_params(deep=True)
    assert params[EPSILON] == 10.0 and params["forecaster__t_end"] == 1.0
    other = clone(ensemble).set_params(**{EPSILON: 3.0})
    assert other.forecaster.pipeline[-1].epsilon == 3.0 and params[EPSILON] == 10.0
    search = GridSearchCV(ensemble, {EPSILON: [3.0, 10.0]}, cv=KFold(2))
    search.fit([0.5, 1.0, 1.5, 0.75])
    scores = search.cv_results_["mean_test_score"]
    assert np.all(np.isfinite(scores)) and np.all(scores < 0)
    best = search.best_params_[EPSILON]
    assert best == [3.0, 10.0][int(np.argmax(scores))]
    assert all(regressor(m).epsilon == best for m in search.best_estimator_.members_)


def test_joblib_round_trip_gives_identical_forecasts(fitted, forecast_and_reference, tmp_path):
    path = tmp_path / "ensemble.joblib"
    joblib.dump(fitted, path)
    [again] = joblib.load(path).predict([1.0])
    forecast, _ = forecast_and_reference
    np.testing.assert_array_equal(again.heights, forecast.heights)


@pytest.mark.parametrize("n_members", [0, 1.5, "a", True, -2])
def test_bad_n_members(n_members):
    with pytest.raises(
        ValueError, match=f"n_members must be a positive integer, got {n_members!r}"
    ):
        CollapseEnsemble(small_forecaster(), n_members=n_members).fit([0.5])


@pytest.mark.parametrize("level", [0, 1, -0.1, 1.5, "a", float("nan")])
def test_bad_level(forecast_and_reference, level):
    forecast, _ = forecast_and_reference
    with pytest.raises(ValueError, match=f"level must be .* got {level!r}"):
        forecast.band(level)
    with pytest.raises(ValueError, match=f"level must be .* got {level!r}"):
        forecast.quantity_band("runout_distance", level)


def test_other_bad_arguments(fitted, forecast_and_reference):
    forecast, _ = forecast_and_reference
    with pytest.raises(ValueError, match=r"q must be .* got 1.5"):
        forecast.quantile(1.5)
    for q in ("0.5", True, ["0.1", 0.9], [0.1, True], None):  # were converted, or a bool 1
        with pytest.raises(ValueError, match=rf"q must be .* got {re.escape(repr(q))}"):
            forecast.quantile(q)
    assert forecast.quantile(np.float32(0.5)).shape == forecast.mean.shape
    assert forecast.quantile([0, 1]).shape == (2, *forecast.mean.shape)
    with pytest.raises(ValueError, match="bootstrap must be True or False, got 'yes'"):
        CollapseEnsemble(small_forecaster(), bootstrap="yes").fit([0.5])
    with pytest.raises(TypeError, match="forecaster must be a CollapseForecaster"):
        CollapseEnsemble(object()).fit([0.5])
    with pytest.raises(NotFittedError):
        CollapseEnsemble(small_forecaster()).predict([1.0])
    # verbose="yes" raised Progress's TypeError ('>' between str and int) after the solve
    for verbose in ("yes", 0.5, None, True):
        message = f"verbose must be an integer, got {type(verbose).__name__} {verbose!r}"
        with pytest.raises(TypeError, match=message):
            CollapseEnsemble(small_forecaster(), verbose=verbose).fit([0.5])
        with pytest.raises(TypeError, match=message):
            copy.copy(fitted).set_params(verbose=verbose).predict([1.0])


def test_row_mode_with_bootstrap_passes_sklearn_checks():
    # the default ensemble is checked with every public estimator in test_common.py
    check_estimator(CollapseEnsemble(n_members=2, bootstrap=True, random_state=0))


def test_plot_band_draws_the_band_mean_and_reference(forecast_and_reference):
    forecast, reference = forecast_and_reference
    ax = plot_band(forecast, 0.5, reference=reference, level=0.8)
    n = int(np.argmin(np.abs(forecast.t - 0.5)))
    [band] = ax.collections
    assert isinstance(band, PolyCollection)
    lower, upper = forecast.band(0.8)
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx(lower[n].min()) and ys.max() == pytest.approx(upper[n].max())
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), forecast.mean[n])
    np.testing.assert_array_equal(ax.lines[1].get_ydata(), reference.at_time(0.5)[0])
    assert ax.get_title() == f"t = {forecast.t[n]:.3g}"
    assert band.get_label() == "80% band of 4 members"
    plt.close("all")
    with pytest.raises(TypeError, match="EnsembleForecast"):
        plot_band(reference, 0.5)


def test_plot_runout_distribution(forecast_and_reference):
    forecast, reference = forecast_and_reference
    ax = plot_runout_distribution(forecast, reference=reference)
    bars = ax.containers[0]
    assert sum(bar.get_height() for bar in bars) == 4
    lo, up = forecast.quantity_band("runout_distance")
    span = ax.patches[-1]  # axvspan's rectangle, in data units along x
    assert span.get_x() == pytest.approx(lo) and span.get_x() + span.get_width() == pytest.approx(
        up
    )
    # uncalibrated, the band is the members' counted runouts; the reference is read alike
    assert ax.lines[-1].get_xdata()[0] == pytest.approx(runout_distance(reference))
    plt.close("all")


def test_the_mean_of_a_physical_forecast_keeps_its_column_and_the_cli_prints_its_band(
    tmp_path, capsys
):
    import joblib
    from skgranular.physical import physical_column_of

    from skgranular import PhysicalColumn, cli

    pipe = make_pipeline(EulerianStencilTransformer(dx=0.04, dt=0.02), StandardScaler(),
                         MultiquadricRBFRegressor(epsilon=10, n_centers=300, alpha=1e-3,
                                                  random_state=0))  # fmt: skip
    model = CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0).fit([0.5, 1.5])
    column = PhysicalColumn.from_scaled(0.5, height=0.1, internal_friction_angle=32,
                                        basal_friction_angle=24)  # fmt: skip
    ensemble = CollapseEnsemble(model, n_members=3, random_state=0).fit([0.5, 1.5])
    [forecast] = ensemble.predict([column])
    assert physical_column_of(forecast.mean_trajectory()) == column
    metres = forecast.runout_distances() * column.length_scale
    setattr(model, cli._MODEL_RECORD, {"format_version": cli.MODEL_FORMAT,
                                       "skgranular_version": "0.1.0"})  # fmt: skip
    joblib.dump(model, tmp_path / "m.joblib")
    argv = ["forecast", "--model", str(tmp_path / "m.joblib"), "--height", "0.1", "--width",
            f"{column.width!r}", "--friction", "32", "24", "--ensemble", "3"]  # fmt: skip
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    # the command refits calibrated members (random_state=0) on the model's two columns:
    # they calibrate at most 2/3, so the 90 % interval is unbounded, and says so
    assert "ensemble of 3 members (" in out and "calibrated on 2 training columns" in out
    assert "90 % interval unbounded: 2 training columns calibrate at most 67%" in out
    assert "(not calibrated)" in out
    calibrated = CollapseEnsemble(model, n_members=3, random_state=0, interval="conformal")
    [forecast] = calibrated.fit([0.5, 1.5]).predict([column])
    runout = forecast.quantity_estimate("runout_distance") * column.length_scale
    assert f"runout {runout:.3g} m" in out
    assert np.isfinite(metres).all()


def test_the_mean_of_held_members_is_held_from_the_first_of_them():
    # a member held from t = 1 (u = 0 set) while still moving: the mean's u fell to
    # zero there, and without held_from its stop time was the start of the hold
    from skgranular.quantities import stopping_time

    t, x = np.arange(6) * 0.5, np.array([0.25, 0.75, 1.25])
    h = np.tile([1.0, 0.5, 0.0], (6, 1))
    u = np.zeros((6, 3))
    u[:2, 1] = 0.3
    members = [
        CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0, settings={"held_from": 1.0}),
        CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0, settings={"held_from": 2.0}),
    ]
    mean = EnsembleForecast(members).mean_trajectory()
    assert mean.settings["held_from"] == 1.0
    assert stopping_time(mean) is None
    free = [CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0)]
    assert EnsembleForecast(free).mean_trajectory().settings["held_from"] is None


def test_members_warnings_that_differ_only_in_their_novel_share_are_one_warning():
    from skgranular.exceptions import ExtrapolationWarning
    from skgranular.forecasting.ensemble import _grouped_warnings

    def novel(share):
        return (f"forecast of A=1 left the training data: {share}% of the stencil states it "
                "visited are farther from every training state than 99% of the training "
                "states are (extrapolation_share=0.1).")  # fmt: skip

    wide = "forecast of A=1 extrapolates: its scaled width L = 0.2 is outside the range."
    grouped = _grouped_warnings({
        (ExtrapolationWarning, novel(25)): [1],
        (ExtrapolationWarning, novel(12)): [0, 2],
        (ExtrapolationWarning, wide): [3],
        (UserWarning, novel(40)): [4],
    })  # fmt: skip
    assert grouped == [
        (ExtrapolationWarning, novel("12-25"), [0, 1, 2]),
        (ExtrapolationWarning, wide, [3]),
        (UserWarning, novel(40), [4]),
    ]


def test_each_forecast_is_warned_of_its_own_configurations_warnings_alone(fitted):
    """``warned`` took the messages naming ``of {label} ``: A=3's took those of a physical
    column of A = 3 forecast with it (``"forecast of A=3 (0.3 m high) extrapolates"``)."""
    from skgranular import PhysicalColumn
    from skgranular.exceptions import ExtrapolationWarning

    column = PhysicalColumn(height=0.3, width=0.1)  # A = 3, outside the training range
    with pytest.warns(ExtrapolationWarning):
        physical, scaled = fitted.predict([column, 3.0])
    for forecast, own in ((physical, "A=3 (0.3 m high)"), (scaled, "A=3")):
        messages = [m for found in forecast.warned.values() for m in found]
        assert messages and all(m.startswith(f"forecast of {own} ") for m in messages)
        assert forecast is physical or not any("(0.3 m high)" in m for m in messages), messages


@pytest.mark.parametrize("value", ["1.5", True, np.array([1.0, 2.0]), np.array([1.0]), 1 + 2j])
def test_a_quantity_that_is_no_real_number_is_named(forecast_and_reference, value):
    """A string or a bool was converted (``float("1.5")``, ``True`` as 1), an array or a
    complex number raised float()'s TypeError, naming neither the quantity nor the member."""
    forecast, _ = forecast_and_reference
    with pytest.raises(
        TypeError, match=r"must give a real number or None per member, .* for member 0"
    ):
        forecast.quantity(lambda m: value)
    assert forecast.quantity(lambda m: np.float32(0.5)).tolist() == [0.5] * 4
    assert forecast.quantity(lambda m: np.array(2)).tolist() == [2.0] * 4


def test_a_band_of_a_quantity_some_members_put_at_infinity_reaches_it():
    """Between two infinite ranks (or -inf and a number) numpy's linear interpolation is
    NaN: the band of [1, 1, inf, inf] was (1.0, nan), with a RuntimeWarning."""
    x = np.array([0.25, 0.75])
    members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
                                  u=np.zeros((2, 2)), column_width=0.5)
               for c in (0.1, 0.2, 0.3, 0.4)]  # fmt: skip
    forecast = EnsembleForecast(members)

    def at_infinity(values):
        return lambda m: values[int(round(m.h[1, 1] * 10)) - 1]

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for level in (0.5, 0.8, 0.9):
            assert forecast.quantity_band(at_infinity([1.0, 1.0, np.inf, np.inf]), level) == (
                1.0,
                np.inf,
            )
            lower, upper = forecast.quantity_band(at_infinity([-np.inf, 2.0, 3.0, 4.0]), level)
            assert lower == -np.inf and 3.0 < upper <= 4.0
        assert forecast.quantity_band(at_infinity([1.0, 2.0, 3.0, 4.0]), 0.5) == (1.75, 3.25)
