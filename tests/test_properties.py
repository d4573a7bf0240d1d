"""Direct properties of the numerics, each of which a small semantic slip would break."""

import numpy as np
import pytest
from skgranular._resample import remap_profiles
from skgranular.frameworks.lagrangian import lagrangian_rows
from skgranular.frameworks.state import FrameworkState, StepResult
from skgranular.guards import GuardLimits, RolloutStep, mass_drift

from skgranular import (
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    simulate_collapse,
    simulate_flow,
)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_a_column_at_the_wall_is_half_of_its_mirror_image_away_from_walls(engine):
    """The wall at x = 0 is a mirror: a column of width L against it evolves exactly as
    the right half of a column of width 2 L centred far from any wall."""
    dx, L = 0.02, 0.5
    wall = simulate_collapse(column_width=L, dx=dx, t_end=1.5, output_interval=0.1, engine=engine)
    n_half = 150  # cells right of the centre; the domain is twice that
    centre = n_half * dx
    x = (np.arange(2 * n_half) + 0.5) * dx
    h0 = np.where(np.abs(x - centre) < L, 1.0, 0.0)
    free = simulate_flow(h0, dx=dx, t_end=1.5, output_interval=0.1, engine=engine)
    n = min(wall.x.size, n_half)
    np.testing.assert_array_equal(free.h[:, n_half : n_half + n], wall.h[:, :n])
    np.testing.assert_array_equal(free.u[:, n_half : n_half + n], wall.u[:, :n])
    np.testing.assert_array_equal(free.h[:, n_half - 1 :: -1][:, :n], wall.h[:, :n])


@pytest.mark.parametrize("ratio", [1.5, 2.5, 3.7])
def test_a_non_integer_remap_keeps_mass_and_momentum(ratio, rng):
    x = (np.arange(200) + 0.5) * 0.01
    h = np.abs(rng.normal(size=(3, 200))) * (x < 1.5)
    u = rng.normal(size=(3, 200))
    dx = ratio * 0.01
    n_points = int(np.ceil(2.0 / dx)) + 1  # covers the source grid
    H, U = remap_profiles(x, h, u, dx, n_points)
    np.testing.assert_allclose(H.sum(axis=1) * dx, h.sum(axis=1) * 0.01, rtol=1e-12)
    np.testing.assert_allclose((H * U).sum(axis=1) * dx, (h * u).sum(axis=1) * 0.01, rtol=1e-10)


def test_lagrangian_dry_ghosts_move_with_the_last_point():
    x = np.array([[0.1, 0.3, 0.5, 0.7]])
    h = np.array([[1.0, 0.8, 0.5, 0.2]])
    u = np.array([[0.0, 0.4, 0.9, 1.3]])
    for radius in (1, 2):
        rows = lagrangian_rows(x, h, u, radius).reshape(4, 3, 2 * radius + 1)
        last = rows[-1]
        ghost_x, ghost_h, ghost_u = (
            last[0, radius + 1 :],
            last[1, radius + 1 :],
            last[2, radius + 1 :],
        )
        np.testing.assert_allclose(ghost_x, 0.7 + 0.2 * np.arange(1, radius + 1))
        np.testing.assert_array_equal(ghost_h, 0.0)
        np.testing.assert_array_equal(ghost_u, 1.3)  # the last point's velocity, not zero


def test_chunked_prediction_covers_rows_that_do_not_divide_the_chunk(rng):
    X = rng.normal(size=(300, 6))
    y = np.column_stack((X.sum(axis=1), X[:, 0]))
    model = MultiquadricRBFRegressor(epsilon=1.0, n_centers=120, alpha=1e-6, random_state=0)
    whole = model.fit(X, y).predict(X[:257])
    # a budget of 0.002 MiB holds 2 rows of 120 centres: 257 rows leave a remainder
    chunked = model.set_params(working_memory=0.002).predict(X[:257])
    np.testing.assert_array_equal(chunked, whole)
    assert not np.any(chunked[-1] == 0.0)


def test_the_mass_guard_accepts_a_drift_of_exactly_its_tolerance():
    grid = (np.arange(10) + 0.5) * 0.1
    h0 = np.ones(10)

    def drift_of(scale):
        state = FrameworkState(0.1, grid, scale * h0, np.zeros(10))
        step = RolloutStep(
            1,
            StepResult(state, state.h, np.ones(10, bool)),
            EulerianStencilTransformer(dx=0.1),
            grid,
            1.0,
            1.0,
            GuardLimits(mass_tolerance=0.25),
        )
        return mass_drift(step)

    assert drift_of(0.75) is None  # |0.75 - 1| / 1 = 0.25: at the tolerance, accepted
    assert drift_of(0.7499) is not None


def test_lagrangian_seeds_tile_the_column():
    st = LagrangianStencilTransformer(dx=0.05)
    seeds = st.seeds(0.5)
    np.testing.assert_allclose(np.diff(seeds), 0.05)
    assert seeds[0] == pytest.approx(0.025) and seeds[-1] == pytest.approx(0.475)


def test_references_are_interpolated_in_time_not_taken_from_the_next_output():
    """Profiles linear in time, stored every 0.1, against a forecast every 0.01: linear
    interpolation is exact, so the error is zero (taking the next stored profile, as
    before, gave an error of the size of the change over one output interval)."""
    from skgranular import CollapseTrajectory
    from skgranular.metrics import rollout_rmse

    x = (np.arange(50) + 0.5) * 0.02
    base = np.clip(1.0 - x, 0.0, None)

    def traj(times):
        h = base[None, :] * (1.0 + 0.5 * times[:, None])
        return CollapseTrajectory(t=times, x=x, h=h, u=np.zeros_like(h), column_width=1.0)

    coarse, fine = traj(np.linspace(0.0, 1.0, 11)), traj(np.linspace(0.0, 1.0, 101))
    assert rollout_rmse(coarse, fine) == pytest.approx(0.0, abs=1e-14)


def test_a_reference_shorter_than_the_forecast_is_said_to_be():
    from skgranular import CollapseTrajectory
    from skgranular.metrics import ShortReferenceWarning, rollout_rmse

    solved = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.05)
    cut = CollapseTrajectory(
        t=solved.t[:10], x=solved.x, h=solved.h[:10], u=solved.u[:10], column_width=0.5
    )
    with pytest.warns(ShortReferenceWarning, match="the reference ends at t=0.45"):
        rollout_rmse(cut, solved)
    assert solved.t_rest is not None  # a reference at rest stands for later times silently
    rollout_rmse(solved, solved)


def test_unbounded_solver_work_is_refused_with_its_estimate():
    with pytest.raises(ValueError, match=r"cfl=1e-12 and dx=0.02 need about .* time steps"):
        simulate_collapse(1, dx=0.02, cfl=1e-12)


def test_the_step_loop_in_chunks_gives_the_same_bits(monkeypatch):
    """The compiled loop returns to Python every STEP_CHUNK steps; cutting the run into
    chunks of 7 steps changes nothing."""
    import skgranular.solver.simulate as solver

    whole = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.25)
    monkeypatch.setattr(solver, "STEP_CHUNK", 7)
    chunked = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.25)
    np.testing.assert_array_equal(chunked.h, whole.h)
    np.testing.assert_array_equal(chunked.u, whole.u)
    assert chunked.settings["n_steps"] == whole.settings["n_steps"]


@pytest.mark.parametrize(("dx", "n_points"), [(0.004, 101), (0.01, 4000)])
def test_the_memory_estimate_matches_the_measured_peak(dx, n_points):
    """The solver's guard compares this estimate with its limit: it must match the
    measured peak (profiles and material points) within 30 %."""
    import tracemalloc

    from skgranular.solver import peak_memory

    simulate_collapse(column_width=0.5, dx=0.05)  # compile outside the measurement
    tracemalloc.start()
    traj = simulate_collapse(
        column_width=0.5, dx=dx, output_interval=0.005, n_material_points=n_points
    )
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # the estimate for the run as it went (rest near t = 2, not the 2.5 assumed upfront)
    estimate = peak_memory(traj.x.size, float(traj.t[-1]), 0.005, n_points)
    assert 0.7 < peak / estimate < 1.3, (peak, estimate)


def test_material_points_count_in_the_memory_guard():
    with pytest.raises(ValueError, match=r"GiB of memory for its 100000000 material points"):
        simulate_collapse(column_width=0.5, dx=0.02, n_material_points=100_000_000)
