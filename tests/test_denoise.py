"""smooth_profiles: exact mass, the wall as a mirror, a known kernel, bad arguments."""

import math

import numpy as np
import pytest
from scipy.special import comb
from skgranular.dem import load_dem_collapses

from skgranular import CollapseTrajectory, simulate_collapse, smooth_profiles


def noisy_trajectory(seed=0, n_times=30, n_cells=80):
    rng = np.random.default_rng(seed)
    x = (np.arange(n_cells) + 0.5) * 0.05
    h = np.where(x < 1.5, 1.0, 0.0) + rng.uniform(0, 0.3, (n_times, n_cells))
    h *= rng.uniform(0, 1, (n_times, n_cells)) > 0.2  # dry gaps
    h *= h[0].sum() / h.sum(axis=1, keepdims=True)  # one mass at every time
    u = rng.normal(size=h.shape)
    t = 0.01 * np.arange(n_times)
    return CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.5)


@pytest.mark.parametrize("space, time", [(1, 0), (3, 0), (0, 2), (2, 2), (5, 7)])
def test_mass_of_every_profile_is_kept(space, time):
    traj = noisy_trajectory()
    smooth = smooth_profiles(traj, space=space, time=time)
    np.testing.assert_allclose(smooth.mass(), traj.mass(), rtol=1e-13, atol=0)
    assert smooth.h.min() >= 0


def test_mass_of_dem_columns_is_kept():
    for traj in load_dem_collapses([0.5, 2.0]):
        smooth = smooth_profiles(traj, space=2, time=2)
        np.testing.assert_allclose(smooth.mass(), traj.mass(), rtol=1e-13, atol=0)


def test_material_at_the_wall_stays_in_the_domain():
    """All material in the first cell: a mirror sends back what would cross the wall."""
    h = np.zeros((1, 10))
    h[0, 0] = 1.0
    traj = CollapseTrajectory(t=[0.0], x=np.arange(10) + 0.5, h=h, u=0 * h, column_width=1.0)
    smooth = smooth_profiles(traj, space=1)
    # the ghost left of the wall is the first cell itself: (1 + 2) / 4 stays, 1 / 4 moves on
    np.testing.assert_allclose(smooth.h[0, :3], [0.75, 0.25, 0.0], rtol=0, atol=1e-15)


def test_constant_profile_is_unchanged():
    h = np.full((6, 12), 0.7)
    u = np.full((6, 12), 0.3)
    traj = CollapseTrajectory(t=np.arange(6.0), x=np.arange(12) + 0.5, h=h, u=u, column_width=1)
    smooth = smooth_profiles(traj, space=4, time=3)
    np.testing.assert_allclose(smooth.h, h, rtol=1e-15)
    # momentum is odd at the walls, so the velocity next to them is pulled towards zero;
    # away from the ends (more than 4 cells) it is the constant itself
    np.testing.assert_allclose(smooth.u[:, 4:-4], 0.3, rtol=1e-14)


@pytest.mark.parametrize("passes", [1, 2, 5])
def test_a_step_is_smoothed_by_the_binomial_kernel(passes):
    """k passes of [1, 2, 1] / 4 are the kernel C(2k, j) / 4^k, so a step far from the
    ends becomes the cumulative sums of binomial weights (an independent reference)."""
    n, edge = 40, 20
    h = np.where(np.arange(n) < edge, 1.0, 0.0)[None, :]
    traj = CollapseTrajectory(t=[0.0], x=np.arange(n) + 0.5, h=h, u=0 * h, column_width=20.0)
    smooth = smooth_profiles(traj, space=passes).h[0]
    weights = comb(2 * passes, np.arange(2 * passes + 1)) / 4.0**passes
    # cell edge + m (m = -k .. k - 1) keeps the weights of offsets j - k < -m
    expected = h[0].copy()
    for m in range(-passes, passes):
        i = edge + m
        expected[i] = weights[: passes - m].sum() if m >= 0 else 1 - weights[passes - m :].sum()
    np.testing.assert_allclose(smooth, expected, rtol=0, atol=1e-15)
    # a standard deviation of sqrt(k / 2) cells: the smoothed step's slope has it
    slope = -np.diff(smooth)
    centre = np.sum(slope * np.arange(slope.size)) / slope.sum()
    assert math.isclose(np.sum(slope * (np.arange(slope.size) - centre) ** 2), passes / 2)


def test_smoothing_in_time_is_a_convex_combination_of_profiles():
    traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.05)
    smooth = smooth_profiles(traj, space=0, time=1)
    # interior: (h[n-1] + 2 h[n] + h[n+1]) / 4; first and last: their own mirror image
    np.testing.assert_allclose(
        smooth.h[1:-1], 0.25 * traj.h[:-2] + 0.5 * traj.h[1:-1] + 0.25 * traj.h[2:], atol=1e-15
    )
    np.testing.assert_allclose(smooth.h[0], 0.75 * traj.h[0] + 0.25 * traj.h[1], atol=1e-15)
    q = traj.h * traj.u
    mom = 0.25 * q[:-2] + 0.5 * q[1:-1] + 0.25 * q[2:]
    wet = smooth.h[1:-1] > 1e-9
    np.testing.assert_allclose(smooth.u[1:-1][wet], mom[wet] / smooth.h[1:-1][wet], rtol=1e-12)
    np.testing.assert_allclose(smooth.mass(), traj.mass(), rtol=1e-13)


def test_returns_a_new_trajectory_and_records_the_settings():
    [dem] = load_dem_collapses([1.0])
    before = dem.h.copy()
    smooth = smooth_profiles(dem, space=2, time=3)
    assert smooth is not dem and np.array_equal(dem.h, before)
    record = smooth.settings["denoise"]
    assert (record["space"], record["time"]) == (2, 3)
    assert record["space_std_samples"] == 1.0
    assert math.isclose(record["space_std"], dem.dx)
    assert smooth.settings["dem"] == dem.settings["dem"]
    assert "denoise" not in dem.settings
    # the physical column survives: the smoothed profiles in metres, same grid
    assert math.isclose(smooth.to_physical().dx, dem.to_physical().dx)
    # smoothing again records what came before
    again = smooth_profiles(smooth, space=1)
    assert again.settings["denoise"]["previous"] == record


def test_zero_passes_are_the_identity():
    traj = noisy_trajectory(3)
    same = smooth_profiles(traj, space=0, time=0)
    np.testing.assert_array_equal(same.h, traj.h)
    wet = traj.h > 1e-12
    np.testing.assert_allclose(same.u[wet], traj.u[wet], rtol=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"space": -1}, "space must be a non-negative integer.*-1"),
        ({"space": 1.5}, "space must be a non-negative integer.*1.5"),
        ({"space": True}, "space must be a non-negative integer.*True"),
        ({"time": -2}, "time must be a non-negative integer.*-2"),
        ({"time": "2"}, "time must be a non-negative integer.*'2'"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, match):
    with pytest.raises(ValueError, match=match):
        smooth_profiles(noisy_trajectory(), **kwargs)


def test_not_a_trajectory_is_a_type_error():
    with pytest.raises(TypeError, match="trajectory must be a CollapseTrajectory"):
        smooth_profiles(np.zeros((3, 3)), space=1)
