"""Verification of the bundled solver against exact results of the model."""

import math

import numpy as np
import pytest
from skgranular.scaling import (
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
    earth_pressure_coefficient,
)

from skgranular import (
    CollapseTrajectory,
    DomainTooShortError,
    front_position_exact,
    simulate_collapse,
    simulate_flow,
)

TALL = 0.25  # a tall column: L < 0.7216, the whole column fails
SHORT = 1.0  # a short column: L > 0.7216, a static region stays at the wall


def ritter_height(x, t, gate):
    """Frictionless dam break (Ritter 1892) with the gate at x = gate, valid for t < gate."""
    xi = (x - gate) / t
    return np.where(xi <= -1, 1.0, np.where(xi >= 2, 0.0, (2 - xi) ** 2 / 9))


def cell_average(func, x, dx, n=40):
    sub = x[:, None] + ((np.arange(n) + 0.5) / n - 0.5)[None, :] * dx
    return func(sub).mean(axis=1)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"column_width": TALL, "dx": 0.01},
        {"column_width": SHORT, "dx": 0.01},
        {"column_width": 0.5, "dx": 0.01, "friction": False, "t_end": 0.5},
    ],
)
def test_mass_conserved_and_height_non_negative(kwargs):
    """Finite volumes with zero flux through both walls conserve mass to round-off."""
    traj = simulate_collapse(**kwargs)
    mass = traj.mass()
    assert np.max(np.abs(mass - mass[0])) / mass[0] < 1e-12
    assert traj.h.min() >= 0.0
    assert mass[0] == pytest.approx(kwargs["column_width"], rel=1e-12)


def test_ritter_dam_break_converges_at_first_order_or_better():
    """Ritter's solution h = (2 - (x - L)/t)^2 / 9 on L - t < x < L + 2t (REFERENCE sec. 2),
    valid while t < L; the L1 error of cell averages must fall at an observed order >= 1."""
    gate, t_end = 1.0, 0.5
    dxs = np.array([0.02, 0.01, 0.005])
    errors = []
    for dx in dxs:
        traj = simulate_collapse(
            column_width=gate, dx=dx, friction=False, t_end=t_end, output_interval=t_end
        )
        assert traj.t[-1] == pytest.approx(t_end)
        exact = cell_average(lambda x: ritter_height(x, t_end, gate), traj.x, dx)
        errors.append(np.sum(np.abs(traj.h[-1] - exact)) * dx)
    order = np.polyfit(np.log(dxs), np.log(errors), 1)[0]
    assert errors[-1] < 3e-3
    assert order >= 1.0, (errors, order)


@pytest.mark.parametrize("width", [TALL, SHORT])
def test_front_follows_coulomb_solution_and_converges(width):
    """With friction the front is x_f = L + 2t - t^2/2 and stops at t = 2 with runout 2
    (Mangeney et al. 2000; Kerswell 2005).  Near the front h = (x_f - x)^2 / (9 t^2), so the
    point where h falls to a threshold h* trails x_f by 3 t sqrt(h*): compare with that."""
    thr = 1e-3
    front_errors, runout_errors = [], []
    for dx in [0.01, 0.005, 0.0025]:
        traj = simulate_collapse(column_width=width, dx=dx, output_interval=0.05)
        moving = (traj.t > 0) & (traj.t <= 1.5)
        t = traj.t[moving]
        exact = front_position_exact(t, width) - 3 * t * math.sqrt(thr)
        front_errors.append(np.abs(traj.front_position(thr)[moving] - exact).max())
        runout_errors.append(abs(traj.front_position(1e-6)[-1] - width - 2.0))
        assert traj.t_rest == pytest.approx(2.0, abs=0.15)
    assert front_errors[0] > front_errors[1] > front_errors[2]
    assert runout_errors[0] > runout_errors[1] > runout_errors[2]
    assert front_errors[-1] < 0.06
    assert runout_errors[-1] < 0.1 * 2.0


def test_short_column_keeps_static_region_at_wall():
    """For L > 0.7216 the failure front stops 0.7216 behind the gate (Kerswell 2005), so the
    material between the wall and L - 0.7216 never moves."""
    for dx in [0.01, 0.005]:
        traj = simulate_collapse(column_width=SHORT, dx=dx)
        static = traj.x + 0.5 * dx < SHORT - 0.7216 - 0.01
        assert static.sum() > 10
        assert np.all(traj.h[:, static] == 1.0)
        assert np.all(traj.u[:, static] == 0.0)
        # and material just ahead of the failure edge did move: the edge is not far behind
        moved = np.any(traj.h != 1.0, axis=0) & (traj.x < SHORT)
        first_moved = traj.x[np.argmax(moved)]
        assert first_moved == pytest.approx(SHORT - 0.7216, abs=2 * dx)


def test_heap_below_yield_slope_stays_exactly_at_rest():
    """Coulomb yield: a resting heap with |h_x| < 1 everywhere is in equilibrium."""
    dx = 0.01
    x = (np.arange(300) + 0.5) * dx
    heap = np.clip(0.6 - 0.8 * np.abs(x - 1.2), 0.0, None)
    traj = simulate_flow(heap, dx=dx, t_end=1.0, output_interval=0.1)
    assert np.array_equal(traj.h, np.broadcast_to(heap, traj.h.shape))
    assert not traj.u.any()


def test_steep_heap_slumps_to_rest_below_yield_slope():
    """A heap steeper than the yield slope flows, and the deposit rests with |h_x| <= 1."""
    dx = 0.01
    x = (np.arange(300) + 0.5) * dx
    heap = np.clip(0.6 - 3.0 * np.abs(x - 1.2), 0.0, None)
    traj = simulate_flow(heap, dx=dx)
    assert traj.t_rest is not None
    assert np.abs(traj.h[1] - heap).max() > 1e-3
    assert not traj.u[-1].any()
    assert np.abs(np.diff(traj.h[-1])).max() / dx <= 1.0 + 1e-12
    assert traj.mass()[-1] == pytest.approx(traj.mass()[0], rel=1e-12)


@pytest.mark.parametrize("width", [TALL, SHORT])
def test_final_deposit_at_rest_with_slope_at_most_one(width):
    """Every final deposit has u = 0 and a slope within the yield slope."""
    traj = simulate_collapse(column_width=width, dx=0.005)
    assert traj.t_rest is not None and traj.t[-1] >= traj.t_rest
    assert not traj.u[-1].any()
    assert np.abs(np.diff(traj.h[-1])).max() / traj.dx <= 1.0 + 1e-12


def test_compiled_kernel_matches_numpy_reference():
    """The numba kernel and its plain-numpy twin implement the same scheme."""
    a = simulate_collapse(column_width=0.4, dx=0.01, engine="compiled")
    b = simulate_collapse(column_width=0.4, dx=0.01, engine="numpy")
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.h, b.h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)


def test_material_points_move_with_the_flow_velocity():
    """Material points tracked by their mass coordinate satisfy dx_p/dt = u(x_p)."""
    traj = simulate_collapse(
        column_width=0.5, dx=0.005, output_interval=0.005, n_material_points=21
    )
    mx, mu = traj.material_x, traj.material_u
    assert mx.shape == (traj.n_times, 21)
    np.testing.assert_allclose(mx[0], np.linspace(0, 0.5, 21), atol=1e-12)
    assert np.abs(mx[:, 0]).max() < 1e-15  # the wall point stays at the wall
    assert np.all(np.diff(mx, axis=1) >= 0)  # material points never cross
    window = (traj.t > 0.2) & (traj.t < 1.5)
    velocity = np.gradient(mx, traj.t, axis=0)[window][:, 1:-1]
    speed_scale = np.abs(mu[window][:, 1:-1]).max()
    assert np.median(np.abs(velocity - mu[window][:, 1:-1])) < 0.02 * speed_scale


def test_aspect_ratio_maps_to_scaled_width():
    """L = tan(delta) / (K A) with the Savage-Hutter active K (REFERENCE sec. 1)."""
    assert earth_pressure_coefficient(30, 30) == pytest.approx(1.667, abs=1e-3)
    assert earth_pressure_coefficient(25, 25) == pytest.approx(1.435, abs=1e-3)
    assert earth_pressure_coefficient(30, 25) == pytest.approx(0.880, abs=1e-3)
    assert earth_pressure_coefficient(30, 20) == pytest.approx(0.632, abs=1e-3)
    phi = math.radians(30)
    rankine = (1 - math.sin(phi)) / (1 + math.sin(phi))
    assert earth_pressure_coefficient(30, 1e-9) == pytest.approx(rankine, rel=1e-9)
    traj = simulate_collapse(aspect_ratio=1.5, dx=0.01)
    assert traj.column_width == pytest.approx(column_width_from_aspect_ratio(1.5))
    assert traj.aspect_ratio == 1.5
    k = earth_pressure_coefficient(27.4, 22.0)
    assert traj.column_width == pytest.approx(math.tan(math.radians(22.0)) / (k * 1.5))


def test_save_load_round_trip_is_lossless(tmp_path):
    traj = simulate_collapse(column_width=0.3, dx=0.01)
    path = tmp_path / "c.npz"
    traj.save(path)
    back = CollapseTrajectory.load(path)
    for name in ["t", "x", "h", "u", "material_x0", "material_x", "material_h", "material_u"]:
        assert np.array_equal(getattr(back, name), getattr(traj, name)), name
    assert back.settings == traj.settings
    assert (back.column_width, back.aspect_ratio, back.t_rest) == (
        traj.column_width,
        traj.aspect_ratio,
        traj.t_rest,
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({}, "exactly one of aspect_ratio and column_width"),
        ({"aspect_ratio": 1.0, "column_width": 1.0}, "exactly one"),
        ({"aspect_ratio": -1.0}, "aspect_ratio must be a positive finite number, got -1.0"),
        ({"aspect_ratio": float("nan")}, "aspect_ratio must be"),
        ({"column_width": 0.0}, "column_width must be a positive finite number, got 0.0"),
        ({"column_width": float("inf")}, "column_width"),
        ({"column_width": 1.0, "dx": -0.01}, "dx must be a positive finite number, got -0.01"),
        ({"column_width": 1.0, "dx": 0.5}, "dx=0.5 is too coarse"),
        ({"column_width": 1.0, "t_end": 0.0}, "t_end must be a positive finite number, got 0.0"),
        ({"column_width": 1.0, "output_interval": float("nan")}, "output_interval"),
        ({"column_width": 1.0, "friction": False}, "needs friction=True"),
        ({"column_width": 1.0, "friction": "no"}, "friction must be True or False, got 'no'"),
        ({"column_width": 1.0, "friction": None}, "friction must be True or False, got None"),
        ({"aspect_ratio": 1e-320}, "aspect_ratio=1e-320 maps to inf in eq. 3"),
        ({"column_width": 1.0, "cfl": 0.9}, "cfl must be in"),
        ({"column_width": 1.0, "n_material_points": 1}, "n_material_points"),
        ({"column_width": 1.0, "engine": "fortran"}, "engine must be one of"),
        ({"column_width": 1.0, "domain_length": 1.0}, "domain_length=1.0 must exceed"),
    ],
)
def test_bad_input_names_argument_and_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_collapse(**kwargs)


@pytest.mark.parametrize(
    ("func", "args", "error", "match"),
    [
        (earth_pressure_coefficient, ("30", 20), TypeError, "internal_friction_angle .* str '30'"),
        (earth_pressure_coefficient, (30, True), TypeError, "basal_friction_angle .* bool True"),
        (earth_pressure_coefficient, (None, 20), TypeError, "internal_friction_angle .* None"),
        (column_width_from_aspect_ratio, ("1.0",), TypeError, "aspect_ratio .* str '1.0'"),
        (column_width_from_aspect_ratio, (True,), TypeError, "aspect_ratio .* bool True"),
        (column_width_from_aspect_ratio, (None,), ValueError, "aspect_ratio .* got None"),
        (column_width_from_aspect_ratio, (1e-320,), ValueError, "aspect_ratio=1e-320 maps to inf"),
        (aspect_ratio_from_width, ("0.5",), TypeError, "column_width .* str '0.5'"),
        (aspect_ratio_from_width, (1e-320,), ValueError, "column_width=1e-320 maps to inf"),
    ],
)
def test_scaling_names_bad_arguments(func, args, error, match):
    """Strings and None were a TypeError naming no argument, True an angle of one degree
    or an aspect ratio of one, and a subnormal aspect ratio an infinite width."""
    with pytest.raises(error, match=match):
        func(*args)


def test_the_solver_names_bad_friction_angles():
    with pytest.raises(TypeError, match="internal_friction_angle must be a real number, got str"):
        simulate_collapse(1.0, dx=0.02, internal_friction_angle="30")
    with pytest.raises(TypeError, match="basal_friction_angle must be a real number, got bool"):
        simulate_collapse(1.0, dx=0.02, basal_friction_angle=True)


def test_domain_too_short_is_reported():
    with pytest.raises(DomainTooShortError, match="larger domain_length"):
        simulate_collapse(column_width=0.5, dx=0.01, domain_length=1.0)


def test_a_flow_reaching_the_end_of_its_profile_is_told_to_pad_it():
    """simulate_flow's domain is the profile it is given: the error advised "give a
    larger domain_length", an argument simulate_flow does not take."""
    heap = np.r_[np.ones(20), np.zeros(60)]
    with pytest.raises(DomainTooShortError, match="pad initial_height with dry cells") as info:
        simulate_flow(heap, dx=0.01)
    assert "domain_length" not in str(info.value)
    assert simulate_flow(np.r_[heap, np.zeros(200)], dx=0.01).t_rest is not None  # padded


@pytest.mark.parametrize(
    ("output_interval", "max_time", "times"),
    [(100.0, 20.0, [0.0, 100.0]), (1.5, 2.5, [0.0, 1.5, 3.0])],
)
def test_an_output_time_beyond_max_time_still_runs_to_rest(output_interval, max_time, times):
    # an output time beyond max_time stopped the run before it was stepped to, with "the
    # deposit did not come to rest by max_time" (it rests by t = 2)
    traj = simulate_collapse(
        column_width=0.5, dx=0.02, output_interval=output_interval, max_time=max_time
    )
    assert traj.t.tolist() == times
    assert traj.t_rest is not None and 1.5 < traj.t_rest < 2.5
    rested = simulate_collapse(column_width=0.5, dx=0.02)
    assert abs(traj.front_position()[-1] - rested.front_position()[-1]) <= 0.02
    with pytest.raises(RuntimeError, match=r"did not come to rest by max_time=0\.5"):
        simulate_collapse(column_width=0.5, dx=0.02, output_interval=3.0, max_time=0.5)


@pytest.mark.parametrize(
    ("t", "error", "match"),
    [
        (-1.0, ValueError, r"t must hold finite times >= 0, got t=-1.0\.$"),
        (np.nan, ValueError, r"t must hold finite times >= 0, got t=nan\."),
        ([0.0, 1.0, -0.5], ValueError, r"got t=-0.5 at index 2\."),
        ("1", TypeError, "t must be a time or an array of times, got '1'"),
        (True, TypeError, "t must be a time or an array of times, got True"),
        (None, TypeError, "t must be a time or an array of times, got None"),
    ],
)
def test_the_exact_front_refuses_times_it_is_not_defined_at(t, error, match):
    """x_f = L + 2t - t^2/2 holds for 0 <= t <= 2 (then L + 2): a negative time put the
    front behind the gate (-2.0 for t = -1, L = 0.5) and a string was read as a number."""
    with pytest.raises(error, match=match):
        front_position_exact(t, 0.5)
    exact = front_position_exact(np.array([0.0, 1.0, 2.0, 3.0]), 0.5)
    np.testing.assert_allclose(exact, [0.5, 2.0, 2.5, 2.5], rtol=0, atol=1e-15)
