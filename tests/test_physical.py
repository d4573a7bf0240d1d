"""Physical columns: eq. 3 both ways, one scaled model for every material."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skgranular.physical import physical_column_of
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


# -- adversarial pass on the physical surface (issue 11's classes) ------------------------


@pytest.mark.parametrize("name", ["height", "width", "g"])
@pytest.mark.parametrize("value", [True, np.bool_(True), "0.2", b"0.2"])
def test_bools_and_strings_are_not_numbers_of_a_column(name, value):
    # True would be 1 m (or g = 1) and "0.2" would be converted, silently
    args = {"height": 0.2, "width": 0.1, "g": 9.81, name: value}
    with pytest.raises(TypeError, match=rf"{name} must be a real number, got"):
        PhysicalColumn(**args)


@pytest.mark.parametrize(
    "values",
    [
        (np.float32(0.2), np.float32(0.1), np.float32(32), np.float32(24), np.float32(9.81)),
        (np.int64(2), np.int64(1), np.int64(32), np.int64(24), np.int64(10)),
        (np.float16(0.5), 1, np.float64(32.0), np.int8(24), np.uint8(10)),
    ],
)
def test_numpy_scalars_make_the_same_column_as_floats(values):
    column = PhysicalColumn(*values)
    assert column == PhysicalColumn(*(float(v) for v in values))
    assert all(type(v) is float for v in column.to_dict().values())


extreme = st.sampled_from(
    [5e-324, 1e-320, 1e-308, 1e-300, 1e-150, 1e150, 1e300, 1e308, 1.7976931348623157e308,
     89.9999999999999, 89.99999999, 89.99999, 1e-12, -0.0, 0.5, 45.0]
)  # fmt: skip


@given(height=extreme, width=extreme, phi=extreme, delta=extreme, g=extreme)
@settings(max_examples=150, deadline=None)
def test_extreme_columns_have_finite_scales_or_are_refused(height, width, phi, delta, g):
    """Subnormal angles divided by zero, h0 = 1e308 overflowed the length scale to inf
    and phi at 90 to round-off gave K = -1: a ValueError naming the values, or scales
    that are all positive and finite."""
    try:
        column = PhysicalColumn(height, width, phi, delta, g)
    except ValueError as exc:
        assert "\n" not in str(exc)
        return
    scales = [column.earth_pressure_coefficient, column.length_scale, column.time_scale,
              column.velocity_scale, column.aspect_ratio, column.column_width]  # fmt: skip
    assert all(math.isfinite(v) and v > 0 for v in scales), scales


@pytest.mark.parametrize(
    "args, shown",
    [
        ((0.2, 0.1, 30, 5e-324), "basal_friction_angle=5e-324"),
        ((1e308, 1.0), "height=1e+308"),
        ((0.2, 5e-324), "width=5e-324"),
    ],
)
def test_columns_whose_scales_do_not_exist_are_refused_at_once(args, shown):
    with pytest.raises(ValueError, match=rf"{re.escape(shown)}.*no positive finite scales of eq"):
        PhysicalColumn(*args)


def test_a_steep_internal_angle_keeps_its_scales():
    # K = 2 sec^2(phi) (1 - r) - 1 used to cancel to -1 at phi = 89.99999999 deg; computed
    # as 2 / (cos^2(delta) (1 + r)) - 1 it stays accurate, so the column exists
    column = PhysicalColumn(0.2, 0.1, 89.99999999, 22)
    d = math.radians(22.0)
    r = math.sqrt(1 - math.cos(math.radians(89.99999999)) ** 2 / math.cos(d) ** 2)
    assert column.earth_pressure_coefficient == pytest.approx(2 / (math.cos(d) ** 2 * (1 + r)) - 1)


def test_cli_subnormal_friction_is_one_line_exit_2(capsys):
    # was a ZeroDivisionError traceback out of simulate_collapse
    from skgranular.cli import main

    argv = ["simulate", "--height", "0.2", "--width", "0.1", "--friction", "30", "5e-324"]
    assert main([*argv, "--dx", "0.02"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "basal_friction_angle=5e-324" in err[0]


@pytest.mark.parametrize(
    "record, error, match",
    [
        ([0.2, 0.1], TypeError, r"settings\['physical_column'\] must be a dict"),
        ("0.2 m", TypeError, r"settings\['physical_column'\] must be a dict"),
        ({"width": 0.1}, ValueError, r"lacks \['height'\]"),
        ({"height": "0.2", "width": 0.1}, TypeError, "height must be a real number"),
    ],
)
def test_physical_column_of_a_bad_record_names_it(record, error, match):
    traj = simulate_collapse(column_width=0.5, dx=0.02)
    traj.settings["physical_column"] = record
    with pytest.raises(error, match=match):
        physical_column_of(traj)


def _with_record(tmp_path, change):
    import json

    path = tmp_path / "sand.npz"
    simulate_collapse(column=SAND, dx=0.02, output_interval=0.1).save(path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    change(meta["settings"])
    arrays["meta"] = np.array(json.dumps(meta))
    edited = tmp_path / "edited sand é.npz"  # a space and a non-ASCII letter too
    np.savez(edited, **arrays)
    return edited


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda s: s.__setitem__("physical_column", [0.2, 0.1]), "must be a dict"),
        (lambda s: s["physical_column"].__setitem__("extra", 1), r"unknown keys \['extra'\]"),
        (lambda s: s["physical_column"].__setitem__("height", "0.2"), "height must be a real"),
        (lambda s: s["physical_column"].__setitem__("height", True), "height must be a real"),
        (lambda s: s["physical_column"].__setitem__("basal_friction_angle", 32.0), "below"),
        (lambda s: s["physical_column"].__setitem__("g", -9.81), "g must be a positive"),
        (lambda s: s["physical_column"].__setitem__("height", 0.4), "different collapses"),
        (lambda s: s["physical_column"].pop("width"), r"lacks \['width'\]"),
    ],
)
def test_a_trajectory_file_with_a_bad_physical_column_is_refused_on_load(tmp_path, change, match):
    """The record was read as it was, to fail (a TypeError from dict() of a list) or to
    give metres of another column at the first to_physical."""
    from skgranular.io import load_profiles

    path = _with_record(tmp_path, change)
    for load in (CollapseTrajectory.load, load_profiles):
        with pytest.raises(ValueError, match=match) as info:
            load(path)
        message = str(info.value)
        assert "edited sand é.npz" in message and "physical_column" in message
        assert "\n" not in message


def test_save_profiles_refuses_a_physical_view_and_unbacked_physical_units(tmp_path):
    from skgranular.io import save_profiles

    traj = simulate_collapse(column=SAND, dx=0.02, output_interval=0.1)
    for name in ("view.csv", "view.npz"):  # the CSV was written in metres, marked scaled
        with pytest.raises(TypeError, match=r"PhysicalTrajectory: pass its .to_scaled\(\)"):
            save_profiles(traj.to_physical(), tmp_path / name)
        assert not (tmp_path / name).exists()
    plain = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
    for name in ("plain.csv", "plain.npz"):  # units="physical" was ignored for an .npz
        with pytest.raises(ValueError, match="units='physical' needs a trajectory that records"):
            save_profiles(plain, tmp_path / name, units="physical")
        assert not (tmp_path / name).exists()


MOON = PhysicalColumn(0.2, 0.1, internal_friction_angle=32, basal_friction_angle=24, g=1.62)


@pytest.fixture(scope="module")
def moon_csv(tmp_path_factory):
    from skgranular.io import save_profiles

    path = tmp_path_factory.mktemp("moon") / "moon.csv"
    save_profiles(simulate_collapse(column=MOON, dx=0.02, output_interval=0.1), path,
                  units="physical")  # fmt: skip
    return path


RIGHT = {"h0": 0.2, "internal_friction_angle": 32, "basal_friction_angle": 24, "g": 1.62}


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({}, r"is in seconds and metres.*h0=0.2, internal_friction_angle=32.0.*g=1.62"),
        ({**RIGHT, "h0": 0.1}, r"h0=0.1 differs from the h0=0.2 of the column"),
        ({**RIGHT, "g": 9.81}, r"g=9.81 differs from the g=1.62"),
        ({**RIGHT, "internal_friction_angle": 27.4}, r"internal_friction_angle=27.4 differs"),
        ({**RIGHT, "basal_friction_angle": 22.0}, r"basal_friction_angle=22.0 differs"),
    ],
)
def test_a_csv_in_metres_is_read_only_with_its_own_column(moon_csv, kwargs, match):
    """It was read as scaled without h0, and scaled with any h0, angles and g given."""
    from skgranular.io import load_profiles

    with pytest.raises(ValueError, match=match) as info:
        load_profiles(moon_csv, **kwargs)
    assert "moon.csv" in str(info.value)


def test_a_csv_in_metres_reads_back_with_its_column(moon_csv):
    from skgranular.io import load_profiles

    traj = simulate_collapse(column=MOON, dx=0.02, output_interval=0.1)
    back = load_profiles(moon_csv, dx=traj.dx, **RIGHT)
    np.testing.assert_allclose(back.h, traj.h[:, : back.x.size], atol=1e-12)
    np.testing.assert_allclose(back.t, traj.t, rtol=1e-12)
    assert "column {" in moon_csv.read_text().splitlines()[1]  # exact, with g


def test_a_csv_in_metres_reads_back_its_column_width(moon_csv):
    # the width was the wet extent of the first profile, up to a cell wider than the
    # column (0.300 against 0.298 here): the aspect ratio and normalised runout were off
    from skgranular.io import load_profiles

    traj = simulate_collapse(column=MOON, dx=0.02, output_interval=0.1)
    back = load_profiles(moon_csv, **RIGHT)
    assert back.column_width == pytest.approx(MOON.column_width, rel=1e-12)
    assert back.aspect_ratio == pytest.approx(0.2 / 0.1, rel=1e-12)
    assert physical_column_of(back) == MOON
    phys, expected = back.to_physical(), traj.to_physical()
    assert phys.normalised_runout() == pytest.approx(expected.normalised_runout(), rel=1e-9)
    assert phys.runout_distance() == pytest.approx(expected.runout_distance(), rel=1e-9)
    # a width of the caller's own is kept, and the trajectory records the column of that
    # width instead of the file's
    own = load_profiles(moon_csv, column_width=0.05, **RIGHT)
    assert physical_column_of(own) == PhysicalColumn(0.2, 0.05, 32, 24, 1.62)
    assert own.aspect_ratio == pytest.approx(4.0, rel=1e-12)


def test_a_csv_in_metres_from_elsewhere_records_its_column(tmp_path):
    """A lab's CSV in metres (no line of skgranular's) read with h0 recorded no physical
    column: to_physical() and the friction angles' calibration refused it, and
    fit_recipe(calibrate="auto") skipped the calibration in silence.  It records the
    column of h0, the width (the first profile's wet extent, or the caller's) and the
    angles it was scaled with."""
    from skgranular.forecasting.calibration import with_friction_angles
    from skgranular.io import load_profiles

    column = PhysicalColumn(0.1, 0.1, 35.0, 18.0)
    p = simulate_collapse(column=column, dx=0.02, output_interval=0.05).to_physical()
    rows = [
        f"{t:.6f},{x:.6f},{h:.6f}"
        for t, hs in zip(p.t, p.h, strict=True)
        for x, h in zip(p.x, hs, strict=True)
    ]
    path = tmp_path / "lab.csv"
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    angles = {"internal_friction_angle": 35.0, "basal_friction_angle": 18.0}
    back = load_profiles(path, h0=0.1, **angles)
    read = physical_column_of(back)
    assert (read.height, read.internal_friction_angle, read.basal_friction_angle, read.g) == (
        0.1, 35.0, 18.0, 9.81
    )  # fmt: skip
    # the first profile's wet extent, as back.column_width: up to a bin or so wider
    assert read.width == pytest.approx(0.1, abs=1.5 * float(p.x[1] - p.x[0]))
    assert read.column_width == pytest.approx(back.column_width, rel=1e-12)
    assert back.aspect_ratio == pytest.approx(read.aspect_ratio, rel=1e-12)
    np.testing.assert_allclose(back.to_physical().h, back.h * 0.1)
    with_friction_angles(back, 30.0, 15.0)  # its units can change: it can be calibrated
    given = load_profiles(path, h0=0.1, column_width=0.1, **angles)
    assert physical_column_of(given) == column
    assert physical_column_of(load_profiles(path)) is None  # scaled data: no metres


def test_fit_refuses_a_csv_in_metres_without_h0(moon_csv, tmp_path, capsys):
    from skgranular.cli import main

    argv = ["fit", "--trajectories", str(moon_csv), "--output", str(tmp_path / "m.joblib")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "moon.csv" in err[0] and "seconds and metres" in err[0]


def test_fit_reads_a_csv_in_metres_with_its_angles_and_gravity(moon_csv, tmp_path):
    from skgranular.cli import main

    argv = ["fit", "--trajectories", str(moon_csv), "--h0", "0.2", "--friction", "32", "24",
            "--gravity", "1.62", "--dx", "0.04", "--dt", "0.1", "--n-centers", "100",
            "--output", str(tmp_path / "m.joblib"), "--quiet"]  # fmt: skip
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse: unrecognized arguments
        code = exc.code
    assert code == 0


def test_earth_pressure_coefficient_keeps_its_precision_near_90_degrees():
    from skgranular import earth_pressure_coefficient

    for phi in (89.999, 89.9999, 89.99999):
        p, d = math.radians(phi), math.radians(22.0)
        r = math.sqrt(1 - math.cos(p) ** 2 / math.cos(d) ** 2)
        exact = 2 / (math.cos(d) ** 2 * (1 + r)) - 1
        assert earth_pressure_coefficient(phi, 22.0) == pytest.approx(exact, rel=1e-9)


def test_a_trajectory_in_metres_given_for_scaled_ones_names_its_scaled_attribute():
    """fit_recipe (and every function taking trajectories) refused a PhysicalTrajectory
    without saying that the scaled trajectory it holds is what they take."""
    from skgranular import fit_recipe

    runs = [simulate_collapse(column=SAND, dx=0.02, output_interval=0.05)]
    metres = runs[0].to_physical()
    with pytest.raises(TypeError, match=r"trajectories\[1\] .* PhysicalTrajectory; its .scaled"):
        fit_recipe([runs[0], metres, runs[0]])
