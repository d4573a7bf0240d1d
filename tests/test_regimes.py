"""Two grids: narrow columns forecast by a model on a finer grid of their own."""

from __future__ import annotations

import numpy as np
import pytest

from skgranular import (
    CollapseForecaster,
    TwoGridForecaster,
    load_model,
    save_model,
    simulate_collapse,
)
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.metrics import rollout_rmse

TRAIN = [1.0, 2.0, 3.0, 4.0]


def forecaster(dx: float, dt: float) -> CollapseForecaster:
    pipe = rbf_pipeline("conservative", dx=dx, dt=dt, epsilon=3.0, n_centers=600, alpha=1e-6)
    pipe.set_params(conservativestenciltransformer__radius=2)
    return CollapseForecaster(pipe, solver_dx=0.005, extrapolation_share=None)


@pytest.fixture(scope="module")
def two_grids():
    model = TwoGridForecaster(
        forecaster(0.08, 0.02),
        forecaster(0.02, 0.01),
        narrow_width=float(column_width_from_aspect_ratio(3.0)),
        narrow_training_width=float(column_width_from_aspect_ratio(2.0)),
    )
    return model.fit(TRAIN)


def test_columns_are_routed_by_width_and_forecast_by_their_part(two_grids):
    model = two_grids
    # A = 2 trains both parts; A >= 3 is forecast by the narrow one
    which = model.models_for([1.5, 2.0, 2.5, 3.0, 3.5])
    assert which == ["wide", "wide", "wide", "narrow", "narrow"]
    assert list(model.narrow_columns_) == [1, 2, 3]
    assert len(model.wide_.training_trajectories_) == 4
    assert len(model.narrow_.training_trajectories_) == 3
    mixed = model.predict([3.5, 1.5, 3.0])
    [narrow_35, narrow_30] = model.narrow_.predict([3.5, 3.0])
    [wide_15] = model.wide_.predict([1.5])
    for got, expected in zip(mixed, [narrow_35, wide_15, narrow_30], strict=True):
        np.testing.assert_array_equal(got.h, expected.h)
        np.testing.assert_array_equal(got.x, expected.x)


def test_the_fine_grid_forecasts_a_narrow_column_the_coarse_one_cannot(two_grids):
    # A = 3.5 is 1.8 cells of the wide grid (7 of the narrow): too few to learn it on
    model = two_grids
    truth = simulate_collapse(3.5, dx=0.005, output_interval=0.02)
    [wide] = model.wide_.predict([3.5])
    [split] = model.predict([3.5])
    wide_error = rollout_rmse(truth, wide)
    split_error = rollout_rmse(truth, split)
    assert split_error < 0.5 * wide_error
    assert split_error < 0.02
    # mass kept to round-off by the conservative framework on either grid
    dx = split.x[1] - split.x[0]
    mass = split.h.sum(axis=1) * dx
    np.testing.assert_allclose(mass, mass[0], rtol=1e-12)


def test_score_is_minus_the_mean_error_of_the_routed_forecasts(two_grids):
    model = two_grids
    # each against the solver at the output interval of its part's step
    truths = [
        simulate_collapse(a, dx=0.005, output_interval=dt) for a, dt in ((1.5, 0.02), (3.5, 0.01))
    ]
    forecasts = model.predict([1.5, 3.5])
    expected = -np.mean([rollout_rmse(t, f) for f, t in zip(forecasts, truths, strict=True)])
    assert model.score([1.5, 3.5]) == pytest.approx(expected, rel=1e-9)


def test_without_a_split_the_wide_part_forecasts_everything():
    model = TwoGridForecaster(forecaster(0.08, 0.02), forecaster(0.02, 0.01)).fit([1.0, 2.0])
    assert model.narrow_ is None and model.models_for([4.0]) == ["wide"]
    [got] = model.predict([1.5])
    [expected] = model.wide_.predict([1.5])
    np.testing.assert_array_equal(got.h, expected.h)


def test_a_model_file_round_trips(two_grids, tmp_path):
    path = tmp_path / "two_grids.npz"
    save_model(two_grids, path)
    loaded = load_model(path)
    assert isinstance(loaded, TwoGridForecaster)
    for a in (1.5, 3.5):
        [got] = loaded.predict([a])
        [expected] = two_grids.predict([a])
        np.testing.assert_array_equal(got.h, expected.h)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"narrow_width": -0.1}, ValueError, "narrow_width"),
        ({"narrow_width": "wide"}, TypeError, "narrow_width"),
        ({"wide": "coarse"}, TypeError, "wide must be a CollapseForecaster"),
        ({"narrow": 3}, TypeError, "narrow must be a CollapseForecaster"),
        ({"narrow_width": 0.2, "narrow_training_width": 0.0}, ValueError, "narrow_training"),
        # without narrow_width the narrow part is never fitted: the width did nothing
        ({"narrow_training_width": 0.5}, ValueError, "narrow_training_width=0.5 was given"),
    ],
)
def test_bad_parameters_are_named(kwargs, error, match):
    with pytest.raises(error, match=match):
        TwoGridForecaster(**kwargs).fit([1.0, 2.0])


def test_a_split_that_no_training_column_falls_under_says_so():
    """narrow_width given, but no training column is narrow enough to fit the narrow part:
    the wide part forecasts every column, which it did without a word."""
    model = TwoGridForecaster(
        forecaster(0.08, 0.02), forecaster(0.02, 0.01), narrow_width=0.3, narrow_training_width=0.01
    )
    with pytest.warns(UserWarning, match="no training column is at most 0.01 wide"):
        model.fit([1.0, 2.0])
    assert model.narrow_ is None and model.models_for([4.0]) == ["wide"]


def test_predict_before_fit_says_so():
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError, match="TwoGridForecaster"):
        TwoGridForecaster().predict([1.0])
