"""Every long computation is bounded before it starts, with an estimate in the error.

The solver bounds its cell updates (cells x time steps), the smoother its passes and
sample updates, the ensemble its members; each bound is checked at the example that
ran for minutes and at its neighbours on both sides of the limit."""

import argparse
import time

import numpy as np
import pytest

from skgranular import CollapseEnsemble, CollapseTrajectory, simulate_collapse
from skgranular.cli._columns import ensemble_forecast
from skgranular.forecasting import ensemble as ensemble_module
from skgranular.io import denoise
from skgranular.io.denoise import smooth_profiles
from skgranular.solver import _limits


def test_a_fine_grid_is_refused_at_once_with_its_cost():
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"dx=3e-05 and cfl=0.45 need about 2.\d+e\+10 cell") as e:
        simulate_collapse(1.0, dx=3e-5)
    assert time.perf_counter() - start < 5.0  # refused before any step, not after minutes
    message = str(e.value)
    assert "minutes here" in message and "\n" not in message
    # the estimate in minutes is the work over the stated rate
    work = float(message.split("need about ")[1].split(" cell")[0])
    minutes = float(message.split("; about ")[1].split(" minutes")[0])
    assert minutes == pytest.approx(work / _limits.CELL_STEPS_PER_SECOND / 60.0, rel=1e-2)


@pytest.mark.parametrize("aspect_ratio", [0.5, 1.0, 3.0])
def test_the_work_estimate_bounds_the_steps_taken(aspect_ratio):
    # the estimate (initial fastest signal |u| + 2 sqrt(h) over the whole horizon) is an
    # upper bound of the steps the solver takes, and within a factor of two of them
    traj = simulate_collapse(aspect_ratio, dx=0.01)
    taken = traj.settings["n_steps"]
    estimate = _limits.COLLAPSE_TIME * 2.0 * np.sqrt(traj.h[0].max()) / (0.45 * 0.01)
    assert taken <= estimate <= 2.0 * taken


def test_the_cell_bound_sits_between_neighbours(monkeypatch):
    traj = simulate_collapse(1.0, dx=0.02)
    n_cells = traj.h.shape[1]
    estimate = _limits.COLLAPSE_TIME * 2.0 / (0.45 * 0.02) * n_cells
    monkeypatch.setattr(_limits, "MAX_CELL_STEPS", 1.01 * estimate)
    simulate_collapse(1.0, dx=0.02)  # just under the bound: runs
    monkeypatch.setattr(_limits, "MAX_CELL_STEPS", 0.99 * estimate)
    with pytest.raises(ValueError, match="cell updates"):
        simulate_collapse(1.0, dx=0.02)


def _small_trajectory(n_times=4, n_cells=5):
    rng = np.random.default_rng(0)
    h = rng.uniform(0.1, 1.0, (n_times, n_cells))
    return CollapseTrajectory(
        t=np.arange(n_times) * 0.1,
        x=(np.arange(n_cells) + 0.5) * 0.2,
        h=h,
        u=rng.uniform(-0.2, 0.2, h.shape),
        column_width=0.4,
    )


def test_smoothing_wider_than_the_axis_is_refused():
    traj = _small_trajectory(n_times=4, n_cells=5)
    with pytest.raises(ValueError, match=r"space=1000000 passes .* wider than the 5 samples"):
        smooth_profiles(traj, space=10**6)
    smooth_profiles(traj, space=2 * 5 * 5)  # a kernel as wide as the axis: allowed
    with pytest.raises(ValueError, match="space=51 passes"):
        smooth_profiles(traj, space=2 * 5 * 5 + 1)
    smooth_profiles(traj, time=2 * 4 * 4)
    with pytest.raises(ValueError, match=r"time=33 passes .* the 4 samples"):
        smooth_profiles(traj, time=2 * 4 * 4 + 1)


def test_time_passes_on_a_single_profile_are_not_work():
    traj = _small_trajectory(n_times=1, n_cells=5)
    out = smooth_profiles(traj, space=0, time=10**6)
    np.testing.assert_array_equal(out.h, traj.h)


def test_smoothing_work_is_bounded_with_its_count(monkeypatch):
    traj = _small_trajectory(n_times=4, n_cells=50)
    monkeypatch.setattr(denoise, "MAX_SMOOTHING_WORK", 10 * traj.h.size)
    smooth_profiles(traj, space=10)  # exactly at the bound
    with pytest.raises(ValueError, match=r"space=11 passes over 200 samples are 2\.2e\+03"):
        smooth_profiles(traj, space=11)


def test_an_ensemble_of_too_many_members_is_refused_before_any_fit(monkeypatch):
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"n_members=10000000 would fit 10000000 forecasters"):
        CollapseEnsemble(n_members=10**7).fit([0.5, 1.5])
    assert time.perf_counter() - start < 5.0
    monkeypatch.setattr(ensemble_module, "MAX_MEMBERS", 2)
    with pytest.raises(ValueError, match="more than 2"):
        CollapseEnsemble(n_members=3).fit([0.5])
    assert CollapseEnsemble(n_members=2)._template() is not None


@pytest.mark.parametrize("count", [0, -1, ensemble_module.MAX_MEMBERS + 1, 100_000])
def test_the_command_line_ensemble_is_bounded(count):
    args = argparse.Namespace(ensemble=count, model="m.joblib")
    with pytest.raises(ValueError, match=rf"--ensemble must be .* got {count}\.$"):
        ensemble_forecast(None, None, args)
