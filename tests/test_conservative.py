"""The conservative (flux-form) framework: exact targets, exact mass, h >= 0."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from skgranular.frameworks.conservative import (
    FLUX_BASELINES,
    face_fluxes,
    hll_flux,
    limit_fluxes,
    rusanov_flux,
)
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    ConservativeStencilTransformer,
    MultiquadricRBFRegressor,
    simulate_collapse,
)


@pytest.mark.parametrize("baseline", sorted(FLUX_BASELINES))
def test_flux_targets_rebuild_the_next_profile_exactly(small_collapses, baseline):
    """H^n - (F_{i+1/2} - F_{i-1/2}) is H^{n+1}: the targets (with the baseline added
    back) hold the whole step."""
    traj = small_collapses[1]
    stencil = ConservativeStencilTransformer(dx=traj.dx, dt=0.01, radius=2, flux_baseline=baseline)
    rows, targets = stencil._collect_one(traj)
    m = traj.x.size
    H, U = rows[:, 2].reshape(-1, m), rows[:, 7].reshape(-1, m)  # H[i], U[i] of radius 2
    flux_base, u_base = stencil._baselines(H, U, rows)
    flux = (targets[:, 0] + flux_base).reshape(-1, m)
    rebuilt = H - np.diff(flux, axis=1, prepend=0.0)
    np.testing.assert_allclose(rebuilt, traj.h[1:], atol=1e-13)
    np.testing.assert_allclose((targets[:, 1] + u_base).reshape(-1, m), traj.u[1:], atol=1e-13)
    assert np.abs(flux[:, -1]).max() < 1e-12  # nothing leaves the domain


@given(
    h=st.lists(st.floats(0, 2), min_size=3, max_size=40),
    seed=st.integers(0, 2**31 - 1),
    size=st.floats(0, 5),
)
def test_limited_fluxes_keep_mass_and_positivity(h, seed, size):
    H = np.array(h)
    F = np.random.default_rng(seed).normal(scale=size, size=H.size)
    G = limit_fluxes(H, F)
    new = H - np.diff(G, prepend=0.0)
    assert new.min() >= -1e-12 * max(1.0, H.max())
    assert abs(new.sum() - H.sum()) <= 1e-12 * max(1.0, H.sum())
    assert G[-1] == 0.0
    # where no cell would end below zero the fluxes pass unchanged, even where material
    # passes through a cell within the step (outflow above the height, made up by inflow)
    F[-1] = 0.0
    if np.all(H - np.diff(F, prepend=0.0) >= 0.0):
        np.testing.assert_array_equal(G, F)
    # and the limiter only ever scales fluxes down, never turns them round
    assert np.all(np.abs(G) <= np.abs(F)) and np.all(G * F >= 0.0)


def test_limiter_lets_material_cross_a_cell_within_one_step():
    """At Courant numbers above 1 material crosses whole cells in one step: a flux
    through a cell larger than its height is kept when the inflow makes up for it."""
    H = np.array([1.0, 0.2, 0.0, 0.0])
    F = np.array([0.5, 0.6, 0.1, 0.0])  # cell 1 gives 0.6 out of 0.2 + 0.5
    np.testing.assert_array_equal(limit_fluxes(H, F), F)
    F = np.array([0.5, 0.9, 0.1, 0.0])  # 0.9 > 0.7: cell 1's outflow scaled to 0.7
    G = limit_fluxes(H, F)
    new = H - np.diff(G, prepend=0.0)
    np.testing.assert_allclose(G[:2], [0.5, 0.7])
    assert new.min() >= -1e-15 and abs(new[1]) < 1e-15
    np.testing.assert_allclose(new.sum(), H.sum(), rtol=1e-15)


@pytest.mark.parametrize("baseline", ["solver", "solver_flux"])
@pytest.mark.parametrize("dt", [0.005, 0.02])
def test_solver_baseline_with_no_correction_is_the_bundled_solver(dt, baseline):
    """The solver's baselines with a model that corrects no flux roll out the bundled
    solver on the framework's grid, to round-off: at a Courant number below 1 and at
    one of about 2 (dt = 0.02 on dx = 0.02).  With "solver_flux" the velocities are
    the solver's whatever the model says of them."""
    dx, width = 0.02, 0.6
    truth = simulate_collapse(column_width=width, dx=dx, output_interval=dt, t_end=50 * dt)
    stencil = ConservativeStencilTransformer(dx=dx, dt=dt, flux_baseline=baseline)
    state = stencil.initial_state(width)
    ignored = 5.0 if baseline == "solver_flux" else 0.0

    class NoCorrection:
        def predict(self, rows):
            return np.column_stack((np.zeros(rows.shape[0]), np.full(rows.shape[0], ignored)))

    m = truth.x.size
    for k in range(1, 51):
        state = stencil.step(state, NoCorrection())
        np.testing.assert_allclose(state.h[:m], truth.h[k], atol=1e-12)
        # momentum, as u = q / h at the front's thinnest cells amplifies the rounding
        np.testing.assert_allclose(state.h[:m] * state.u[:m], truth.h[k] * truth.u[k], atol=1e-12)
        assert not state.h[m:].any()
    assert truth.front_position()[-1] > width + 10 * dx  # the front crossed many cells
    courant = ((np.abs(truth.u) + np.sqrt(truth.h)) * dt / dx).max()
    assert courant > 1.5 if dt > dx / 2 else courant < 1.0


def test_solver_flux_baseline_learns_no_velocity(small_collapses):
    """ "solver_flux": the velocity targets are zero (the solver's velocity stands) and the
    flux targets are the data's face fluxes less the solver's, a small correction."""
    traj = small_collapses[1]
    flux_only = ConservativeStencilTransformer(dx=0.02, dt=0.02, flux_baseline="solver_flux")
    both = ConservativeStencilTransformer(dx=0.02, dt=0.02, flux_baseline="solver")
    rows, y = flux_only._collect_one(traj)
    rows2, y2 = both._collect_one(traj)
    np.testing.assert_array_equal(rows, rows2)
    np.testing.assert_array_equal(y[:, 0], y2[:, 0])
    assert not y[:, 1].any() and np.abs(y2[:, 1]).max() > 1e-3
    m = flux_only._grid(traj)[1]
    H, U = rows[:, 1].reshape(-1, m), rows[:, 4].reshape(-1, m)  # H[i], U[i] at radius 1
    flux_base, _ = flux_only._baselines(H, U, rows)
    exact = y[:, 0] + flux_base
    assert np.abs(exact).max() > 0.05  # the data move mass
    assert np.abs(y[:, 0]).mean() < 0.05 * np.abs(exact).mean()  # 0.012 measured


def test_solver_baseline_needs_whole_profiles():
    stencil = ConservativeStencilTransformer(dx=0.02, dt=0.01, flux_baseline="solver")
    with pytest.raises(ValueError, match="steps whole profiles"):
        stencil.baseline_fluxes(np.zeros((1, 6)))


class RandomFluxes:
    """An adversarial 'model': large random fluxes and velocities."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)

    def predict(self, rows):
        return self.rng.normal(scale=0.5, size=(rows.shape[0], 2))


@pytest.mark.parametrize("baseline", sorted(FLUX_BASELINES))
def test_hundred_steps_of_any_model_keep_mass_to_round_off(baseline):
    stencil = ConservativeStencilTransformer(dx=0.02, dt=0.05, radius=2, flux_baseline=baseline)
    stencil.courant_number_ = 2.4  # as if collected from fast data: two substeps
    state = stencil.initial_state(0.7)
    mass0 = state.h.sum() * stencil.dx
    model = RandomFluxes()
    for _ in range(100):
        state = stencil.step(state, model)
        assert state.h.min() >= 0.0
    assert abs(state.h.sum() * stencil.dx - mass0) < 1e-12


def test_fitted_conservative_rollout_keeps_mass_and_spreads(tmp_path):
    pipe = make_pipeline(
        ConservativeStencilTransformer(dx=0.04, dt=0.01, radius=2),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=1000, alpha=1e-4, random_state=0),
    )
    forecaster = CollapseForecaster(pipe, solver_dx=0.01, memory=tmp_path, on_failure="flag")
    forecaster.fit([0.5, 1.5])
    [pred] = forecaster.predict([1.0])
    assert pred.n_times > 100 and pred.settings["rollout_status"] == "ok"
    mass = pred.mass()
    assert np.abs(mass - mass[0]).max() < 1e-12
    assert pred.h.min() >= 0.0
    assert pred.front_position()[-1] > pred.front_position()[0] + 1.0
    truth = simulate_collapse(1.0, dx=0.01, output_interval=0.01)
    assert -forecaster.score([truth]) < 0.1


def test_conservative_targets_must_be_absolute():
    with pytest.raises(ValueError, match="targets must be 'absolute', got 'increment'"):
        ConservativeStencilTransformer(targets="increment").initial_state(0.5)
    assert np.array_equal(face_fluxes(np.zeros((1, 3)), np.zeros((1, 3))), np.zeros((1, 3)))


@pytest.mark.parametrize("flux", [rusanov_flux, hll_flux])
def test_baseline_fluxes_are_consistent_and_mirror_symmetric(flux):
    """A numerical flux of a uniform state is the exact flux ``h u``; mirroring the two
    states (left <-> right, u -> -u) reverses it; a state at rest on both sides
    with equal heights moves nothing."""
    rng = np.random.default_rng(3)
    h, u = rng.uniform(0.0, 2.0, 50), rng.normal(size=50)
    np.testing.assert_allclose(flux(h, u, h, u, 0.5), 0.5 * h * u, atol=1e-15)
    hl, hr, ul, ur = rng.uniform(0.0, 2.0, 50), rng.uniform(0.0, 2.0, 50), *rng.normal(size=(2, 50))
    np.testing.assert_allclose(flux(hr, -ur, hl, -ul, 0.5), -flux(hl, ul, hr, ur, 0.5), atol=1e-14)
    assert np.all(flux(h, 0.0 * h, h, 0.0 * h, 0.5) == 0.0)


def test_dam_break_baselines_match_their_wave_speeds():
    """Dry bed right of a still column of depth 1: Rusanov diffuses at a = 1, so it
    moves half the height per unit of dt/dx; HLL's waves run at -1 and +2
    (the dry front's 2 sqrt(h)), so 2/3 of it (Toro, Shock-capturing methods, 10.4)."""
    assert rusanov_flux(1.0, 0.0, 0.0, 0.0, 1.0) == pytest.approx(0.5)
    assert hll_flux(1.0, 0.0, 0.0, 0.0, 1.0) == pytest.approx(2.0 / 3.0)
    # wet-wet: h_l = 1, h_r = 0.25, at rest: HLL speeds -1 and +1
    assert hll_flux(1.0, 0.0, 0.25, 0.0, 1.0) == pytest.approx(0.375)


def test_flux_baseline_is_checked_and_old_model_files_keep_learning_the_whole_flux():
    import pickle

    with pytest.raises(ValueError, match="flux_baseline must be .*, got 'roe'"):
        ConservativeStencilTransformer(flux_baseline="roe").initial_state(0.5)
    old = ConservativeStencilTransformer(dx=0.02, dt=0.01)
    del old.flux_baseline  # as pickled before the parameter existed
    restored = pickle.loads(pickle.dumps(old))
    assert restored.flux_baseline == "none"
    rows = np.array([[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]])
    assert restored.baseline_fluxes(rows)[0] == 0.0


def test_substepped_rusanov_is_one_rusanov_step_for_one_substep_and_consistent():
    """One substep is the two-cell Rusanov flux; any number of substeps of a uniform
    state moves ``ratio h u`` through the face (the exact flux, nothing changes);
    mirroring the window reverses the flux."""
    from skgranular.frameworks.conservative import substepped_rusanov_flux

    rng = np.random.default_rng(5)
    H, U = rng.uniform(0.0, 1.5, (40, 7)), rng.normal(size=(40, 7))
    one = substepped_rusanov_flux(H, U, 0.5, 1)
    np.testing.assert_allclose(one, rusanov_flux(H[:, 3], U[:, 3], H[:, 4], U[:, 4], 0.5))
    h, u = rng.uniform(0.1, 1.5, 40), rng.normal(size=40)
    uniform = substepped_rusanov_flux(np.tile(h[:, None], 7), np.tile(u[:, None], 7), 2.0, 3)
    np.testing.assert_allclose(uniform, 2.0 * h * u, rtol=1e-12)
    # a window of 2r + 1 = 7 cells centred on cell i: face i+1/2 mirrors to face i-1/2 of
    # the reversed window, so shift by one cell with an 8-cell window cut both ways
    W_h, W_u = rng.uniform(0.0, 1.5, (40, 8)), rng.normal(size=(40, 8))
    right = substepped_rusanov_flux(W_h[:, :7], W_u[:, :7], 0.5, 2)
    mirrored = substepped_rusanov_flux(W_h[:, ::-1][:, :7], -W_u[:, ::-1][:, :7], 0.5, 2)
    np.testing.assert_allclose(mirrored, -right, atol=1e-13)


def test_substeps_follow_the_courant_number_up_to_the_radius(small_collapses):
    import warnings

    stencil = ConservativeStencilTransformer(
        dx=0.02, dt=0.03, radius=3, flux_baseline="rusanov_substepped"
    )
    assert stencil._substepping() == (1.5, 1)  # before collect: one substep
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # three substeps fit a stencil of radius 3
        stencil.collect(small_collapses)
    assert 2.0 < stencil.courant_number_ <= 3.0
    assert stencil._substepping()[1] == 3
    with pytest.warns(UserWarning, match=r"takes 3 substeps .* radius 2 holds only 2"):
        stencil.set_params(radius=2).collect(small_collapses)
    assert stencil._substepping()[1] == 2  # never beyond the window


def test_correcting_the_rusanov_flux_beats_learning_the_whole_flux(tmp_path):
    """The lever of the ablation on a small grid: A = 1 unseen, radius 2, 1000 centres.
    Measured: 0.0088 against 0.0475 (eq. 18)."""
    truth = simulate_collapse(1.0, dx=0.01, output_interval=0.01)
    scores = {}
    for baseline in ("none", "rusanov"):
        pipe = make_pipeline(
            ConservativeStencilTransformer(dx=0.04, dt=0.01, radius=2, flux_baseline=baseline),
            StandardScaler(),
            MultiquadricRBFRegressor(epsilon=10.0, n_centers=1000, alpha=1e-2, random_state=0),
        )
        # the whole-flux rollout leaves its training states (that is the point); the
        # accuracy is measured here, so the extrapolation check is off
        forecaster = CollapseForecaster(
            pipe, solver_dx=0.01, memory=tmp_path, extrapolation_share=None
        )
        scores[baseline] = -forecaster.fit([0.5, 1.5]).score([truth])
    assert scores["rusanov"] < 0.015
    assert scores["rusanov"] < 0.5 * scores["none"]


def test_solver_baseline_reports_a_runaway_speed_instead_of_stepping_part_way(monkeypatch):
    """A state that needs more substeps than the budget comes back as NaN (which the
    rollout's non-finite guard reports), not as a state advanced part of dt; an
    infinite speed ends within the budget instead of looping."""
    from skgranular.solver import fluxes
    from skgranular.solver.fluxes import solver_step

    H = np.array([[1.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]])
    flux, _ = solver_step(H, np.zeros_like(H), dx=0.01, dt=0.01)  # about 3 substeps
    assert np.isfinite(flux).all() and flux[0, 1] > 0
    monkeypatch.setattr(fluxes, "SOLVER_SUBSTEPS", 1)
    flux, u_next = solver_step(H, np.zeros_like(H), dx=0.01, dt=0.01)
    assert np.isnan(flux[0, :2]).all() and np.isnan(u_next).all()
    monkeypatch.undo()
    U = np.array([[0.0, np.inf, np.inf, 0.0, 0.0, 0.0, 0.0, 0.0]])
    flux, u_next = solver_step(H, U, dx=0.01, dt=0.01)
    assert not np.isfinite(flux).all() or not np.isfinite(u_next).all()
