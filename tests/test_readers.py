"""Strict readers: what load_profiles, CollapseTrajectory.load and the command line's
model loading accept, and the one-line errors, naming the file, for everything else.

Each class of issue 11's readers part has its examples and their neighbours here:
silently wrong results (incomplete profiles, repeated keys, repeated columns, unsorted
positions, values that are not finite or overflow later, grids beyond the cap), options
ignored for trajectory files, malformed files, and the version records of trajectory
and model files.
"""

import os
import pickle
import tracemalloc
import warnings
import zipfile

import joblib
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from skgranular.trajectory import (  # noqa: E402
    MAX_ABS_VALUE,
    MAX_GRID_VALUES,
    TRAJECTORY_FORMAT,
)

from skgranular import (  # noqa: E402
    CollapseForecaster,
    CollapseTrajectory,
    __version__,
    simulate_collapse,  # noqa: E402
)
from skgranular import cli as cli_module  # noqa: E402
from skgranular.cli import main  # noqa: E402
from skgranular.io import load_profiles, save_profiles  # noqa: E402

T = (0.0, 0.1, 0.2)
X = tuple(round(0.05 + 0.1 * i, 10) for i in range(10))


def height(t, x):
    return max(0.0, 1.0 - x * (1.0 - t)) if x < 0.5 + t else 0.0


def rows(with_u=True):
    """A complete long-format table: every time at every position."""
    return [(t, x, height(t, x), *((t * x,) if with_u else ())) for t in T for x in X]


def csv_text(table, header=None):
    width = len(table[0]) if table else 4
    header = header or "t,x,h,u"[: 2 * width - 1]
    return header + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in table)


def write(tmp_path, name, content):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def small():
    return simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)


@pytest.fixture
def trajectory_file(tmp_path, small):
    path = tmp_path / "traj.npz"
    small.save(path)
    return path


def one_line_error(capsys, argv, name):
    """Run the CLI; it must exit 2 with one line on stderr naming the file."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert name in err[0], err[0]
    return err[0]


# -- 1. silently wrong results --------------------------------------------------------


def test_the_reference_table_loads(tmp_path):
    traj = load_profiles(write(tmp_path, "ok.csv", csv_text(rows())))
    assert traj.h.shape == (3, 9) and traj.settings["velocity"] == "measured"


@given(
    n_time=st.integers(1, 2),
    drop=st.sets(st.integers(0, len(X) - 1), min_size=1, max_size=len(X) - 1),
)
def test_a_time_with_fewer_positions_is_an_error_not_padded(tmp_path_factory, n_time, drop):
    """Rows lost from a later time (at its end: the issue's mass 0.6 -> 0.34, or in its
    middle) are refused, never padded with h = 0 or interpolated over."""
    table = [r for r in rows() if not (r[0] == T[n_time] and X.index(r[1]) in drop)]
    path = write(tmp_path_factory.mktemp("c"), "short.csv", csv_text(table))
    with pytest.raises(ValueError, match=rf"profile at t={T[n_time]!r} lacks {len(drop)} of"):
        load_profiles(path)


def test_a_first_profile_shorter_than_the_later_ones_is_an_error(tmp_path):
    table = [r for r in rows() if not (r[0] == 0.0 and r[1] > 0.6)]
    with pytest.raises(ValueError, match=r"t=0.0 lacks 4 of the 10 positions"):
        load_profiles(write(tmp_path, "first.csv", csv_text(table)))


def test_profiles_that_do_not_span_the_grid_are_refused(tmp_path):
    """Profiles at positions of their own (not subsets) must still reach the grid's
    last cell centre and start within a cell of the wall."""
    table = [(0.0, x, 1.0) for x in (0.1, 0.3, 0.5, 0.7, 0.9)]
    table += [(0.1, x, 0.5) for x in (0.15, 0.35, 0.55)]
    with pytest.raises(ValueError, match=r"t=0.1 ends at x=0.55, short of the others"):
        load_profiles(write(tmp_path, "span.csv", csv_text(table, "t,x,h")))
    table = [(0.0, x, 1.0) for x in (0.1, 0.3, 0.5, 0.7, 0.9)]
    table += [(0.1, x, 0.5) for x in (0.55, 0.75, 0.95)]
    with pytest.raises(ValueError, match=r"t=0.1 starts at x=0.55.*from the wall"):
        load_profiles(write(tmp_path, "wall.csv", csv_text(table, "t,x,h")))


@given(
    index=st.integers(0, 3 * len(X) - 1),
    column=st.sampled_from([2, 3, None]),
    delta=st.sampled_from([1e-3, 0.5]),
)
def test_repeated_t_x_rows_are_an_error_and_say_whether_they_agree(
    tmp_path_factory, index, column, delta
):
    table = rows()
    extra = list(table[index])
    if column is not None:
        extra[column] += delta
    table = [*table, tuple(extra)]
    path = write(tmp_path_factory.mktemp("d"), "dup.csv", csv_text(table))
    line = index + 2
    if column is None:
        match = rf"lines {line} and {len(table) + 1} repeat the sample.*exact duplicates"
    else:
        name = "hu"[column - 2]
        match = rf"lines {line} and {len(table) + 1} give two samples.*values \({name}="
    with pytest.raises(ValueError, match=match):
        load_profiles(path)


@pytest.mark.parametrize("header", ["t,x,h,x", "t,x,h,h", "t,t,x,h", "T,x,h,t", "t,x,h,U,u"])
def test_a_column_named_twice_is_an_error(tmp_path, header):
    n = header.count(",") + 1
    content = header + "\n" + "".join(",".join(["0.1"] * n) + "\n" for _ in range(4))
    with pytest.raises(ValueError, match=r"names the column\(s\) .* more than once"):
        load_profiles(write(tmp_path, "head.csv", content))


@given(perm=st.permutations(range(3 * len(X))))
def test_rows_in_any_order_give_the_same_trajectory(tmp_path_factory, perm):
    table = rows()
    folder = tmp_path_factory.mktemp("p")
    ref = load_profiles(write(folder, "a.csv", csv_text(table)))
    back = load_profiles(write(folder, "b.csv", csv_text([table[i] for i in perm])))
    np.testing.assert_array_equal(back.h, ref.h)
    np.testing.assert_array_equal(back.u, ref.u)


@given(perm_x=st.permutations(range(len(X))), perm_t=st.permutations(range(3)))
def test_npz_positions_and_times_in_any_order_are_sorted(tmp_path_factory, perm_x, perm_t):
    """Reversed x is sorted, not "a single position"; so are shuffled x and t."""
    t, x = np.array(T), np.array(X)
    h = np.array([[height(a, b) for b in X] for a in T])
    folder = tmp_path_factory.mktemp("n")
    np.savez(folder / "a.npz", t=t, x=x, h=h)
    np.savez(folder / "b.npz", t=t[list(perm_t)], x=x[list(perm_x)], h=h[np.ix_(perm_t, perm_x)])
    ref, back = load_profiles(folder / "a.npz"), load_profiles(folder / "b.npz")
    np.testing.assert_array_equal(back.h, ref.h)
    np.testing.assert_array_equal(back.t, ref.t)


def test_reversed_x_in_an_npz_loads(tmp_path):
    x = np.array(X[::-1])
    np.savez(tmp_path / "rev.npz", t=T, x=x, h=[[height(a, b) for b in x] for a in T])
    assert load_profiles(tmp_path / "rev.npz").h.shape == (3, 9)


@pytest.mark.parametrize(
    ("name", "arrays", "match"),
    [
        ("t", {"t": [0.0, 0.1, 0.1]}, r"t holds the time 0.1 twice \(t\[1\] and t\[2\]\)"),
        ("x", {"x": [0.1, 0.3, 0.1]}, r"x holds the position 0.1 twice \(x\[0\] and x\[2\]\)"),
    ],
)
def test_repeated_times_or_positions_in_an_npz_are_named(tmp_path, name, arrays, match):
    """Duplicate times are not "u must be finite"."""
    base = {"t": [0.0, 0.1, 0.2], "x": [0.1, 0.3, 0.5]}
    base.update(arrays)
    np.savez(tmp_path / "d.npz", h=np.ones((3, 3)), **base)
    with pytest.raises(ValueError, match=match):
        load_profiles(tmp_path / "d.npz")


@given(
    column=st.integers(0, 3),
    row=st.integers(0, 3 * len(X) - 1),
    value=st.sampled_from(["nan", "NaN", "inf", "-inf", "1e308", "1e309", "-1e13", "1.5e12"]),
)
def test_values_not_finite_or_beyond_the_limit_are_named_by_line(
    tmp_path_factory, column, row, value
):
    lines = csv_text(rows()).splitlines()
    fields = lines[row + 1].split(",")
    fields[column] = value
    lines[row + 1] = ",".join(fields)
    path = write(tmp_path_factory.mktemp("v"), "bad.csv", "\n".join(lines) + "\n")
    name = "txhu"[column]
    finite = value not in ("nan", "NaN", "inf", "-inf", "1e309")
    why = "beyond the limit" if finite else "values must be finite"
    with pytest.raises(ValueError, match=rf"line {row + 2}, {name} is .*{why}"):
        load_profiles(path)


def test_values_that_overflow_in_the_scaling_are_refused(tmp_path):
    path = write(tmp_path, "ok.csv", csv_text(rows()))
    with pytest.raises(ValueError, match=r"scaled with h0=1e-300.*beyond the limit"):
        load_profiles(path, h0=1e-300)


@pytest.mark.parametrize(
    ("nbytes_spacing", "given"), [(1e-7, None), (1e-9, None), (1e-12, None), (None, 1e-8)]
)
def test_the_grid_a_small_file_implies_is_refused_before_allocating(
    tmp_path, nbytes_spacing, given
):
    """The issue's 48-byte CSV with one spacing of 1e-7 allocated 1.1 GB; 1e-9 asked
    for 7 TiB.  Both are refused from the spacings, with next to no memory."""
    s = nbytes_spacing if nbytes_spacing is not None else 0.1
    content = f"t,x,h\n0,0,1\n0,{s!r},1\n0,1,0\n1,0,1\n1,{s!r},1\n1,1,0\n"
    path = write(tmp_path, "tiny.csv", content)
    assert len(content) <= 50
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"beyond the limit of 5e\+06.*pass a coarser dx"):
            load_profiles(path, dx=given)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6


@given(exponent=st.floats(-12.0, -1.0), n_times=st.integers(2, 5))
def test_the_grid_is_within_the_cap_or_refused(tmp_path_factory, exponent, n_times):
    spacing = 10.0**exponent
    content = "t,x,h\n" + "".join(f"{n},0,1\n{n},{spacing!r},1\n{n},1,0\n" for n in range(n_times))
    path = write(tmp_path_factory.mktemp("g"), "g.csv", content)
    if n_times / spacing > MAX_GRID_VALUES * 1.0001:
        with pytest.raises(ValueError, match="pass a coarser dx"):
            load_profiles(path)
    elif n_times / spacing < MAX_GRID_VALUES / 10:
        assert load_profiles(path).h.size <= MAX_GRID_VALUES


def test_limits_are_as_documented():
    assert MAX_GRID_VALUES == 5_000_000 and MAX_ABS_VALUE == 1e12


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda a: a["h"].__setitem__((1, 1), np.nan), r"h\[1, 1\] is nan"),
        (lambda a: a["h"].__setitem__((1, 1), 1e308), r"h\[1, 1\] is 1e\+308, beyond"),
        (lambda a: a["u"].__setitem__((0, 2), -np.inf), r"u\[0, 2\] is -inf"),
        (lambda a: a.__setitem__("x", a["x"][::-1].copy()), "x must be uniformly spaced and inc"),
        (lambda a: a.__setitem__("t", np.zeros_like(a["t"])), "t must be finite and strictly inc"),
        (lambda a: a.pop("u"), r"lacks the arrays \['u'\]"),
        (lambda a: a.__setitem__("extra", np.ones(2)), r"unexpected arrays \['extra'\]"),
        (lambda a: a.__setitem__("material_x", a["material_x"][:-1]), "material_x must have"),
        (lambda a: a.__setitem__("h", a["h"].astype(complex)), "dtype complex128"),
    ],
)
def test_trajectory_load_checks_what_it_reads(tmp_path, small, change, match):
    with np.load(_saved(tmp_path, small)) as data:
        arrays = {k: data[k].copy() for k in data.files}
    change(arrays)
    path = tmp_path / "edited.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=match) as info:
        CollapseTrajectory.load(path)
    assert "edited.npz" in str(info.value)
    with pytest.raises(ValueError, match=match):
        load_profiles(path)


def _saved(tmp_path, traj):
    path = tmp_path / "saved.npz"
    if not path.exists():
        traj.save(path)
    return path


# -- 2. options a trajectory file would ignore ----------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"h0": 0.1}, r"h0=0.1 is for dimensional profiles.*without h0"),
        ({"dx": 0.01}, r"dx=0.01 differs from the 0.02 of.*without dx"),
        ({"column_width": 0.4}, r"column_width=0.4 differs from the 0.5 of"),
        ({"internal_friction_angle": 30.0}, r"internal_friction_angle=30.0 is for scaling"),
        ({"basal_friction_angle": 10.0}, r"basal_friction_angle=10.0 is for scaling"),
        ({"g": 1.0}, r"g=1.0 is for scaling"),
    ],
)
def test_options_for_a_trajectory_file_are_applied_or_refused(trajectory_file, kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        load_profiles(trajectory_file, **kwargs)
    assert "traj.npz" in str(info.value)


def test_options_that_repeat_the_trajectory_file_are_accepted(trajectory_file, small):
    back = load_profiles(trajectory_file, dx=small.dx, column_width=small.column_width)
    np.testing.assert_array_equal(back.h, small.h)


def test_fit_refuses_h0_for_a_trajectory_file(trajectory_file, tmp_path, capsys):
    argv = ["fit", "--trajectories", str(trajectory_file), "--h0", "0.1"]
    line = one_line_error(capsys, [*argv, "--output", str(tmp_path / "m.joblib")], "traj.npz")
    assert "--h0" in line and "--trajectories" in line
    assert not (tmp_path / "m.joblib").exists()


# -- 3. malformed files ---------------------------------------------------------------


def test_a_byte_order_mark_is_not_an_error(tmp_path):
    text = csv_text(rows())
    plain = load_profiles(write(tmp_path, "plain.csv", text))
    bom = load_profiles(write(tmp_path, "bom.csv", b"\xef\xbb\xbf" + text.encode()))
    np.testing.assert_array_equal(bom.h, plain.h)
    crlf = load_profiles(write(tmp_path, "crlf.csv", text.replace("\n", "\r\n").encode()))
    np.testing.assert_array_equal(crlf.h, plain.h)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "is empty"),
        (b"\n\n  \n", "is empty"),
        (b"t,x,h\n\xff\xfe0,1,2\n", r"not UTF-8 text: byte 0xff on line 2"),
        ("t,x,h\n0,0.1,caf\u00e9\n".encode("latin-1"), r"not UTF-8 text: byte 0xe9 on line 2"),
        (b"PK\x03\x04\x00\x00binary", "header must name columns t, x and h"),
        (b"t,x,h\n0,0.1,abc\n", r"line 2, column h: 'abc' is not a number"),
        (b"t,x,h\n0,,1\n", r"line 2, column x: '' is not a number"),
        (b"t,x,h\n0,0.1,1\n0,0.2\n", r"line 3 has 2 values, the header names 3"),
        (b"t,x,h\n# only comments\n", "holds no rows of data"),
    ],
)
def test_malformed_csv_files_get_one_line_errors(tmp_path, capsys, content, match):
    path = write(tmp_path, "bad.csv", content)
    with pytest.raises(ValueError, match=match) as info:
        load_profiles(path)
    assert "bad.csv" in str(info.value) and "\n" not in str(info.value)
    argv = ["fit", "--trajectories", str(path), "--output", str(tmp_path / "m.joblib")]
    one_line_error(capsys, argv, "bad.csv")


def _npz_bytes(tmp_path, **arrays):
    path = tmp_path / "src.npz"
    np.savez(path, **arrays)
    return path.read_bytes()


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda d: b"", r"is empty \(0 bytes\)"),
        (lambda d: b"hello, not a zip", "not a zip archive"),
        (lambda d: d[: len(d) // 2], "not a zip archive"),
        (lambda d: d[:-1], "not a zip archive|damaged or truncated"),
        (lambda d: d[:30] + bytes(b ^ 0xFF for b in d[30:60]) + d[60:], "damaged or truncated|npy"),
        (lambda d: b"\x93NUMPY\x01\x00", "single .npy array"),
    ],
)
def test_malformed_npz_files_get_one_line_errors(tmp_path, small, capsys, make, match):
    good = (_saved(tmp_path, small)).read_bytes()
    path = write(tmp_path, "bad.npz", make(good))
    for load in (load_profiles, CollapseTrajectory.load):
        with pytest.raises(ValueError, match=match) as info:
            load(path)
        assert "bad.npz" in str(info.value) and "\n" not in str(info.value)
    argv = ["fit", "--trajectories", str(path), "--output", str(tmp_path / "m.joblib")]
    one_line_error(capsys, argv, "bad.npz")


@given(cut=st.integers(0, 10_000), flip=st.integers(-1, 10_000))
def test_any_truncated_or_damaged_trajectory_file_is_a_value_error(
    tmp_path_factory, small, cut, flip
):
    folder = tmp_path_factory.mktemp("z")
    data = bytearray(_saved(folder, small).read_bytes())
    data = data[: min(cut * 40, len(data))] if cut < 9_000 else data
    if 0 <= flip < len(data):
        data[flip] ^= 0x5A
    path = write(folder, "cut.npz", bytes(data))
    for load in (load_profiles, CollapseTrajectory.load):
        try:
            load(path)
        except ValueError as exc:
            assert "cut.npz" in str(exc) and "\n" not in str(exc)


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"t": [0.0, 1.0], "x": [0.1, 0.2]}, r"needs arrays t, x and h, it has \['t', 'x'\]"),
        ({"t": np.array([0, 1], dtype=object), "x": [0.1], "h": [[1]]}, "pickled Python obj"),
        ({"t": ["a", "b"], "x": [0.1, 0.2], "h": np.ones((2, 2))}, "t holds <U1 values"),
        ({"t": [0.0, 1.0], "x": [0.1, 0.2], "h": np.ones((2, 3))}, r"h must have shape"),
        ({"t": [[0.0, 1.0]], "x": [0.1, 0.2], "h": np.ones((2, 2))}, r"t must be 1-D"),
        ({"meta": "{", "t": [0.0]}, "metadata is not valid JSON"),
        ({"meta": '{"format": "other"}'}, "not a skgranular trajectory file"),
    ],
)
def test_npz_with_missing_or_wrong_arrays(tmp_path, arrays, match):
    path = tmp_path / "a.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=match) as info:
        load_profiles(path)
    assert "a.npz" in str(info.value)


def test_an_array_beyond_the_cap_is_refused_from_its_header(tmp_path):
    """A compressed .npz of 3e7 zeros is small on disk; it is refused unread."""
    path = tmp_path / "bomb.npz"
    np.savez_compressed(path, t=[0.0, 1.0], x=[0.1, 0.2], h=np.zeros((2, 15_000_000), np.uint8))
    assert path.stat().st_size < 200_000
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"array 'h' has shape \(2, 15000000\)"):
            load_profiles(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6


def test_readers_never_unpickle(tmp_path):
    """A trajectory file whose metadata is a pickle is refused without running it."""
    path = tmp_path / "evil.npz"
    np.savez(path, meta=np.array([object()], dtype=object), t=[0.0])
    with pytest.raises(ValueError, match="pickled Python objects"):
        CollapseTrajectory.load(path)


# -- model files ----------------------------------------------------------------------


def _model_path(tmp_path, obj, name="m.joblib"):
    path = tmp_path / name
    joblib.dump(obj, path)
    return path


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda p: p.write_text("not a model\n"), "is not a model file written by"),
        (lambda p: p.write_bytes(b""), r"is empty \(0 bytes\)"),
        (lambda p: joblib.dump({"h": [1.0]}, p), "holds a builtins.dict, not a CollapseForecaster"),
        (lambda p: p.write_bytes(pickle.dumps([1, 2])[:-3]), "is not a model file"),
        (lambda p: p.write_bytes(b"\x80\x04\x95garbage"), "is not a model file"),
        (lambda p: p.write_bytes(pickle.dumps(np.ones(3))), "holds a numpy.ndarray"),
        (lambda p: p.mkdir(), "is not a file"),
        (lambda p: None, "does not exist"),
    ],
)
def test_forecast_refuses_files_that_are_not_models(tmp_path, capsys, make, match):
    path = tmp_path / "model.joblib"
    make(path)
    line = one_line_error(
        capsys, ["forecast", "--model", str(path), "--aspect-ratio", "1.0"], "model.joblib"
    )
    assert match.replace("\\", "") in line or __import__("re").search(match, line), line


def _record(forecaster, fmt, version):
    forecaster._skgranular_model_file = {"format_version": fmt, "skgranular_version": version}
    return forecaster


def test_a_model_of_a_newer_format_is_an_error(tmp_path, capsys):
    path = _model_path(tmp_path, _record(CollapseForecaster(), 99, "9.0"))
    line = one_line_error(capsys, ["forecast", "--model", str(path), "--aspect-ratio", "1"], "m.")
    assert "written by skgranular 9.0 in model format 99" in line and __version__ in line


def test_a_model_of_an_older_skgranular_warns_naming_both_versions(tmp_path):
    path = _model_path(tmp_path, _record(CollapseForecaster(), 1, "0.0.1"))
    with pytest.warns(UserWarning, match=rf"skgranular 0.0.1, this is skgranular {__version__}"):
        model = cli_module._load_model(str(path))
    assert isinstance(model, CollapseForecaster)
    same = _model_path(tmp_path, _record(CollapseForecaster(), 1, __version__), "same.joblib")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cli_module._load_model(str(same))
        cli_module._load_model(str(_model_path(tmp_path, CollapseForecaster(), "bare.joblib")))


def test_fit_records_the_version_and_format(tmp_path):
    model = tmp_path / "m.joblib"
    argv = ["fit", "--aspect-ratios", "0.5", "--dx", "0.04", "--dt", "0.02", "--n-centers"]
    argv += ["50", "--epsilon", "100", "--solver-dx", "0.02", "--output", str(model), "--quiet"]
    assert main(argv) == 0
    import json

    with np.load(model) as archive:  # the npz model format: its record is JSON
        record = json.loads(str(archive["skgranular_model"]))
    assert record["format_version"] == cli_module.MODEL_FORMAT
    assert record["skgranular_version"] == __version__


# -- 4. trajectory files record what wrote them ---------------------------------------


def test_trajectory_files_record_version_and_format(trajectory_file):
    import json

    with np.load(trajectory_file) as data:
        meta = json.loads(str(data["meta"]))
    assert meta["version"] == TRAJECTORY_FORMAT and meta["skgranular_version"] == __version__


def test_a_trajectory_of_a_newer_format_is_an_error(tmp_path, trajectory_file):
    import json

    with np.load(trajectory_file) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta.update(version=TRAJECTORY_FORMAT + 1, skgranular_version="9.9")
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "new.npz", **arrays)
    match = rf"written by skgranular 9.9 in trajectory format {TRAJECTORY_FORMAT + 1}"
    with pytest.raises(ValueError, match=match):
        CollapseTrajectory.load(tmp_path / "new.npz")
    meta.update(version=1)
    del meta["column_width"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **arrays)
    with pytest.raises(ValueError, match=r"metadata lacks \['column_width'\]"):
        CollapseTrajectory.load(tmp_path / "old.npz")


def test_every_loader_says_model_files_are_pickles_that_run_code():
    for doc in (CollapseTrajectory.load.__doc__, load_profiles.__doc__):
        assert "pickles" in doc and "runs the code" in " ".join(doc.split())
    help_text = " ".join(
        cli_module._parser()._subparsers._group_actions[0].choices["forecast"].format_help().split()
    )
    assert "pickle" in help_text and "runs the code" in help_text


# -- the command line maps what readers raise -----------------------------------------


@pytest.mark.parametrize(
    "exc",
    [
        zipfile.BadZipFile("File is not a zip file"),
        EOFError("No data left in file"),
        pickle.UnpicklingError("invalid load key, 'x'."),
        KeyError("h"),
        UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"),
        ValueError("two\nlines"),
    ],
)
def test_the_cli_exits_2_on_reader_errors(tmp_path, capsys, monkeypatch, exc):
    import skgranular.io

    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(skgranular.io, "load_profiles", broken)
    argv = ["fit", "--trajectories", "x.csv", "--output", str(tmp_path / "m.joblib")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skgranular fit: error:")


def test_csv_round_trip_still_exact(tmp_path, small):
    path = tmp_path / "c.csv"
    save_profiles(small, path)
    back = load_profiles(path, dx=small.dx)
    np.testing.assert_array_equal(back.t, small.t)
    assert os.path.getsize(path) > 0
