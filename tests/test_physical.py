"""Physical columns: eq. 3 both ways, one scaled model for every material."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.pipeline import make_pipeline

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    PhysicalColumn,
    PhysicalTrajectory,
    front_position_exact,
    simulate_collapse,
)
from skgranular.physical import physical_column_of

SAND = PhysicalColumn(0.2, 0.1, internal_friction_angle=32, basal_friction_angle=24)


@pytest.fixture(scope="module")
def forecaster():
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        MultiquadricRBFRegressor(epsilon=100, n_centers=1000, alpha=1e-2, random_state=0),
    )
    return CollapseForecaster(pipe, solver_dx=0.02).fit([1.0, 2.5])


def test_scales_are_those_of_a_frictional_dam_break():
    # independent of eq. 3's algebra: the front of a dam break leaves at twice the
    # shallow-water wave speed sqrt(g K h0) and Coulomb friction decelerates it at
    # g tan(delta); the scaled front L + 2 t - t^2/2 must say the same in metres
    c = SAND
    k, tan_d = c.earth_pressure_coefficient, math.tan(math.radians(c.basal_friction_angle))
    t = np.linspace(0.0, 0.3, 7)  # seconds
    expected = c.width + 2 * math.sqrt(c.g * k * c.height) * t - 0.5 * c.g * tan_d * t**2
    scaled = front_position_exact(t / c.time_scale, c.column_width)
    np.testing.assert_allclose(scaled * c.length_scale, expected, rtol=1e-13)
    assert c.velocity_scale == pytest.approx(c.length_scale / c.time_scale, rel=1e-14)
    assert c.column_width == pytest.approx(tan_d / (k * c.aspect_ratio), rel=1e-14)


def test_simulated_front_in_metres_follows_the_exact_front():
    # near the front h = (x_f - x)^2 / (9 t^2) (scaled), so the point where h falls to
    # a threshold trails x_f by 3 t sqrt(threshold); the solver's error there is about
    # 0.05 scaled units at this dx (tests/test_solver.py), a few centimetres here
    traj = simulate_collapse(column=SAND, dx=0.0025, output_interval=0.05)
    phys = traj.to_physical()
    t_s = phys.t / SAND.time_scale
    moving = (t_s > 0) & (t_s <= 1.5)
    exact = front_position_exact(t_s[moving], SAND.column_width) - 3 * t_s[moving] * 1e-3**0.5
    front = phys.front_positions(threshold=1e-3)[moving]
    np.testing.assert_allclose(front, exact * SAND.length_scale, atol=0.05 * SAND.length_scale)
    assert phys.h[0].max() == pytest.approx(0.2, rel=1e-12)
    assert phys.deposit_area() == pytest.approx(0.2 * 0.1, rel=5e-3)
    assert phys.stopping_time() == pytest.approx(2.0 * SAND.time_scale, rel=0.1)


def test_round_trips_are_exact():
    assert PhysicalColumn.from_dict(SAND.to_dict()) == SAND
    back = PhysicalColumn.from_scaled(SAND.column_width, SAND.height, 32, 24)
    assert back.width == pytest.approx(SAND.width, rel=1e-15)
    traj = simulate_collapse(column=SAND, dx=0.02)
    phys = traj.to_physical()
    assert phys.to_scaled() is traj
    np.testing.assert_allclose(phys.x / SAND.length_scale, traj.x, rtol=1e-15)
    np.testing.assert_allclose(phys.t / SAND.time_scale, traj.t, rtol=1e-15, atol=0)
    np.testing.assert_allclose(phys.u / SAND.velocity_scale, traj.u, rtol=1e-15, atol=0)
    np.testing.assert_allclose(phys.h / SAND.height, traj.h, rtol=1e-15, atol=0)


def test_a_saved_trajectory_keeps_its_column(tmp_path):
    traj = simulate_collapse(column=SAND, dx=0.02)
    traj.save(tmp_path / "sand.npz")
    back = CollapseTrajectory.load(tmp_path / "sand.npz")
    assert physical_column_of(back) == SAND
    assert back.to_physical().runout_distance() == traj.to_physical().runout_distance()


def test_one_scaled_model_serves_two_materials(forecaster):
    glass = PhysicalColumn.from_scaled(SAND.column_width, height=0.05, internal_friction_angle=40,
                                       basal_friction_angle=30, g=9.81)  # fmt: skip
    assert glass.aspect_ratio != pytest.approx(SAND.aspect_ratio)
    f_sand, f_glass = forecaster.predict([SAND, glass])
    np.testing.assert_array_equal(f_sand.h, f_glass.h)  # one scaled forecast
    p_sand, p_glass = f_sand.to_physical(), f_glass.to_physical()
    assert physical_column_of(f_glass) == glass
    ratio = glass.length_scale / SAND.length_scale
    np.testing.assert_allclose(p_glass.x, p_sand.x * ratio, rtol=1e-14)
    np.testing.assert_allclose(p_glass.h, p_sand.h * 0.05 / 0.2, rtol=1e-14)
    np.testing.assert_allclose(p_glass.t, p_sand.t * glass.time_scale / SAND.time_scale)
    assert p_glass.runout_distance() == pytest.approx(p_sand.runout_distance() * ratio, 1e-14)
    assert p_glass.normalised_runout() == pytest.approx(p_sand.normalised_runout(), 1e-14)
    # score and fit take physical columns too; the reference is the solver's run of it
    assert forecaster.score([SAND]) == pytest.approx(forecaster.score([_aspect(SAND)]), rel=1e-9)


def _aspect(column):
    """The aspect ratio whose default-material column has the same scaled width."""
    from skgranular import aspect_ratio_from_width

    return aspect_ratio_from_width(column.column_width)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"internal_friction_angle": 24, "basal_friction_angle": 32}, "basal_friction_angle"),
        ({"internal_friction_angle": 30, "basal_friction_angle": 30}, "basal_friction_angle"),
        ({"internal_friction_angle": 90}, "internal_friction_angle"),
        ({"internal_friction_angle": 0}, "internal_friction_angle"),
        ({"basal_friction_angle": -5}, "basal_friction_angle"),
        ({"basal_friction_angle": float("nan")}, "basal_friction_angle"),
        ({"internal_friction_angle": float("inf")}, "internal_friction_angle"),
        ({"height": 0.0}, "height"),
        ({"width": -0.1}, "width"),
        ({"height": float("nan")}, "height"),
        ({"g": 0}, "g"),
    ],
)
def test_bad_columns_name_the_argument(kwargs, name):
    args = {"height": 0.2, "width": 0.1, **kwargs}
    with pytest.raises(ValueError, match=name):
        PhysicalColumn(**args)


def test_angles_must_be_numbers():
    with pytest.raises(TypeError, match="internal_friction_angle"):
        PhysicalColumn(0.2, 0.1, "32", 24)


def test_solver_refuses_angles_beside_a_column():
    with pytest.raises(ValueError, match="internal_friction_angle=30"):
        simulate_collapse(column=SAND, internal_friction_angle=30, dx=0.02)
    with pytest.raises(ValueError, match="exactly one"):
        simulate_collapse(1.0, column=SAND, dx=0.02)
    with pytest.raises(TypeError, match="PhysicalColumn"):
        simulate_collapse(column=(0.2, 0.1), dx=0.02)


def test_to_physical_needs_the_right_column():
    traj = simulate_collapse(column_width=0.5, dx=0.02)
    with pytest.raises(ValueError, match="records no physical column"):
        traj.to_physical()
    with pytest.raises(ValueError, match="different collapses"):
        traj.to_physical(SAND)
    phys = traj.to_physical(PhysicalColumn.from_scaled(0.5, height=0.1))
    assert isinstance(phys, PhysicalTrajectory)
    assert phys.stopping_time() == pytest.approx(1.86 * phys.column.time_scale, abs=0.1)


def test_cli_simulate_speaks_metres_and_seconds(tmp_path, capsys):
    from skgranular import load_profiles
    from skgranular.cli import main

    csv = tmp_path / "sand.csv"
    argv = ["simulate", "--height", "0.2", "--width", "0.1", "--friction", "32", "24"]
    assert main([*argv, "--dx", "0.01", "--output", str(csv)]) == 0
    out = capsys.readouterr().out
    phys = simulate_collapse(column=SAND, dx=0.01).to_physical()
    assert f"runout {phys.runout_distance():.3g} m" in out
    assert f"stops at {phys.stopping_time():.3g} s" in out
    back = load_profiles(
        csv, h0=0.2, internal_friction_angle=32, basal_friction_angle=24, dx=phys.scaled.dx
    )
    np.testing.assert_allclose(back.h, phys.scaled.h[:, : back.x.size], atol=1e-12)
    np.testing.assert_allclose(back.t, phys.scaled.t, atol=1e-12)


def test_cli_forecast_takes_a_physical_column(tmp_path, capsys, forecaster):
    import joblib

    from skgranular import cli

    model = tmp_path / "m.joblib"
    setattr(forecaster, cli._MODEL_RECORD, {"format_version": cli.MODEL_FORMAT,
                                            "skgranular_version": "0.1.0"})  # fmt: skip
    joblib.dump(forecaster, model)
    out_file = tmp_path / "f.npz"
    argv = ["forecast", "--model", str(model), "--height", "0.2", "--width", "0.1"]
    assert cli.main([*argv, "--friction", "32", "24", "--output", str(out_file)]) == 0
    saved = CollapseTrajectory.load(out_file)
    assert physical_column_of(saved) == SAND
    assert f"runout {saved.to_physical().runout_distance():.3g} m" in capsys.readouterr().out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--height", "0.2"], "--height needs --width"),
        (["--aspect-ratio", "1", "--width", "0.1"], "--width describes a physical column"),
        (["--height", "0.2", "--width", "0.1", "--friction", "24", "32"], "--friction DELTA"),
        (["--height", "-0.2", "--width", "0.1"], "--height"),
        (["--height", "0.2", "--width", "0.1", "--gravity", "0"], "--gravity"),
    ],
)
def test_cli_bad_physical_columns_are_one_line_exit_2(extra, message, capsys):
    from skgranular.cli import main

    assert main(["simulate", *extra, "--dx", "0.02"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_the_data_reader_scales_as_the_physical_column_does():
    # two implementations of eq. 3: the readers' scale_to_model and PhysicalColumn
    from skgranular.io import scale_to_model

    one = np.ones(1)
    out = scale_to_model(t=one, x=one, h=one, u=one, h0=0.2, internal_friction_angle=32,
                         basal_friction_angle=24, g=9.81)  # fmt: skip
    assert out["t"][0] == pytest.approx(1 / SAND.time_scale, rel=1e-14)
    assert out["x"][0] == pytest.approx(1 / SAND.length_scale, rel=1e-14)
    assert out["h"][0] == pytest.approx(1 / SAND.height, rel=1e-14)
    assert out["u"][0] == pytest.approx(1 / SAND.velocity_scale, rel=1e-14)


finite = {"allow_nan": False, "allow_infinity": False}


@given(
    height=st.floats(1e-3, 1e3, **finite),
    width=st.floats(1e-3, 1e3, **finite),
    phi=st.floats(0.5, 89.5, **finite),
    fraction=st.floats(0.01, 0.99, **finite),
    g=st.floats(0.1, 100, **finite),
)
@settings(max_examples=200, deadline=None)
def test_any_valid_column_round_trips(height, width, phi, fraction, g):
    column = PhysicalColumn(height, width, phi, phi * fraction, g)
    assert PhysicalColumn.from_dict(column.to_dict()) == column
    back = PhysicalColumn.from_scaled(column.column_width, height, phi, phi * fraction, g)
    assert back.width == pytest.approx(width, rel=1e-12)
    assert column.velocity_scale == pytest.approx(column.length_scale / column.time_scale, 1e-12)


@given(
    name=st.sampled_from(
        ["height", "width", "internal_friction_angle", "basal_friction_angle", "g"]
    ),  # fmt: skip
    value=st.one_of(
        st.floats(max_value=0.0),
        st.just(float("nan")),
        st.just(float("inf")),
        st.floats(min_value=90.0, allow_infinity=False),
    ),
)
@settings(max_examples=200, deadline=None)
def test_any_bad_value_names_its_argument(name, value):
    args = {"height": 0.2, "width": 0.1, "internal_friction_angle": 32,
            "basal_friction_angle": 24, "g": 9.81}  # fmt: skip
    args[name] = value
    if name in ("height", "width", "g") and value >= 90.0:
        return  # large sizes and g are fine
    with pytest.raises(ValueError, match=name):
        PhysicalColumn(**args)
