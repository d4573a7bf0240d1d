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
    column; tiny: the wide column's grid would not fit in memory."""
    if not (math.isfinite(a) and a > 0):
        match = "aspect_ratio must be a positive finite number"
    elif a > 3.2:
        match = "too coarse to resolve a column"
    elif a < 1e-4:
        match = r"grid is too large.*aspect_ratio="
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
    from skgranular.io import load_profiles
    from skgranular.trajectory import MAX_GRID_VALUES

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
