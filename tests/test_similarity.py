"""Columns of any width: forecasts on a grid that follows the column (the similarity of
the scaled equations, ``CollapseForecaster(min_column_cells=...)``)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from skgranular import CollapseForecaster, PhysicalColumn, simulate_collapse
from skgranular.core.physical import SETTINGS_KEY
from skgranular.exceptions import ExtrapolationWarning
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.forecasting.similarity import FACTOR_KEY, similarity_factor, to_similar_units
from skgranular.metrics import rollout_rmse

WIDTHS = (0.08, 0.2, 0.5, 0.8)


@pytest.fixture(scope="module")
def training():
    return [simulate_collapse(column_width=w, dx=0.004, output_interval=0.005) for w in WIDTHS]


def fitted(training, min_column_cells):
    pipe = rbf_pipeline(
        "conservative",
        dx=0.04,
        dt=0.02,
        epsilon=30,
        n_centers=1000,
        alpha=1e-3,
        framework_params={"radius": 2},
    )
    forecaster = CollapseForecaster(pipe, min_column_cells=min_column_cells, on_failure="flag")
    return forecaster.fit(training)


def test_units_change_and_back_exactly():
    traj = simulate_collapse(column_width=0.2, dx=0.01, output_interval=0.05, t_end=0.5)
    wide = to_similar_units(traj, 0.25)
    np.testing.assert_allclose(wide.x, 4 * traj.x)
    np.testing.assert_allclose(wide.h, 4 * traj.h)
    np.testing.assert_allclose(wide.t, 2 * traj.t)
    np.testing.assert_allclose(wide.u, 2 * traj.u)
    np.testing.assert_allclose(wide.material_x, 4 * traj.material_x)
    assert wide.settings[FACTOR_KEY] == 0.25
    # mass is a length times a height: it scales with 1/f^2
    np.testing.assert_allclose(wide.mass(), 16 * traj.mass())
    back = to_similar_units(wide, 4.0)
    np.testing.assert_allclose(back.h, traj.h, atol=1e-14)
    np.testing.assert_allclose(back.t, traj.t, atol=1e-14)
    assert FACTOR_KEY not in back.settings
    assert to_similar_units(traj, 1.0) is traj
    assert similarity_factor(0.1, 0.4) == 0.25 and similarity_factor(0.8, 0.4) == 1.0


def test_a_units_change_drops_the_physical_column_it_no_longer_describes():
    column = PhysicalColumn(0.2, 0.05)
    traj = simulate_collapse(column=column, dx=0.005, output_interval=0.05, t_end=0.3)
    assert SETTINGS_KEY in traj.settings
    assert SETTINGS_KEY not in to_similar_units(traj, 0.5).settings


def test_a_column_a_few_cells_wide_is_forecast_on_a_grid_that_follows_it(training):
    """A column three cells wide, against the solver's exact run of it: on the fixed
    grid the learned map holds it in place (front 0.40 against 1.64, measured); in the
    units where it is four cells wide it runs out with the solver."""
    reference = simulate_collapse(column_width=0.12, dx=0.002, output_interval=0.005)
    truth_front = reference.front_position()[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fixed grid's forecast leaves the training data
        [fixed] = fitted(training, None).predict([reference])
    [following] = fitted(training, 4).predict([reference])
    assert following.settings[FACTOR_KEY] == pytest.approx(0.12 / 0.16)
    assert following.rollout_status.ok
    assert rollout_rmse(reference, following) < 0.02 < 0.05 < rollout_rmse(reference, fixed)
    assert abs(following.front_position()[-1] - truth_front) < 0.1 * truth_front
    assert abs(fixed.front_position()[-1] - truth_front) > 0.5 * truth_front
    # in the column's own units, and mass to round-off
    assert following.column_width == pytest.approx(0.12)
    mass = following.mass()
    assert np.max(np.abs(mass - mass[0])) <= 1e-12 * mass[0]


def test_columns_given_as_numbers_or_in_metres_are_forecast_alike(training):
    forecaster = fitted(training, 4)
    column = PhysicalColumn.from_scaled(0.12, height=0.3)
    reference = simulate_collapse(column=column, dx=0.002, output_interval=0.005)
    [from_traj, from_ratio, from_column] = forecaster.predict(
        [reference, column.aspect_ratio, column]
    )
    assert from_ratio.settings[FACTOR_KEY] == from_traj.settings[FACTOR_KEY]
    np.testing.assert_allclose(from_column.h, from_ratio.h, rtol=0, atol=1e-12)
    # the same initial column, so the same rollout (the domains differ in length only)
    n = min(from_ratio.x.size, from_traj.x.size)
    np.testing.assert_allclose(from_traj.h[:, :n], from_ratio.h[:, :n], atol=1e-9)
    assert max(from_traj.h[:, n:].max(initial=0), from_ratio.h[:, n:].max(initial=0)) == 0.0
    # a forecast in metres of the column it was asked for
    assert from_column.to_physical().column.height == pytest.approx(0.3)
    assert from_traj.to_physical().column.height == pytest.approx(0.3)


def test_wide_columns_are_left_as_they_are(training):
    forecaster = fitted(training, 4)
    # the narrow training column was learned from in the units where it is 4 cells wide
    widths = sorted(t.column_width for t in forecaster.training_trajectories_)
    assert widths == pytest.approx([0.16, 0.2, 0.5, 0.8])
    [wide] = forecaster.predict([0.5 / 0.501])  # A of the scaled width 0.5, 12 cells
    assert FACTOR_KEY not in wide.settings
    assert wide.dx == pytest.approx(0.04)
    assert wide.column_width == pytest.approx(0.5, rel=1e-2)


@pytest.mark.parametrize("value", [-1.0, 0.0, float("nan"), "4", True])
def test_a_bad_min_column_cells_is_named(value):
    with pytest.raises((ValueError, TypeError), match="min_column_cells"):
        CollapseForecaster(min_column_cells=value).fit([0.5, 1.0])


def test_a_column_on_bins_coarser_than_the_models_cells_is_forecast_from_its_first_profile():
    """Data of a column shorter than every training column have coarser scaled bins than
    the model's cells: the forecast starts from the first profile split onto finer bins
    (mass exact), the same start as from fine data of the same column."""
    from skgranular import fit_recipe
    from skgranular.forecasting.recipe import RecipeChoice

    runs = [
        simulate_collapse(column_width=w, dx=0.01, output_interval=0.02) for w in (0.3, 0.5, 0.8)
    ]
    start = RecipeChoice(smoothing=0, dx_bins=2.0, dt_bins=2.0)
    forecaster = fit_recipe(  # one member: the forecaster itself, not an average of them
        runs, search_space={"epsilon": (30.0,)}, start=start, n_rounds=1, n_centers=300,
        n_members=1,
    )  # fmt: skip
    assert forecaster.pipeline_[0].dx == pytest.approx(0.02)
    coarse = simulate_collapse(column_width=0.5, dx=0.05, output_interval=0.02)  # 2.5 cells a bin
    fine = simulate_collapse(column_width=0.5, dx=0.01, output_interval=0.02)
    assert forecaster.material_tolerance is not None
    with pytest.warns(ExtrapolationWarning, match="cannot be checked against the material"):
        [a] = forecaster.predict([coarse])  # its steps are coarser than the model's cells
    [b] = forecaster.predict([fine])
    n = min(a.x.size, b.x.size)
    np.testing.assert_allclose(a.h[:, :n], b.h[:, :n], atol=1e-12)
    assert a.mass()[0] == pytest.approx(coarse.mass()[0], rel=1e-12)


@pytest.fixture(scope="module")
def coarse_model():
    pipe = rbf_pipeline("eulerian", dx=0.05, dt=0.025, epsilon=10, n_centers=50, alpha=1e-4)
    return CollapseForecaster(pipe, t_end=0.5, solver_dx=0.01).fit([0.5, 1.0])


@pytest.mark.parametrize("config", [50.0, 1e4, PhysicalColumn(1.0, 0.02)])
def test_a_column_narrower_than_a_cell_is_refused_unless_its_grid_follows_it(coarse_model, config):
    """On cells of 0.05 a column of width 0.01 (A = 50) was a layer 0.2 high in its first
    cell, and its forecast of that layer returned, flagged only as an extrapolation (the
    command line printed 'runout 0, status: ok' for A = 1e4)."""
    with pytest.raises(
        ValueError, match=r"narrower than one of the framework's cells \(dx=0\.05\)"
    ):
        coarse_model.predict([config])
    coarse_model.set_params(min_column_cells=4)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            [forecast] = coarse_model.predict([config], on_failure="flag")
    finally:
        coarse_model.set_params(min_column_cells=None)
    assert forecast.h[0].max() == pytest.approx(1.0)  # the column, on cells that follow it
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it leaves the training range, and may fail
        coarse_model.predict([5.0], on_failure="flag")  # two cells wide: rolled out
