"""Conformal intervals: the finite-sample quantiles on known distributions, and
CollapseEnsemble(interval="conformal"): its folds, calibrated bands, and refusals."""

import math
import warnings
from dataclasses import fields, replace

import numpy as np
import pytest
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseEnsemble,
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
)
from skgranular.core.base import RolloutStatus
from skgranular.exceptions import ExtrapolationWarning, RolloutWarning
from skgranular.forecasting.conformal import (
    CALIBRATED_QUANTITIES,
    ConformalCalibration,
    finite_sample_quantile,
    max_level,
    pool_calibrations,
    pooled_quantile,
    quantity_functions,
)

TRAIN = [0.5, 0.75, 1.0, 1.25, 1.5]


def small_forecaster():
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=300, alpha=1e-3, random_state=0),
    )
    return CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0)


@pytest.fixture(scope="module")
def conformal():
    return CollapseEnsemble(
        small_forecaster(), n_members=6, random_state=0, interval="conformal"
    ).fit(TRAIN)


def test_finite_sample_quantile_covers_a_new_score_at_its_rank():
    rng = np.random.default_rng(0)
    n, trials = 19, 20_000
    scores = np.abs(rng.standard_t(3, size=(trials, n + 1)))  # heavy tails: no shape assumed
    for level in (0.5, 0.8, 0.9):
        q = np.array([finite_sample_quantile(s[:n], level) for s in scores])
        covered = float(np.mean(scores[:, n] <= q))
        exact = math.ceil((n + 1) * level) / (n + 1)  # 0.5, 0.8, 0.9 for n = 19
        assert abs(covered - exact) < 4 * math.sqrt(exact * (1 - exact) / trials)


def test_finite_sample_quantile_ranks_by_hand_and_grows_with_the_level():
    """A level so small that ``(n + 1) level`` fell below the rounding tolerance ranked
    0, and ``sort(scores)[-1]`` gave the largest score: the band at 1e-13 was the widest."""
    scores = np.array([0.5, 0.1, 0.4, 0.2, 0.3])  # n = 5
    levels = [5e-324, 1e-300, 1e-13, 1e-12, 1e-9, 0.1, 0.2, 0.5, 0.6, 0.8, 5 / 6]
    for level in levels:
        rank = max(1, math.ceil(6 * level))  # the ceil((n + 1) level)-th smallest
        assert finite_sample_quantile(scores, level) == np.sort(scores)[rank - 1]
    got = [finite_sample_quantile(scores, level) for level in levels]
    assert got == sorted(got)
    assert finite_sample_quantile(scores, 0.84) == math.inf


def test_few_columns_give_an_unbounded_interval_never_a_narrower_one():
    assert max_level(9) == pytest.approx(0.9)
    assert finite_sample_quantile(np.arange(9.0), 0.9) == 8.0  # the largest of nine
    assert finite_sample_quantile(np.arange(8.0), 0.9) == math.inf
    assert finite_sample_quantile([1.0, np.nan, 2.0], 0.5) == 2.0  # NaN ranks last
    assert pooled_quantile([np.ones(50)] * 4, 0.8) == 1.0
    assert pooled_quantile([np.ones(50)] * 4, 0.81) == math.inf
    assert pooled_quantile([], 0.5) == math.inf
    with pytest.raises(ValueError, match="level must be .* got 1.0"):
        finite_sample_quantile([1.0], 1.0)


def test_pooled_quantile_covers_points_of_new_columns_at_its_level():
    # each column errs on its own scale (its bias of difficulty), its points around it
    rng = np.random.default_rng(1)
    trials, n = 400, 12
    for level in (0.5, 0.9):
        shares = []
        for _ in range(trials):
            scales = rng.lognormal(0.0, 0.3, size=n + 1)
            sizes = rng.integers(50, 200, size=n + 1)
            cols = [np.abs(rng.normal(0.0, s, size=k)) for s, k in zip(scales, sizes, strict=True)]
            q = pooled_quantile(cols[:n], level)
            shares.append(np.mean(cols[n] <= q))
        # the mean share over new columns is the level, to the sampling error of the trials
        assert abs(np.mean(shares) - level) < 4 * np.std(shares) / math.sqrt(trials) + 0.01


def test_jackknife_interval_removes_a_shared_bias_and_covers():
    rng = np.random.default_rng(2)
    trials, n, bias = 4000, 19, 0.5
    covered, widths = 0, []
    for _ in range(trials):
        r = bias + rng.normal(0.0, 0.1, size=n + 1)  # truth - estimate, per column
        cal = ConformalCalibration([np.zeros(1)] * n, {"runout_distance": r[:n]}, np.ones(n))
        lo, hi = cal.quantity_interval("runout_distance", 1.0, 0.9)
        covered += lo <= 1.0 + r[n] <= hi
        widths.append(hi - lo)
    assert abs(covered / trials - 0.9) < 4 * math.sqrt(0.09 / trials) + 0.01
    assert np.mean(widths) < 2 * bias  # centred on the bias, not stretched to reach it


def test_members_skip_folds_and_the_calibration_scores_them(conformal):
    assert conformal.held_out_ == [[0, 3], [1, 4], [2], [0, 3], [1, 4], [2]]
    for member, out in zip(conformal.members_, conformal.held_out_, strict=True):
        widths = [t.column_width for t in member.training_trajectories_]
        expected = [t.column_width for j, t in enumerate(conformal.training_trajectories_)
                    if j not in out]  # fmt: skip
        assert widths == expected
    cal = conformal.calibration_
    assert cal.n_columns == 5 and cal.failed == [0] * 5
    assert set(cal.residuals) == set(CALIBRATED_QUANTITIES)
    assert all(e.size > 10 and np.all(e >= 0) for e in cal.height_errors)
    assert conformal.calibration_seconds_ > 0


def test_calibrated_bands_are_the_mean_plus_minus_the_halfwidth(conformal):
    [forecast] = conformal.predict([0.9])
    assert forecast.interval == "conformal" and forecast.refusal is None
    q = conformal.calibration_.height_halfwidth(0.8)
    lower, upper = forecast.band(0.8)
    np.testing.assert_allclose(upper, forecast.mean + q)
    np.testing.assert_allclose(lower, np.maximum(forecast.mean - q, 0.0))
    lo, hi = forecast.quantity_band("runout_distance", 0.8)
    assert lo < forecast.quantity_estimate("runout_distance") < hi
    # five columns calibrate at most 5/6: a 90 % interval is unbounded
    assert forecast.quantity_band("runout_distance", 0.9) == (-math.inf, math.inf)
    assert np.isinf(forecast.band(0.9)[1]).all()
    with pytest.raises(ValueError, match="calibrated intervals exist for .* got 'deposit_mass'"):
        forecast.quantity_band("deposit_mass", 0.8)


def test_bands_outside_the_training_range_are_never_narrower_than_inside(conformal):
    [inside] = conformal.predict([1.0])
    with pytest.warns(ExtrapolationWarning, match=r"ensemble members? [\d, ]+ \(\d+ of 6\): "):
        [outside] = conformal.predict([3.0])
    assert "A=3" in outside.refusal and "outside the training range" in outside.refusal
    assert outside.warned and set(outside.warned) <= set(range(6))
    for level in (0.5, 0.8):
        lo_in, up_in = inside.band(level)
        lo_out, up_out = outside.band(level)
        assert (up_out - lo_out).min() >= (up_in - lo_in).max()
        for name in CALIBRATED_QUANTITIES:
            a, b = inside.quantity_band(name, level)
            c, d = outside.quantity_band(name, level)
            assert (c, d) == (-math.inf, math.inf)  # inside, NaN without a value (no rest)
            assert not d - c < b - a
    spread = CollapseEnsemble(small_forecaster(), n_members=3, random_state=0).fit(TRAIN)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        [far] = spread.predict([3.0])
    assert far.refusal is not None and np.isinf(far.band(0.9)[1]).all()


def test_conformal_refuses_what_it_cannot_calibrate():
    with pytest.raises(ValueError, match="interval must be .spread. or .conformal., got .bands."):
        CollapseEnsemble(small_forecaster(), interval="bands").fit(TRAIN)
    with pytest.raises(ValueError, match="bootstrap=True resamples them otherwise"):
        CollapseEnsemble(small_forecaster(), interval="conformal", bootstrap=True).fit(TRAIN)
    with pytest.raises(ValueError, match=r"got 1 column\(s\)"):
        CollapseEnsemble(small_forecaster(), n_members=2, interval="conformal").fit([1.0])
    with pytest.raises(ValueError, match="n_members=2"):
        CollapseEnsemble(small_forecaster(), n_members=2, interval="conformal").fit(TRAIN)
    with pytest.raises(ValueError, match="not site rows"):
        CollapseEnsemble(interval="conformal").fit(np.zeros((4, 3)), np.zeros((4, 2)))


def test_relative_scores_cover_errors_that_grow_with_the_estimate():
    # the error of each column is proportional to its value: in absolute units the
    # small columns are over-covered and the large under-covered; relative units cover both
    rng = np.random.default_rng(3)
    trials, n = 3000, 19
    hits = {"absolute": [0, 0], "relative": [0, 0]}
    for _ in range(trials):
        m = rng.uniform(1.0, 10.0, size=n + 1)
        r = m * (0.2 + rng.normal(0.0, 0.05, size=n + 1))
        cal = ConformalCalibration([np.zeros(1)] * n, {"runout_distance": r[:n]}, np.ones(n),
                                   estimates={"runout_distance": m[:n]})  # fmt: skip
        for scale in hits:
            lo, hi = cal.with_options(scale=scale).quantity_interval("runout_distance", m[n], 0.9)
            hits[scale][int(m[n] > 5.5)] += lo <= m[n] + r[n] <= hi
    tol = 4 * math.sqrt(0.09 / (trials / 2)) + 0.02
    small, large = (h / (trials / 2) for h in hits["relative"])
    assert abs(small - 0.9) < tol and abs(large - 0.9) < tol
    small, large = (h / (trials / 2) for h in hits["absolute"])
    assert small > 0.93 and large < 0.88  # 0.945 and 0.862, the sampling error 0.008


def test_spread_scores_need_the_members_spread():
    cal = ConformalCalibration([np.zeros(1)] * 9, {"runout_distance": np.linspace(0, 1, 9)},
                               np.ones(9), spreads={"runout_distance": np.full(9, 0.5)},
                               scale="spread")  # fmt: skip
    lo, hi = cal.quantity_interval("runout_distance", 2.0, 0.5, spread=1.0)
    wide = cal.quantity_interval("runout_distance", 2.0, 0.5, spread=2.0)
    assert wide[1] - wide[0] == pytest.approx(2 * (hi - lo))  # the width follows the spread
    with pytest.raises(ValueError, match="scale='spread' sizes the interval .* got None"):
        cal.quantity_interval("runout_distance", 2.0, 0.5)
    with pytest.raises(ValueError, match="scale='relative' divides .* estimates has none"):
        ConformalCalibration([np.zeros(1)], {"runout_distance": np.zeros(1)}, np.ones(1),
                             scale="relative")  # fmt: skip
    with pytest.raises(ValueError, match="scale must be one of .* got 'log'"):
        cal.with_options(scale="log")


def test_pooled_calibrations_reach_levels_that_one_cannot(conformal):
    cal = conformal.calibration_
    assert cal.interior.tolist() == [False, True, True, True, False]
    inner = cal.with_options(columns="interior")
    assert inner.n_columns == 3 and inner.max_level == pytest.approx(0.75)
    assert inner.height_halfwidth(0.7) == pooled_quantile(
        [cal.height_errors[j] for j in (1, 2, 3)], 0.7
    )
    assert set(cal.estimates) == set(cal.spreads) == set(CALIBRATED_QUANTITIES)
    pooled = pool_calibrations([cal, cal], scale="relative")
    assert pooled.n_columns == 10 and pooled.max_level >= 0.9 > cal.max_level
    assert pooled.scale == "relative" and np.isfinite(pooled.height_halfwidth(0.9))
    np.testing.assert_array_equal(
        pooled.residuals["runout_distance"], np.tile(cal.residuals["runout_distance"], 2)
    )
    with pytest.raises(TypeError, match="non-empty sequence of ConformalCalibration"):
        pool_calibrations([])


def test_fold_pairing_cancels_a_bias_each_fold_shares():
    # each fold's model has its own bias, shared by every column it forecasts: paired
    # with its own fold's forecast of the new column, a residual carries it over exactly
    rng = np.random.default_rng(4)
    trials, n, folds, level = 2000, 12, 3, 0.8
    column_folds = np.arange(n) % folds
    hits, widths = {"ensemble": 0, "fold": 0}, {"ensemble": [], "fold": []}
    for _ in range(trials):
        bias = rng.uniform(0.2, 0.7, size=folds)
        r = bias[column_folds] + rng.normal(0.0, 0.02, size=n)
        truth = 1.0
        by_fold = {f: truth - bias[f] - rng.normal(0.0, 0.02) for f in range(folds)}
        estimate = float(np.median(list(by_fold.values())))
        cal = ConformalCalibration([np.zeros(1)] * n, {"runout_distance": r}, np.ones(n),
                                   column_folds=column_folds)  # fmt: skip
        for pairing in hits:
            lo, hi = cal.with_options(pairing=pairing).quantity_interval(
                "runout_distance", estimate, level, fold_estimates=by_fold
            )
            hits[pairing] += lo <= truth <= hi
            widths[pairing].append(hi - lo)
    assert hits["fold"] / trials > level - 4 * math.sqrt(level * (1 - level) / trials)
    assert np.mean(widths["fold"]) < np.mean(widths["ensemble"]) / 3
    with pytest.raises(ValueError, match="pairing='fold' needs fold_estimates"):
        cal.with_options(pairing="fold").quantity_interval("runout_distance", 1.0, 0.5)
    with pytest.raises(ValueError, match="pairing='fold' .* needs column_folds"):
        ConformalCalibration([np.zeros(1)], {"runout_distance": np.zeros(1)}, np.ones(1),
                             pairing="fold")  # fmt: skip
    with pytest.raises(ValueError, match="pooled calibrations pair with the ensemble's"):
        pool_calibrations([cal, cal], pairing="fold")


def test_fold_pooled_scores_cover_at_their_level_however_the_folds_correlate():
    # two folds, each with its own bias; at any column their errors correlate by rho.
    # The estimate (the median of the paired values) pools both folds, so it errs like
    # their mean: "fold" scores one fold's error and over-covers where the folds err
    # independently; "fold-pooled" measures how much they disagree on probe columns and
    # covers at about its level for any rho
    rng = np.random.default_rng(6)
    trials, n, folds, n_probes, noise = 1500, 12, 2, 6, 0.1
    column_folds = np.arange(n) % folds
    levels = (0.5, 0.7, 0.9)
    for rho in (0.0, 0.8):
        chol = np.linalg.cholesky(noise**2 * ((1 - rho) * np.eye(folds) + rho))
        hits = {p: dict.fromkeys(levels, 0) for p in ("fold", "fold-pooled")}
        factors = []
        for _ in range(trials):
            bias = rng.uniform(0.2, 0.7, size=folds)
            at_columns = (chol @ rng.normal(size=(folds, n))).T  # both folds, every column
            r = bias[column_folds] + at_columns[np.arange(n), column_folds]
            new = chol @ rng.normal(size=folds)
            by_fold = {f: 1.0 - bias[f] - new[f] for f in range(folds)}
            at_probes = (chol @ rng.normal(size=(folds, n_probes))).T
            probes = 3.0 - bias - at_probes  # any truth: it cancels between the folds
            cal = ConformalCalibration(
                [np.zeros(1)] * n, {"runout_distance": r}, np.ones(n),
                column_folds=column_folds, pairing="fold-pooled",
                probe_fold_estimates={"runout_distance": probes},
            )  # fmt: skip
            factors.append(cal.pooling_factor("runout_distance"))
            for pairing, counts in hits.items():
                one = cal.with_options(pairing=pairing)
                for level in levels:
                    lo, hi = one.quantity_interval("runout_distance", 0.5, level,
                                                   fold_estimates=by_fold)  # fmt: skip
                    counts[level] += lo <= 1.0 <= hi
        # the factor follows sqrt((1 + rho) / 2), the error of a mean of two folds
        assert abs(np.median(factors) - math.sqrt((1 + rho) / 2)) < 0.08
        for level in levels:
            pooled, fold = hits["fold-pooled"][level] / trials, hits["fold"][level] / trials
            # not a finite-sample bound (the scores are not the estimate's own), so
            # within 0.04 of nominal plus four standard errors of the trials
            assert abs(pooled - level) < 0.04 + 4 * math.sqrt(level * (1 - level) / trials)
            if rho == 0.0:
                assert fold > level + 0.07
    # without probes the folds are taken to err alike: the factor is 1, never below
    alike = ConformalCalibration([np.zeros(1)] * n, {"runout_distance": r}, np.ones(n),
                                 column_folds=column_folds, pairing="fold-pooled")  # fmt: skip
    assert alike.pooling_factor("runout_distance") == 1.0
    assert math.isnan(alike.fold_disagreement("runout_distance"))
    # a fold with one column, or missing at the new column, leaves its columns unscored
    cal = ConformalCalibration([np.zeros(1)] * 3, {"runout_distance": np.zeros(3)},
                               np.ones(3), column_folds=np.array([0, 0, 1]),
                               pairing="fold-pooled")  # fmt: skip
    scores = cal._pooled_scores("runout_distance", np.array([1.0, 1.0, 1.0]))
    assert scores[2] == math.inf and np.isfinite(scores[:2]).all()
    # a missing paired value is unscored; its residual still corrects its fold-mate
    scores = cal._pooled_scores("runout_distance", np.array([1.0, np.nan, 1.0]))
    assert np.isfinite(scores[0]) and np.isinf(scores[1:]).all()
    with pytest.raises(ValueError, match="pairing='fold-pooled' needs fold_estimates"):
        cal.quantity_interval("runout_distance", 1.0, 0.5)


def test_an_ensemble_pairs_each_column_with_its_fold(conformal):
    cal = conformal.calibration_.with_options(pairing="fold")
    assert cal.column_folds.tolist() == [0, 1, 2, 0, 1]  # column j in fold j mod 3
    [forecast] = conformal.predict([0.9])
    forecast.calibration = cal
    by_fold = forecast._fold_medians("runout_distance")
    runouts = forecast.runout_distances(interpolate=True)  # as calibrated
    for fold in range(3):
        mine = [v for k, v in zip(forecast.member_ids, runouts, strict=True) if k % 3 == fold]
        assert by_fold[fold] == pytest.approx(np.median(mine))
    lo, hi = forecast.quantity_band("runout_distance", 0.8)
    assert lo <= forecast.quantity_estimate("runout_distance") <= hi


def test_a_band_most_members_failed_on_is_refused_not_narrowed(conformal, monkeypatch):
    import skgranular.forecasting.ensemble as ensemble_module

    real = ensemble_module._member_forecasts
    calls = iter(range(6))

    def failing(member, configs):  # members 0 to 3 of 6 fail on every configuration
        forecasts, caught = real(member, configs)
        if next(calls) < 4:
            for f in forecasts:
                f.settings.update(RolloutStatus("mass drifted", 3).to_settings())
        return forecasts, caught

    [before] = conformal.predict([1.0])
    # one by one, so that each member's forecasts pass through _member_forecasts
    monkeypatch.setattr(ensemble_module, "ROLL_OUT_TOGETHER", False)
    monkeypatch.setattr(ensemble_module, "_member_forecasts", failing)
    with pytest.warns(RolloutWarning, match="2 of 6 members remain"):
        [after] = conformal.predict([1.0])
    assert after.n_failed == 4 and sorted(after.failed) == [0, 1, 2, 3]
    assert "4 of 6 members failed on it (more than half)" in after.refusal
    for level in (0.5, 0.8):
        assert np.isinf(after.band(level)[1]).all()
        assert after.quantity_band("runout_distance", level) == (-math.inf, math.inf)
        a, b = before.band(level)
        assert np.isfinite(b).all() and (b - a).max() < np.inf


def test_the_ensemble_pairs_by_member_by_default_and_checks_the_pairing(conformal):
    assert conformal.pairing == "member" and conformal.calibration_.pairing == "member"
    [forecast] = conformal.predict([0.9])
    cal = conformal.calibration_.with_options(pairing="fold")
    forecast.calibration = cal
    by_fold = forecast._fold_medians("runout_distance")
    v = [by_fold[f] + r for f, r in zip(cal.column_folds, cal.residuals["runout_distance"],
                                        strict=True)]  # fmt: skip
    assert forecast.quantity_estimate("runout_distance") == pytest.approx(np.median(v))
    with pytest.raises(ValueError, match="pairing must be .* got 'nearest'"):
        CollapseEnsemble(small_forecaster(), interval="conformal", pairing="nearest").fit(TRAIN)


def test_a_fold_pooled_ensemble_measures_its_folds_on_probes_none_learned_from():
    ensemble = CollapseEnsemble(
        small_forecaster(), n_members=4, random_state=0, interval="conformal",
        calibration_folds=2, pairing="fold-pooled",
    ).fit(TRAIN)  # fmt: skip
    probes = ensemble._probes()
    # geometric midpoints of neighbouring training columns: no member learned from them
    assert probes == pytest.approx(np.sqrt(np.multiply(TRAIN[1:], TRAIN[:-1])))
    cal = ensemble.calibration_
    table = cal.probe_fold_estimates["runout_distance"]
    assert table.shape == (len(probes), 2)
    forecasts = ensemble.predict(probes)
    for p, forecast in enumerate(forecasts):
        runouts = forecast.runout_distances(interpolate=True)
        for fold in (0, 1):
            mine = [v for k, v in zip(forecast.member_ids, runouts, strict=True) if k % 2 == fold]
            assert table[p, fold] == pytest.approx(np.median(mine))
    factor = cal.pooling_factor("runout_distance")
    assert 1 / math.sqrt(2) - 1e-12 <= factor <= 1.0
    # the probes are forecast only for this pairing; without them the factor is 1
    assert cal.with_options(pairing="fold").probe_fold_estimates is not None
    plain = CollapseEnsemble(small_forecaster(), n_members=4, random_state=0,
                             interval="conformal", calibration_folds=2).fit(TRAIN)  # fmt: skip
    assert plain.calibration_.probe_fold_estimates is None
    assert (
        plain.calibration_.with_options(pairing="fold-pooled").pooling_factor("runout_distance")
        == 1.0
    )


def test_columns_that_do_not_know_their_aspect_ratio_get_no_probes():
    import copy

    ensemble = CollapseEnsemble(
        small_forecaster(), n_members=4, random_state=0, interval="conformal",
        calibration_folds=2, pairing="fold-pooled",
    ).fit(TRAIN)  # fmt: skip
    anonymous = []
    for t in ensemble.training_trajectories_:
        t = copy.copy(t)
        t.aspect_ratio = None
        anonymous.append(t)
    ensemble.training_trajectories_ = anonymous
    assert ensemble._probes() == []


def test_a_fold_pooled_fit_without_probes_still_counts_every_step(capsys):
    # verbose progress counts the probes' forecasts; without probes (a column that does
    # not know its aspect ratio) they are counted done at once, so the count ends full
    import copy

    trajs = []
    for a in TRAIN:
        t = copy.copy(small_forecaster().fit([a]).training_trajectories_[0])
        t.aspect_ratio = None
        trajs.append(t)
    ensemble = CollapseEnsemble(small_forecaster(), n_members=4, random_state=0,
                                interval="conformal", calibration_folds=2,
                                pairing="fold-pooled", verbose=1).fit(trajs)  # fmt: skip
    assert ensemble.calibration_.probe_fold_estimates is None
    err = capsys.readouterr().err
    assert "12/12" in err and "no probe columns" in err


def test_fold_pooled_intervals_of_folds_of_one_column_are_unbounded_never_narrow():
    # leave one column out: no column has a fold-mate to be scored against
    n = 10
    cal = ConformalCalibration([np.zeros(1)] * n, {"runout_distance": np.linspace(0, 1, n)},
                               np.ones(n), column_folds=np.arange(n),
                               pairing="fold-pooled")  # fmt: skip
    by_fold = {f: 1.0 for f in range(n)}
    assert cal.quantity_interval("runout_distance", 1.0, 0.5, fold_estimates=by_fold) == (
        -math.inf,
        math.inf,
    )


def test_the_calibrated_runout_and_stop_time_are_read_within_a_cell(conformal, tmp_path):
    """An ensemble calibrates the interpolated runout and stop time and says so; its
    estimate is the bias-corrected median of the members' interpolated runouts; a model
    file keeps the record; a calibration that records none (an older file's) is read as
    counted, its estimate from the members' counted runouts."""
    from skgranular import load_model, save_model

    cal = conformal.calibration_
    assert cal.quantity_definitions == "interpolated"
    [forecast] = conformal.predict([0.9])
    within = forecast.runout_distances(interpolate=True)
    counted = forecast.runout_distances()
    assert not np.allclose(within, counted)  # the two readings differ on this forecast
    assert forecast._median("runout_distance") == pytest.approx(np.median(within))
    forecast.calibration = replace(cal, quantity_definitions="counted")
    assert forecast._median("runout_distance") == pytest.approx(np.median(counted))
    assert forecast._function("stopping_time") is quantity_functions("counted")["stopping_time"]
    forecast.calibration = cal
    import matplotlib

    matplotlib.use("Agg")
    from skgranular.plotting import plot_runout_distribution

    reference = conformal.training_trajectories_[2]
    ax = plot_runout_distribution(forecast, reference=reference)
    assert ax.lines[-1].get_xdata()[0] == pytest.approx(
        quantity_functions()["runout_distance"](reference)
    )
    assert ax.lines[-1].get_xdata()[0] != pytest.approx(
        quantity_functions("counted")["runout_distance"](reference)
    )
    save_model(conformal, tmp_path / "e.pkl", format="pickle")
    assert (
        load_model(tmp_path / "e.pkl", allow_pickle=True).calibration_.quantity_definitions
        == "interpolated"
    )
    old = object.__new__(ConformalCalibration)  # unpickled from a file that predates it
    assert old.quantity_definitions == "counted"
    state = {f.name: getattr(cal, f.name) for f in fields(cal) if f.name != "quantity_definitions"}
    assert ConformalCalibration(**state).quantity_definitions == "counted"
    with pytest.raises(ValueError, match="quantity_definitions must be one of"):
        replace(cal, quantity_definitions="rounded")
    with pytest.raises(ValueError, match=r"read their quantities alike to be pooled"):
        pool_calibrations([cal, replace(cal, quantity_definitions="counted")])


def test_replicas_of_a_column_are_refused_and_distinct_columns_fold_as_before():
    """Two training columns of one width (replicas, or one column given twice) would be
    two calibration columns and one could be left out while its twin is learned from:
    refused, naming them.  Distinct columns fold as j mod F."""
    plain = CollapseEnsemble(
        small_forecaster(), n_members=3, random_state=0, interval="conformal"
    ).fit(TRAIN)
    assert plain.held_out_ == [[0, 3], [1, 4], [2]]
    assert plain.calibration_.column_folds.tolist() == [0, 1, 2, 0, 1]
    with pytest.raises(ValueError, match=r"columns \[0, 2\] share the scaled width"):
        CollapseEnsemble(small_forecaster(), n_members=3, interval="conformal").fit(
            [0.5, 0.75, 0.5, 1.0]
        )
    # the spread of the members needs no calibration columns: replicas are fine there
    spread = CollapseEnsemble(small_forecaster(), n_members=2, random_state=0)
    assert len(spread.fit([0.5, 0.75, 0.5, 1.0]).training_trajectories_) == 4


def test_replicas_scaled_through_their_own_h0_are_refused_too():
    """Runs of one column scaled through their own measured h0 (the DEM benchmark's
    replicas) differ in width by its scatter, not to a millionth: they are known by their
    stated aspect ratio, and a conformal calibration refuses them, naming them."""
    from skgranular.io.dem_benchmark import load_dem_benchmark

    columns = load_dem_benchmark("glass", [0.75, 1.5, 3.0])
    replicas = [run for column in columns for run in column.replicas]
    widths = [float(r.column_width) for r in replicas[:3]]
    assert len(set(widths)) == 3 and max(widths) / min(widths) - 1 > 1e-6
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.1, dt=0.05),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=300, alpha=1e-3, random_state=0),
    )
    ensemble = CollapseEnsemble(CollapseForecaster(pipe), n_members=3, interval="conformal")
    runs = r"columns \[0, 1, 2\] are runs of one column, glass A = 0.75"
    with pytest.raises(ValueError, match=runs):
        ensemble.fit(replicas)
    # their means, one a column, are distinct columns
    assert len(ensemble.fit([c.mean for c in columns]).training_trajectories_) == 3


def test_a_skipped_column_a_member_cannot_forecast_scores_as_its_failure():
    """A training column narrower than one of the members' cells: the members that skip
    it cannot forecast it (predict refuses it), so it scores as a failure of theirs, and
    the calibration goes on instead of stopping the fit."""
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.05, dt=0.025),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10, n_centers=150, alpha=1e-4, random_state=0),
    )
    member = CollapseForecaster(pipe, solver_dx=0.005)
    from skgranular.exceptions import UnresolvedColumnError

    with pytest.raises(UnresolvedColumnError, match="narrower than one of the framework's cells"):
        member.fit([0.5, 1.0]).predict([12.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # members trained on the narrow column fail, flagged
        ensemble = CollapseEnsemble(member, n_members=3, random_state=0, interval="conformal").fit(
            [0.5, 0.75, 1.0, 12.0]
        )
    cal = ensemble.calibration_
    assert ensemble.held_out_[0] == [0, 3]
    assert cal.failed[3] == 1  # its one member could not forecast it
    assert np.isnan(cal.residuals["runout_distance"][3])
    assert np.isinf(cal.height_errors[3]).all()


def test_the_calibration_raises_an_error_that_is_not_an_unresolved_column(monkeypatch):
    import skgranular.forecasting.ensemble as ensemble_module

    def broken(members, configs, n_jobs=None):
        raise ValueError("operands could not be broadcast together")
        yield  # a generator, as the real one

    monkeypatch.setattr(ensemble_module, "_members_forecasts", broken)
    with pytest.raises(ValueError, match="operands could not be broadcast"):
        CollapseEnsemble(small_forecaster(), n_members=3, interval="conformal").fit(TRAIN)


def test_several_partitions_give_each_column_members_that_learned_from_other_columns(tmp_path):
    """calibration_partitions=P: member k skips fold k mod F of partition (k // F) mod P,
    partition 0 the folds j mod F; every column is skipped by n_members / F members, no
    two of which skipped the same columns, and its residual is paired with their median
    on the new column."""
    ensemble = CollapseEnsemble(
        small_forecaster(), n_members=6, random_state=0, interval="conformal",
        calibration_partitions=2,
    ).fit(TRAIN)  # fmt: skip
    held = ensemble.held_out_
    assert held[:3] == [[0, 3], [1, 4], [2]]  # partition 0: j mod 3
    assert sorted(j for out in held[3:] for j in out) == list(range(len(TRAIN)))
    cal = ensemble.calibration_
    assert cal.column_folds.tolist() == list(range(len(TRAIN)))  # a group per column
    for j, group in enumerate(cal.group_members):
        assert group == tuple(k for k, out in enumerate(held) if j in out)
        assert len(group) == 2 and held[group[0]] != held[group[1]]
    with warnings.catch_warnings():  # members of 3 of the 5 columns: some novel states
        warnings.simplefilter("ignore", ExtrapolationWarning)
        [forecast] = ensemble.predict([0.9])
    runouts = forecast.runout_distances(interpolate=True)  # as calibrated
    value = dict(zip(forecast.member_ids, runouts, strict=True))
    residuals = cal.residuals["runout_distance"]
    v = [np.median([value[k] for k in g]) + r
         for g, r in zip(cal.group_members, residuals, strict=True)]  # fmt: skip
    assert forecast.quantity_estimate("runout_distance") == pytest.approx(np.median(v))
    lo, hi = forecast.quantity_band("runout_distance", 0.8)
    scores = [abs(v[j] - np.median(np.delete(v, j))) for j in range(len(v))]
    q = finite_sample_quantile(scores, 0.8)
    assert (lo, hi) == pytest.approx((np.median(v) - q, np.median(v) + q))
    # a model file (npz, which runs no code when loaded) keeps the groups and each
    # member's residuals
    from skgranular import load_model, save_model

    save_model(ensemble, tmp_path / "e.npz")
    back = load_model(tmp_path / "e.npz")
    assert back.calibration_.group_members == cal.group_members
    for pairing in ("fold", "member"):
        back.calibration_ = back.calibration_.with_options(pairing=pairing)
        ensemble.calibration_ = cal.with_options(pairing=pairing)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            [a], [b] = ensemble.predict([0.9]), back.predict([0.9])
        assert a.quantity_band("runout_distance", 0.8) == b.quantity_band("runout_distance", 0.8)
    # one partition is the folds, as before
    one = CollapseEnsemble(small_forecaster(), n_members=6, random_state=0,
                           interval="conformal", calibration_partitions=1).fit(TRAIN)  # fmt: skip
    assert one.calibration_.group_members is None and one.held_out_ == held[:3] * 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"calibration_partitions": 0}, r"calibration_partitions must be .* got 0"),
        ({"calibration_partitions": 3}, r"from 1 to n_members // calibration_folds = 6 // 3"),
        ({"calibration_partitions": 1.5}, r"calibration_partitions must be .* got 1.5"),
        ({"calibration_partitions": 2, "pairing": "fold-pooled"}, r"'fold-pooled' .* fold-mates"),
    ],
)
def test_bad_partitions_are_named(kwargs, match):
    ensemble = CollapseEnsemble(small_forecaster(), n_members=6, interval="conformal", **kwargs)
    with pytest.raises(ValueError, match=match):
        ensemble.fit(TRAIN)


def test_a_calibration_of_member_groups_refuses_fold_pooled_scores():
    cal = ConformalCalibration([np.zeros(1)] * 3, {"runout_distance": np.zeros(3)}, np.ones(3),
                               column_folds=np.arange(3), pairing="fold",
                               group_members=((0, 1), (1, 2), (0, 2)))  # fmt: skip
    with pytest.raises(ValueError, match="a group per column"):
        cal.with_options(pairing="fold-pooled")


def test_member_pairing_cancels_a_bias_each_member_carries():
    # each member has its own bias, shared by every column it forecasts; the members that
    # skip a column are any few of them: each member's residual, added to its own value
    # on the new column, carries its bias over exactly, whichever members a column has
    rng = np.random.default_rng(5)
    trials, n, n_members, level = 1000, 12, 9, 0.8
    hits, widths = {"ensemble": 0, "member": 0}, {"ensemble": [], "member": []}
    for _ in range(trials):
        bias = rng.uniform(0.2, 0.7, size=n_members)
        column_members = tuple(
            tuple(sorted(rng.choice(n_members, size=3, replace=False).tolist())) for _ in range(n)
        )
        own = [bias[list(m)] + rng.normal(0.0, 0.02, size=3) for m in column_members]
        truth = 1.0
        values = {k: truth - bias[k] - rng.normal(0.0, 0.02) for k in range(n_members)}
        estimate = float(np.median(list(values.values())))
        cal = ConformalCalibration(
            [np.zeros(1)] * n, {"runout_distance": np.array([np.median(o) for o in own])},
            np.ones(n), column_members=column_members,
            member_residuals={"runout_distance": own},
        )  # fmt: skip
        for pairing in hits:
            lo, hi = cal.with_options(pairing=pairing).quantity_interval(
                "runout_distance", estimate, level, fold_estimates=values
            )
            hits[pairing] += lo <= truth <= hi
            widths[pairing].append(hi - lo)
    assert hits["member"] / trials > level - 4 * math.sqrt(level * (1 - level) / trials)
    assert np.mean(widths["member"]) < np.mean(widths["ensemble"]) / 3
    # the paired values by hand: the median over a column's members of value + residual
    v = [np.median([values[k] for k in m] + o) for m, o in zip(column_members, own, strict=True)]
    member = cal.with_options(pairing="member")
    assert member.quantity_estimate("runout_distance", estimate, fold_estimates=values) == (
        pytest.approx(np.median(v))
    )
    with pytest.raises(ValueError, match="pairing='member' .* needs column_members"):
        ConformalCalibration([np.zeros(1)], {"runout_distance": np.zeros(1)}, np.ones(1),
                             pairing="member")  # fmt: skip


def test_an_ensemble_records_each_member_s_residuals_for_member_pairing(conformal):
    cal = conformal.calibration_
    assert cal.column_members == ((0, 3), (1, 4), (2, 5), (0, 3), (1, 4))  # j mod 3 of 6
    [forecast] = conformal.predict([0.9])
    forecast.calibration = cal.with_options(pairing="member")
    runouts = forecast.runout_distances(interpolate=True)  # as calibrated
    value = dict(zip(forecast.member_ids, runouts, strict=True))
    truth = [CALIBRATED_QUANTITIES["runout_distance"](t) for t in conformal.training_trajectories_]
    with warnings.catch_warnings():  # the ends of the range are its members' extrapolations
        warnings.simplefilter("ignore", ExtrapolationWarning)
        skipped = conformal.predict(conformal.training_trajectories_)
    for j, members in enumerate(cal.column_members):
        for k, r in zip(members, cal.member_residuals["runout_distance"][j], strict=True):
            # member k's own forecast of column j, which it skipped
            mine = skipped[j].members[skipped[j].member_ids.index(k)]
            assert r == pytest.approx(truth[j] - CALIBRATED_QUANTITIES["runout_distance"](mine))
    v = [np.median([value[k] + r for k, r in zip(m, cal.member_residuals["runout_distance"][j],
                                                   strict=True)])
         for j, m in enumerate(cal.column_members)]  # fmt: skip
    assert forecast.quantity_estimate("runout_distance") == pytest.approx(np.median(v))


def test_a_calibration_pickled_before_the_member_fields_existed_loads_with_their_defaults():
    import pickle

    cal = ConformalCalibration([np.zeros(1)] * 3, {"runout_distance": np.zeros(3)}, np.ones(3),
                               column_folds=np.arange(3) % 2, pairing="fold")  # fmt: skip
    old = dict(cal.__dict__)
    for name in ("group_members", "column_members", "member_residuals", "quantity_definitions"):
        del old[name]  # what an earlier version pickled
    back = pickle.loads(pickle.dumps(cal))
    back.__setstate__(old)
    assert back.quantity_definitions == "counted" and back.column_members is None
    assert back.with_options(pairing="ensemble").pairing == "ensemble"
    with pytest.raises(ValueError, match="pairing='member' .* needs column_members"):
        back.with_options(pairing="member")


def test_plots_of_a_calibrated_forecast_name_the_calibration_and_draw_no_unbounded_band(
    conformal,
):
    """Five columns calibrate at most 5/6: the 90 % band is unbounded, so it is not drawn
    (its legend entry would lie) and the warning says why; the 80 % band is drawn, and
    its legend says it is calibrated on the columns, not the members' spread."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skgranular.plotting import plot_band, plot_runout_distribution

    [forecast] = conformal.predict([0.9])
    why = "90% unbounded, 5 training columns calibrate at most 83%"
    with pytest.warns(UserWarning, match=f"plot_band draws no band: {why}"):
        ax = plot_band(forecast, 0.5)
    assert not ax.collections
    assert ax.lines[0].get_label() == "ensemble mean (no 90% band: unbounded)"
    with pytest.warns(UserWarning, match=f"plot_runout_distribution draws no band: {why}"):
        ax = plot_runout_distribution(forecast)
    assert ax.get_title() == "no 90% band: unbounded"
    ax = plot_band(forecast, 0.5, level=0.8)
    assert ax.collections[0].get_label() == "calibrated 80% band (5 columns)"
    plt.close("all")


def test_a_runout_plot_with_no_member_runout_draws_neither_bars_nor_band(conformal, monkeypatch):
    """No member with a runout: the histogram of NaN alone was an error of numpy's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from skgranular.plotting import plot_runout_distribution

    [inside] = conformal.predict([1.0])
    monkeypatch.setattr(inside, "quantity", lambda f: np.full(6, np.nan))
    monkeypatch.setattr(inside, "quantity_band", lambda name, level: (np.nan, np.nan))
    with pytest.warns(UserWarning, match="draws no band: no member has a runout"):
        ax = plot_runout_distribution(inside)
    assert not ax.patches and ax.get_title() == "no 90% band: no member has a runout"
    plt.close("all")


@pytest.mark.parametrize("name", [["runout_distance"], {"runout_distance": 1}, None, len])
def test_a_calibrated_forecast_names_a_bad_quantity(conformal, name):
    """A list or a dict raised numpy's TypeError (unhashable), naming neither."""
    [forecast] = conformal.predict([0.9])
    for method in (forecast.quantity_band, forecast.quantity_estimate):
        with pytest.raises(ValueError, match=r"calibrated intervals exist for .* got "):
            method(name)
