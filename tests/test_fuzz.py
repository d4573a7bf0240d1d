"""Bad input, fuzzed: every public entry point answers with a clear ValueError or
TypeError naming the argument, and the solver's invariants hold on random columns."""

import math
import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from skgranular import (  # noqa: E402
    CollapseForecaster,
    CollapseTrajectory,
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    simulate_collapse,
)

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(a=any_float)
def test_simulate_rejects_bad_aspect_ratios_by_name(a):
    """Zero, negative, NaN or inf: named; huge: the grid is too coarse for the narrow
    column; tiny: the wide column's grid would not fit in memory, or its width overflows."""
    if not (math.isfinite(a) and a > 0):
        match = "aspect_ratio must be a positive finite number"
    elif a > 3.2:
        match = "too coarse to resolve a column"
    elif a < 1e-4:  # too wide for memory, or (below ~1e-308) for floating point
        match = r"grid is too large.*aspect_ratio=|aspect_ratio=.* maps to inf in eq. 3"
    else:
        return  # a valid column: the invariant test below runs such ones
    with pytest.raises(ValueError, match=match):
        simulate_collapse(a, dx=0.02)


@given(
    a=st.floats(min_value=0.25, max_value=2.5),
    dx=st.sampled_from([0.0125, 0.02]),
)
def test_solver_invariants_on_random_columns(a, dx):
    """Mass to round-off, h >= 0, and a deposit at rest with |h_x| <= 1."""
    try:
        traj = simulate_collapse(a, dx=dx, output_interval=0.05)
    except ValueError as exc:
        assert "too coarse" in str(exc)
        return
    mass = traj.mass()
    assert np.max(np.abs(mass - mass[0])) / mass[0] < 1e-12
    assert traj.h.min() >= 0.0
    assert traj.t_rest is not None and not traj.u[-1].any()
    assert np.abs(np.diff(traj.h[-1])).max() <= dx * (1 + 1e-12)


@given(name=st.sampled_from(["dx", "output_interval", "t_end", "cfl", "max_time"]), v=any_float)
def test_simulate_rejects_bad_numbers_by_name(name, v):
    if math.isfinite(v) and v > 0 and not (name == "cfl" and v > 0.5):
        return
    with pytest.raises(ValueError, match=name):
        simulate_collapse(column_width=0.5, **{name: v})


@given(
    shape=st.tuples(st.integers(0, 4), st.integers(0, 6)),
    poison=st.sampled_from([np.nan, np.inf, -1.0, None]),
)
def test_trajectory_rejects_bad_arrays(shape, poison):
    n_t, n_x = shape
    t = np.arange(max(n_t, 1), dtype=float)
    x = (np.arange(max(n_x, 2)) + 0.5) * 0.1
    h = np.ones(shape)
    if poison is not None and h.size:
        h.flat[0] = poison
    valid = n_t >= 1 and n_x >= 2 and poison is None
    if valid:
        CollapseTrajectory(t=t[:n_t], x=x[:n_x], h=h, u=np.zeros(shape), column_width=0.1)
    else:
        with pytest.raises(ValueError, match=r"\b(t|x|h)\b"):
            CollapseTrajectory(t=t[:n_t], x=x[:n_x], h=h, u=np.zeros(shape), column_width=0.1)


@pytest.mark.parametrize(
    ("name", "value", "error", "match"),
    [
        ("column_width", "0.1", TypeError, "column_width must be a real number, got str '0.1'"),
        ("column_width", True, TypeError, "column_width must be a real number, got bool True"),
        (
            "column_width",
            None,
            ValueError,
            "column_width must be a positive finite number, got None",
        ),
        (
            "aspect_ratio",
            -1.0,
            ValueError,
            "aspect_ratio must be a positive finite number, got -1.0",
        ),
        (
            "aspect_ratio",
            math.nan,
            ValueError,
            "aspect_ratio must be a positive finite number, got nan",
        ),
        ("aspect_ratio", "x", TypeError, "aspect_ratio must be a real number, got str 'x'"),
        ("t_rest", True, TypeError, "t_rest must be a real number, got bool True"),
        ("t_rest", "x", TypeError, "t_rest must be a real number, got str 'x'"),
    ],
)
def test_trajectory_names_bad_scalars(name, value, error, match):
    """A negative or NaN aspect ratio was kept (and labelled forecasts), True became 1 and
    strings raised errors naming no argument."""
    arrays = {"t": [0.0, 1.0], "x": [0.05, 0.15, 0.25], "h": np.ones((2, 3)), "u": np.zeros((2, 3))}
    kwargs = {**arrays, "column_width": 0.1, name: value}
    with pytest.raises(error, match=match):
        CollapseTrajectory(**kwargs)


@given(
    cls=st.sampled_from([EulerianStencilTransformer, LagrangianStencilTransformer]),
    dx=any_float,
    dt=any_float,
)
def test_frameworks_reject_dx_and_dt_that_do_not_fit(small_collapses, cls, dx, dt):
    traj = small_collapses[0]
    try:
        X, y, g = cls(dx=dx, dt=dt).collect(traj)
    except ValueError as exc:
        assert "dx" in str(exc) or "dt" in str(exc)
        return
    assert math.isfinite(dx) and math.isfinite(dt) and dx > 0 and dt > 0
    assert np.all(np.isfinite(X)) and np.all(np.isfinite(y)) and X.shape[0] == y.shape[0]


def test_trajectories_of_different_lengths_and_grids_collect_together(small_collapses):
    coarse = simulate_collapse(column_width=0.6, dx=0.02, output_interval=0.02)
    trajs = [*small_collapses, coarse]
    assert len({t.n_times for t in trajs}) == 3 and len({t.dx for t in trajs}) == 2
    X, y, groups = EulerianStencilTransformer(dx=0.02, dt=0.02).collect(trajs)
    assert set(groups) == {0, 1, 2} and np.all(np.isfinite(X))
    with pytest.raises(ValueError, match="dx=0.01 is finer than the trajectory's grid"):
        EulerianStencilTransformer(dx=0.01, dt=0.02).collect(trajs)


@given(
    poison=st.sampled_from([np.nan, np.inf, -np.inf]),
    n=st.integers(2, 30),
    d=st.integers(1, 6),
)
def test_regressor_rejects_non_finite_input(poison, n, d):
    X = np.random.default_rng(0).uniform(size=(n, d))
    y = X.sum(axis=1)
    X[0, 0] = poison
    with pytest.raises(ValueError, match="Input X contains"):
        MultiquadricRBFRegressor().fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = MultiquadricRBFRegressor(n_centers=5).fit(np.nan_to_num(X, posinf=1, neginf=0), y)
    with pytest.raises(ValueError, match="Input X contains"):
        model.predict(X)


def test_regressor_rejects_wrong_shapes_and_dtypes():
    with pytest.raises(ValueError, match="Expected 2D array"):
        MultiquadricRBFRegressor().fit(np.ones(5), np.ones(5))
    with pytest.raises(ValueError, match="could not convert|dtype"):
        MultiquadricRBFRegressor().fit(np.array([["a", "b"], ["c", "d"]]), [1.0, 2.0])
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        MultiquadricRBFRegressor().fit(np.ones((5, 2)), np.ones(4))
    with pytest.raises(ValueError, match="0 sample"):
        MultiquadricRBFRegressor().fit(np.ones((0, 2)), np.ones(0))


junk = st.one_of(
    any_float,
    st.integers(-5, 5),
    st.text(max_size=3),
    st.none(),
    st.booleans(),
    st.lists(st.floats(0.1, 2.0), max_size=2),
)


@given(items=st.lists(junk, max_size=4))
def test_forecaster_rejects_bad_configurations_by_name(items):
    def valid(v):
        return (
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        )

    if items and all(valid(v) for v in items):
        return
    with pytest.raises((ValueError, TypeError), match=r"X"):
        CollapseForecaster(t_end=0.1).fit(items)


# -- readers and the command line, end to end (issue 11) ---------------------------------

_CSV = "t,x,h,u\n" + "".join(
    f"{t},{0.05 + 0.1 * i:.2f},{max(0.0, 1 - 0.1 * i - t):.3f},{t * i / 10}\n"
    for t in (0.0, 0.1, 0.2)
    for i in range(10)
)


@given(
    suffix=st.sampled_from([".csv", ".npz"]),
    content=st.one_of(
        st.binary(max_size=200),
        st.text(max_size=200).map(lambda s: s.encode("utf-8")),
        st.integers(0, len(_CSV)).map(lambda n: _CSV[:n].encode()),
    ),
)
def test_readers_answer_any_bytes_with_a_value_error_naming_the_file(
    tmp_path_factory, suffix, content
):
    from skgranular.io import load_profiles

    path = tmp_path_factory.mktemp("f") / f"data{suffix}"
    path.write_bytes(content)
    try:
        load_profiles(path)
    except ValueError as exc:
        assert "data" + suffix in str(exc) and "\n" not in str(exc)


@given(
    edits=st.lists(
        st.tuples(st.integers(0, len(_CSV) - 1), st.sampled_from(list(",\n-.e0189#xnaif \ufeff"))),
        min_size=1,
        max_size=4,
    ),
    delete=st.booleans(),
)
def test_a_mutated_csv_loads_validly_or_is_refused_in_one_line(tmp_path_factory, edits, delete):
    """Characters replaced or removed anywhere: either a valid trajectory (finite, on a
    grid within the cap) or a one-line ValueError naming the file, never another error."""
    from skgranular.trajectory import MAX_GRID_VALUES

    from skgranular.io import load_profiles

    text = list(_CSV)
    for pos, char in sorted(edits, reverse=True):
        if delete:
            del text[pos]
        else:
            text[pos] = char
    path = tmp_path_factory.mktemp("m") / "mut.csv"
    path.write_text("".join(text), encoding="utf-8")
    try:
        traj = load_profiles(path)
    except ValueError as exc:
        assert "mut.csv" in str(exc) and "\n" not in str(exc)
        return
    assert traj.h.size <= MAX_GRID_VALUES and np.all(np.isfinite(traj.h))
    assert np.all(np.isfinite(traj.u))


@given(content=st.binary(max_size=64), command=st.sampled_from(["fit", "forecast"]))
def test_the_cli_exits_2_in_one_line_on_any_bad_input_file(tmp_path_factory, content, command):
    import contextlib
    import io

    from skgranular.cli import main

    folder = tmp_path_factory.mktemp("c")
    path = folder / ("in.csv" if command == "fit" else "in.joblib")
    path.write_bytes(content)
    if command == "fit":
        argv = ["fit", "--trajectories", str(path), "--output", str(folder / "m.joblib")]
    else:
        argv = ["forecast", "--model", str(path), "--aspect-ratio", "1.0"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(argv) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and path.name in lines[0]


# -- adversarial pass, second round: the classes again, with other inputs ----------------

from skgranular import PhysicalColumn  # noqa: E402
from skgranular.cli import main  # noqa: E402
from skgranular.io import load_profiles  # noqa: E402


def _one_line_exit_2(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for needle in needles:
        assert needle in err[0], err[0]
    return err[0]


@pytest.fixture(scope="module")
def saved_collapse(tmp_path_factory):
    traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.1)
    path = tmp_path_factory.mktemp("saved") / "saved.npz"
    traj.save(path)
    return traj, path


def _edited_meta(tmp_path, path, edit):
    import json

    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["meta"] = np.array(edit(json.loads(str(arrays["meta"]))))
    out = tmp_path / "edited.npz"
    np.savez(out, **arrays)
    return out


def test_metadata_nested_too_deeply_is_a_value_error_not_a_recursion_error(
    tmp_path, saved_collapse
):
    import json

    def deep(meta):
        return json.dumps(meta)[:-1] + ', "deep": ' + "[" * 100_000 + "]" * 100_000 + "}"

    path = _edited_meta(tmp_path, saved_collapse[1], deep)
    for load in (CollapseTrajectory.load, load_profiles):
        with pytest.raises(ValueError, match="edited.npz.*nested too deeply"):
            load(path)


@pytest.mark.parametrize("t_rest", [-5.0, 1e9, 1e12, 2.5])
def test_a_rest_time_outside_the_stored_times_is_refused(tmp_path, saved_collapse, t_rest):
    """A file with t_rest = 1e9 loaded fine; a forecaster fitted on it asked for a
    rollout to t = 1e9 (a 29.8 TiB MemoryError at predict)."""
    traj, path = saved_collapse

    def edit(meta):
        import json

        return json.dumps({**meta, "t_rest": t_rest})

    edited = _edited_meta(tmp_path, path, edit)
    with pytest.raises(ValueError, match=rf"edited.npz.*t_rest={t_rest!r} is outside the stored"):
        CollapseTrajectory.load(edited)
    with pytest.raises(ValueError, match="t_rest"):
        CollapseTrajectory(traj.t, traj.x, traj.h, traj.u, traj.column_width, t_rest=t_rest)
    CollapseTrajectory(traj.t, traj.x, traj.h, traj.u, traj.column_width, t_rest=traj.t[-1])


_READER_NUMBERS = ["column_width", "dx", "h0", "internal_friction_angle",
                   "basal_friction_angle", "g"]  # fmt: skip


@given(
    name=st.sampled_from(_READER_NUMBERS),
    value=st.sampled_from([True, False, np.bool_(True), "0.2", "32", b"1", [0.2], {}, 1j]),
    suffix=st.sampled_from([".csv", ".npz"]),
)
def test_reader_options_that_are_not_numbers_are_refused_by_name(
    tmp_path_factory, name, value, suffix
):
    """h0=True read metres as if h0 were 1, column_width="0.1" was converted, and a
    string h0 or angle was a TypeError naming nothing."""
    folder = tmp_path_factory.mktemp("opt")
    path = folder / f"p{suffix}"
    if suffix == ".csv":
        path.write_text(_CSV)
    else:
        np.savez(path, t=np.array([0.0, 0.1]), x=np.array([0.05, 0.15, 0.25]),
                 h=np.array([[1.0, 1.0, 0.0], [1.0, 0.5, 0.2]]))  # fmt: skip
    with pytest.raises(TypeError, match=rf"^{name} must be a real number, got"):
        load_profiles(path, **{name: value})


def test_a_column_width_beyond_the_data_is_refused(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text(_CSV)
    assert load_profiles(path, column_width=0.5).column_width == 0.5
    with pytest.raises(ValueError, match=r"p.csv.*column_width=1000000.0 is beyond the data's"):
        load_profiles(path, column_width=1e6)
    with pytest.raises(ValueError, match=r"column_width=1000000.0, L = .* beyond the data's"):
        load_profiles(path, column_width=1e6, h0=1.0)


def _variant(text, ending, separator):
    return text.replace(",", separator).replace("\n", ending)


@given(
    ending=st.sampled_from(["\n", "\r\n", "\r"]),
    separator=st.sampled_from([",", " ,", ", ", "\t,\t", ",\u00a0"]),
    bom=st.booleans(),
)
def test_line_ends_and_blanks_do_not_change_what_is_read(tmp_path_factory, ending, separator, bom):
    """Old Mac CR-only line ends were one long header line ('names the column(s) 0.0,
    ... more than once'); CRLF, blanks around commas and a leading BOM were fine."""
    folder = tmp_path_factory.mktemp("v")
    plain = folder / "plain.csv"
    plain.write_text(_CSV, encoding="utf-8")
    path = folder / "variant.csv"
    text = ("\ufeff" if bom else "") + _variant(_CSV, ending, separator)
    path.write_bytes(text.encode())
    a, b = load_profiles(plain), load_profiles(path)
    np.testing.assert_array_equal(a.h, b.h)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.t, b.t)


def test_a_huge_header_is_read_in_linear_time(tmp_path):
    """A 3.3 MB CSV with 50,000 extra header columns took minutes (names.count in a
    loop); now it is read in a fraction of a second."""
    import time

    n = 50_000
    head, body = _CSV.split("\n", 1)
    extra = "," + ",".join("0" for _ in range(n))
    path = tmp_path / "wide.csv"
    path.write_text(
        head + "," + ",".join(f"c{i}" for i in range(n)) + "\n"
        + "".join(line + extra + "\n" for line in body.splitlines())
    )  # fmt: skip
    start = time.perf_counter()
    traj = load_profiles(path)
    assert time.perf_counter() - start < 10.0
    assert traj.h.shape == load_profiles(_plain(tmp_path)).h.shape


def _plain(tmp_path):
    path = tmp_path / "plain.csv"
    path.write_text(_CSV)
    return path


def test_a_search_fold_whose_fit_raised_counts_as_failed():
    """GridSearchCV's default error_score=nan gives NaN in every column, the
    failed_rollouts one too, which counted as 'never failed': refit_working chose the
    candidate that could not even be fitted, without a word."""
    from skgranular.search import FailedSearchWarning, failed_folds, refit_working

    results = {
        "mean_test_rmse": np.array([np.nan, -500.0]),
        "split0_test_rmse": np.array([np.nan, -1000.0]),
        "split1_test_rmse": np.array([np.nan, -0.1]),
        "split0_test_failed_rollouts": np.array([np.nan, 1.0]),
        "split1_test_failed_rollouts": np.array([np.nan, 0.0]),
    }
    assert failed_folds(results).tolist() == [2, 1]
    with pytest.warns(FailedSearchWarning, match="fewest folds"):
        assert refit_working(results) == 1


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda v: simulate_collapse(v, dx=0.02), "aspect_ratio"),
        (lambda v: simulate_collapse(column_width=8.0, dx=v), "dx"),
        (lambda v: simulate_collapse(column_width=0.5, dx=0.02, t_end=v), "t_end"),
        (lambda v: CollapseForecaster(mass_tolerance=v).fit([1.0]), "mass_tolerance"),
        (lambda v: CollapseForecaster(extrapolation_share=v).fit([1.0]), "extrapolation_share"),
        (lambda v: CollapseForecaster(t_end=v).fit([1.0]), "t_end"),
        (
            lambda v: MultiquadricRBFRegressor(n_centers=v).fit(np.ones((4, 2)), np.ones(4)),
            "n_centers",
        ),  # fmt: skip
        (lambda v: EulerianStencilTransformer(dx=v, dt=0.01).fit(None), "dx"),
        (lambda v: PhysicalColumn.from_scaled(v, height=0.1), "column_width"),
    ],
)
@pytest.mark.parametrize("value", [True, np.bool_(True)])
def test_a_bool_is_not_a_number_anywhere(call, name, value):
    """True was taken as 1: simulate_collapse(True) simulated A = 1, n_centers=True fitted
    one centre, extrapolation_share=True checked nothing."""
    with pytest.raises(TypeError, match=rf"{name} must be .*bool"):
        call(value)


# -- defects outside this pass's files (cli.py, forecaster.py): expected to fail -------


@pytest.fixture(scope="module")
def row_mode_model(tmp_path_factory):
    import joblib
    from skgranular.forecaster import rbf_pipeline

    pipe = rbf_pipeline(dx=0.04, dt=0.02, n_centers=50, epsilon=30, alpha=1e-2)
    X, y, _ = pipe[0].collect(simulate_collapse(1.0, dx=0.02, output_interval=0.02))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        forecaster = CollapseForecaster(pipe).fit(X, y)
    path = tmp_path_factory.mktemp("rows") / "rows.joblib"
    joblib.dump(forecaster, path)
    return forecaster, path


@pytest.mark.parametrize(
    "column", [["--aspect-ratio", "1"], ["--height", "0.2", "--width", "0.1"]]
)  # fmt: skip
def test_forecast_refuses_a_model_fitted_on_site_rows(row_mode_model, capsys, column):
    _, path = row_mode_model
    _one_line_exit_2(capsys, ["forecast", "--model", str(path), *column], "rows.joblib", "rows")


def test_a_row_mode_forecaster_refuses_configurations(row_mode_model):
    forecaster, _ = row_mode_model
    with pytest.raises((TypeError, ValueError), match="row mode|site rows"):
        forecaster.predict([PhysicalColumn(0.2, 0.1)])


def test_forecast_refuses_to_write_over_its_own_model(tmp_path, capsys):
    import joblib
    from skgranular.forecaster import rbf_pipeline

    pipe = rbf_pipeline(dx=0.04, dt=0.02, n_centers=100, epsilon=30, alpha=1e-2)
    model = tmp_path / "model.npz"  # joblib writes any name; .npz passes --output's check
    joblib.dump(CollapseForecaster(pipe, solver_dx=0.02).fit([1.0]), model)
    before = model.read_bytes()
    argv = ["forecast", "--model", str(model), "--aspect-ratio", "1", "--on-failure", "flag"]
    status = main([*argv, "--output", str(model), "--force", "--quiet"])
    capsys.readouterr()
    assert model.read_bytes() == before and status == 2
