"""A small model learned from the shipped DEM columns beats holding the column still."""

import numpy as np
import pytest
from skgranular.quantities import stopping_time
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    ConservativeStencilTransformer,
    MultiquadricRBFRegressor,
    load_dem_collapses,
    smooth_profiles,
)
from skgranular.metrics import rollout_rmse


@pytest.fixture(scope="module")
def columns():
    return {c.settings["dem"]["aspect_ratio_nominal"]: c for c in load_dem_collapses()}


def test_a_small_fit_beats_the_still_column_by_half(columns):
    # the configuration of examples/plot_dem.py with a quarter of its centres
    train = [smooth_profiles(columns[a], space=2, time=2) for a in (0.5, 1.5)]
    for traj in train:
        traj.t_rest = stopping_time(traj, 0.02, 0.05)
    dx = 2 * max(c.dx for c in columns.values()) * (1 + 1e-9)
    dt = 2 * max(float(np.max(np.diff(c.t))) for c in columns.values()) * (1 + 1e-9)
    pipe = make_pipeline(
        ConservativeStencilTransformer(
            dx=dx, dt=dt, radius=2, dry_depth=0.02, flux_baseline="none"
        ),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10, n_centers=500, alpha=1e-3, random_state=0),
    )
    dem = columns[1.0]
    forecaster = CollapseForecaster(pipe, t_end=float(dem.t[-1]), extrapolation_share=None)
    [forecast] = forecaster.fit(train).predict([smooth_profiles(dem, space=2)])
    assert forecast.settings["rollout_status"] == "ok"
    mass = forecast.mass()
    assert np.ptp(mass) <= 1e-12 * mass[0]  # the conservative framework, on noisy data too
    still = CollapseTrajectory(t=dem.t, x=dem.x, h=np.tile(dem.h[0], (dem.n_times, 1)),
                               u=0 * dem.u, column_width=dem.column_width)  # fmt: skip
    learned, held = rollout_rmse(dem, forecast), rollout_rmse(dem, still)
    assert held > 0.15  # the column does collapse
    assert learned < 0.5 * held, (learned, held)
