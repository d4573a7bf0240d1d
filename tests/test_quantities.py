"""Engineering quantities against the model's exact results (Kerswell 2005)."""

import warnings

import numpy as np
import pytest
from skgranular.quantities import (
    deposit_mass,
    final_wall_height,
    front_positions,
    normalised_runout,
    runout_distance,
    stopping_time,
)
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.pipeline import make_pipeline

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    EulerianStencilTransformer,
    PhysicalColumn,
    RolloutWarning,
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
    earth_pressure_coefficient,
    front_position_exact,
    simulate_collapse,
)


@pytest.fixture(scope="module")
def refinements():
    return [simulate_collapse(column_width=0.5, dx=dx) for dx in (0.02, 0.01, 0.005)]


def test_front_follows_the_exact_coulomb_front_ever_closer(refinements):
    """x_f = L + 2 t - t^2 / 2 (the wave from the wall never catches the front)."""
    errors = []
    for traj in refinements:
        early = traj.t <= 1.5
        front = front_positions(traj, threshold=1e-6)[early]
        errors.append(np.abs(front - front_position_exact(traj.t[early], 0.5)).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.25


def test_runout_approaches_two_beyond_the_gate_as_dx_shrinks(refinements):
    runouts = [runout_distance(t, threshold=1e-6) - 0.5 for t in refinements]
    errors = [2.0 - r for r in runouts]
    assert 0 < errors[2] < errors[1] < errors[0] < 0.5
    assert errors[2] < 0.25


def test_normalised_runout_approaches_the_models_2_K_A_over_tan_delta(refinements):
    aspect = aspect_ratio_from_width(0.5)
    L = column_width_from_aspect_ratio(aspect)
    K = earth_pressure_coefficient()
    exact = 2 * K * aspect / np.tan(np.radians(22.0))
    assert exact == pytest.approx(2 / L, rel=1e-12)
    errors = [abs(normalised_runout(t, threshold=1e-6) - 2 / 0.5) for t in refinements]
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] < 0.5


def test_the_deposit_stops_near_t_two(refinements):
    for traj in refinements:
        stop = stopping_time(traj)
        assert 1.8 <= stop <= 2.05
        assert stop <= traj.t_rest + 1e-12
    moving = simulate_collapse(column_width=0.5, dx=0.02, t_end=1.0)
    assert stopping_time(moving) is None


def test_wall_height_and_deposit_mass(refinements):
    traj = refinements[-1]
    assert deposit_mass(traj) == pytest.approx(0.5, rel=1e-12)  # h = 1 on 0 < x < 0.5
    assert final_wall_height(traj) == traj.h[-1, 0]
    assert 0.6 < final_wall_height(traj) < 1.0  # the static wedge at the wall survives


def test_quantities_name_bad_arguments():
    traj = simulate_collapse(column_width=0.5, dx=0.02)
    with pytest.raises(TypeError, match="trajectory must be a CollapseTrajectory"):
        runout_distance([1.0])
    with pytest.raises(ValueError, match="threshold == -1"):
        front_positions(traj, threshold=-1)
    with pytest.raises(ValueError, match="tolerance must be finite"):
        stopping_time(traj, tolerance=float("nan"))


def test_stopping_time_is_the_first_profile_of_the_final_rest():
    # moving at the first three outputs, at rest from the fourth (index 3) on; a dry
    # sample's speed does not count, nor does a speed at the tolerance itself
    t = np.arange(6) * 0.5
    x = np.array([0.25, 0.75, 1.25])
    h = np.tile([1.0, 0.5, 0.0], (6, 1))
    u = np.zeros((6, 3))
    u[:3, 1] = [0.3, 0.2, 0.1]
    u[3:, 1] = 1e-3
    u[:, 2] = 5.0  # dry: ignored
    traj = CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0)
    assert stopping_time(traj) == 1.5
    assert stopping_time(traj, tolerance=0.5) == 0.0


class _Leaky(RegressorMixin, BaseEstimator):
    """Loses a tenth of every height each step: the mass guard trips at step 3."""

    def fit(self, X, y):
        self.fitted_ = True
        return self

    def predict(self, rows):
        return np.column_stack((0.9 * rows[:, 1], rows[:, 4]))


@pytest.fixture(scope="module")
def failed_forecast():
    pipe = make_pipeline(EulerianStencilTransformer(dx=0.02, dt=0.01), _Leaky())
    pipe.fit(np.zeros((3, 6)), np.zeros((3, 2)))
    column = PhysicalColumn(0.05, 0.05, internal_friction_angle=24, basal_friction_angle=18)
    with pytest.warns(RolloutWarning, match="failed at step 3"):
        [forecast] = CollapseForecaster(pipe, t_end=0.5, on_failure="flag").predict([column])
    assert forecast.settings["rollout_failed_step"] == 3
    return forecast


@pytest.mark.parametrize(
    "quantity",
    [runout_distance, normalised_runout, stopping_time, final_wall_height, deposit_mass],
)
def test_a_quantity_of_a_failed_forecast_warns(failed_forecast, quantity):
    # the front at t = 0.02, where the rollout stopped, was returned as the runout
    # without a word; now the value is the same, and it says what it is
    name = quantity.__name__
    with pytest.warns(RolloutWarning, match=rf"{name} of a forecast whose rollout failed"):
        quantity(failed_forecast)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quantity(simulate_collapse(column_width=0.5, dx=0.02))  # a solved one does not


def test_the_summary_of_a_failed_forecast_gives_no_runout(failed_forecast):
    phys = failed_forecast.to_physical()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the line says it: no warning besides
        line = phys.summary()
    assert line.startswith("its rollout failed at step 3 (mass drifted")
    assert "no runout or stop time" in line and "runout " not in line.replace("no runout", "")
    assert f"{phys.t[-1]:.3g} s" in line


def test_a_held_forecast_stops_by_its_predicted_profiles_only():
    # held from t = 2 (u = 0 set, not predicted) while still moving at 0.3: its stop
    # time was 2.0, the start of the hold; a deposit at rest before the hold keeps its own
    t = np.arange(8) * 0.5
    x = np.array([0.25, 0.75, 1.25])
    h = np.tile([1.0, 0.5, 0.0], (8, 1))
    u = np.zeros((8, 3))
    u[:4, 1] = 0.3
    held = CollapseTrajectory(t=t, x=x, h=h, u=u.copy(), column_width=1.0,
                              settings={"held_from": 2.0})  # fmt: skip
    assert stopping_time(held) is None
    assert stopping_time(CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0)) == 2.0
    u[2:4, 1] = 0.0
    rested = CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0, settings={"held_from": 2.0})
    assert stopping_time(rested) == 1.0


def test_mass_fronts_against_the_exact_front_of_a_triangle():
    """h = 1 - x on 0 < x < 1: the mass behind x is x - x^2 / 2, so the front with a
    share f of the mass behind it is 1 - sqrt(1 - 2 f m_total) = 1 - sqrt(1 - f)."""
    from skgranular.core.quantities import mass_fronts

    for dx in (1e-2, 1e-3):
        x = (np.arange(int(round(2 / dx))) + 0.5) * dx
        h = np.clip(1 - x, 0, None)[None]
        traj = CollapseTrajectory(t=[0.0], x=x, h=h, u=0 * h, column_width=1.0)
        for f in (0.5, 0.9, 0.99):
            exact = 1 - np.sqrt(1 - f)
            assert abs(mass_fronts(traj, f)[0] - exact) < 2 * dx**2 / (1 - exact + dx)


def test_mass_fronts_ignore_a_lone_grain_that_moves_the_height_front():
    from skgranular.core.quantities import mass_fronts

    x = (np.arange(200) + 0.5) * 0.01
    h = np.where(x < 1, 1.0, 0.0)
    h_grain = h.copy()
    h_grain[150] = 0.02  # a grain at x = 1.5, above the 1e-2 threshold
    traj = CollapseTrajectory(
        t=[0.0, 1.0], x=x, h=np.stack([h, h_grain]), u=0 * np.stack([h, h]), column_width=1.0
    )
    height_front = front_positions(traj)
    assert height_front[1] - height_front[0] > 0.5  # the grain moves it half a column
    moved = mass_fronts(traj, 0.99)
    assert abs(moved[1] - moved[0]) < 0.01  # the mass front hardly notices
    for bad in (0, 1.5):
        with pytest.raises(ValueError, match="fraction"):
            mass_fronts(traj, bad)
    with pytest.raises(TypeError, match="trajectory must be a CollapseTrajectory"):
        mass_fronts(h, 0.5)


@pytest.mark.parametrize("shift", np.linspace(0.0, 0.1, 11))
def test_the_interpolated_front_finds_a_linear_profiles_crossing_exactly(shift):
    """A wedge h = (x_0 - x) / 2 moved by any fraction of a cell: the interpolated front
    is where it crosses the threshold, x_0 - 2 threshold, to round-off; the face moves
    in whole cells, up to half a cell off."""
    x = (np.arange(40) + 0.5) * 0.1
    x0 = 2.0 + shift
    h = np.clip((x0 - x) / 2.0, 0.0, None)[None].repeat(2, 0)
    wedge = CollapseTrajectory(t=[0.0, 1.0], x=x, h=h, u=0 * h, column_width=1.0)
    exact = x0 - 2 * 0.05
    assert front_positions(wedge, 0.05, interpolate=True) == pytest.approx([exact] * 2, abs=1e-12)
    assert runout_distance(wedge, 0.05, interpolate=True) == pytest.approx(exact, abs=1e-12)
    face = runout_distance(wedge, 0.05)
    assert round(face / 0.1, 9) % 1 == 0  # a face
    assert abs(face - exact) <= 0.05 + 1e-12


def test_the_interpolated_front_of_a_bed_wet_to_the_end_stays_in_the_domain():
    x = (np.arange(10) + 0.5) * 0.1
    h = np.ones((1, 10))
    bed = CollapseTrajectory(t=[0.0], x=x, h=h, u=0 * h, column_width=1.0)
    assert front_positions(bed, interpolate=True)[0] == pytest.approx(1.0, abs=1e-12)
    dry = CollapseTrajectory(t=[0.0], x=x, h=0 * h, u=0 * h, column_width=1.0)
    assert front_positions(dry, interpolate=True)[0] == 0.0


def test_the_interpolated_runout_converges_with_the_grid_and_lies_within_a_cell(refinements):
    """The interpolated runouts of the refinements approach each other, and each lies
    within half a cell of its face."""
    runouts = [runout_distance(t, interpolate=True) for t in refinements]
    for traj, within in zip(refinements, runouts, strict=True):
        assert abs(within - runout_distance(traj)) <= 0.5 * traj.dx + 1e-12
    assert 0 < runouts[1] - runouts[0]
    assert 0 < runouts[2] - runouts[1] < 0.6 * (runouts[1] - runouts[0])


def test_the_interpolated_stop_time_finds_a_linear_decays_crossing():
    """Speeds falling linearly in time, u = 1 - t on a wet bed, output every 0.3: the
    deposit is at rest to 0.25 from t = 0.75 exactly, the first resting output at 0.9."""
    t = np.arange(0.0, 1.51, 0.3)
    x = (np.arange(5) + 0.5) * 0.2
    u = np.clip(1.0 - t, 0.0, None)[:, None] * np.ones(5)
    h = np.ones_like(u)
    traj = CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=1.0)
    assert stopping_time(traj, 0.25) == pytest.approx(0.9)
    assert stopping_time(traj, 0.25, interpolate=True) == pytest.approx(0.75, abs=1e-12)
    at_rest = CollapseTrajectory(t=t, x=x, h=h, u=0 * u, column_width=1.0)
    assert stopping_time(at_rest, 0.25, interpolate=True) == 0.0


def test_interpolate_must_be_a_bool():
    traj = simulate_collapse(column_width=0.5, dx=0.05)
    for quantity in (front_positions, runout_distance, stopping_time):
        with pytest.raises(TypeError, match="interpolate must be True or False, got 'yes'"):
            quantity(traj, interpolate="yes")


def test_a_deposit_below_the_threshold_has_its_front_at_the_wall_with_a_warning():
    """A deposit thinner than the threshold everywhere (a tall column's at 0.1 h0) put its
    front at the wall, a runout of 0 and a normalised runout of -1, in silence."""
    x = (np.arange(30) + 0.5) * 0.1
    thin = np.where(x < 2.0, 0.05, 0.0)  # mass 0.1, all of it 0.05 high
    h = np.vstack((np.where(x < 0.1, 1.0, 0.0), thin))
    traj = CollapseTrajectory(t=[0.0, 1.0], x=x, h=h, u=0 * h, column_width=0.1)
    match = r"no sample of the last profile \(t = 1\) exceeds threshold=0.1 \(its highest"
    with pytest.warns(UserWarning, match=match):
        assert runout_distance(traj, threshold=0.1) == 0.0
    with pytest.warns(UserWarning, match="normalised_runout: no sample"):
        assert normalised_runout(traj, threshold=0.1) == pytest.approx(-1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a threshold below the deposit: its front, silent
        assert runout_distance(traj, threshold=0.01) == pytest.approx(2.0)
        assert normalised_runout(traj, threshold=0.01) == pytest.approx(19.0)
    dry = CollapseTrajectory(t=[0.0], x=x, h=0 * x[None], u=0 * x[None], column_width=0.1)
    with pytest.warns(UserWarning, match="it holds no material"):
        assert runout_distance(dry) == 0.0


def test_a_stop_time_read_below_the_threshold_warns():
    """A tall column's deposit lies below 0.1 h0: its stop time at that threshold was the
    time it thinned below it (0.54, while the solver's rest is 1.95), in silence."""
    traj = simulate_collapse(aspect_ratio=10.0, dx=0.005, output_interval=0.01)
    assert traj.h[-1].max() < 0.2  # the whole deposit below 0.2 h0
    with pytest.warns(UserWarning, match=r"stopping_time: no sample .* threshold=0.2"):
        early = stopping_time(traj, threshold=0.2)
    assert early < 0.5 * traj.t_rest
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert stopping_time(traj) == pytest.approx(traj.t_rest, abs=0.25)
