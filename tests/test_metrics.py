"""The errors' footprint: what counts as wet."""

import numpy as np
import pytest

from skgranular import CollapseTrajectory, PhysicalColumn, simulate_collapse
from skgranular.metrics import (
    WET_HEIGHT,
    data_rmse,
    final_profile_error,
    mass_drift,
    on_reference_grid,
    reference_on,
    rollout_rmse,
    runout_error,
)


def test_round_off_of_a_remap_does_not_widen_the_footprint():
    """A reference on cells that do not line up with the forecast's leaves heights of
    about 1e-15 beyond the material when remapped; counted as wet, they diluted eq. 18
    (a DEM column's calibrated-solver error read 0.054 instead of 0.058)."""
    fine = simulate_collapse(column_width=0.3, dx=0.0071, output_interval=0.05, t_end=0.5)
    x = (np.arange(40) + 0.5) * 0.05
    coarse = CollapseTrajectory(
        t=fine.t, x=x, h=np.zeros((fine.t.size, x.size)), u=np.zeros((fine.t.size, x.size)),
        column_width=0.3,
    )  # fmt: skip
    coarse.h[:, :6] = 1.0  # a still column of six cells, scored against the collapse
    exact = rollout_rmse(fine, coarse)
    noisy = simulate_collapse(column_width=0.3, dx=0.0071, output_interval=0.05, t_end=0.5)
    wet = noisy.h > 0
    noisy.h[~wet] = 0.1 * WET_HEIGHT  # round-off everywhere the material is not
    assert rollout_rmse(noisy, coarse) == pytest.approx(exact, rel=1e-9)
    assert final_profile_error(noisy, coarse) == pytest.approx(
        final_profile_error(fine, coarse), rel=1e-9
    )
    noisy.h[~wet] = 10 * WET_HEIGHT  # above it: wet, and the footprint grows
    assert rollout_rmse(noisy, coarse) < exact


def test_flow_after_the_data_came_to_rest_is_charged():
    """``data_rmse`` holds the data's deposit until the forecast ends: a forecast equal
    to the data until their rest and flowing on afterwards scores the later frames'
    error, by hand; data not known to be at rest are compared on their frames only."""
    from skgranular.metrics import data_rmse

    data = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.05)
    assert data.t_rest is not None
    n_late = 10
    late_t = data.t[-1] + 0.05 * np.arange(1, n_late + 1)
    late_h = np.repeat(data.h[-1:], n_late, axis=0)
    late_h[:, 0] *= 0.5  # mass moves from the wall cell to the next one
    late_h[:, 1] += 0.5 * data.h[-1, 0]
    forecast = CollapseTrajectory(
        t=np.concatenate((data.t, late_t)), x=data.x,
        h=np.vstack((data.h, late_h)), u=np.zeros((data.t.size + n_late, data.x.size)),
        column_width=0.5,
    )  # fmt: skip
    foot = (data.h > WET_HEIGHT).any(axis=0)
    diff = np.zeros((data.t.size - 1 + n_late, data.x.size))
    diff[-n_late:] = late_h - data.h[-1]
    by_hand = np.sqrt(np.mean(diff[:, foot] ** 2))
    assert data_rmse(forecast, data) == pytest.approx(by_hand, rel=1e-12)
    assert rollout_rmse(on_reference_grid(forecast, data), data) == 0.0
    data.t_rest = None  # not known to be at rest: its own frames only
    assert data_rmse(forecast, data) == 0.0


@pytest.fixture(scope="module")
def two_grids():
    coarse = simulate_collapse(column_width=0.5, dx=0.04, output_interval=0.1)
    fine = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
    return coarse, fine


@pytest.mark.parametrize(
    ("error", "arguments", "name"),
    [
        (rollout_rmse, lambda c: ([c], c), "truth"),
        (rollout_rmse, lambda c: (c, 1.0), "pred"),
        (final_profile_error, lambda c: (c, [c]), "pred"),
        (runout_error, lambda c: (c, [c]), "pred"),
        (mass_drift, lambda c: ([c],), "pred"),
        (data_rmse, lambda c: (c, None), "data"),
        (on_reference_grid, lambda c: ((c,), c), "forecast"),
        (reference_on, lambda c: (c, c.to_physical()), "truth"),
    ],
)
def test_errors_name_an_argument_that_is_not_a_trajectory(error, arguments, name):
    # a list, a float or a physical trajectory raised AttributeError ("'list' object has
    # no attribute 't'"), and physical trajectories were scored in metres, silently
    coarse = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.04, output_interval=0.1)
    with pytest.raises(TypeError, match=rf"^{name} must be a CollapseTrajectory") as info:
        error(*arguments(coarse))
    assert "\n" not in str(info.value)
    with pytest.raises(TypeError, match="pass its to_scaled"):
        rollout_rmse(coarse.to_physical(), coarse.to_physical())


def test_a_forecast_finer_than_its_reference_is_refused_naming_both(two_grids):
    # the remap's own check spoke of a "dx" the caller never passed
    coarse, fine = two_grids
    with pytest.raises(ValueError, match=r"pred's cells \(dx=0\.02\) are finer than truth's"):
        rollout_rmse(coarse, fine)
    with pytest.raises(ValueError, match="on_reference_grid"):
        final_profile_error(coarse, fine)
    # the way the message gives
    assert 0 < rollout_rmse(coarse, on_reference_grid(fine, coarse)) < 0.05


def test_degenerate_forecasts_are_refused_not_scored_perfect():
    """A forecast of one profile has no step for eq. 18 to sum over: it scored 0.0, a
    perfect score, against any reference (and data_rmse against data of one frame); a
    forecast whose first profile is dry gave a mass drift of NaN with a numpy
    RuntimeWarning."""
    run = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.05)
    first = CollapseTrajectory(
        t=run.t[:1], x=run.x, h=run.h[:1], u=run.u[:1], column_width=0.5
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"^pred holds a single profile \(t=0\.0\)"):
        rollout_rmse(run, first)
    with pytest.raises(ValueError, match=r"^data hold a single profile \(t=0\.0\)"):
        data_rmse(run, first)
    assert rollout_rmse(run, run) == 0.0  # two profiles or more: scored as before
    dry = CollapseTrajectory(
        t=run.t[:3], x=run.x, h=np.zeros((3, run.x.size)), u=np.zeros((3, run.x.size)),
        column_width=0.5,
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"^pred's first profile holds no mass"):
        mass_drift(dry)
    assert mass_drift(run) < 1e-12
