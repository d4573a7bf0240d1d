"""Fitting the solver's friction angles to columns in metres, and data in their units."""

import numpy as np
import pytest

from skgranular import PhysicalColumn, fit_recipe, simulate_collapse
from skgranular.forecasting.calibration import calibrate_friction_angles, with_friction_angles
from skgranular.metrics import data_rmse


@pytest.fixture(scope="module")
def truth():
    """Runs of columns of a material with phi = 30, delta = 12 deg, recorded in metres."""
    return [
        simulate_collapse(column=PhysicalColumn(0.1, w, 30.0, 12.0), dx=0.01, output_interval=0.02)
        for w in (0.06, 0.1, 0.2)
    ]


def test_the_units_change_and_the_metres_stay(truth):
    run = truth[1]
    other = with_friction_angles(run, 40.0, 5.0)
    a, b = run.to_physical(), other.to_physical()
    np.testing.assert_allclose(b.x, a.x, rtol=1e-12)
    np.testing.assert_allclose(b.t, a.t, rtol=1e-12)
    np.testing.assert_allclose(b.h, a.h)
    np.testing.assert_allclose(b.u, a.u, rtol=1e-12, atol=1e-15)
    assert other.settings["physical_column"]["basal_friction_angle"] == 5.0
    assert other.column_width == pytest.approx(PhysicalColumn(0.1, 0.1, 40.0, 5.0).column_width)
    back = with_friction_angles(other, 30.0, 12.0)
    np.testing.assert_allclose(back.x, run.x, rtol=1e-12)
    assert back.t_rest == pytest.approx(run.t_rest)


def test_the_calibration_recovers_the_angles_the_data_were_made_with(truth):
    data = [with_friction_angles(t, 27.4, 22.0) for t in truth]  # scaled with the wrong ones
    fit = calibrate_friction_angles(data, dx=0.01)
    assert fit.internal_friction_angle == pytest.approx(30.0, abs=0.5)
    assert fit.basal_friction_angle == pytest.approx(12.0, abs=0.3)
    assert fit.rmse < 0.01  # the solver against itself, on other grids
    wrong = np.mean([data_rmse(simulate_collapse(column_width=d.column_width, dx=0.005), d)
                     for d in data])  # fmt: skip
    assert wrong > 5 * fit.rmse


def test_a_trajectory_without_its_metres_is_refused():
    run = simulate_collapse(column_width=0.5, dx=0.02)
    with pytest.raises(ValueError, match="records no physical column"):
        with_friction_angles(run, 30.0, 10.0)
    with pytest.raises(ValueError, match=r"trajectories\[0\] records no physical column"):
        calibrate_friction_angles([run])


def test_the_hybrid_is_a_recipe_choice_on_calibrated_data(truth):
    """On data scaled with their own angles, a correction of the solver's step is among
    the recipe's candidates, and a model that learns almost nothing rolls out the solver."""
    data = [with_friction_angles(t, 30.0, 12.0) for t in truth]
    forecaster = fit_recipe(
        data, search_space={"flux_baseline": ("none", "solver")}, n_rounds=1, n_centers=300
    )
    tried = {c["choice"]["flux_baseline"] for c in forecaster.recipe_["candidates"]}
    assert tried == {"none", "solver"}
    assert forecaster.recipe_["choice"]["flux_baseline"] == "solver"  # the data are the solver's


def _pipe():
    from skgranular.forecasting.forecaster import rbf_pipeline

    return rbf_pipeline(
        "conservative", dx=0.04, dt=0.04, epsilon=30, n_centers=300, alpha=1e-3,
        framework_params={"radius": 2, "flux_baseline": "solver"},
    )  # fmt: skip


def test_a_forecaster_in_other_angles_forecasts_in_the_units_it_was_asked_in(truth):
    """friction_angles: learned and forecast in the units of the given angles, returned in
    the configuration's own; the same as rescaling by hand around a plain forecaster."""
    from skgranular import CollapseForecaster

    own = [with_friction_angles(t, 27.4, 22.0) for t in truth]  # as a user loads them
    inside = CollapseForecaster(_pipe(), friction_angles=(30.0, 12.0)).fit(own)
    by_hand = CollapseForecaster(_pipe()).fit([with_friction_angles(t, 30.0, 12.0) for t in own])
    query = own[1]
    [a] = inside.predict([query])
    [b] = by_hand.predict([with_friction_angles(query, 30.0, 12.0)])
    assert a.settings["physical_column"] == query.settings["physical_column"]  # own units
    np.testing.assert_allclose(a.to_physical().h, b.to_physical().h, atol=1e-12)
    np.testing.assert_allclose(a.to_physical().x, b.to_physical().x, rtol=1e-12)
    np.testing.assert_allclose(a.t, with_friction_angles(b, 27.4, 22.0).t, rtol=1e-12)
    # a column in metres is taken at the model's angles and answered at its own
    column = PhysicalColumn(0.1, 0.1, 27.4, 22.0)
    [c] = inside.predict([column])
    assert c.settings["physical_column"]["basal_friction_angle"] == 22.0
    np.testing.assert_allclose(c.to_physical().h[-1].sum(), a.to_physical().h[-1].sum(), rtol=0.05)


@pytest.mark.parametrize("angles", [(30.0,), (12.0, 30.0), "30, 12", (95.0, 10.0)])
def test_bad_friction_angles_are_named(angles):
    from skgranular import CollapseForecaster

    with pytest.raises((ValueError, TypeError), match="friction_angles|angle"):
        CollapseForecaster(_pipe(), friction_angles=angles).fit([0.5, 1.0])


def test_numbers_without_metres_are_refused_with_friction_angles(truth):
    from skgranular import CollapseForecaster

    with pytest.raises(ValueError, match="record their physical column; A=0.5 records none"):
        CollapseForecaster(_pipe(), friction_angles=(30.0, 12.0)).fit([0.5, 1.0])
    fitted = CollapseForecaster(_pipe(), friction_angles=(30.0, 12.0)).fit(truth)
    with pytest.raises(ValueError, match="needs configurations in metres.*got 1.5"):
        fitted.predict([1.5])


def test_the_recipe_calibrates_and_chooses_the_hybrid_by_its_folds(truth):
    """fit_recipe(calibrate=True) on data scaled with the wrong angles: it fits the angles
    the data were made with, and its folds choose to correct the solver's step in their
    units (the data are the solver's there); forecasts come back in the data's units."""
    own = [with_friction_angles(t, 27.4, 22.0) for t in truth]
    forecaster = fit_recipe(
        own,
        calibrate=True,
        search_space={"flux_baseline": ("none", "solver")},
        n_centers=300,
    )
    recipe = forecaster.recipe_
    fitted = recipe["calibration"]
    assert fitted["internal_friction_angle"] == pytest.approx(30.0, abs=0.5)
    assert fitted["basal_friction_angle"] == pytest.approx(12.0, abs=0.3)
    chosen = recipe["choice"]
    assert chosen["friction_angles"] == (
        fitted["internal_friction_angle"],
        fitted["basal_friction_angle"],
    )
    assert chosen["flux_baseline"] == "solver"
    [forecast] = forecaster.predict([own[1]])
    assert forecast.settings["physical_column"] == own[1].settings["physical_column"]
    assert data_rmse(forecast, own[1]) < 0.02


def test_a_model_file_keeps_the_friction_angles(truth, tmp_path):
    from skgranular import CollapseForecaster, load_model, save_model

    forecaster = CollapseForecaster(_pipe(), friction_angles=(30.0, 12.0)).fit(truth)
    save_model(forecaster, tmp_path / "model.npz")
    loaded = load_model(tmp_path / "model.npz")
    assert tuple(loaded.friction_angles) == (30.0, 12.0)
    [a], [b] = forecaster.predict([truth[1]]), loaded.predict([truth[1]])
    np.testing.assert_array_equal(a.h, b.h)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"dx": "0.01"}, TypeError, "dx must be a real number, got str '0.01'"),
        ({"dx": True}, TypeError, "dx must be a real number, got bool True"),
        ({"dx": np.inf}, ValueError, "dx must be a positive finite number, got inf"),
        ({"dx": 0.0}, ValueError, "dx must be a positive finite number, got 0.0"),
        ({"output_interval": 0}, ValueError, "output_interval must be a positive finite number"),
        ({"output_interval": np.nan}, ValueError, "output_interval must be a positive finite"),
    ],
)
def test_bad_solver_settings_of_a_calibration_are_named(truth, kwargs, error, match):
    """Refused before the first trial run: a zero interval gave a ZeroDivisionError, a
    NaN one 'cannot convert float NaN to integer', and dx=True or inf fitted."""
    with pytest.raises(error, match=match):
        calibrate_friction_angles(truth[:1], **kwargs)
