"""Know when it is guessing: forecasts outside the training range are named."""

import copy
import warnings

import joblib
import numpy as np
import pytest
from skgranular.extrapolation import NOVELTY_QUANTILE, ExtrapolationWarning, TrainingRange
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import CollapseForecaster, EulerianStencilTransformer, MultiquadricRBFRegressor


def small(**kwargs):
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=3, n_centers=300, alpha=1e-3, random_state=0),
    )
    return CollapseForecaster(pipe, solver_dx=0.02, on_failure="flag", **kwargs)


@pytest.fixture(scope="module")
def forecaster():
    return small().fit([0.5, 1.5])


def extrapolation_warnings(forecaster, X, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster.predict(X, **kwargs)
    return [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]


def test_novel_share_counts_states_beyond_the_training_quantile():
    rng = np.random.default_rng(1)
    known = TrainingRange.from_rows(np.array([0.5, 1.0]), rng.normal(size=(8000, 4)))
    # states drawn like the training states are novel at the rate the quantile sets
    share = known.novel_share(rng.normal(size=(20_000, 4)))
    expected = 1 - NOVELTY_QUANTILE
    assert abs(share - expected) < 5 * np.sqrt(expected * (1 - expected) / 20_000) + 0.005
    assert known.novel_share(rng.normal(size=(100, 4)) + 10.0) == 1.0
    assert known.novel_share(np.empty((0, 4))) == 0.0


def test_the_configuration_range_is_the_training_widths():
    known = TrainingRange.from_rows(np.array([0.4, 0.2, 0.8]), np.zeros((10, 2)))
    assert known.configuration_problem(0.2) is None and known.configuration_problem(0.8) is None
    assert "L in [0.2, 0.8]" in known.configuration_problem(0.19)
    assert "L in [0.2, 0.8]" in known.configuration_problem(0.81)


def test_inside_the_range_no_word_outside_a_warning_naming_it(forecaster):
    assert not any("extrapolates" in m for m in extrapolation_warnings(forecaster, [1.0]))
    messages = extrapolation_warnings(forecaster, [3.0])
    assert any("A=3 extrapolates" in m and "A in [0.5, 1.5]" in m for m in messages)


def test_a_warning_names_the_caller_s_line_however_deep_it_was_raised(forecaster):
    # score() reached the warning through predict(): it named a line of forecaster.py,
    # and a search's through scikit-learn's frames; now the caller's own line
    from sklearn.model_selection import cross_val_score

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster.predict([3.0])
        forecaster.score([3.0])
        cross_val_score(small(), [0.5, 1.0, 1.5, 3.0], cv=2)
    found = [w for w in caught if issubclass(w.category, ExtrapolationWarning)]
    assert len(found) >= 3
    assert {w.filename for w in found} == {__file__}


def test_state_share_threshold_and_none(forecaster):
    # a share of 0 flags any novel state at all; a share of 1 never flags states
    strict = small(extrapolation_share=0.0).fit([0.5, 1.5])
    assert any("left the training data" in m for m in extrapolation_warnings(strict, [1.0]))
    lax = small(extrapolation_share=1.0).fit([0.5, 1.5])
    assert not any("left the training data" in m for m in extrapolation_warnings(lax, [3.0]))
    quiet = small(extrapolation_share=None).fit([0.5, 1.5])
    assert extrapolation_warnings(quiet, [3.0]) == []
    # a forecast records the share it was judged by (none is judged without a share)
    [judged], [unjudged] = strict.predict([1.0]), quiet.predict([1.0])
    messages = extrapolation_warnings(strict, [1.0])
    share = judged.settings["novel_share"]
    assert 0.0 < share < 1.0 and any(f"{share:.0%} of the stencil" in m for m in messages)
    assert "novel_share" not in unjudged.settings


@pytest.mark.parametrize("share", [-0.1, 1.5, float("nan"), "a"])
def test_bad_share_is_named(share):
    with pytest.raises((ValueError, TypeError), match="extrapolation_share"):
        small(extrapolation_share=share).fit([0.5, 1.5])


def test_warnings_survive_a_model_file_and_worker_processes(forecaster, tmp_path):
    here = extrapolation_warnings(forecaster, [3.0])  # builds the search tree here
    joblib.dump(forecaster, tmp_path / "m.joblib")
    loaded = joblib.load(tmp_path / "m.joblib")
    assert loaded.training_range_._tree is None  # the file keeps the sample, not the tree
    assert extrapolation_warnings(loaded, [3.0]) == here
    loaded.set_params(n_jobs=2)
    assert extrapolation_warnings(loaded, [3.0, 1.0]) == here


def test_a_model_file_from_before_the_parameter_loads_with_its_default(forecaster, tmp_path):
    old = copy.deepcopy(forecaster)
    del old.__dict__["extrapolation_share"], old.__dict__["training_range_"]
    joblib.dump(old, tmp_path / "old.joblib")
    loaded = joblib.load(tmp_path / "old.joblib")
    assert loaded.get_params()["extrapolation_share"] == 0.1
    [forecast] = loaded.predict([1.0])  # no training range recorded: nothing to check
    np.testing.assert_array_equal(forecast.h, forecaster.predict([1.0])[0].h)


def test_the_one_step_error_is_relative_to_the_whole_flux_not_the_baseline_s_correction():
    """With a flux baseline the model learns a correction of the baseline's face flux;
    the relative error was over that correction's size, which is mostly noise when the
    baseline is close to the data (near one for any material).  It is over the whole
    flux: the same residual, the size of the flux a framework without a baseline learns."""
    from skgranular import ConservativeStencilTransformer, simulate_collapse
    from skgranular.forecasting.extrapolation import one_step_error

    run = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.02)
    errors = {}
    for baseline in ("none", "rusanov"):
        pipe = make_pipeline(
            ConservativeStencilTransformer(dx=0.04, dt=0.02, radius=2, flux_baseline=baseline),
            StandardScaler(),
            MultiquadricRBFRegressor(epsilon=10, n_centers=200, alpha=1e-3, random_state=0),
        )
        rows, targets, _ = pipe[0].collect([run])
        pipe.fit(rows, targets)
        errors[baseline] = one_step_error(pipe, run)
        if baseline == "rusanov":
            wet = pipe[0]._wet_sites(rows)
            residual = pipe.predict(rows[wet])[:, 0] - targets[wet, 0]
            whole = pipe[0].baseline_fluxes(rows[wet]) + targets[wet, 0]
            expected = np.sqrt(np.mean(residual**2) / np.mean(whole**2))
            assert errors[baseline] == pytest.approx(expected, rel=1e-9)
            correction = np.sqrt(np.mean(residual**2) / np.mean(targets[wet, 0] ** 2))
            assert errors[baseline] < 0.5 * correction


@pytest.fixture(scope="module")
def material_runs():
    """A column of the training material and one of another (an inertial friction the
    training runs did not have), on the bins and frames of a measurement."""
    from skgranular import simulate_collapse

    own = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.02)
    other = simulate_collapse(
        column_width=0.5, dx=0.01, output_interval=0.02, inertial_friction=1.0
    )
    return own, other


def conservative(**kwargs):
    from skgranular.forecasting.forecaster import rbf_pipeline

    pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, epsilon=30, n_centers=500)
    return CollapseForecaster(pipe, solver_dx=0.02, **kwargs)


def mismatch_warnings(model, X):
    from skgranular.exceptions import DataMismatchWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecasts = model.predict(X)
    return forecasts, [str(w.message) for w in caught if w.category is DataMismatchWarning]


def first_frames(run, end):
    """The record of ``run`` up to ``end``, as a measurement stopped then would be (not
    known to be at rest)."""
    from skgranular import CollapseTrajectory

    n = int(np.searchsorted(run.t, end + 1e-12, side="right"))
    return CollapseTrajectory(
        t=run.t[:n], x=run.x, h=run.h[:n], u=run.u[:n], column_width=run.column_width
    )


def test_a_forecast_unlike_its_own_frames_warns_with_the_error_it_records(material_runs):
    from skgranular.metrics import data_rmse

    own, other = material_runs
    forecaster = conservative().fit([0.5, 1.5])
    [plain] = forecaster.predict([own])
    assert "data_rmse" not in plain.settings  # None: nothing computed, as before
    # the reference: eq. 18 on the data's bins and frames, the forecast standing after its
    # end (the other material flows on long after it: to t = 13.5 against 1.9)
    errors = {
        name: data_rmse(plain if name == "own" else forecaster.predict([run])[0], run)
        for name, run in (("own", own), ("other", other))
    }
    # the other material's forecast errs more than twice as much as the own one's
    # (measured: 0.088 against 0.033)
    assert errors["other"] > 2 * errors["own"], errors
    model = copy.deepcopy(forecaster).set_params(error_tolerance=1.5 * errors["own"])
    (f_own, f_other), messages = mismatch_warnings(model, [own, other])
    assert f_own.settings["data_rmse"] == pytest.approx(errors["own"], rel=1e-12)
    assert f_other.settings["data_rmse"] == pytest.approx(errors["other"], rel=1e-12)
    np.testing.assert_array_equal(f_own.h, plain.h)  # the check changes no forecast
    [message] = messages
    assert f"RMSE/h0 {errors['other']:.3g}" in message
    assert f"error_tolerance, {1.5 * errors['own']:.3g}" in message
    assert f"to t = {float(other.t[-1]):.3g}" in message
    # a column without frames (an aspect ratio, a single profile) has nothing to check
    assert mismatch_warnings(model, [1.0, first_frames(own, 0.0)])[1] == []


def test_a_partial_record_is_held_to_the_tolerance_at_its_end(material_runs):
    """A curve (times, tolerances): a record that stops early is compared over its own
    frames and held to the tolerance where they end; the whole record to the last."""
    from skgranular.metrics import data_rmse

    own, _ = material_runs
    forecaster = conservative().fit([0.5, 1.5])
    [plain] = forecaster.predict([own])
    early = first_frames(own, 0.5)
    early_error = data_rmse(plain, early)
    whole_error = data_rmse(plain, own)
    # between the two: the early one within 2x its own error, the whole beyond half its
    curve = ((0.5, float(own.t[-1])), (2 * early_error, 0.5 * whole_error))
    model = copy.deepcopy(forecaster).set_params(error_tolerance=curve)
    ([f_early, f_whole]), messages = mismatch_warnings(model, [early, own])
    assert f_early.settings["data_rmse"] == pytest.approx(early_error, rel=1e-12)
    [message] = messages
    assert f"RMSE/h0 {whole_error:.3g}" in message
    assert f_whole.settings["data_rmse"] == pytest.approx(whole_error, rel=1e-12)
    # the same frames known to be at rest are a whole record (its deposit then stands to
    # the forecast's end): held to the curve's last value, not to the value where it ends
    from skgranular import CollapseTrajectory

    at_rest = CollapseTrajectory(
        t=early.t, x=early.x, h=early.h, u=early.u, column_width=early.column_width,
        t_rest=float(early.t[-1]),
    )  # fmt: skip
    assert data_rmse(plain, at_rest) > 0.5 * whole_error  # so the last value is exceeded
    [_], messages = mismatch_warnings(model, [at_rest])
    [message] = messages
    assert f"error_tolerance for a whole record, {0.5 * whole_error:.3g}" in message


@pytest.mark.parametrize(
    "curve", [((1.0, 0.5), (0.1, 0.1)), ((0.5,), (0.1, 0.2)), ((0.5, 1.0), (0.1, -0.1)),
              ((0.5, float("nan")), (0.1, 0.1)), (("a", "b"), (1, 2))]
)  # fmt: skip
def test_a_bad_tolerance_curve_is_named(curve, forecaster):
    with pytest.raises(ValueError, match="error_tolerance must be None"):
        copy.deepcopy(forecaster).set_params(error_tolerance=curve).predict([1.0])


def test_an_average_checks_its_mean_forecast_once(material_runs):
    from skgranular.forecasting.averaging import AveragedForecaster
    from skgranular.metrics import data_rmse

    own, other = material_runs
    average = AveragedForecaster(conservative(error_tolerance=1e-6), n_members=3, random_state=0)
    average.fit([0.5, 1.5])
    [mean], messages = mismatch_warnings(average, [other])
    assert len(messages) == 1 and "members" not in messages[0]  # one warning, the mean's
    expected = data_rmse(mean, other)
    assert mean.settings["data_rmse"] == pytest.approx(expected, rel=1e-12)
    assert f"RMSE/h0 {expected:.3g}" in messages[0]


@pytest.mark.parametrize("tolerance", [-0.1, 0.0, float("nan"), "0.1", True])
def test_bad_error_tolerance_is_named(tolerance, forecaster):
    with pytest.raises((TypeError, ValueError), match="error_tolerance"):
        copy.deepcopy(forecaster).set_params(error_tolerance=tolerance).predict([1.0])


def test_an_ensemble_s_members_do_not_check_by_the_template_s_tolerance(material_runs):
    """The template's tolerance was set from its own folds: the members (which skip
    columns) would warn on their own fits, and the default path (rollouts together) and
    the joblib one would differ."""
    from skgranular import CollapseEnsemble
    from skgranular.forecasting import ensemble as ensemble_module

    _, other = material_runs
    for together in (True, False):
        ensemble_module.ROLL_OUT_TOGETHER = together
        try:
            band = CollapseEnsemble(conservative(error_tolerance=1e-6), n_members=3).fit(
                [0.5, 1.0, 1.5]
            )
            _, messages = mismatch_warnings(band, [other])
        finally:
            ensemble_module.ROLL_OUT_TOGETHER = True
        assert messages == []
        assert all(m.error_tolerance is None for m in band.members_)


def test_a_tolerance_curve_survives_a_model_file(material_runs, tmp_path):
    from skgranular import load_model, save_model

    own, _ = material_runs
    curve = ((0.5, 1.0, 1.9), (0.2, 0.1, 0.05))
    model = conservative(error_tolerance=curve).fit([0.5, 1.5])
    save_model(model, tmp_path / "m.npz")
    loaded = load_model(tmp_path / "m.npz")
    assert loaded.error_tolerance == curve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        [a], [b] = model.predict([own]), loaded.predict([own])
    assert a.settings["data_rmse"] == b.settings["data_rmse"]


def test_a_fold_without_error_gives_a_tolerance_a_forecaster_accepts():
    """A fold forecast of exact data errs 0: twice it is no tolerance, and a curve of
    zeros would make every predict refuse its parameters."""
    from skgranular.forecasting.extrapolation import check_error_tolerance, tolerance_at
    from skgranular.forecasting.recipe import _error_tolerance

    curve = _error_tolerance([((0.1, 0.2), (0.0, 0.0)), ((0.15, 0.3), (0.02, 0.01))], [0, 1], {0})
    check_error_tolerance(curve)  # no error
    assert 0.0 < tolerance_at(curve, 0.2) < 1e-300
    # the uncounted fold is left out; counted, it sets the envelope
    curve = _error_tolerance([((0.1, 0.2), (0.0, 0.0)), ((0.15, 0.3), (0.02, 0.01))], [0, 1],
                             {0, 1})  # fmt: skip
    assert tolerance_at(curve, 0.15) == pytest.approx(0.04)
    assert tolerance_at(curve, 1.0) == pytest.approx(0.02)
