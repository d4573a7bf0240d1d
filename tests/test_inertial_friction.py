"""The solver's rate-dependent basal friction (``inertial_friction``, a linearised mu(I)).

In scaled units the friction of a cell of height ``h`` moving at ``u`` is
``1 + c |u| / h**1.5``; the split step integrates ``d|u|/dt = -(1 + a |u|)``, ``a = c /
h**1.5``, exactly, so a uniform layer decelerates as the ODE's solution
``u(t) = (u0 + 1/a) exp(-a t) - 1/a`` until ``t* = ln(1 + a u0) / a``, where it stops.
With ``c = 0`` the solver is the Coulomb one it was, bit for bit: the arrays of
``tests/data/solver_reference_coulomb.npz`` were written by this module's ``__main__``
(``python tests/test_inertial_friction.py OUT.npz``) on the solver before the parameter
existed.
"""

import decimal
import math
import os
import sys

import numpy as np
import pytest

from skgranular import CollapseTrajectory, simulate_collapse, simulate_flow
from skgranular.core.quantities import mass_fronts
from skgranular.solver.fluxes import solver_step

REFERENCE = os.path.join(os.path.dirname(__file__), "data", "solver_reference_coulomb.npz")
ENGINES = ("compiled", "numpy")


def reference_runs(**extra) -> dict:
    """The runs of the stored reference, with ``extra`` solver keywords: a collapse to
    rest, a heap released with velocities of both signs, and two solver steps."""
    out = {}
    x = (np.arange(160) + 0.5) * 0.02
    heap = np.clip(0.6 - 2.0 * np.abs(x - 1.2), 0.0, None)
    vel = np.where(heap > 0, 0.8 * np.sin(3.0 * x), 0.0)
    for engine in ENGINES:
        a = simulate_collapse(
            column_width=0.4, dx=0.02, output_interval=0.1, engine=engine, **extra
        )
        b = simulate_flow(
            heap,
            dx=0.02,
            initial_velocity=vel,
            t_end=1.0,
            output_interval=0.1,
            engine=engine,
            **extra,
        )
        out[f"collapse_{engine}_h"], out[f"collapse_{engine}_u"] = a.h, a.u
        out[f"flow_{engine}_h"], out[f"flow_{engine}_u"] = b.h, b.u
    H = np.array(
        [[1.0, 1.0, 0.8, 0.3, 0.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.5, 0.5, 0.4, 0.1, 0.0, 0.0]]
    )
    U = np.array(
        [[0.0, 0.2, 0.5, 0.9, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    )
    out["step_flux"], out["step_u"] = solver_step(H, U, 0.05, 0.02, **extra)
    return out


def exact_speed(u0, t, a: float) -> np.ndarray:
    """Solution of du/dt = -(1 + a u), u(0) = u0 >= 0, held at zero once it stops:
    ``(u0 + 1/a) exp(-a t) - 1/a``, in 800-digit decimals, so that its cancellation for
    a tiny ``a`` loses nothing (``u0 - t`` for ``a = 0``)."""
    with decimal.localcontext() as ctx:
        ctx.prec = 800
        A = decimal.Decimal(a)

        def one(u, s):
            u, s = decimal.Decimal(float(u)), decimal.Decimal(float(s))
            value = u - s if a == 0 else (u + 1 / A) * (-A * s).exp() - 1 / A
            return max(float(value), 0.0)

        u0, t = np.broadcast_arrays(np.asarray(u0, dtype=float), np.asarray(t, dtype=float))
        return np.array([one(u, s) for u, s in zip(u0.ravel(), t.ravel(), strict=True)]).reshape(
            u0.shape
        )


@pytest.mark.parametrize("extra", [{}, {"inertial_friction": 0.0}, {"inertial_friction": 0}])
def test_zero_inertial_friction_is_the_coulomb_solver_bit_for_bit(extra):
    """Both engines and solver_step, against arrays stored before the parameter existed."""
    stored = np.load(REFERENCE)
    runs = reference_runs(**extra)
    assert set(runs) == set(stored.files)
    for name in stored.files:
        assert np.array_equal(runs[name], stored[name]), name


@pytest.mark.parametrize("drag", [0.0, 1e-300, 1e-6, 0.3, 4.0, 1e3, 1e18])
@pytest.mark.parametrize("dt", [1e-4, 0.01, 0.5])
def test_the_friction_step_is_the_exact_solution_of_its_ode(drag, dt):
    """One split step, compiled and numpy, is the exact solution over dt: for thin
    layers (huge drag) too, where it stops the material without overflow or NaN."""
    # imported here, so that __main__ runs on a solver without the drag
    from skgranular.solver._finite_volume import friction_speed, friction_speeds

    speeds = np.array([0.0, 1e-9, 0.004, 0.3, 1.0, 7.5])
    exact = exact_speed(speeds, dt, drag)
    compiled = np.array([friction_speed(float(s), dt, drag) for s in speeds])
    numpy = friction_speeds(speeds, dt, None if drag == 0 else np.full(speeds.size, drag))
    for got in (compiled, numpy):
        assert np.all(np.isfinite(got)) and np.all(got >= 0.0)
        np.testing.assert_allclose(got, exact, rtol=1e-12, atol=1e-15)
    if drag == 0.0:  # Coulomb's step as the solver always computed it
        assert np.array_equal(compiled, np.maximum(speeds - dt, 0.0))
        assert np.array_equal(numpy, np.maximum(speeds - dt, 0.0))
    # the drag only adds friction: never faster than Coulomb's step alone
    assert np.all(compiled <= np.maximum(speeds - dt, 0.0))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("c", [0.0, 0.05, 0.5])
def test_a_uniform_sliding_layer_decelerates_as_the_exact_solution(engine, c):
    """A layer of height h sliding at u0 far from its edges feels no pressure gradient:
    it slows as du/dt = -(1 + c u / h**1.5) and stops at t* = ln(1 + a u0) / a.  The
    fluxes of a uniform state cancel exactly and the split step is the exact solution,
    so the layer's middle follows it to round-off until the edges' waves arrive (at
    sqrt(h) = 0.5 relative to the layer, their round-off precursors at about 0.8: some
    1.4 from the middle by t = 1.2)."""
    h, u0, dx = 0.25, 1.0, 0.01
    x = (np.arange(750) + 0.5) * dx
    layer = (x > 0.5) & (x < 4.5)
    traj = simulate_flow(
        np.where(layer, h, 0.0),
        dx=dx,
        initial_velocity=np.where(layer, u0, 0.0),
        inertial_friction=c,
        t_end=1.2,
        output_interval=0.02,
        engine=engine,
    )
    a = c / h**1.5
    t_stop = math.log1p(a * u0) / a if a > 0 else u0
    exact = exact_speed(u0, traj.t, a)
    # the layer's middle moves with it: x = 2.5 + the integral of the exact speed
    moved = np.concatenate(([0.0], np.cumsum(0.5 * (exact[1:] + exact[:-1]) * np.diff(traj.t))))
    for k, t in enumerate(traj.t):
        middle = np.abs(traj.x - (2.5 + moved[k])) < 0.25
        np.testing.assert_allclose(traj.u[k, middle], exact[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(traj.h[k, middle], h, rtol=0, atol=1e-12)
        if t > t_stop + 1e-9:  # stopped, exactly
            assert not traj.u[k, middle].any(), t
    assert traj.settings["inertial_friction"] == c


@pytest.mark.parametrize("c", [0.1, 1.0])
def test_the_engines_agree_with_inertial_friction(c):
    """The numba kernel and the numpy twin take the same drag step."""
    x = (np.arange(160) + 0.5) * 0.02
    heap = np.clip(0.6 - 2.0 * np.abs(x - 1.2), 0.0, None)
    vel = np.where(heap > 0, 0.8 * np.sin(3.0 * x), 0.0)
    runs = {}
    for engine in ENGINES:
        collapse = simulate_collapse(
            column_width=0.4, dx=0.02, output_interval=0.1, inertial_friction=c, engine=engine
        )
        flow = simulate_flow(
            heap, dx=0.02, initial_velocity=vel, t_end=1.0, inertial_friction=c, engine=engine
        )
        runs[engine] = (collapse, flow)
    for a, b in zip(runs["compiled"], runs["numpy"], strict=True):
        assert a.t.shape == b.t.shape and a.t_rest == b.t_rest
        np.testing.assert_allclose(a.h, b.h, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)


def test_more_inertial_friction_gives_a_shorter_runout_and_a_taller_deposit():
    """The drag brakes the thin, fast front most: the runout (by mass and at the edge)
    shortens and the wall height grows with c; mass, positivity and the deposit at rest
    within the yield slope hold as with Coulomb friction alone."""
    dx, width = 0.01, 0.4
    runs = [
        simulate_collapse(column_width=width, dx=dx, inertial_friction=c, max_time=60.0)
        for c in (0.0, 0.01, 0.03, 0.1, 0.3, 1.0)
    ]
    by_mass = [float(mass_fronts(r, 0.99)[-1]) for r in runs]
    edge = [float(r.front_position(1e-6)[-1]) for r in runs]
    wall = [float(r.h[-1, 0]) for r in runs]
    assert np.all(np.diff(by_mass) < 0), by_mass
    assert np.all(np.diff(edge) < 0), edge
    assert np.all(np.diff(wall) > 0), wall
    for r in runs:
        mass = r.mass()
        assert np.max(np.abs(mass - mass[0])) / mass[0] < 1e-12
        assert r.h.min() >= 0.0
        assert r.t_rest is not None and not r.u[-1].any()
        assert np.abs(np.diff(r.h[-1])).max() <= dx * (1 + 1e-12)


def test_a_thin_fast_film_is_stopped_without_overflow():
    """Drag c / h**1.5 is huge on a thin film: the implicit-exact step stops it in one
    step, with no NaN, negative height or lost mass (an explicit drag would blow up)."""
    dx = 0.01
    x = (np.arange(300) + 0.5) * dx
    h0 = np.where(x < 1.0, 1.0, np.where(x < 2.0, 1e-9, 0.0))
    u0 = np.where(x < 2.0, 5.0, 0.0)
    traj = simulate_flow(h0, dx=dx, initial_velocity=u0, inertial_friction=1e3, t_end=0.2)
    assert np.all(np.isfinite(traj.h)) and np.all(np.isfinite(traj.u))
    assert traj.h.min() >= 0.0
    film = (x > 1.5) & (x < 1.9)
    assert np.all(traj.u[1:, film] == 0.0)
    assert traj.mass()[-1] == pytest.approx(traj.mass()[0], rel=1e-12)


def test_solver_step_takes_the_inertial_friction():
    """In the middle of a uniform sliding layer, far from the wall and the front, one
    step is the exact deceleration, Coulomb's or with the drag."""
    H = np.where(np.arange(40) < 30, 0.5, 0.0)[None]
    U = np.where(H > 0, 0.8, 0.0)
    _, coulomb = solver_step(H, U, 0.05, 0.02)
    _, dragged = solver_step(H, U, 0.05, 0.02, inertial_friction=0.5)
    a = 0.5 / 0.5**1.5
    assert coulomb[0, 15] == pytest.approx(0.8 - 0.02, abs=1e-12)
    assert dragged[0, 15] == pytest.approx(float(exact_speed(0.8, 0.02, a)), abs=1e-12)
    with pytest.raises(ValueError, match="inertial_friction must be a finite number >= 0"):
        solver_step(H, U, 0.05, 0.02, inertial_friction=-1.0)


def test_the_setting_is_recorded_and_survives_a_round_trip(tmp_path):
    traj = simulate_collapse(column_width=0.3, dx=0.02, inertial_friction=0.25)
    assert traj.settings["inertial_friction"] == 0.25
    assert simulate_collapse(column_width=0.3, dx=0.02).settings["inertial_friction"] == 0.0
    path = tmp_path / "c.npz"
    traj.save(path)
    assert CollapseTrajectory.load(path).settings == traj.settings


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        (-0.1, ValueError, r"inertial_friction must be a finite number >= 0, got -0.1"),
        (float("nan"), ValueError, r"inertial_friction must be a finite number >= 0, got nan"),
        (float("inf"), ValueError, r"inertial_friction must be a finite number >= 0, got inf"),
        ("0.1", TypeError, r"inertial_friction must be a real number, got str '0.1'"),
        (True, TypeError, r"inertial_friction must be a real number, got bool True"),
        (None, TypeError, r"inertial_friction must be a real number, got NoneType None"),
        (np.array([0.1]), TypeError, r"inertial_friction must be a real number, got ndarray"),
    ],
)
def test_bad_inertial_friction_is_refused_by_name(value, error, match):
    with pytest.raises(error, match=match):
        simulate_collapse(column_width=0.5, dx=0.02, inertial_friction=value)
    h0 = np.where(np.arange(50) < 20, 1.0, 0.0)
    with pytest.raises(error, match=match):
        simulate_flow(h0, dx=0.02, t_end=0.1, inertial_friction=value)


def test_inertial_friction_needs_the_coulomb_friction():
    with pytest.raises(ValueError, match=r"inertial_friction=0.5 adds to the basal friction"):
        simulate_collapse(
            column_width=0.5, dx=0.02, t_end=0.5, friction=False, inertial_friction=0.5
        )
    frictionless = simulate_collapse(
        column_width=0.5, dx=0.02, t_end=0.5, friction=False, inertial_friction=0.0
    )
    assert frictionless.settings["inertial_friction"] == 0.0


if __name__ == "__main__":  # write the reference (see the module's docstring)
    np.savez_compressed(sys.argv[1], **reference_runs())


def test_the_deposit_converges_with_the_grid_and_its_time_of_rest_does_not():
    """As the docstring of simulate_collapse says: with the drag the deposit (wall height,
    99 % mass front) settles as dx shrinks, while the creep at its end, stopped cell by
    cell once its speed is about dt, lasts ever longer: t_rest is the grid's."""
    runs = [
        simulate_collapse(
            column_width=0.5, dx=dx, inertial_friction=1.0, max_time=60.0, output_interval=0.01
        )
        for dx in (0.02, 0.01)
    ]
    walls = [float(r.h[-1, 0]) for r in runs]
    fronts = [float(mass_fronts(r, 0.99)[-1]) for r in runs]
    assert walls == pytest.approx([0.941, 0.943], abs=1e-3)
    assert abs(fronts[1] - fronts[0]) < 1e-3
    assert runs[1].t_rest > 1.4 * runs[0].t_rest > 1.4 * 8.0
