"""A ``memory=`` cache is checked before it is trusted: an entry that cannot be read, or
that holds another run than the one asked for, is recomputed and replaced with a one-line
warning naming the entry; a run of the same settings is used as it is.  ``memory`` must
be a folder, a joblib.Memory or None."""

import dataclasses
import pickle
import warnings
from pathlib import Path

import joblib
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.pipeline import make_pipeline

from skgranular import (
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    PhysicalColumn,
    simulate_collapse,
)
from skgranular.forecasting.configurations import (
    CACHE_KEYED_SETTINGS,
    cached_run_mismatch,
    check_memory,
    solve_configurations,
)

DX, INTERVAL = 0.02, 0.1
REQUEST = {"aspect_ratio": 1.0, "dx": DX, "output_interval": INTERVAL}


@pytest.fixture(scope="module")
def run():
    return simulate_collapse(**REQUEST)


def solve(cache, configs=(1.0,), **kwargs):
    """The runs of ``configs`` through the cache, and the warnings they gave."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runs = solve_configurations(
            list(configs), dx=DX, output_interval=INTERVAL, memory=cache, **kwargs
        )
    return runs, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def entry_of(cache: Path) -> Path:
    [output] = cache.glob("**/simulate_collapse/*/output.pkl")
    return output


def same_run(a, b):
    np.testing.assert_array_equal(a.h, b.h)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.t, b.t)
    assert a.aspect_ratio == b.aspect_ratio and a.column_width == b.column_width


@pytest.mark.parametrize(
    "content",
    [b"garbage", b"", pickle.dumps(12)[:5], b"\x80\x04K\x0c."],
    ids=["text", "empty", "truncated pickle", "a pickled int"],
)
def test_an_unreadable_or_foreign_entry_is_recomputed_in_one_line(tmp_path, run, capfd, content):
    solve(tmp_path)
    entry = entry_of(tmp_path)
    entry.write_bytes(content)
    capfd.readouterr()
    [again], said = solve(tmp_path)
    same_run(again, run)
    printed = capfd.readouterr()
    assert "Traceback" not in printed.err + printed.out  # joblib's 20 lines are gone
    [message] = said
    assert str(entry.parent) in message and "\n" not in message
    assert "recomputed and the entry replaced" in message
    # the entry was replaced: the next call reads it, silently
    [third], said = solve(tmp_path)
    assert said == [] and entry.read_bytes() != content
    same_run(third, run)


@pytest.mark.parametrize(
    ("other", "named"),
    [
        ({"aspect_ratio": 2.0, "dx": 0.02}, "aspect_ratio=2, not 1"),
        ({"aspect_ratio": 1.0, "dx": 0.01}, "dx=0.01, not 0.02"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "output_interval": 0.05}, "output_interval=0.05"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "t_end": 1.0}, "t_end=1, not None"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "cfl": 0.3}, "cfl=0.3, not 0.45"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "n_material_points": 11}, "n_material_points=11"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "engine": "numpy"}, "engine='numpy'"),
        ({"aspect_ratio": 1.0, "dx": 0.02, "basal_friction_angle": 20.0}, "basal_friction_angle"),
    ],
)
def test_an_entry_holding_another_run_is_not_used(tmp_path, run, other, named):
    solve(tmp_path)
    entry = entry_of(tmp_path)
    joblib.dump(simulate_collapse(**{"output_interval": INTERVAL, **other}), entry)
    [again], said = solve(tmp_path)
    same_run(again, run)
    [message] = said
    assert str(entry.parent) in message and named in message
    assert solve(tmp_path)[1] == []  # replaced by the run asked for


def test_an_entry_of_the_same_settings_is_used_as_it_is(tmp_path, run):
    # settings the call does not key on (the wall time) do not matter: the cache is read
    solve(tmp_path)
    entry = entry_of(tmp_path)
    marked = dataclasses.replace(run, settings={**run.settings, "wall_time": -1.0})
    joblib.dump(marked, entry)
    [again], said = solve(tmp_path)
    assert said == [] and again.settings["wall_time"] == -1.0


def test_a_physical_column_entry_is_checked_by_its_column(tmp_path):
    column = PhysicalColumn(height=0.2, width=0.2)
    [first], _ = solve(tmp_path, [column])
    # the same scaled run of another column: the same aspect ratio, another height
    joblib.dump(simulate_collapse(column=PhysicalColumn(0.4, 0.4), dx=DX, output_interval=0.1),
                entry_of(tmp_path))  # fmt: skip
    [again], said = solve(tmp_path, [column])
    [message] = said
    assert "physical_column" in message
    assert again.settings["physical_column"] == column.to_dict()
    same_run(again, first)


def test_a_forged_grid_or_initial_column_is_not_used(tmp_path, run):
    solve(tmp_path)
    entry = entry_of(tmp_path)
    shifted = dataclasses.replace(run, x=run.x + 0.5 * DX)
    joblib.dump(shifted, entry)
    assert "its grid has cells" in solve(tmp_path)[1][0]
    fuller = dataclasses.replace(run, h=run.h * 1.01)
    joblib.dump(fuller, entry)
    assert "its initial column holds" in solve(tmp_path)[1][0]


def test_warnings_of_worker_processes_reach_the_caller(tmp_path, run):
    # the entry written by a worker too: a process that has used the solver's cache
    # elsewhere writes no func_code.py into a new folder (joblib keeps the code's hash in
    # memory), and a worker finding none takes the cache for stale and recomputes, silently
    solve(tmp_path, n_jobs=2)
    entry_of(tmp_path).write_bytes(b"garbage")
    [again], said = solve(tmp_path, n_jobs=2)
    [message] = said
    assert "cannot be read" in message and str(entry_of(tmp_path).parent) in message
    same_run(again, run)


def test_a_forecaster_fits_the_same_map_from_a_swapped_cache(tmp_path):
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        MultiquadricRBFRegressor(epsilon=30, n_centers=200, alpha=1e-2, random_state=0),
    )
    fresh = CollapseForecaster(clone(pipe), solver_dx=DX).fit([1.0])
    cached = CollapseForecaster(clone(pipe), solver_dx=DX, memory=tmp_path)
    cached.fit([1.0])
    joblib.dump(simulate_collapse(2.0, dx=DX, output_interval=0.02), entry_of(tmp_path))
    with pytest.warns(UserWarning, match="is not the run asked for"):
        cached.fit([1.0])
    np.testing.assert_array_equal(cached.pipeline_[-1].dual_coef_, fresh.pipeline_[-1].dual_coef_)


@given(
    key=st.sampled_from(["dx", "output_interval", "cfl", "max_time", "internal_friction_angle"]),
    change=st.floats(1e-10, 0.5) | st.floats(-0.5, -1e-10),
)
def test_any_change_of_a_keyed_number_is_named(run, key, change):
    forged = {**run.settings, key: run.settings[key] * (1 + change)}
    assert f"it records {key}=" in cached_run_mismatch(
        dataclasses.replace(run, settings=forged), REQUEST
    )


@given(ratio=st.floats(0.2, 5.0).filter(lambda a: abs(a - 1.0) > 1e-9))
def test_any_other_aspect_ratio_is_named(run, ratio):
    assert "aspect_ratio" in cached_run_mismatch(run, {**REQUEST, "aspect_ratio": ratio})


def test_every_keyed_setting_is_checked_and_round_off_is_not_a_change(run):
    assert cached_run_mismatch(run, REQUEST) is None
    for key in CACHE_KEYED_SETTINGS:
        forged = {k: v for k, v in run.settings.items() if k != key}
        assert key in cached_run_mismatch(dataclasses.replace(run, settings=forged), REQUEST)
    # the same numbers to round-off are the same run
    near = {**run.settings, "dx": run.settings["dx"] * (1 + 1e-15)}
    assert cached_run_mismatch(dataclasses.replace(run, settings=near), REQUEST) is None
    assert "not a CollapseTrajectory" in cached_run_mismatch({"h": run.h}, REQUEST)
    assert "friction=False, not True" in cached_run_mismatch(
        dataclasses.replace(run, settings={**run.settings, "friction": False}), REQUEST
    )


@pytest.mark.parametrize("memory", [123, 1.5, True, ["cache"], b"cache", object()])
def test_memory_that_is_not_a_folder_or_a_memory_is_named_at_fit(memory):
    forecaster = CollapseForecaster(memory=memory)  # __init__ stores it, clone copies it
    assert forecaster.memory is memory and type(clone(forecaster).memory) is type(memory)
    with pytest.raises(TypeError, match=r"^memory must be None, a folder path or a joblib") as e:
        forecaster.fit([1.0])
    assert repr(memory) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(TypeError, match="memory must be"):
        solve_configurations([1.0], dx=DX, output_interval=INTERVAL, memory=memory)


def test_an_empty_folder_name_is_refused_and_folders_and_memories_pass(tmp_path):
    with pytest.raises(ValueError, match=r"memory must name a folder, got ''"):
        CollapseForecaster(memory="").fit([1.0])
    for memory in (None, str(tmp_path), tmp_path, joblib.Memory(tmp_path, verbose=0)):
        assert check_memory(memory) is memory
