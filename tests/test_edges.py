"""Boundary cases of the numerics that the simulated data never reach (issue 23).

Every simulated collapse has a dry last cell, resting velocities between output times
and heights that never sit exactly on a threshold; each test here builds the edge case
by hand and checks it against an exact or independent reference.
"""

import math
import os

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    earth_pressure_coefficient,
    front_position_exact,
    material_point_positions,
    sample_profiles,
    simulate_flow,
    smooth_profiles,
)
from skgranular import _atomic as atomic
from skgranular.cli import main
from skgranular.core._resample import profiles_at, remap_profiles, resample_times
from skgranular.core.quantities import front_positions
from skgranular.learning.frameworks.eulerian import eulerian_rows
from skgranular.learning.frameworks.state import FrameworkState

# -- 1. Eulerian ghosts past the far end -------------------------------------------------


@pytest.mark.parametrize("radius", [1, 2])
def test_eulerian_ghosts_past_a_wet_last_cell_are_dry(radius):
    """Beyond the last fixed point the bed is dry: ghosts of height and velocity zero,
    even when the last cell is wet (a mirror at the wall on the left)."""
    H = np.array([[1.0, 0.8, 0.6, 0.4]])
    U = np.array([[0.1, 0.3, 0.5, 0.7]])
    rows = eulerian_rows(H, U, radius)
    r = radius
    Hp = np.concatenate((H[0, :r][::-1], H[0], np.zeros(r)))
    Up = np.concatenate((-U[0, :r][::-1], U[0], np.zeros(r)))
    expected = np.array(
        [np.concatenate((Hp[i : i + 2 * r + 1], Up[i : i + 2 * r + 1])) for i in range(4)]
    )
    np.testing.assert_array_equal(rows, expected)
    # the last site's right neighbours are dry
    np.testing.assert_array_equal(rows[-1, 2 * r + 1 - r : 2 * r + 1], 0.0)
    np.testing.assert_array_equal(rows[-1, -r:], 0.0)


# -- 2. time interpolation of velocities ---------------------------------------------------


def test_velocities_between_output_times_are_the_linear_interpolation():
    t = np.array([0.0, 1.0, 3.0])
    rng = np.random.default_rng(2)
    h = rng.uniform(0.5, 1.0, size=(3, 5))
    u = rng.normal(size=(3, 5))  # nonzero and different at every time
    times = np.array([0.25, 1.5, 2.9])
    H, U = profiles_at(t, h, u, times)
    for values, got in ((h, H), (u, U)):
        exact = np.column_stack([np.interp(times, t, values[:, j]) for j in range(5)])
        np.testing.assert_allclose(got, exact, rtol=1e-14, atol=1e-15)
    # by hand at t = 0.25 (a quarter of the first interval) and t = 1.5 (a quarter of the second)
    np.testing.assert_allclose(U[0], 0.75 * u[0] + 0.25 * u[1], rtol=1e-14)
    np.testing.assert_allclose(U[1], 0.75 * u[1] + 0.25 * u[2], rtol=1e-14)


def test_resampled_trajectory_interpolates_a_time_varying_velocity():
    x = (np.arange(4) + 0.5) * 0.1
    t = np.array([0.0, 0.1, 0.2])
    h = np.ones((3, 4))
    u = np.array([[0.0, 1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0], [2.0, 2.0, 2.0, 2.0]])
    traj = CollapseTrajectory(t=t, x=x, h=h, u=u, column_width=0.4)
    times, _, U = resample_times(traj, 0.125)
    np.testing.assert_allclose(times, [0.0, 0.125])
    np.testing.assert_allclose(U[1], 0.75 * u[1] + 0.25 * u[2], rtol=1e-12)


# -- 3. the conservative remap up to the last cell -----------------------------------------


@pytest.mark.parametrize("ratio", [1.0, 2.0, 1.5, 2.5, 3.7])
def test_a_remap_keeps_the_mass_of_a_profile_wet_to_its_last_cell(ratio, rng):
    n = 37
    x = (np.arange(n) + 0.5) * 0.01
    h = rng.uniform(0.5, 2.0, size=(3, n))
    h[:, -1] = 5.0  # the last cell holds the most
    u = rng.normal(size=(3, n))
    dx = ratio * 0.01
    n_points = math.ceil(n / ratio - 1e-9)  # just enough new cells to cover the old
    H, U = remap_profiles(x, h, u, dx, n_points)
    np.testing.assert_allclose(H.sum(axis=1) * dx, h.sum(axis=1) * 0.01, rtol=1e-13)
    np.testing.assert_allclose((H * U).sum(axis=1) * dx, (h * u).sum(axis=1) * 0.01, rtol=1e-10)
    # the last new cell holds what the old cells under it held
    first_old = int(np.floor((n_points - 1) * ratio + 1e-9))
    covered = h[:, first_old:].sum(axis=1) * 0.01
    partial = ((n_points - 1) * ratio - first_old) * h[:, first_old] * 0.01
    np.testing.assert_allclose(H[:, -1] * dx, covered - partial, rtol=1e-10)


# -- 4. the ridge of the RBF solves ---------------------------------------------------------


def rbf_data():
    rng = np.random.default_rng(4)
    X = rng.uniform(size=(60, 3))
    y = np.column_stack((np.sin(3 * X[:, 0]) + X[:, 1], X[:, 2] ** 2))
    return X, y


def test_least_squares_rbf_weights_solve_the_documented_ridge_problem():
    """(A^T A + alpha I) w = A^T y, with A the kernel of the fitting rows and centres."""
    X, y = rbf_data()
    alpha = 1e-2
    model = MultiquadricRBFRegressor(
        epsilon=1.0, n_centers=15, n_fit_rows=60, alpha=alpha, fit_tolerance=1.0, random_state=0
    ).fit(X, y)
    assert model.solver_ == "normal-equations"
    A = np.sqrt(1.0 + 1.0 * cdist(X, model.centers_, "sqeuclidean"))
    w = np.linalg.solve(A.T @ A + alpha * np.eye(15), A.T @ y)
    np.testing.assert_allclose(model.dual_coef_, w, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(model.predict(X), A @ w, rtol=1e-8, atol=1e-10)


def test_square_rbf_weights_solve_the_documented_ridge_problem():
    """(A - alpha I) w = y on the centres."""
    X, y = rbf_data()
    alpha = 1e-2
    model = MultiquadricRBFRegressor(epsilon=2.0, n_centers=60, alpha=alpha, random_state=0)
    model.fit(X, y)
    A = np.sqrt(1.0 + 2.0 * cdist(model.centers_, model.centers_, "sqeuclidean"))
    w = np.linalg.solve(A - alpha * np.eye(60), y)
    np.testing.assert_allclose(model.dual_coef_, w, rtol=1e-7, atol=1e-9)


# -- 5. the front: heights that exceed the threshold ----------------------------------------


def test_a_cell_exactly_at_the_threshold_is_not_part_of_the_front():
    x = (np.arange(5) + 0.5) * 0.1
    h = np.array([[1.0, 0.5, 0.25, 0.0, 0.0], [1.0, 0.5, 0.5, 0.01, 0.0]])
    traj = CollapseTrajectory(t=[0.0, 1.0], x=x, h=h, u=0 * h, column_width=0.3)
    np.testing.assert_allclose(front_positions(traj, threshold=0.25), [0.2, 0.3])
    # the default threshold 1e-2: the cell at exactly 0.01 does not count
    np.testing.assert_allclose(traj.front_position(), [0.3, 0.3])


# -- 6. smoothing's momentum mirror at the wall ---------------------------------------------


def test_smoothing_mirrors_the_momentum_oddly_at_the_wall_and_the_far_end():
    x = (np.arange(4) + 0.5) * 0.1
    h = np.array([[1.0, 1.0, 2.0, 2.0]])
    u = np.array([[1.0, 2.0, 1.5, 2.0]])  # momentum q = [1, 2, 3, 4]
    traj = CollapseTrajectory(t=[0.0], x=x, h=h, u=u, column_width=0.4)
    smooth = smooth_profiles(traj, space=1)
    # ghosts: h[-1] = h[0] (even), q[-1] = -q[0] (odd); likewise past the far end
    h_exp = np.array(
        [0.25 * 1 + 0.5 * 1 + 0.25 * 1, 0.25 + 0.5 + 0.5, 0.25 + 1 + 0.5, 0.5 + 1 + 0.5]
    )
    q_exp = np.array(
        [
            0.25 * -1 + 0.5 * 1 + 0.25 * 2,
            0.25 * 1 + 0.5 * 2 + 0.25 * 3,
            0.25 * 2 + 0.5 * 3 + 0.25 * 4,
            0.25 * 3 + 0.5 * 4 + 0.25 * -4,
        ]
    )
    np.testing.assert_allclose(smooth.h[0], h_exp, rtol=1e-15)
    np.testing.assert_allclose(smooth.u[0] * smooth.h[0], q_exp, rtol=1e-15)
    np.testing.assert_allclose(smooth.u[0, 0], 0.75, rtol=1e-15)


# -- 7. the fsync before the rename -------------------------------------------------------


@pytest.mark.parametrize("overwrite", [False, True])
def test_the_temporary_file_is_synced_before_it_is_moved_into_place(
    tmp_path, monkeypatch, overwrite
):
    calls = []
    real_fsync, real_replace, real_link = os.fsync, os.replace, os.link

    def fsync(fd):
        calls.append(("fsync", os.fstat(fd).st_ino))
        return real_fsync(fd)

    def replace(src, dst, *args, **kwargs):
        calls.append(("move", os.stat(src).st_ino))
        return real_replace(src, dst, *args, **kwargs)

    def link(src, dst, *args, **kwargs):
        calls.append(("move", os.stat(src).st_ino))
        return real_link(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    monkeypatch.setattr(os, "link", link)
    dest = tmp_path / "out.txt"
    if overwrite:
        dest.write_text("old")
    with atomic.atomic_path(dest, overwrite=overwrite) as tmp:
        with open(tmp, "w") as fh:
            fh.write("new")
        inode = os.stat(tmp).st_ino
    assert dest.read_text() == "new"
    assert calls == [("fsync", inode), ("move", inode)]


def test_a_staged_folder_syncs_every_file_before_moving_it(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_link = os.fsync, os.link
    monkeypatch.setattr(
        os, "fsync", lambda fd: (calls.append(("fsync", os.fstat(fd).st_ino)), real_fsync(fd))[1]
    )
    monkeypatch.setattr(
        os, "link", lambda s, d: (calls.append(("move", os.stat(s).st_ino)), real_link(s, d))[1]
    )
    with atomic.staged_folder(tmp_path / "out", ["a.txt", "b.txt"]) as staging:
        inodes = []
        for name in ("a.txt", "b.txt"):
            path = os.path.join(staging, name)
            with open(path, "w") as fh:
                fh.write(name)
            inodes.append(os.stat(path).st_ino)
    assert calls == [(kind, ino) for ino in inodes for kind in ("fsync", "move")]


# -- 8. Lagrangian positions reflected at the wall -----------------------------------------


class CentreValues:
    """A stub model: every material point keeps its height and velocity."""

    def predict(self, rows):
        return rows[:, [4, 7]]


def test_a_material_point_stepped_past_the_wall_is_reflected():
    stencil = LagrangianStencilTransformer(dx=0.1, dt=0.01)
    state = FrameworkState(
        0.0, np.array([0.05, 0.15, 0.25]), np.ones(3), np.array([-10.0, 0.0, 0.0])
    )
    new = stencil.advance(state, CentreValues()).state
    # 0.05 - 10 * 0.01 = -0.05, reflected to 0.05
    np.testing.assert_allclose(new.x, [0.05, 0.15, 0.25], rtol=1e-12)
    assert new.t == pytest.approx(0.01)


# -- 9. the earth-pressure coefficient, both branches ----------------------------------------


def savage_hutter(phi_deg, delta_deg, sign):
    phi, delta = math.radians(phi_deg), math.radians(delta_deg)
    root = math.sqrt(1.0 - math.cos(phi) ** 2 * (1.0 + math.tan(delta) ** 2))
    return 2.0 * (1.0 + sign * root) / math.cos(phi) ** 2 - 1.0


@pytest.mark.parametrize("phi, delta", [(30, 20), (30, 25), (27.4, 22.0), (40, 10), (35, 1e-9)])
def test_both_branches_of_the_earth_pressure_coefficient_are_savage_hutters(phi, delta):
    passive = earth_pressure_coefficient(phi, delta, branch="passive")
    active = earth_pressure_coefficient(phi, delta, branch="active")
    assert passive == pytest.approx(savage_hutter(phi, delta, +1.0), rel=1e-12)
    assert active == pytest.approx(savage_hutter(phi, delta, -1.0), rel=1e-12)
    assert passive > active


def test_the_passive_coefficient_without_basal_friction_is_rankines():
    s = math.sin(math.radians(30))
    assert earth_pressure_coefficient(30, 1e-9, branch="passive") == pytest.approx(
        (1 + s) / (1 - s), rel=1e-12
    )


# -- 10. what a new user gets wrong, refused with the argument and its value ------------------


@pytest.mark.parametrize(
    "flag, message",
    [("--dx 0", "argument --dx: must be a positive finite number, got '0'"),
     ("--dx -1", "argument --dx: must be a positive finite number, got '-1'"),
     ("--dt -1", "argument --dt: must be a positive finite number, got '-1'"),
     ("--dt nan", "argument --dt: must be a positive finite number, got 'nan'")],
)  # fmt: skip
def test_fit_names_a_bad_framework_spacing_not_the_solver_s(tmp_path, capsys, flag, message):
    # --dx 0 was a ZeroDivisionError traceback, --dx -1 "solver_dx is too coarse" and
    # --dt -1 "output_interval must be positive": the flags are checked when parsed
    argv = ["fit", "--aspect-ratios", "1", "--output", str(tmp_path / "m.npz"), *flag.split()]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("skgranular fit: error: ") and message in err
    assert err.count("\n") == 1 and not (tmp_path / "m.npz").exists()


def _one_cell_trajectory(**changes):
    x = (np.arange(20) + 0.5) * 0.1
    h = np.where(x < 1.0, 1.0, 0.0)[None, :]
    return CollapseTrajectory(**{"t": [0.0], "x": x, "h": h, "u": 0 * h, "column_width": 1.0,
                                 **changes})  # fmt: skip


@pytest.mark.parametrize(
    "changes, message",
    [({"material_x0": [0.1, 0.2], "material_x": np.zeros((5, 5))},
      "material_x must have shape (len(t), len(material_x0)) = (1, 2), got (5, 5)"),
     ({"material_x": np.zeros((1, 2))}, "material point paths need material_x0"),
     ({"material_x0": [np.nan, 0.2]}, "material_x0[0] is nan"),
     ({"x": (np.arange(20) + 0.5) * 0.1 + 5.0}, "its grid does not start at the wall"),
     ({"column_width": 50.0}, "column_width=50.0 is wider than its domain"),
     ({"settings": [1]}, "settings are not a mapping")],
)  # fmt: skip
def test_save_refuses_what_load_would_refuse_and_writes_nothing(tmp_path, changes, message):
    # each was written, and the file then refused by CollapseTrajectory.load
    path = tmp_path / "traj.npz"
    with pytest.raises(ValueError, match="not written: it would not load back") as info:
        _one_cell_trajectory(**changes).save(path)
    assert message in str(info.value)
    assert os.listdir(tmp_path) == []


def test_save_names_settings_that_are_not_json(tmp_path):
    with pytest.raises(TypeError, match="settings must be JSON-serialisable"):
        _one_cell_trajectory(settings={"a": object()}).save(tmp_path / "traj.npz")
    assert os.listdir(tmp_path) == []


def test_profile_interpolation_refuses_profiles_that_do_not_match_their_grid():
    x = np.array([0.5, 1.5, 2.5])
    # one value too many was read on the grid of three, silently
    with pytest.raises(
        ValueError, match=r"values must have shape .* len\(x\) = 3, got shape \(4,\)"
    ):
        sample_profiles(x, np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0]))
    with pytest.raises(ValueError, match=r"h must have shape .* len\(x\) = 3, got shape \(4,\)"):
        material_point_positions(x, np.array([1.0, 1.0, 0.0, 0.0]), np.array([0.5]))
    uneven = np.array([0.5, 1.0, 3.0])
    with pytest.raises(ValueError, match="x must be finite, uniformly spaced and increasing"):
        sample_profiles(uneven, np.array([1.0, 2.0, 3.0]), np.array([2.0]))
    with pytest.raises(ValueError, match="x must be finite, uniformly spaced and increasing"):
        material_point_positions(uneven, np.array([1.0, 1.0, 0.0]), np.array([0.5]))
    with pytest.raises(ValueError, match="positions must be finite"):
        sample_profiles(x, np.array([1.0, 2.0, 3.0]), np.array([np.nan]))
    with pytest.raises(ValueError, match="mass_coordinate must be finite"):
        material_point_positions(x, np.array([1.0, 1.0, 0.0]), np.array([np.nan]))
    with pytest.raises(ValueError, match="h must be non-negative, its minimum is -1.0"):
        material_point_positions(x, np.array([1.0, -1.0, 0.0]), np.array([0.5]))


def test_front_and_nearest_profile_refuse_a_nan_or_negative_argument():
    traj = _one_cell_trajectory()
    # a NaN threshold put the front at the wall, a negative one at the domain's end
    with pytest.raises(ValueError, match="threshold must be finite, got nan"):
        traj.front_position(np.nan)
    with pytest.raises(ValueError, match="threshold == -1"):
        traj.front_position(-1)
    # a NaN time gave the first profile
    with pytest.raises(ValueError, match="time must be finite, got nan"):
        traj.at_time(np.nan)
    with pytest.raises(TypeError, match="time must be a real number, got str"):
        traj.at_time("0.5")
    with pytest.raises(ValueError, match="column_width must be a positive finite number, got nan"):
        front_position_exact(1.0, np.nan)


def test_simulate_flow_names_the_bad_initial_value():
    h0 = np.r_[1.0, 1.0, np.zeros(10)]
    with pytest.raises(ValueError, match=r"got initial_height\[1\]=-1.0"):
        simulate_flow(np.r_[1.0, -1.0, np.zeros(10)], dx=0.05)
    # the shapes agree: the message said "finite with the shape ... got shape (12,)"
    with pytest.raises(
        ValueError, match=r"initial_velocity must be finite, got initial_velocity\[0\]=nan"
    ):
        simulate_flow(h0, dx=0.05, initial_velocity=np.r_[np.nan, np.zeros(11)])


@pytest.mark.parametrize("selection", ["random", "kmeans", "farthest"])
def test_least_squares_on_fewer_rows_than_centres_is_refused(selection):
    # random and farthest fitted on the centres alone, k-means on too few rows
    rng = np.random.default_rng(0)
    X, y = rng.random((50, 3)), rng.random(50)
    model = MultiquadricRBFRegressor(n_centers=10, n_fit_rows=5, center_selection=selection)
    with pytest.raises(ValueError, match="n_fit_rows=5 is below n_centers=10"):
        model.fit(X, y)


def test_a_single_extra_guard_not_in_a_list_is_named():
    with pytest.raises(TypeError, match="extra_guards must be None or a list .* in a list"):
        CollapseForecaster(extra_guards=lambda state: None).fit([1.0])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["forecast", "--model", "m.npz", "--aspect-ratio", "nan"], "--aspect-ratio must be"),
        (["fit", "--aspect-ratios", "1", "inf", "--output", "m.npz"], "--aspect-ratios must be"),
    ],
)
def test_the_command_line_names_the_flag_of_a_bad_aspect_ratio(tmp_path, capsys, argv, message):
    # they named X[0] and X[1], the forecaster's argument, which the command line has not
    argv = [str(tmp_path / a) if a == "m.npz" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"skgranular {argv[0]}: error: {message} a positive finite number, got ")
    assert err.count("\n") == 1


# -- the training range of a material of other friction angles ---------------------------


def test_the_training_range_reports_the_columns_own_aspect_ratios(tmp_path):
    """A material of other friction angles has other A at one scaled width: the range an
    extrapolating forecast names is that of the training columns' A, not the A of the
    package's default angles at their widths (which named A in [0.808, 1.62] for these
    columns of A = 1 and 2), also after a model file's round trip."""
    from skgranular import PhysicalColumn, load_model, save_model, simulate_collapse
    from skgranular.exceptions import ExtrapolationWarning
    from skgranular.forecasting import rbf_pipeline

    columns = [PhysicalColumn(0.1 * a, 0.1, 34.0, 26.0) for a in (1.0, 1.5, 2.0)]
    runs = [simulate_collapse(column=c, dx=0.02, output_interval=0.04) for c in columns]
    pipe = rbf_pipeline("conservative", dx=0.04, dt=0.04, epsilon=30, n_centers=200)
    forecaster = CollapseForecaster(pipe).fit(runs)
    save_model(forecaster, tmp_path / "m.npz")
    far = PhysicalColumn(0.02, 0.2, 34.0, 26.0)  # A = 0.1
    for model in (forecaster, load_model(tmp_path / "m.npz")):
        with pytest.warns(ExtrapolationWarning, match=r"extrapolates") as caught:
            model.predict([far])
        [message] = [str(w.message) for w in caught if "extrapolates" in str(w.message)]
        assert "(A in [1, 2])" in message, message


def test_columns_that_do_not_know_their_aspect_ratio_are_reported_in_the_default_angles():
    from skgranular import CollapseTrajectory, simulate_collapse
    from skgranular.core.scaling import aspect_ratio_from_width
    from skgranular.forecasting.forecaster import rbf_pipeline

    columns = []
    for width in (0.5, 1.0):
        run = simulate_collapse(column_width=width, dx=0.02, output_interval=0.02)
        columns.append(CollapseTrajectory(t=run.t, x=run.x, h=run.h, u=run.u, column_width=width))
    assert all(c.aspect_ratio is None for c in columns)
    forecaster = CollapseForecaster(rbf_pipeline("conservative", 0.04, 0.02, 10, 300, 1e-4))
    message = forecaster.fit(columns).training_range_.configuration_problem(2.0)
    a_lo, a_hi = aspect_ratio_from_width(1.0), aspect_ratio_from_width(0.5)
    assert f"(A in [{a_lo:.3g}, {a_hi:.3g}])" in message, message


# -- fit --h0 with columns of different heights ----------------------------------------


def test_fit_scales_each_trajectory_file_with_its_own_h0(tmp_path, capsys):
    """Columns of one material measured at different heights: ``fit --h0`` takes one
    height per file (it took one for all, and the files that record another h0 were
    refused with no way to give theirs); a count that matches neither is named."""
    from skgranular import PhysicalColumn, load_model, simulate_collapse
    from skgranular.io import save_profiles

    columns = [PhysicalColumn(h0, 0.1, 34.0, 26.0) for h0 in (0.1, 0.15, 0.2)]
    paths = []
    for k, column in enumerate(columns):
        run = simulate_collapse(column=column, dx=0.02, output_interval=0.04)
        paths.append(str(tmp_path / f"c{k}.csv"))
        save_profiles(run, paths[-1], units="physical")
    model = str(tmp_path / "m.npz")
    common = ["--friction", "34", "26", "--dx", "0.04", "--dt", "0.04", "--n-centers", "100"]
    argv = ["fit", "--trajectories", *paths, "--h0", "0.1", "0.15", "0.2", *common]
    assert main([*argv, "--output", model, "--quiet"]) == 0
    widths = [t.column_width for t in load_model(model).training_trajectories_]
    np.testing.assert_allclose(widths, [c.column_width for c in columns], rtol=1e-12)
    other = str(tmp_path / "other.npz")
    assert main([*argv[:-6], "--h0", "0.1", "0.15", *common, "--output", other]) == 2
    err = capsys.readouterr().err
    assert "--h0 gives 2 heights for 3 --trajectories files: give one for every file" in err


# -- refits leave no names of an earlier fit -----------------------------------------------


class _NamedRows(np.ndarray):
    """Site rows that carry column names, as a data frame's do (pandas is not needed)."""


def test_a_refit_on_rows_without_names_forgets_the_names_of_the_first_fit(monkeypatch):
    """Fitted on named rows, then on plain ones: ``feature_names_in_`` of the forecaster
    and of the models built on it went with the second fit, as the pipeline's do, and
    not stayed the first fit's."""
    from sklearn.utils import validation

    from skgranular.forecasting.averaging import AveragedForecaster
    from skgranular.forecasting.forecaster import rbf_pipeline
    from skgranular.forecasting.regimes import TwoGridForecaster

    names = np.array([f"c{i}" for i in range(6)], dtype=object)
    real = validation._get_feature_names
    monkeypatch.setattr(
        validation,
        "_get_feature_names",
        lambda X: names if isinstance(X, _NamedRows) else real(X),
    )
    rng = np.random.default_rng(0)
    X, y = rng.uniform(size=(40, 6)), rng.uniform(size=(40, 2))
    member = CollapseForecaster(rbf_pipeline(dx=0.04, dt=0.02, n_centers=20, alpha=1e-3))
    for model in (
        member,
        AveragedForecaster(member, n_members=2, random_state=0),
        TwoGridForecaster(member),
    ):
        model.fit(X.view(_NamedRows), y)
        assert model.feature_names_in_.tolist() == names.tolist(), type(model).__name__
        model.fit(X, y)
        assert not hasattr(model, "feature_names_in_"), type(model).__name__
        assert model.predict(X).shape == (40, 2)
