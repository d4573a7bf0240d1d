"""Errors that are one line naming the argument or the file (issue 23 E)."""

import json

import numpy as np
import pytest

from skgranular import (
    EulerianStencilTransformer,
    load_dem_collapses,
    load_model,
    simulate_collapse,
    simulate_flow,
)
from skgranular._version import __version__
from skgranular.cli import main
from skgranular.forecasting.persistence import MODEL_FORMAT, RECORD_NAME
from skgranular.io import load_profiles, save_profiles
from skgranular.io.dem_benchmark import load_dem_benchmark


def one_line(info, *names):
    message = str(info.value)
    assert "\n" not in message, message
    for name in names:
        assert name in message, message
    return message


# -- the solver's step and output interval -------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cfl": 5e-324}, r"^cfl=5e-324 and dx=0.02 need infinitely many \(cfl \* dx underflows"),
        ({"cfl": 1e-300}, r"^cfl=1e-300 and dx=0.02 need about 2e\+302 time steps"),
        ({"output_interval": 5e-324}, r"^output_interval=5e-324 asks for infinitely many outputs"),
        ({"output_interval": 1e-7}, r"^output_interval=1e-07 asks for 2.5e\+07 outputs to t=2.5"),
        ({"output_interval": 1e-8, "t_end": 1.0}, r"asks for 1e\+08 outputs to t=1, more than"),
    ],
)
def test_a_vanishing_step_or_output_interval_is_a_value_error_naming_it(kwargs, match):
    """They raised ZeroDivisionError and OverflowError."""
    with pytest.raises(ValueError, match=match) as info:
        simulate_collapse(column_width=0.5, dx=0.02, **kwargs)
    one_line(info)
    h0 = np.where(np.arange(40) < 10, 1.0, 0.0)
    named = match.split(" need")[0].split(" asks")[0]  # the argument and its value
    with pytest.raises(ValueError, match=named or "asks for 1e") as info:
        simulate_flow(h0, dx=0.02, **{"t_end": 2.0, **kwargs})
    one_line(info)


def test_an_output_interval_within_the_limit_still_runs():
    traj = simulate_collapse(column_width=0.5, dx=0.02, t_end=0.1, output_interval=1e-3)
    assert traj.n_times == 101 and traj.t[-1] == pytest.approx(0.1)


# -- load_profiles' g -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def csv_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("g") / "c.csv"
    save_profiles(simulate_collapse(column_width=0.3, dx=0.03, output_interval=0.5), path)
    return path


@pytest.mark.parametrize("g", [0, 0.0, -9.81, float("inf"), float("nan")])
def test_load_profiles_refuses_a_gravity_that_is_not_positive_and_finite(csv_file, g):
    """g=0 was accepted for a scaled file (where it is not used) and reached the scaling
    of a dimensional one."""
    for kwargs in ({}, {"h0": 0.1}):
        with pytest.raises(ValueError, match=rf"^g must be positive and finite, got {g!r}\.$"):
            load_profiles(csv_file, g=g, **kwargs)
    assert load_profiles(csv_file, g=1.62).column_width == 0.3  # the neighbour: any g > 0


# -- booleans where integers are expected ---------------------------------------------------


def write_record(path, tree, **header):
    record = {"format": "skgranular model", "format_version": MODEL_FORMAT}
    record.update({"skgranular_version": __version__, "model": tree, **header})
    np.savez(path, **{RECORD_NAME: np.array(json.dumps(record))})
    return path


@pytest.mark.parametrize("fmt", [True, False, 0, -1, "1", 1.0, None])
def test_a_model_record_whose_format_version_is_not_a_format_number_is_refused(tmp_path, fmt):
    path = write_record(tmp_path / "m.npz", {"__tuple__": [1, 2]}, format_version=fmt)
    with pytest.raises(ValueError, match=r"format_version is .*, not a format number") as info:
        load_model(path)
    assert repr(fmt) in one_line(info, "m.npz")
    ok = write_record(tmp_path / "ok.npz", {"__tuple__": [1, 2]}, format_version=MODEL_FORMAT)
    assert load_model(ok) == (1, 2)


@pytest.mark.parametrize(
    "code, value", [("<i8", True), ("<u4", False), ("<f8", True), ("|b1", 1), ("|b1", 0.0)]
)
def test_a_model_record_scalar_of_the_wrong_kind_is_refused(tmp_path, code, value):
    """An integer scalar of True was read as 1, a bool scalar of 1 as True."""
    path = write_record(tmp_path / "s.npz", {"__scalar__": code, "value": value})
    with pytest.raises(ValueError, match=rf"holds a {code} scalar of {value!r}") as info:
        load_model(path)
    one_line(info, "s.npz")
    for code, value, kind in (
        ("<i8", 3, np.int64),
        ("|b1", True, np.bool_),
        ("<f8", 2, np.float64),
    ):
        back = load_model(write_record(tmp_path / "ok.npz", {"__scalar__": code, "value": value}))
        assert type(back) is kind and back == value


@pytest.mark.parametrize("flag", [True, np.True_, False])
def test_the_dem_loaders_refuse_a_bool_for_an_aspect_ratio(flag):
    """load_dem_collapses([True]) loaded the column of aspect ratio 1."""
    for load in (load_dem_collapses, load_dem_benchmark):
        with pytest.raises(ValueError, match=r"^aspect_ratios\[1\] must be a number, got bool"):
            load(aspect_ratios=[0.5, flag])


# -- degenerate CSVs: errors that name the file ----------------------------------------------


def write_csv(path, times, height):
    x = (np.arange(10) + 0.5) * 0.1
    rows = [f"{t!r},{float(xx)!r},{float(height(t, xx))!r}" for t in times for xx in x]
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    return path


def test_a_csv_dry_at_the_frameworks_depth_is_named_by_its_file(tmp_path, capsys):
    path = write_csv(tmp_path / "thin.csv", [0.0, 0.1, 0.2], lambda t, x: 1e-4 * (x < 0.3))
    traj = load_profiles(path)
    stencil = EulerianStencilTransformer(dx=0.1, dt=0.1)
    with pytest.raises(ValueError, match=r"every site is dry .*\(from '.*thin.csv'\)") as info:
        stencil.collect([traj])
    one_line(info)
    argv = ["fit", "--trajectories", str(path), "--dx", "0.1", "--dt", "0.1", "--n-centers",
            "10", "--output", str(tmp_path / "m.npz"), "--quiet"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # the error is one line; before it, the warning that the file does not start 1 high
    assert "thin.csv" in err[-1] and "every site is dry" in err[-1]
    assert len(err) == 2 and err[0].startswith("skgranular fit: warning:") and "--h0" in err[0]


def test_a_csv_with_negative_times_is_refused_naming_the_file(tmp_path):
    """It loaded, and a forecast from it failed with 't must be finite and strictly
    increasing', naming nothing."""
    path = write_csv(tmp_path / "neg.csv", [-0.2, -0.1, 0.0], lambda t, x: 1.0 * (x < 0.3 + t))
    with pytest.raises(ValueError, match=r"first time is t=-0.2, before the release") as info:
        load_profiles(path)
    one_line(info, "neg.csv")
    ok = write_csv(tmp_path / "late.csv", [0.0, 0.1], lambda t, x: 1.0 * (x < 0.3 + t))
    assert load_profiles(ok).t[0] == 0.0  # the neighbour: from t = 0 on


def test_a_csv_with_a_tiny_time_step_is_refused_naming_the_file(tmp_path):
    """The velocity estimated from the change of mass over 1e-14 reached 1e+13,
    and loaded; the fit then failed naming no file."""
    path = write_csv(tmp_path / "tiny.csv", [0.0, 1e-14], lambda t, x: 1.0 * (x < 0.3 + 1e13 * t))
    with pytest.raises(ValueError, match=r"velocity estimated .* reaches 1e\+13, beyond") as info:
        load_profiles(path)
    one_line(info, "tiny.csv", "t=0.0 and t=1e-14 are too close")
    short = write_csv(tmp_path / "short.csv", [0.0, 1e-3], lambda t, x: 1.0 * (x < 0.3 + t))
    traj = load_profiles(short)
    with pytest.raises(ValueError, match=r"^trajectories\[0\] \(from '.*short.csv'\): dt=0.1 is "):
        EulerianStencilTransformer(dx=0.1, dt=0.1).collect([traj])
