"""The one-call recipe: chosen on the training columns alone, and worth running.

Small searches on a few DEM benchmark columns (every fold fits in well under a second).
"""

from __future__ import annotations

import math
import os
import shutil
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

import skgranular.io.dem_benchmark as dem_benchmark
from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    TwoGridForecaster,
    fit_recipe,
    load_model,
    save_model,
    simulate_collapse,
)
from skgranular.core.quantities import mass_fronts, stopping_time
from skgranular.exceptions import DataMismatchWarning, ExtrapolationWarning
from skgranular.forecasting.averaging import AveragedForecaster
from skgranular.forecasting.recipe import (
    SEARCH_SPACE,
    START,
    RecipeChoice,
    _narrow_columns,
    recipe_pipeline,
)
from skgranular.io.dem_benchmark import load_dem_benchmark, load_dem_benchmark_split
from skgranular.io.denoise import smooth_profiles
from skgranular.metrics import data_rmse, on_reference_grid, rollout_rmse

SMALL = {"radius": (2, 3), "epsilon": (10.0, 30.0)}
TRAIN = [0.5, 1.0, 2.0]


def single(model):
    """The first member of a recipe's averaged model (the model the search scored), or
    the model itself."""
    return model.members_[0] if isinstance(model, AveragedForecaster) else model


@pytest.fixture(scope="module")
def glass_recipe():
    train = [c.mean for c in load_dem_benchmark("glass", TRAIN)]
    # calibrate=False: the calibration (about 20 s) is tested in test_calibration.py
    return train, fit_recipe(train, search_space=SMALL, n_rounds=1, calibrate=False)


def calibrated_solver_rmse(material: str, train, held: float) -> float:
    """The bundled solver with both friction angles fitted to ``train`` (Nelder-Mead on
    the mean training error, the columns scaled with the trial angles), scored on the
    held-out column's replica mean; every error is ``data_rmse`` (runs to rest, the DEM's
    deposit held until they end)."""

    def solve(column):
        return simulate_collapse(
            column_width=column.mean.column_width,
            dx=min(0.005, 0.5 * column.mean.dx),
            output_interval=0.01,
        )

    def objective(angles):
        phi, delta = angles
        if not (0.5 < delta < phi - 0.1 and phi < 80.0):
            return 10.0
        columns = load_dem_benchmark(
            material, train, internal_friction_angle=phi, basal_friction_angle=delta
        )
        return float(np.mean([data_rmse(solve(c), c.mean) for c in columns]))

    res = minimize(objective, x0=[45.0, 5.0], method="Nelder-Mead", options={"maxiter": 60})
    phi, delta = res.x
    [column] = load_dem_benchmark(
        material, [held], internal_friction_angle=phi, basal_friction_angle=delta
    )
    return data_rmse(solve(column), column.mean)


def test_the_recipe_beats_the_calibrated_solver_on_a_held_out_column(glass_recipe):
    # measured: 0.0233 against 0.0494 (0.47x, data_rmse); the margin asked is 0.6x
    _, forecaster = glass_recipe
    [column] = load_dem_benchmark("glass", [1.5])
    [forecast] = forecaster.predict([column.mean])
    learned = data_rmse(forecast, column.mean)
    solver = calibrated_solver_rmse("glass", TRAIN, 1.5)
    assert learned <= 0.6 * solver, (learned, solver)
    # and against every replica, not the mean alone
    for replica in column.replicas:
        assert data_rmse(forecast, replica) < solver


def test_every_learned_rollout_keeps_mass_to_round_off(glass_recipe):
    _, forecaster = glass_recipe
    columns = load_dem_benchmark("glass", [0.75, 1.5])  # inside the training range
    for forecast in forecaster.predict([c.mean for c in columns]):
        mass = forecast.mass()
        assert np.max(np.abs(mass - mass[0])) <= 1e-12 * mass[0]
        assert forecast.h.min() >= 0.0


def test_the_recipe_records_its_search_and_chooses_the_best_candidate(glass_recipe):
    train, forecaster = glass_recipe
    recipe = forecaster.recipe_
    scores = [c["score"] for c in recipe["candidates"]]
    assert recipe["score"] == min(scores)
    # the interior folds: the middle column alone of three
    assert recipe["left_out"] == [1] and len(recipe["fold_rmse"]) == 1
    expected = np.mean(np.multiply(recipe["fold_rmse"], np.add(1, recipe["fold_runout_error"])))
    assert recipe["score"] == pytest.approx(expected)
    chosen = RecipeChoice(**recipe["choice"])
    assert chosen.radius in SMALL["radius"] and chosen.epsilon in SMALL["epsilon"]
    # the fitted forecaster is the chosen configuration, fitted on every column
    first = single(forecaster)
    assert first.pipeline_[0].radius == chosen.radius
    assert first.pipeline_[-1].epsilon == chosen.epsilon
    assert first.start_smoothing == chosen.smoothing
    assert len(first.training_trajectories_) == len(train)


def test_a_fold_is_the_left_out_column_forecast_by_the_others(glass_recipe):
    # the fold of the chosen candidate, rebuilt by hand from the public parts
    train, forecaster = glass_recipe
    choice = RecipeChoice(**forecaster.recipe_["choice"])
    # the one interior fold: A = 1 forecast by A = 0.5 and 2
    left_out = train[1]
    others = [
        smooth_profiles(t, space=choice.smoothing, time=choice.smoothing)
        for t in (train[0], train[2])
    ]
    for t in others:
        t.t_rest = stopping_time(t, choice.rest_tolerance, 0.05)
    dx = max(t.dx for t in train)
    dt = max(float(np.max(np.diff(t.t))) for t in train)
    pipe = recipe_pipeline(choice, choice.dx_bins * dx, choice.dt_bins * dt)
    by_hand = CollapseForecaster(
        pipe,
        start_smoothing=choice.smoothing,
        extrapolation_share=None,
    ).fit(others)
    [forecast] = by_hand.predict([left_out])
    # on the data's bins, the data's deposit held until the forecast ends
    step = left_out.t[-1] - left_out.t[-2]
    n = max(0, int(np.ceil((forecast.t[-1] - left_out.t[-1]) / step)))
    held = CollapseTrajectory(
        t=np.concatenate((left_out.t, left_out.t[-1] + step * np.arange(1, n + 1))),
        x=left_out.x,
        h=np.vstack((left_out.h, np.repeat(left_out.h[-1:], n, axis=0))),
        u=np.vstack((left_out.u, np.zeros((n, left_out.x.size)))),
        column_width=left_out.column_width,
        t_rest=left_out.t_rest,
    )
    expected = rollout_rmse(on_reference_grid(forecast, held), held)
    assert forecaster.recipe_["fold_rmse"][0] == pytest.approx(expected, rel=1e-9)
    l0 = left_out.column_width
    truth = mass_fronts(left_out, 0.99)[-1] - l0
    runout = abs(mass_fronts(forecast, 0.99)[-1] - l0 - truth) / truth
    assert forecaster.recipe_["fold_runout_error"][0] == pytest.approx(runout, rel=1e-9)


def test_the_choices_do_not_see_the_held_out_columns(tmp_path, monkeypatch):
    """No peeking: the benchmark's protocol run on a copy of the data whose held-out
    files are replaced by noise chooses exactly as on the real data; a perturbed
    training column changes the scores (so the test could fail)."""

    def protocol():
        train, _ = load_dem_benchmark_split("sand")
        forecaster = fit_recipe(
            [c.mean for c in train[:3]],
            start=RecipeChoice(radius=3),
            search_space={"epsilon": (30.0,)},
            n_rounds=1,
            calibrate=False,  # fitted to the same training columns; 20 s a protocol
        )
        return forecaster.recipe_

    real = protocol()
    copy = tmp_path / "dem_benchmark"
    shutil.copytree(os.path.join(dem_benchmark._benchmark_dir(), "sand"), copy / "sand")
    meta = dem_benchmark.load_dem_benchmark_metadata("sand")
    rng = np.random.default_rng(0)
    held = [r["file"] for r in meta["runs"] if r["aspect_ratio_nominal"] in meta["held_out"]]
    assert held
    for name in held:
        path = copy / "sand" / name
        with np.load(path) as data:
            arrays = dict(data)
        arrays["h"] = arrays["h"] * rng.uniform(0.0, 3.0, size=arrays["h"].shape)
        np.savez(path, **arrays)
    monkeypatch.setattr(dem_benchmark, "_benchmark_dir", lambda: str(copy))
    perturbed = protocol()
    assert perturbed["choice"] == real["choice"]
    assert [c["fold_rmse"] for c in perturbed["candidates"]] == [
        c["fold_rmse"] for c in real["candidates"]
    ]
    # and so is the test of the average of models that differ in their centres
    assert real["averaging"]["n_members"] == 8
    assert perturbed["averaging"] == real["averaging"]
    # a training file with 1 % noise on its heights does change what the recipe sees
    train_file = next(r["file"] for r in meta["runs"] if r["aspect_ratio_nominal"] == 1.0)
    path = copy / "sand" / train_file
    with np.load(path) as data:
        arrays = dict(data)
    arrays["h"] = arrays["h"] * (1.0 + 0.01 * rng.standard_normal(arrays["h"].shape))
    np.savez(path, **arrays)
    touched = protocol()
    assert touched["validation_rmse"] != real["validation_rmse"]


def test_a_column_outside_the_training_range_warns(glass_recipe):
    _, forecaster = glass_recipe
    [tall] = load_dem_benchmark("glass", [6.0])
    with pytest.warns(ExtrapolationWarning, match="extrapolates") as caught:
        forecaster.predict([tall.mean])
    assert any("L = 0.0845 is outside the training range" in str(w.message) for w in caught)


def test_a_recipe_model_file_round_trips(glass_recipe, tmp_path):
    _, forecaster = glass_recipe
    save_model(forecaster, tmp_path / "recipe.npz")
    loaded = load_model(tmp_path / "recipe.npz")
    assert loaded.recipe_ == forecaster.recipe_
    assert single(loaded).start_smoothing == single(forecaster).start_smoothing
    [column] = load_dem_benchmark("glass", [1.5])
    [a], [b] = forecaster.predict([column.mean]), loaded.predict([column.mean])
    np.testing.assert_array_equal(a.h, b.h)


def test_start_smoothing_smooths_the_first_profile_only():
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.02) for w in (0.3, 0.5)]
    forecaster = fit_recipe(
        [*runs, simulate_collapse(column_width=0.8, dx=0.02, output_interval=0.02)],
        search_space={"smoothing": (0,)},
        start=RecipeChoice(smoothing=0, radius=2, epsilon=30.0),
        n_rounds=1,
        n_centers=300,
    )
    assert single(forecaster).start_smoothing == 0
    smoothing = CollapseForecaster(single(forecaster).pipeline_, start_smoothing=2, t_end=0.2)
    [plain] = CollapseForecaster(single(forecaster).pipeline_, t_end=0.2).predict([runs[1]])
    [smooth] = smoothing.predict([runs[1]])
    assert not np.array_equal(plain.h[0], smooth.h[0])  # the column's corner rounded
    assert smooth.mass()[0] == pytest.approx(plain.mass()[0], rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"search_space": {"epsilonn": (1.0,)}}, "search_space key"),
        ({"search_space": {"epsilon": ()}}, r"search_space\['epsilon'\]"),
        ({"n_rounds": 0}, "n_rounds"),
        ({"n_rounds": True}, "n_rounds"),
        ({"folds": "outer"}, "folds"),
        ({"criterion": "mae"}, "criterion"),
        ({"calibrate": 1}, "calibrate must be True, False or 'auto', got 1"),
        ({"calibrate": "yes"}, "calibrate"),
        # a value no fold can fit used to score as a failed fold and lose, in silence
        ({"search_space": {"radius": (2, 0)}}, r"search_space\['radius'\]: radius == 0"),
        ({"search_space": {"framework": ("nope",)}}, r"search_space\['framework'\]"),
        ({"search_space": {"epsilon": (-1.0,)}}, r"search_space\['epsilon'\]: epsilon"),
        ({"search_space": {"dx_bins": (0.0,)}}, r"search_space\['dx_bins'\]: dx_bins"),
        ({"search_space": {"smoothing": (-1,)}}, r"search_space\['smoothing'\]: smoothing"),
        ({"search_space": {"rest_tolerance": (-0.1,)}}, "rest_tolerance == -0.1"),
        ({"search_space": {"flux_baseline": ("hl",)}}, "flux_baseline must be"),
        ({"search_space": {"friction_angles": ((27.0,),)}}, "friction_angles must be"),
        ({"start": RecipeChoice(alpha=-1.0)}, "start: alpha == -1.0"),
        # every fold failed, and the error blamed the search space
        ({"n_centers": 0}, "n_centers == 0, must be >= 1"),
        ({"random_state": "x"}, "'x' cannot be used to seed"),
        # numpy's own words named neither the argument nor the value
        ({"random_state": -1}, r"random_state must be .* got int -1 "),
        ({"random_state": 2**40}, r"random_state must be .* got int 1099511627776 "),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    with pytest.raises(ValueError, match=match):
        fit_recipe(runs, **kwargs)


def test_a_column_given_twice_is_refused_naming_both():
    # it was taken: each copy's fold was forecast by a model fitted on the other copy
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    a = runs[1]
    copy = CollapseTrajectory(t=a.t.copy(), x=a.x.copy(), h=a.h.copy(), u=a.u.copy(),
                              column_width=a.column_width)  # fmt: skip
    twice = [*runs, copy]
    with pytest.raises(ValueError, match=r"trajectories\[1\] and trajectories\[3\] are the same"):
        fit_recipe(twice, search_space={}, n_rounds=1, n_centers=50, calibrate=False)


@pytest.mark.parametrize("scale", [1.0, 0.98])
def test_replicas_of_a_width_are_left_out_together(scale):
    # a replica (another run of the same width) was in the training columns of its
    # twin's fold, which then forecast a column the model had all but seen; a replica
    # scaled through its own measured h0 (scale: 2 % lower, as the DEM benchmark's
    # replicas differ) was a column of its own
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    a = runs[1]
    twin = CollapseTrajectory(t=a.t.copy(), x=a.x * scale, h=a.h * (1 + 0.02 * np.sin(a.x)),
                              u=a.u.copy(), column_width=a.column_width * scale)  # fmt: skip
    kwargs = {"search_space": {}, "n_rounds": 1, "n_centers": 50, "calibrate": False,
              "n_members": 1, "random_state": 0}  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # a toy of 50 centres
        with_twin = fit_recipe([runs[0], a, twin, runs[2]], **kwargs).recipe_
        alone = fit_recipe(runs, **kwargs).recipe_
    assert with_twin["left_out"] == [1, 2] and alone["left_out"] == [1]
    # the fold of column 1 learns from the same two columns either way: the same model
    assert with_twin["fold_rmse"][0] == alone["fold_rmse"][0]
    assert with_twin["fold_rmse"][1] != with_twin["fold_rmse"][0]  # the twin's own data


def test_the_dem_benchmark_s_replicas_are_one_column_each():
    # each replica is scaled through its own measured h0, so the three runs of a column
    # differ in scaled width by up to 2 %: each was a column of its own, the A = 0.75 and
    # A = 3 runs were "inside the others' range" and every fold learned from its twins
    columns = load_dem_benchmark("glass", [0.75, 1.5, 3.0])
    runs = [r for c in columns for r in c.replicas]
    assert len({t.column_width for t in runs}) == 9
    fitted = fit_recipe(runs, search_space={}, n_rounds=1, n_centers=50, calibrate=False,
                        n_members=1)  # fmt: skip
    assert fitted.recipe_["left_out"] == [3, 4, 5]  # the A = 1.5 runs, and no other
    # the second grid takes the three narrowest columns with their replicas, and leaves
    # out the narrower two: here A = 6 (three runs) and A = 4
    by_ratio = {c.aspect_ratio: c for c in load_dem_benchmark("glass", [0.5, 1, 3, 4, 6])}
    five = [r for c in by_ratio.values() for r in c.replicas]
    among, scored = _narrow_columns(five, [t.column_width for t in five], "auto")
    ratios = [t.settings["dem"]["aspect_ratio_nominal"] for t in five]
    assert [ratios[k] for k in among] == [3.0] * 3 + [4.0] + [6.0] * 3
    assert [ratios[k] for k in scored] == [4.0] + [6.0] * 3


def test_trajectories_of_several_materials_or_units_warn():
    # they were learned as one material, in silence, and the fitted model's material
    # tolerance, set from their folds, then accepted any of them
    kwargs = {"search_space": {}, "n_rounds": 1, "n_centers": 50, "calibrate": False,
              "n_members": 1, "narrow_grid": False}  # fmt: skip
    glass = [c.mean for c in load_dem_benchmark("glass", TRAIN)]
    [sand] = load_dem_benchmark("sand", [1.0])
    [other] = load_dem_benchmark("glass", [1.0], internal_friction_angle=40.0,
                                 basal_friction_angle=10.0)  # fmt: skip
    with pytest.warns(UserWarning, match=r"name 2 materials \('glass': trajectories \[0, 2\]"):
        fit_recipe([glass[0], sand.mean, glass[2]], **kwargs)
    with pytest.warns(UserWarning, match=r"2 sets of friction angles .* phi=40, delta=10"):
        fit_recipe([glass[0], other.mean, glass[2]], **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit_recipe(glass, **kwargs)
    assert not [w for w in caught if "materials" in str(w.message) or "sets of" in str(w.message)]


def test_columns_of_fewer_than_three_widths_are_refused_naming_them():
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.5, 1)]
    a = runs[0]
    twin = CollapseTrajectory(t=a.t.copy(), x=a.x.copy(), h=a.h * 1.01, u=a.u.copy(),
                              column_width=a.column_width)  # fmt: skip
    with pytest.raises(ValueError, match=r"at least three widths .* got widths \[0\.5, 1\.0\]"):
        fit_recipe([a, twin, runs[1]], search_space={}, n_rounds=1, n_centers=50)


def test_a_numpy_integer_number_of_rounds_is_a_number_of_rounds():
    # n_rounds=np.int64(1) (from an array of settings) was refused as "must be a positive
    # integer, got np.int64(1)", while n_members took numpy integers
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    kwargs = {"search_space": {}, "n_centers": 50, "calibrate": False, "n_members": 1}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)  # a toy of 50 centres
        numpy_rounds = fit_recipe(runs, n_rounds=np.int64(1), **kwargs)
        rounds = fit_recipe(runs, n_rounds=1, **kwargs)
    assert numpy_rounds.recipe_["score"] == rounds.recipe_["score"]
    assert numpy_rounds.recipe_["choice"] == rounds.recipe_["choice"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        # a str was split into characters, each a failed candidate
        ({"search_space": {"flux_baseline": "hll"}}, r"search_space\['flux_baseline'\] must be"),
        ({"search_space": {"epsilon": 3.0}}, r"search_space\['epsilon'\] must be a sequence"),
        ({"search_space": "epsilon"}, "search_space must be a mapping"),
        # converted by float() and searched as a number
        ({"search_space": {"epsilon": ("30",)}}, "epsilon must be a real number, got str"),
        ({"n_centers": "100"}, "n_centers must be a real number, got str"),
        ({"n_centers": 2.5}, "n_centers must be an instance of int"),
        ({"n_jobs": "2"}, "n_jobs must be None or an integer"),
        ({"verbose": "1"}, "verbose must be a real number"),
    ],
)
def test_arguments_of_the_wrong_type_are_named(kwargs, match):
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    with pytest.raises(TypeError, match=match):
        fit_recipe(runs, **kwargs)


def test_too_few_columns_and_a_wrong_start_are_refused():
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5)]
    with pytest.raises(ValueError, match="at least three columns.*got 2"):
        fit_recipe(runs)
    with pytest.raises(TypeError, match="start must be a RecipeChoice"):
        fit_recipe([*runs, runs[0]], start={"epsilon": 1.0})
    with pytest.raises(ValueError, match="start_smoothing"):
        CollapseForecaster(start_smoothing=-1).fit([0.5, 1.0])


def test_the_search_space_starts_from_a_value_it_holds():
    for name, values in SEARCH_SPACE.items():
        assert getattr(START, name) in values, name


def test_data_of_another_material_warn_and_the_training_material_does_not(glass_recipe):
    """The glass model's one-step error on the data's own steps: the held-out glass
    column within the tolerance set from the left-out training column, the beads
    (smooth, round, low rolling resistance) beyond it."""
    _, forecaster = glass_recipe
    tolerance = single(forecaster).material_tolerance
    fold = forecaster.recipe_["fold_one_step_error"]
    own = forecaster.recipe_["training_one_step_error"]
    assert tolerance == pytest.approx(2.0 * max(*fold, *own))
    assert all(m.material_tolerance == tolerance for m in forecaster.members_)
    [glass] = load_dem_benchmark("glass", [1.5])
    [beads] = load_dem_benchmark("beads", [1.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrapolationWarning)
        forecaster.predict([glass.mean])  # no warning
    with pytest.warns(ExtrapolationWarning, match="move unlike the material") as caught:
        forecaster.predict([beads.mean])
    # said once, not once by each member of an average (their errors differ)
    assert sum("move unlike the material" in str(w.message) for w in caught) == 1
    # a lone first profile holds no steps: nothing to judge the material by
    first = CollapseTrajectory(
        t=beads.mean.t[:1], x=beads.mean.x, h=beads.mean.h[:1], u=beads.mean.u[:1],
        column_width=beads.mean.column_width,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrapolationWarning)
        forecaster.predict([first])


def test_a_forecast_far_from_its_data_warns_by_the_folds_error(glass_recipe):
    """The rollout's own error against the data's frames, held to twice that of the mean
    forecast of the left-out training column compared as far: glass's held-out columns
    within it (0.030 and 0.023 against 0.061, measured), the beads' A = 0.75 beyond it
    (0.074), said once for the average, its error recorded; the first quarter of the
    held-out glass column's record, compared over its own frames, within the tolerance
    at its end.  The one-step check does not warn on the beads."""
    from skgranular.forecasting.extrapolation import compared_frames, tolerance_at

    _, forecaster = glass_recipe
    [curve] = forecaster.recipe_["averaging"]["mean_fold_error_curve"][0]
    tolerance = forecaster.members_[0].error_tolerance
    assert all(m.error_tolerance == tolerance for m in forecaster.members_)  # shared
    # the whole record's tolerance: twice the fold's whole record's error
    assert tolerance_at(tolerance, 1e9) == pytest.approx(2.0 * curve[1][-1])
    assert tolerance_at(tolerance, curve[0][0]) == pytest.approx(2.0 * curve[1][0])
    glass = load_dem_benchmark("glass", [0.75, 1.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataMismatchWarning)
        forecasts = forecaster.predict([c.mean for c in glass])
    for forecast, column in zip(forecasts, glass, strict=True):
        compared, _ = compared_frames(forecast, column.mean)
        assert forecast.settings["data_rmse"] == pytest.approx(data_rmse(forecast, compared))
        assert forecast.settings["data_rmse"] < tolerance_at(tolerance, math.inf)
    data = glass[0].mean
    quarter = CollapseTrajectory(
        t=data.t[: data.n_times // 4], x=data.x, h=data.h[: data.n_times // 4],
        u=data.u[: data.n_times // 4], column_width=data.column_width,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataMismatchWarning)
        forecaster.predict([quarter])
    [beads] = load_dem_benchmark("beads", [0.75])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        [forecast] = forecaster.predict([beads.mean])
    mismatch = [w for w in caught if w.category is DataMismatchWarning]
    assert len(mismatch) == 1, [str(w.message) for w in caught]
    # the beads' mean is not known to be at rest (a replica was not): read where it ends,
    # after every fold's record, so at the curve's last value
    _, end = compared_frames(forecast, beads.mean)
    assert beads.mean.t_rest is None and end > tolerance[0][-1]
    limit = tolerance_at(tolerance, math.inf)
    assert f"error_tolerance for a record to t = {end:.3g}, {limit:.3g}" in str(mismatch[0].message)
    assert forecast.settings["data_rmse"] > limit


def _coarse_runs(**kwargs):
    return [
        simulate_collapse(column_width=w, dx=0.02, output_interval=0.02, **kwargs)
        for w in (0.3, 0.5, 1)
    ]


@pytest.fixture(scope="module")
def coarse_recipe():
    runs = _coarse_runs()
    return runs, fit_recipe(runs, search_space={}, n_rounds=1, calibrate=False)


def _material_warnings(forecaster, run):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster.predict([run])
    return [w for w in caught if "move unlike the material" in str(w.message)]


def test_the_training_columns_are_of_the_training_material(coarse_recipe):
    """Fitted on every column with the same centres, the model fits each column less
    closely than a fold fits its fewer rows: the tolerance set from the left-out column
    alone made the training columns themselves warn that they move unlike the material
    learned from.  A faster-dissipating material (a rate-dependent drag) still warns."""
    runs, forecaster = coarse_recipe
    for run in runs:
        assert not _material_warnings(forecaster, run), run.column_width
    own = forecaster.recipe_["training_one_step_error"]
    assert single(forecaster).material_tolerance == pytest.approx(
        2.0 * max(*own, *forecaster.recipe_["fold_one_step_error"])
    )
    other = simulate_collapse(column_width=0.6, dx=0.02, output_interval=0.02, inertial_friction=2)
    assert _material_warnings(forecaster, other)


def test_no_column_inside_the_training_range_warns_that_it_left_the_training_data(
    coarse_recipe,
):
    """A rollout drifts off the states of its one-step rows, the more the less accurate
    the model: this coarse model's forecasts of its own training columns visit 20-40 %
    novel states, and at the forecaster's default extrapolation_share (0.1) every one of
    them warned that it had left the training data.  The recipe now sets the share from
    its folds (1.5 times the largest share of a left-out column's forecast or of a
    training column's own, at most 0.5), as it sets material_tolerance."""
    runs, forecaster = coarse_recipe
    recipe = forecaster.recipe_
    assert max(recipe["training_novel_share"]) > 0.1  # the default would have warned
    assert single(forecaster).extrapolation_share == recipe["extrapolation_share"]
    # each member of an average by its own folds and its own forecasts of the columns
    members = getattr(forecaster, "members_", [forecaster])
    assert recipe["extrapolation_shares"] == [m.extrapolation_share for m in members]
    for k, member in enumerate(members):
        folds = recipe["fold_novel_share"]
        if len(members) > 1:
            folds = recipe["averaging"]["member_fold_novel_share"][0][k]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            own = [member.predict([run])[0].settings["novel_share"] for run in runs]
        expected = min(0.5, max(0.1, 1.5 * max(*folds, *own)))
        assert member.extrapolation_share == pytest.approx(expected)
    assert recipe["averaging"]["member_fold_novel_share"][0][0] == recipe["fold_novel_share"]
    inside = simulate_collapse(column_width=0.7, dx=0.02, output_interval=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExtrapolationWarning)
        forecasts = forecaster.predict([*runs, inside])
    # each forecast records its share; the training columns' are the recipe's
    assert [f.settings["novel_share"] for f in forecasts[:3]] == recipe["training_novel_share"]
    assert 0.0 < forecasts[3].settings["novel_share"] <= single(forecaster).extrapolation_share
    # a column outside the training widths still warns
    with pytest.warns(ExtrapolationWarning, match="extrapolates"):
        forecaster.predict([simulate_collapse(column_width=1.3, dx=0.02, output_interval=0.02)])


def test_a_model_correcting_the_solver_still_tells_another_material():
    """The material check's one-step error was relative to the model's own target: with a
    flux baseline, the correction of the baseline's flux.  Correcting the solver's step
    on the solver's own runs leaves a correction that is mostly round-off and noise, so
    the relative error was near one for any data, the tolerance twice that, and data of
    another material passed.  It is now relative to the whole face flux."""
    runs = _coarse_runs()
    forecaster = fit_recipe(
        runs,
        start=RecipeChoice(flux_baseline="solver_flux"),
        search_space={},
        n_rounds=1,
        calibrate=False,
    )
    assert single(forecaster).material_tolerance < 0.1
    for run in runs:
        assert not _material_warnings(forecaster, run), run.column_width
    other = simulate_collapse(column_width=0.6, dx=0.02, output_interval=0.02, inertial_friction=2)
    assert _material_warnings(forecaster, other)


def test_interior_folds_need_a_column_inside_the_others():
    # two columns of the same width and one other: no width strictly inside the others'
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5)]
    for folds in ("interior", "all"):
        with pytest.raises(ValueError, match="at least three widths"):
            fit_recipe([*runs, runs[1]], folds=folds)


def test_calibrate_auto_calibrates_exactly_the_columns_that_record_their_metres(monkeypatch):
    """calibrate="auto" (the default) fits the angles when every column records its
    physical column, and the folds then try them; without metres it cannot and does not."""
    import skgranular.forecasting.recipe as recipe
    from skgranular import PhysicalColumn
    from skgranular.forecasting.calibration import Calibration

    seen = []

    def fake_calibration(trajs):
        seen.append(len(trajs))
        return Calibration(40.0, 12.0, rmse=0.0, n_evaluations=0, seconds=0.0)

    monkeypatch.setattr(recipe, "calibrate_friction_angles", fake_calibration)
    small = {"epsilon": (30.0,)}
    scaled = [
        simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)
    ]
    plain = fit_recipe(scaled, search_space=small, n_rounds=1, n_centers=100)
    assert seen == [] and plain.recipe_["calibration"] is None
    metres = [
        simulate_collapse(column=PhysicalColumn(0.1, w), dx=0.02, output_interval=0.05)
        for w in (0.05, 0.1, 0.2)
    ]
    fitted = fit_recipe(metres, search_space=small, n_rounds=1, n_centers=100)
    assert seen == [3]
    assert fitted.recipe_["calibration"]["basal_friction_angle"] == 12.0
    tried = {c["choice"]["friction_angles"] for c in fitted.recipe_["candidates"]}
    assert tried == {None, (40.0, 12.0)}
    fit_recipe(metres, search_space=small, n_rounds=1, n_centers=100, calibrate=False)
    assert seen == [3]  # False is honoured


def test_round_off_ties_keep_the_earlier_choice_and_angles_go_with_the_flux(monkeypatch):
    """The descent takes a candidate only when it is better by more than TIE; with the
    calibration, every flux baseline is tried at both the data's angles and the fitted
    ones (a flux blind to the units ties on the angles)."""
    import skgranular.forecasting.recipe as recipe
    from skgranular import PhysicalColumn
    from skgranular.forecasting.calibration import Calibration

    scores = {10.0: 1.0, 30.0: 1.0 - 1e-9, 100.0: 1.0 - 1e-3, 3.0: 1.0 - 5e-7}

    def fake_fold(choice, trajs, k, spacing, n_centers, random_state):
        hybrid = (choice.flux_baseline, choice.friction_angles) == ("hll", (40.0, 12.0))
        return scores[choice.epsilon] - (0.5 if hybrid else 0.0), 0.0, 0.1, 0.05, None

    monkeypatch.setattr(recipe, "_fold", fake_fold)
    monkeypatch.setattr(
        recipe, "calibrate_friction_angles", lambda trajs: Calibration(40.0, 12.0, 0.0, 0, 0.0)
    )
    runs = [
        simulate_collapse(column=PhysicalColumn(0.1, w), dx=0.02, output_interval=0.05)
        for w in (0.05, 0.1, 0.2)
    ]
    space = {"epsilon": (30.0, 3.0, 100.0), "flux_baseline": ("none", "hll")}
    fitted = recipe.fit_recipe(runs, search_space=space, n_rounds=1, n_centers=50)
    chosen = fitted.recipe_["choice"]
    assert chosen["epsilon"] == 100.0  # 30 and 3 tie with the start; 100 is better
    assert (chosen["flux_baseline"], chosen["friction_angles"]) == ("hll", (40.0, 12.0))
    tried = {
        (c["choice"]["flux_baseline"], c["choice"]["friction_angles"])
        for c in fitted.recipe_["candidates"]
        if c["choice"]["epsilon"] == 100.0
    }
    assert tried == {(f, a) for f in ("none", "hll") for a in (None, (40.0, 12.0))}
    # without the margin the 1e-9 improvement would have been taken first
    monkeypatch.setattr(recipe, "TIE", 0.0)
    eager = recipe.fit_recipe(
        runs, search_space={"epsilon": (30.0,)}, n_rounds=1, n_centers=50, calibrate=False
    )
    assert eager.recipe_["choice"]["epsilon"] == 30.0


@pytest.fixture(scope="module")
def five_column_recipe():
    train = [c.mean for c in load_dem_benchmark("beads", [0.5, 1.0, 2.0, 4.0, 8.0])]
    forecaster = fit_recipe(
        train,
        search_space={"dx_bins": (1.25, 2.0), "epsilon": (10.0, 30.0)},
        n_rounds=1,
        calibrate=False,
        narrow_grid=True,
    )
    return train, forecaster


def test_the_second_grid_is_searched_on_the_narrowest_columns(five_column_recipe):
    train, model = five_column_recipe
    recipe = model.recipe_
    narrow = recipe["narrow"]
    # the three narrowest (A = 2, 4, 8), the narrower two left out in turn; its cell a
    # multiple of *their* coarsest spacing, finer
    assert narrow["columns"] == [2, 3, 4] and narrow["left_out"] == [3, 4]
    assert narrow["grid_spacing"] == pytest.approx(max(t.dx for t in train[2:]))
    assert narrow["grid_spacing"] < 0.9 * recipe["grid_spacing"]
    assert narrow["score"] == min(c["score"] for c in narrow["candidates"])
    # the main choice on the same two columns, each forecast by the other four; on A = 4
    # that is the main search's own fold
    folds = narrow["wide_folds"]
    at = recipe["left_out"].index(3)
    assert folds["fold_rmse"][0] == pytest.approx(recipe["fold_rmse"][at], rel=1e-12)
    wide = np.mean(np.multiply(folds["fold_rmse"], np.add(1.0, folds["fold_runout_error"])))
    assert narrow["wide_score"] == pytest.approx(wide, rel=1e-12)
    assert narrow["used"] == (narrow["score"] < narrow["wide_score"] * (1.0 - 1e-6))
    # the main search's candidates are its own: three folds each
    assert all(len(c["fold_rmse"]) == 3 for c in recipe["candidates"])
    assert all(len(c["fold_rmse"]) == 2 for c in narrow["candidates"])
    if narrow["used"]:
        assert isinstance(single(model), TwoGridForecaster)
        # the narrow part forecasts the columns at most as wide as A = 4
        assert model.models_for(train) == ["wide", "wide", "wide", "narrow", "narrow"]
        assert len(single(model).narrow_.training_trajectories_) == 3
        # the narrow part's extrapolation share, set from its own folds, is recorded
        assert narrow["extrapolation_share"] == single(model).narrow_.extrapolation_share >= 0.1
        assert len(narrow["training_novel_share"]) == 3
        forecasts = model.predict(train[3:], on_failure="flag")
        for forecast in forecasts:
            assert forecast.rollout_status.ok
            mass = forecast.mass()
            np.testing.assert_allclose(mass, mass[0], rtol=1e-12)
    else:
        assert isinstance(single(model), CollapseForecaster)


def test_the_second_grid_s_first_fold_is_a_4_forecast_by_a_2_and_8(
    five_column_recipe,
):
    train, model = five_column_recipe
    narrow = model.recipe_["narrow"]
    choice = RecipeChoice(**narrow["choice"])
    others = [smooth_profiles(t, space=choice.smoothing, time=choice.smoothing) for t in
              (train[2], train[4])]  # fmt: skip
    for t in others:
        t.t_rest = (
            None if choice.rest_tolerance is None else stopping_time(t, choice.rest_tolerance, 0.05)
        )
    dx = max(t.dx for t in train[2:])
    dt = max(float(np.max(np.diff(t.t))) for t in train[2:])
    pipe = recipe_pipeline(choice, choice.dx_bins * dx, choice.dt_bins * dt)
    by_hand = CollapseForecaster(
        pipe,
        start_smoothing=choice.smoothing,
        min_column_cells=choice.min_column_cells,
        extrapolation_share=None,
    ).fit(others)
    [forecast] = by_hand.predict([train[3]], on_failure="flag")
    chosen = next(c for c in narrow["candidates"] if c["choice"] == narrow["choice"])
    assert chosen["fold_rmse"][0] == pytest.approx(data_rmse(forecast, train[3]), rel=1e-9)


def test_narrow_grid_true_needs_five_columns_and_bad_values_are_named():
    runs = [simulate_collapse(column_width=w, dx=0.02, output_interval=0.05) for w in (0.3, 0.5, 1)]
    with pytest.raises(ValueError, match="narrow_grid=True needs at least five columns.*0.3"):
        fit_recipe(runs, narrow_grid=True)
    # five runs on one grid: a second grid would be the same grid on fewer columns
    five = [
        simulate_collapse(column_width=w, dx=0.02, output_interval=0.05)
        for w in (0.25, 0.3, 0.4, 0.5, 0.7)
    ]
    with pytest.raises(ValueError, match="narrow_grid=True needs the three narrowest.*0.02"):
        fit_recipe(five, narrow_grid=True)
    one_grid = fit_recipe(five, search_space={"epsilon": (10.0,)}, n_rounds=1, n_centers=300)
    assert isinstance(single(one_grid), CollapseForecaster) and one_grid.recipe_["narrow"] is None
    assert len(one_grid.recipe_["candidates"]) == 1  # the start alone: no second search
    with pytest.raises(ValueError, match="narrow_grid must be True, False or 'auto', got 'yes'"):
        fit_recipe(runs, narrow_grid="yes")


def test_a_two_grid_recipe_model_file_round_trips(five_column_recipe, tmp_path):
    train, model = five_column_recipe
    save_model(model, tmp_path / "two.npz")
    loaded = load_model(tmp_path / "two.npz")
    assert type(loaded) is type(model) and loaded.recipe_ == model.recipe_
    [a], [b] = model.predict(train[4:]), loaded.predict(train[4:])
    np.testing.assert_array_equal(a.h, b.h)


def test_when_every_candidate_fails_the_error_says_why():
    """A narrow column on fine bins among coarse ones: the cell the start chooses (twice
    the coarsest spacing) is wider than the column, so every fold fails; the error said
    only that, and now names the column and the cause (and its remedy)."""
    runs = [
        simulate_collapse(column_width=0.05, dx=0.005, output_interval=0.05),
        simulate_collapse(column_width=0.07, dx=0.005, output_interval=0.05),
        simulate_collapse(column_width=0.5, dx=0.04, output_interval=0.05),
    ]
    with pytest.raises(ValueError) as info:
        fit_recipe(
            runs, search_space={"epsilon": (10.0,)}, n_rounds=1, n_centers=50, narrow_grid=False
        )
    message = str(info.value)
    assert message.startswith("every candidate of the recipe failed a leave-one-column-out")
    assert "leaving out trajectories[1] (A = 7.162, L = 0.07) failed: UnresolvedColumnError" in (
        message
    )
    assert "narrower than one of the framework's cells (dx=0.08)" in message
    assert "min_column_cells" in message


def test_a_training_column_narrower_than_a_cell_does_not_stop_the_recipe():
    """The fitted model forecasts its training columns to set its extrapolation share; one
    narrower than its cell (the DEM benchmark's A = 8, which a two-grid recipe forecasts
    on its second grid) cannot be forecast and has no share, instead of an error."""
    runs = [
        simulate_collapse(column_width=w, dx=0.0025, output_interval=0.02)
        for w in (0.03, 0.3, 0.5, 1.0)
    ]
    fitted = fit_recipe(
        runs, search_space={"dx_bins": (16.0,)}, n_rounds=1, n_centers=300, narrow_grid=False
    )
    shares = fitted.recipe_["training_novel_share"]
    assert shares[0] is None and all(0.0 <= s <= 1.0 for s in shares[1:])
    share = single(fitted).extrapolation_share
    assert share >= 1.5 * max(shares[1:]) or share == 0.5


# -- a material no default was chosen on ------------------------------------------------------

UNSEEN = os.path.join(
    os.path.dirname(__file__), os.pardir, "benchmarks", "dem", "results", "unseen", "lively"
)


@pytest.mark.skipif(not os.path.isdir(UNSEEN), reason="the unseen material's runs are absent")
def test_the_recipe_beats_the_fitted_solver_on_a_material_no_default_saw():
    # DEM runs of nearly elastic discs made after every default was set
    # (benchmarks/dem/unseen_material.py), read as a newcomer reads them: load_profiles in
    # metres.  Measured per replica: 0.0190 and 0.0202 against the fitted solver's 0.0354 and
    # 0.0333 (0.54x, 0.61x); asked 0.7x.
    import json

    from skgranular import PhysicalColumn, load_profiles
    from skgranular.forecasting.calibration import (
        calibrate_friction_angles,
        with_friction_angles,
    )

    with open(os.path.join(UNSEEN, "metadata.json"), encoding="utf-8") as fh:
        runs = {(r["aspect_ratio_nominal"], r["replica"]): r for r in json.load(fh)["runs"]}

    def read(a, replica=0):
        r = runs[(a, replica)]
        path = os.path.join(UNSEEN, r["file"])
        return load_profiles(path, h0=r["h0"], column_width=r["l0"]), (r["h0"], r["l0"])

    train = [read(a)[0] for a in (0.5, 1.0, 2.0)]
    forecaster = fit_recipe(train, search_space=SMALL, n_rounds=1, calibrate=False)
    fit = calibrate_friction_angles(train, dx=0.02)
    angles = (fit.internal_friction_angle, fit.basal_friction_angle)
    for replica, (h0, l0) in (read(1.5, k) for k in (0, 1)):
        with warnings.catch_warnings():
            warnings.simplefilter("error", DataMismatchWarning)  # the material's own runs
            [forecast] = forecaster.predict([replica])
        learned = data_rmse(forecast, replica)
        solver = simulate_collapse(
            column=PhysicalColumn(h0, l0, *angles), dx=0.02, output_interval=0.01
        )
        fitted = data_rmse(solver, with_friction_angles(replica, *angles))
        assert learned <= 0.7 * fitted, (learned, fitted)
        mass = forecast.mass()
        assert np.max(np.abs(mass - mass[0])) <= 1e-12 * mass[0]
    # sand's column of that width is another material: its forecast errs 0.063 against
    # the tolerance's 0.041 (twice the mean fold's error), measured
    [sand] = load_dem_benchmark("sand", [1.5])
    with pytest.warns(DataMismatchWarning, match="collapse otherwise"):
        forecaster.predict([sand.mean])
