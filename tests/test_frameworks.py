"""The Lagrangian and Eulerian data-collection frameworks (paper eqs. 6-11)."""

import numpy as np
import pytest
from skgranular.frameworks import FRAMEWORKS

from skgranular import (
    CollapseTrajectory,
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    FrameworkState,
    LagrangianStencilTransformer,
    simulate_collapse,
)


class CentreOracle:
    """A 'model' that predicts no change along material paths: the centre values of
    each stencil (for absolute targets)."""

    def __init__(self, h_col, u_col):
        self.cols = [h_col, u_col]

    def predict(self, rows):
        return rows[:, self.cols]


class ZeroIncrement:
    """The same 'no change' model for increment targets."""

    def predict(self, rows):
        return np.zeros((rows.shape[0], 2))


def mirrored_interp(xq, X, F, odd):
    """Independent reference: interpolation with an explicit mirror image of the data."""
    xs = np.concatenate((-X[::-1], X, [X[-1] + (X[1] - X[0])]))
    fs = np.concatenate(((-F if odd else F)[::-1], F, [0.0]))
    return np.interp(xq, xs, fs, right=0.0)


def test_eulerian_rows_at_native_resolution_are_the_profiles(small_collapses):
    """At the data's own dx and dt the stencil centres are the stored profiles, the wall
    ghost is the mirror image, and targets follow eq. 11 (checked against np.interp)."""
    traj = small_collapses[0]
    st = EulerianStencilTransformer(dx=traj.dx, dt=0.01, dry_depth=0.0, targets="absolute")
    X, y, groups = st.collect(traj)
    n_steps, n_pts = traj.n_times - 1, traj.x.size
    h, u = traj.h[:-1], traj.u[:-1]
    left_h, right_h = np.c_[h[:, :1], h[:, :-1]], np.c_[h[:, 1:], np.zeros(n_steps)]
    left_u, right_u = np.c_[-u[:, :1], u[:, :-1]], np.c_[u[:, 1:], np.zeros(n_steps)]
    full = np.stack((left_h, h, right_h, left_u, u, right_u), axis=-1)
    wet = full[:, :, :3].max(axis=-1) > 0.0  # dry_depth = 0 drops only all-zero stencils
    np.testing.assert_array_equal(X, full[wet])
    step = np.broadcast_to(np.arange(n_steps)[:, None], wet.shape)[wet]
    site = np.broadcast_to(np.arange(n_pts)[None, :], wet.shape)[wet]
    for n in [0, 10, 50, n_steps - 1]:
        sel = step == n
        x_next = traj.x + traj.u[n] * 0.01
        h_ref = mirrored_interp(x_next, traj.x, traj.h[n + 1], False)[site[sel]]
        u_ref = mirrored_interp(x_next, traj.x, traj.u[n + 1], True)[site[sel]]
        np.testing.assert_allclose(y[sel, 0], h_ref, atol=1e-13)
        np.testing.assert_allclose(y[sel, 1], u_ref, atol=1e-13)
    assert np.all(groups == 0)


def test_eulerian_dry_sites_are_left_out(small_collapses):
    traj = small_collapses[0]
    st = EulerianStencilTransformer(dx=traj.dx, dt=0.01, dry_depth=1e-3)
    X, _, _ = st.collect(traj)
    assert np.all(X[:, :3].max(axis=1) > 1e-3)
    h = traj.h[:-1]
    hp = np.concatenate((h[:, :1], h, np.zeros((h.shape[0], 1))), axis=1)
    wet = np.maximum(np.maximum(hp[:, :-2], hp[:, 1:-1]), hp[:, 2:]) > 1e-3
    assert X.shape[0] == wet.sum()


def test_eulerian_coarse_resampling_is_conservative(small_collapses):
    """Remapping onto dx = 2 x the data spacing averages pairs of cells; mass is exact."""
    traj = small_collapses[1]
    st = EulerianStencilTransformer(dx=2 * traj.dx, dt=0.02, dry_depth=0.0)
    X, _, _ = st.collect(traj)
    n_pts = traj.x.size // 2
    h = traj.h[::2][:-1]
    expected = 0.5 * (h[:, 0 : 2 * n_pts : 2] + h[:, 1 : 2 * n_pts : 2])
    wet_centres = X[:, 1][X[:, 1] > 0]
    np.testing.assert_allclose(np.sort(wet_centres), np.sort(expected[expected > 0]), atol=1e-13)
    # mass of the remapped profiles is the mass of the data, exactly
    np.testing.assert_allclose(expected.sum(axis=1) * 2 * traj.dx, traj.column_width, rtol=1e-12)


def test_time_resampling_takes_every_kth_output(small_collapses):
    traj = small_collapses[0]
    st = EulerianStencilTransformer(dx=traj.dx, dt=0.03, dry_depth=0.0)
    X, _, _ = st.collect(traj)
    reference = EulerianStencilTransformer(dx=traj.dx, dt=0.03, dry_depth=0.0)
    sub = CollapseTrajectory(
        t=traj.t[::3], x=traj.x, h=traj.h[::3], u=traj.u[::3], column_width=traj.column_width
    )
    np.testing.assert_array_equal(X, reference.collect(sub)[0])


def test_groups_index_the_trajectories(small_collapses):
    st = EulerianStencilTransformer(dx=0.02, dt=0.02)
    X, y, groups = st.collect(small_collapses)
    sizes = [st.collect(t)[0].shape[0] for t in small_collapses]
    assert np.bincount(groups).tolist() == sizes
    assert X.shape[0] == y.shape[0] == sum(sizes)


def test_lagrangian_paths_follow_eq6(small_collapses):
    """Material points start at the cell centres of the column and move as eq. 6 says,
    x^{n+1} = x^n + u^n dt, up to the O(dt^2) of that estimate."""
    traj = small_collapses[1]
    st = LagrangianStencilTransformer(dx=0.02, dt=0.01, targets="absolute")
    X, y, groups = st.collect(traj)
    n_pts = int(round(traj.column_width / 0.02))
    assert X.shape[0] % n_pts == 0  # material points never run dry here
    rows = X.reshape(-1, n_pts, 9)
    np.testing.assert_allclose(rows[0, :, 1], (np.arange(n_pts) + 0.5) * 0.02, atol=1e-12)
    np.testing.assert_allclose(rows[0, :, 4], 1.0)  # the initial column
    x_now, u_now = rows[:-1, :, 1], rows[:-1, :, 7]
    x_next = rows[1:, :, 1]
    moving = (x_now > 0.2) & (np.abs(u_now) > 0.05)
    err = np.abs(x_next - (x_now + u_now * 0.01))[moving]
    assert np.median(err) < 2e-3 * 0.01 / 0.01  # well below the step length u dt ~ 1e-2
    # wall mirror on the left, dry ghost one spacing beyond on the right
    np.testing.assert_allclose(rows[:, 0, 0], -rows[:, 0, 1])
    np.testing.assert_allclose(rows[:, -1, 2] - rows[:, -1, 1], rows[:, -1, 1] - rows[:, -1, 0])
    assert np.all(rows[:, -1, 5] == 0.0)
    # targets are the next step's h and u of the same point
    np.testing.assert_array_equal(y.reshape(-1, n_pts, 2)[:-1, :, 0], rows[1:, :, 4])


def test_lagrangian_transform_uses_relative_positions():
    st = LagrangianStencilTransformer().fit(np.zeros((2, 9)))
    row = np.array([[0.1, 0.15, 0.22, 1, 2, 3, 4, 5, 6]])
    np.testing.assert_allclose(st.transform(row), [[-0.05, 0.07, 1, 2, 3, 4, 5, 6]])
    names = st.get_feature_names_out().tolist()
    assert names[:3] == ["x[i-1] - x[i]", "x[i+1] - x[i]", "h[i-1]"]
    raw = LagrangianStencilTransformer(relative_positions=False).fit(row)
    np.testing.assert_array_equal(raw.transform(row), row)


def test_eulerian_step_with_a_no_change_model_translates_the_profile():
    """With h and u unchanged along material paths, one step moves the profile by U dt:
    H^{n+1}(X) is H^n interpolated at the points X_i + U dt (Fig. 2b)."""
    st = EulerianStencilTransformer(dx=0.01, dt=0.005, dry_depth=0.0, targets="absolute")
    X = (np.arange(200) + 0.5) * 0.01
    H = np.where(X < 1.5, 0.5 + 0.3 * np.sin(4 * X), 0.0)
    state = FrameworkState(0.0, X, H, np.where(H > 0, 0.4, 0.0))
    new = st.step(state, CentreOracle(1, 4))
    x_mat = X + 0.4 * 0.005 * (H > 0)
    expected = np.interp(X, np.concatenate(([-x_mat[0]], x_mat)), np.concatenate(([H[0]], H)))
    np.testing.assert_allclose(new.h, expected, atol=1e-14)
    assert new.t == pytest.approx(0.005)
    same = st.step(FrameworkState(0.0, X, H, np.zeros_like(H)), CentreOracle(1, 4))
    np.testing.assert_array_equal(same.h, H)
    incr = EulerianStencilTransformer(dx=0.01, dt=0.005, dry_depth=0.0, targets="increment")
    np.testing.assert_allclose(incr.step(state, ZeroIncrement()).h, expected, atol=1e-14)


def test_lagrangian_step_moves_points_by_eq6():
    st = LagrangianStencilTransformer(dx=0.01, dt=0.005, targets="absolute")
    state = st.initial_state(0.5)
    state.u[:] = np.linspace(0, 1, state.x.size)
    new = st.step(state, CentreOracle(4, 7))
    np.testing.assert_allclose(new.x, state.x + state.u * 0.005)
    np.testing.assert_array_equal(new.h, state.h)
    incr = LagrangianStencilTransformer(dx=0.01, dt=0.005, targets="increment")
    incr = incr.step(state, ZeroIncrement())
    np.testing.assert_array_equal(incr.h, state.h)
    np.testing.assert_array_equal(incr.u, state.u)


def test_increment_targets_are_absolute_minus_centre(small_collapses):
    for cls, centre in [
        (EulerianStencilTransformer, [1, 4]),
        (LagrangianStencilTransformer, [4, 7]),
    ]:
        X_a, y_a, _ = cls(dx=0.02, dt=0.02, targets="absolute").collect(small_collapses)
        X_i, y_i, _ = cls(dx=0.02, dt=0.02, targets="increment").collect(small_collapses)
        np.testing.assert_array_equal(X_a, X_i)
        np.testing.assert_allclose(y_i, y_a - X_a[:, centre], atol=1e-15)


def test_dry_sites_stay_dry_in_rollout():
    class Wetter:
        def predict(self, rows):  # would wet everything it is asked about
            return np.ones((rows.shape[0], 2))

    st = EulerianStencilTransformer(dx=0.01, dt=0.005, targets="absolute")
    state = st.initial_state(0.5)
    new = st.step(state, Wetter())
    front = np.flatnonzero(state.h > 0).max()
    assert np.all(new.h[front + 3 :] == 0.0)  # at most the stencil's reach beyond the front


@pytest.mark.parametrize("cls", [EulerianStencilTransformer, LagrangianStencilTransformer])
def test_resampling_refuses_to_invent_data(cls, small_collapses):
    traj = small_collapses[0]
    with pytest.raises(ValueError, match=r"dt=0\.001 is finer than the trajectory's output"):
        cls(dx=0.02, dt=0.001).collect(traj)
    with pytest.raises(ValueError, match="dt=100.0 is longer than the trajectory"):
        cls(dx=0.02, dt=100.0).collect(traj)
    with pytest.raises(ValueError, match=r"dx == -1.0, must be > 0"):
        cls(dx=-1.0).collect(traj)
    with pytest.raises(TypeError, match="trajectories must be a CollapseTrajectory"):
        cls().collect("a.npz")
    with pytest.raises(TypeError, match=r"trajectories\[1\] must be a CollapseTrajectory"):
        cls().collect([traj, np.zeros(3)])
    with pytest.raises(ValueError, match="empty"):
        cls().collect([])


def test_eulerian_refuses_dx_finer_than_the_data(small_collapses):
    with pytest.raises(ValueError, match=r"dx=0\.005 is finer than the trajectory's grid"):
        EulerianStencilTransformer(dx=0.005, dt=0.01).collect(small_collapses[0])


def test_measured_profiles_on_another_grid_are_collected():
    """Any trajectory works, not only the solver's: a hand-made one on a 0.02 grid."""
    x = (np.arange(100) + 0.5) * 0.02
    t = np.array([0.0, 0.1, 0.2])
    h = np.stack([np.clip(1.0 - k * 0.1 - x, 0, None) for k in range(3)])
    traj = CollapseTrajectory(t=t, x=x, h=h, u=np.zeros_like(h), column_width=1.0)
    X, y, g = EulerianStencilTransformer(dx=0.04, dt=0.1, targets="absolute").collect(traj)
    assert X.shape[1] == 6 and y.shape[1] == 2 and set(g) == {0}
    np.testing.assert_allclose(y[:, 0].reshape(2, -1)[0][:5], 0.5 * (h[1, 0:10:2] + h[1, 1:10:2]))


def test_radius_two_rows_follow_the_mirror_and_dry_rules(small_collapses):
    """Stencils of half-width 2 at the data's own resolution: cell -1-k mirrors cell k
    (heights even, velocities odd) and cells beyond the end are dry (independent
    index arithmetic)."""
    traj = small_collapses[0]
    st = EulerianStencilTransformer(dx=traj.dx, dt=0.01, radius=2, dry_depth=0.0)
    X, _, _ = st.collect(traj)
    m = traj.x.size
    idx = np.arange(m)[:, None] + np.arange(-2, 3)[None, :]
    mirror = np.where(idx < 0, -1 - idx, idx)
    sign = np.where(idx < 0, -1.0, 1.0)
    dry = idx >= m
    h, u = traj.h[:-1], traj.u[:-1]
    H = np.where(dry, 0.0, h[:, np.minimum(mirror, m - 1)])
    U = np.where(dry, 0.0, sign * u[:, np.minimum(mirror, m - 1)])
    full = np.concatenate((H, U), axis=-1)
    wet = H.max(axis=-1) > 0.0
    np.testing.assert_array_equal(X, full[wet])
    assert st.fit(X).get_feature_names_out().tolist() == [
        "H[i-2]", "H[i-1]", "H[i]", "H[i+1]", "H[i+2]",
        "U[i-2]", "U[i-1]", "U[i]", "U[i+1]", "U[i+2]",
    ]  # fmt: skip


def test_lagrangian_radius_two_names_and_offsets(small_collapses):
    st = LagrangianStencilTransformer(dx=0.02, dt=0.02, radius=2)
    X, _, _ = st.collect(small_collapses[1])
    assert X.shape[1] == 15
    names = st.fit(X).get_feature_names_out().tolist()
    assert names[:4] == ["x[i-2] - x[i]", "x[i-1] - x[i]", "x[i+1] - x[i]", "x[i+2] - x[i]"]
    assert names[4:9] == ["h[i-2]", "h[i-1]", "h[i]", "h[i+1]", "h[i+2]"]
    F = st.transform(X)
    np.testing.assert_array_equal(F[:, 0], X[:, 0] - X[:, 2])
    np.testing.assert_array_equal(F[:, 3], X[:, 4] - X[:, 2])
    # the first material point's left neighbours are the mirror images of points 0 and 1
    first = X[0]
    np.testing.assert_allclose(first[[0, 1]], -first[[3, 2]])


@pytest.mark.parametrize(("dt", "radius"), [(0.01, 2), (0.015, 3), (0.02, 3), (0.005, 1)])
def test_auto_radius_is_the_ceiling_of_the_courant_number(dt, radius):
    """h = 0.25 and u = 1 on the wet part: |u| + sqrt(h) = 1.5, so C = 1.5 dt / dx."""
    x = (np.arange(100) + 0.5) * 0.01
    t = np.arange(0, 0.2001, 0.005)
    h = np.where(x < 0.5, 0.25, 0.0)[None, :].repeat(t.size, axis=0)
    u = np.where(h > 0, 1.0, 0.0)
    traj = CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=0.5)
    st = EulerianStencilTransformer(dx=0.01, dt=dt, radius="auto")
    X, _, _ = st.collect(traj)
    assert st.courant_number_ == pytest.approx(1.5 * dt / 0.01)
    assert st.radius_ == radius and X.shape[1] == 2 * (2 * radius + 1)
    assert st.fit(X).n_features_in_ == X.shape[1]


def test_auto_radius_refit_on_rows_of_another_radius_takes_theirs(small_collapses):
    """A radius="auto" transformer refitted on site rows of another stencil width takes
    their radius: it kept the first fit's, and the Lagrangian one then took positions
    as features where offsets belong."""
    X1, _, _ = LagrangianStencilTransformer(dx=0.02, dt=0.02, radius=1).collect(small_collapses[1])
    three = LagrangianStencilTransformer(dx=0.02, dt=0.02, radius=3)
    X3, _, _ = three.collect(small_collapses[1])
    st = LagrangianStencilTransformer(dx=0.02, dt=0.02, radius="auto")
    assert st.fit(X1).radius_ == 1
    assert st.fit(X3).radius_ == 3
    np.testing.assert_array_equal(st.transform(X3), three.fit(X3).transform(X3))
    assert st.get_feature_names_out().tolist() == three.get_feature_names_out().tolist()
    # the radius collect() chose stays while the rows are of its width
    auto = EulerianStencilTransformer(dx=0.02, dt=0.02, radius="auto")
    X, _, _ = auto.collect(small_collapses[1])
    assert auto.fit(X).radius_ == auto.stencil_radius() == (X.shape[1] // 2 - 1) // 2


def test_auto_radius_needs_collect_before_a_step():
    from sklearn.exceptions import NotFittedError

    st = EulerianStencilTransformer(radius="auto")
    with pytest.raises(NotFittedError, match="radius='auto' is chosen from the data"):
        st.step(EulerianStencilTransformer().initial_state(0.5), CentreOracle(1, 4))
    with pytest.raises(ValueError, match="radius == 0, must be >= 1"):
        EulerianStencilTransformer(radius=0).collect([])


@pytest.mark.parametrize(
    "cls",
    [EulerianStencilTransformer, LagrangianStencilTransformer, ConservativeStencilTransformer],
)
@pytest.mark.parametrize(
    ("domain_length", "error", "match"),
    [
        (-1.0, ValueError, "domain_length == -1.0, must be > 0"),
        (float("inf"), ValueError, "domain_length must be finite, got inf"),
        ("3", TypeError, "domain_length must be a real number, got str '3'"),
        (0.3, ValueError, "domain_length=0.3 does not hold the initial column, .* x = 0.5"),
    ],
)
def test_initial_state_names_a_domain_that_cannot_hold_the_column(
    cls, domain_length, error, match, small_collapses
):
    """A negative domain gave an empty state, a short one cut the column off (its mass
    lost), a string a TypeError from an arithmetic operator."""
    with pytest.raises(error, match=match):
        cls(dx=0.05, dt=0.01).initial_state(0.5, domain_length=domain_length)
    traj = small_collapses[0]
    reach = traj.x[np.flatnonzero(traj.h[0] > 0)[-1]] + 0.5 * traj.dx
    with pytest.raises(ValueError, match="does not hold the initial column"):
        cls(dx=0.05, dt=0.01).initial_state(trajectory=traj, domain_length=0.5 * reach)
    state = cls(dx=0.05, dt=0.01).initial_state(0.5, domain_length=2.0)
    if cls is not LagrangianStencilTransformer:  # its points lie in the column, domain or not
        assert np.sum(state.h) * 0.05 == pytest.approx(0.5)


@pytest.mark.parametrize(
    "cls",
    [EulerianStencilTransformer, LagrangianStencilTransformer, ConservativeStencilTransformer],
)
def test_a_single_profile_is_no_step_to_learn_from(cls, small_collapses):
    """It was refused as a dt 'finer than the trajectory's output interval inf'."""
    traj = small_collapses[0]
    one = CollapseTrajectory(
        t=traj.t[:1], x=traj.x, h=traj.h[:1], u=traj.u[:1], column_width=traj.column_width
    )
    with pytest.raises(ValueError, match=r"a single profile \(t=0.0\): no step to learn from"):
        cls(dx=0.04, dt=0.02).collect([one])


@pytest.mark.parametrize("framework", sorted(FRAMEWORKS))
def test_collect_with_every_site_dry_names_dry_depth(framework):
    """A dry_depth above every height leaves no rows: said at collect, by name, not
    later by the regressor's '0 sample(s)'."""
    traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.05, t_end=0.2)
    stencil = FRAMEWORKS[framework](dx=0.04, dt=0.05, dry_depth=2.0)
    with pytest.raises(ValueError, match=r"every site is dry at dry_depth=2.0.*deepest height"):
        stencil.collect(traj)


def test_step_names_a_bad_state_or_predictor():
    """step refuses what is not a state or has no predict, by name."""
    stencil = EulerianStencilTransformer(dx=0.04, dt=0.02)
    state = stencil.initial_state(0.5)
    with pytest.raises(TypeError, match="predictor must have a predict method.*str"):
        stencil.step(state, "model")
    with pytest.raises(TypeError, match="state must be a FrameworkState, got str"):
        stencil.step("state", CentreOracle(1, 4))
