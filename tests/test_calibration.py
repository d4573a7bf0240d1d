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
