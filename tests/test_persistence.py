"""Model files: the npz format gives back the model it was given, runs no code of the
file, refuses what it cannot hold; pickles only on request; old model files still load."""

import gzip
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import joblib
import numpy as np
import pytest
from sklearn.linear_model import Ridge
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseEnsemble,
    CollapseForecaster,
    MultiquadricRBFRegressor,
    PhysicalColumn,
    __version__,
    load_model,
    save_model,
)
from skgranular.cli import main
from skgranular.forecasting.forecaster import _ADDED_PARAMETERS, rbf_pipeline
from skgranular.forecasting.persistence import MODEL_FORMAT, RECORD_NAME, is_pickle

DATA = Path(__file__).parent / "data"
#: Written by skgranular 0.1 (the flat layout) with
#: ``skgranular fit --aspect-ratios 0.5 1.0 --dx 0.05 --dt 0.025 --n-centers 30
#: --solver-dx 0.05 --output model_skgranular_0_1.joblib.gz``.
OLD_MODEL = DATA / "model_skgranular_0_1.joblib.gz"
OLD_FIT = ["fit", "--aspect-ratios", "0.5", "1.0", "--dx", "0.05", "--dt", "0.025"]
OLD_FIT += ["--n-centers", "30", "--solver-dx", "0.05", "--quiet"]
# the defaults of fit when the old file was written (the paper's pipeline), given in full
OLD_FIT += ["--framework", "eulerian", "--radius", "1", "--epsilon", "10", "--alpha", "1e-4"]
OLD_FIT += ["--centers", "random"]


def small(framework="eulerian", **kwargs):
    pipe = rbf_pipeline(framework, dx=0.05, dt=0.025, epsilon=10, n_centers=50, alpha=1e-4)
    return CollapseForecaster(pipe, t_end=0.5, **kwargs)


@pytest.fixture(scope="module")
def fitted():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {fw: small(fw).fit([0.5, 1.0]) for fw in ("eulerian", "lagrangian", "conservative")}


def forecast(model, configs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the small models extrapolate, and say so
        return model.predict(configs)


@pytest.mark.parametrize("framework", ["eulerian", "lagrangian", "conservative"])
def test_npz_round_trip_forecasts_the_same_bits(fitted, framework, tmp_path):
    model = fitted[framework]
    save_model(model, tmp_path / "m.npz")
    back = load_model(tmp_path / "m.npz")
    assert (
        type(back) is CollapseForecaster and back.get_params().keys() == model.get_params().keys()
    )
    column = PhysicalColumn(height=0.2, width=0.25)
    for a, b in zip(forecast(model, [0.75, column]), forecast(back, [0.75, column]), strict=True):
        np.testing.assert_array_equal(a.h, b.h)
        np.testing.assert_array_equal(a.u, b.u)
        assert a.settings == b.settings
    regressor, again = model.pipeline_[-1], back.pipeline_[-1]
    for name, value in vars(regressor).items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, getattr(again, name), err_msg=name)
    assert back.n_training_rows_ == model.n_training_rows_


def test_npz_holds_an_ensemble_and_a_plain_scikit_learn_pipeline(fitted, tmp_path):
    ensemble = CollapseEnsemble(fitted["eulerian"], n_members=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ensemble.fit([0.5, 1.0])
    save_model(ensemble, tmp_path / "e.npz")
    [a], [b] = forecast(ensemble, [0.75]), forecast(load_model(tmp_path / "e.npz"), [0.75])
    np.testing.assert_array_equal(a.mean, b.mean)
    X = np.random.default_rng(0).normal(size=(40, 3))
    pipe = make_pipeline(StandardScaler(), Ridge(alpha=0.5)).fit(X, X @ [1.0, 2.0, 3.0])
    save_model(pipe, tmp_path / "p.npz")
    np.testing.assert_array_equal(load_model(tmp_path / "p.npz").predict(X), pipe.predict(X))


def test_npz_gives_back_numpy_scalars_and_containers_as_they_were(tmp_path):
    X = np.random.default_rng(0).normal(size=(40, 3))
    model = Ridge().fit(X, X.sum(axis=1))
    model.extra_ = {
        "f32 nan": np.float32("nan"),
        "f16 inf": np.float16("-inf"),
        "f64": np.float64(1.5),
        "i64": np.int64(-3),
        "u8": np.uint8(200),
        "bool": np.bool_(True),
        "str": np.str_("s"),
        "nan": float("nan"),
        (1, 2.5): [1, (2, [3.0])],
        7: None,
    }
    save_model(model, tmp_path / "m.npz")
    back = load_model(tmp_path / "m.npz").extra_
    assert list(back) == list(model.extra_)
    for key, value in model.extra_.items():
        assert type(back[key]) is type(value) and repr(back[key]) == repr(value), key


def test_npz_writes_an_array_held_in_several_places_once(tmp_path):
    """The members of an average share their training data: one copy in the file, and
    the places that held one array hold one array again; equal arrays that are not the
    same object stay two."""
    import zipfile

    X = np.random.default_rng(0).normal(size=(40, 3))
    model = Ridge().fit(X, X.sum(axis=1))
    shared, twin = np.arange(1000.0), np.arange(1000.0)
    model.extra_ = [shared, shared, twin]
    save_model(model, tmp_path / "m.npz")
    with zipfile.ZipFile(tmp_path / "m.npz") as archive:
        arrays = [n for n in archive.namelist() if n.endswith(".npy")]
    plain = Ridge().fit(X, X.sum(axis=1))
    save_model(plain, tmp_path / "plain.npz")
    with zipfile.ZipFile(tmp_path / "plain.npz") as archive:
        assert len(arrays) == len([n for n in archive.namelist() if n.endswith(".npy")]) + 2
    a, b, c = load_model(tmp_path / "m.npz").extra_
    assert a is b and c is not a
    np.testing.assert_array_equal(c, twin)


def test_npz_holds_a_random_state_given_as_a_numpy_random_state(tmp_path):
    X = np.random.default_rng(0).normal(size=(60, 3))
    model = MultiquadricRBFRegressor(n_centers=20, random_state=np.random.RandomState(3))
    model.fit(X, X.sum(axis=1))
    save_model(model, tmp_path / "m.npz")
    back = load_model(tmp_path / "m.npz")
    assert type(back.random_state) is np.random.RandomState
    np.testing.assert_array_equal(back.predict(X), model.predict(X))
    # the generator goes on where the saved one stood: a refit draws the same centres
    np.testing.assert_array_equal(
        back.fit(X, X.sum(axis=1)).predict(X), model.fit(X, X.sum(axis=1)).predict(X)
    )


def test_npz_writes_a_memory_folder_but_does_not_restore_it(tmp_path):
    # the folder is written as it is (a Path), and loads as None with a note: a cache
    # holds pickles, and a file that runs no code must not choose where they are read from
    model = small(memory=tmp_path / "cache")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.fit([0.5, 1.0])
    save_model(model, tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as archive:
        assert str(tmp_path / "cache") in str(archive[RECORD_NAME])
    with pytest.warns(UserWarning, match=r"sets memory=.*cache.* on its CollapseForecaster") as w:
        back = load_model(tmp_path / "m.npz")
    [note] = [str(x.message) for x in w if "memory" in str(x.message)]
    assert "m.npz" in note and "not restored" in note and "\n" not in note
    assert back.memory is None and model.memory == tmp_path / "cache"
    np.testing.assert_array_equal(forecast(back, [0.75])[0].h, forecast(model, [0.75])[0].h)
    # a pickle runs the code it holds anyway: it keeps its folder
    save_model(model, tmp_path / "m.pkl", format="pickle")
    assert load_model(tmp_path / "m.pkl", allow_pickle=True).memory == tmp_path / "cache"


def set_memory(tree, folder):
    """The record with every estimator's ``memory`` set to ``folder``; how many were set."""
    count = 0
    if isinstance(tree, dict):
        if "__object__" in tree and "memory" in tree["state"]:
            tree["state"]["memory"] = folder
            count += 1
        count += sum(set_memory(v, folder) for v in tree.values())
    elif isinstance(tree, list):
        count += sum(set_memory(v, folder) for v in tree)
    return count


@pytest.mark.parametrize("which", ["forecaster", "ensemble"])
def test_a_crafted_memory_folder_anywhere_in_a_model_is_dropped_with_one_note(fitted, tmp_path,
                                                                              which):  # fmt: skip
    model = fitted["eulerian"]
    if which == "ensemble":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = CollapseEnsemble(small(), n_members=2, random_state=0).fit([0.5, 1.0])
    save_model(model, tmp_path / "m.npz")
    arrays = dict(np.load(tmp_path / "m.npz", allow_pickle=False))
    record = json.loads(str(arrays[RECORD_NAME]))
    # the forecaster's own and its pipelines' (sklearn's Pipeline caches its fits there)
    count = set_memory(record["model"], str(tmp_path / "planted"))
    assert count >= 3
    arrays[RECORD_NAME] = np.array(json.dumps(record))
    np.savez(tmp_path / "crafted.npz", **arrays)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        back = load_model(tmp_path / "crafted.npz")
    [note] = [str(w.message) for w in caught if "memory" in str(w.message)]
    assert f"({count} in all)" in note and "Pipeline" in note and "planted" in note
    assert set_memory_of(back) == {None}


def set_memory_of(model):
    """Every ``memory`` parameter found in a model's estimators."""
    found, stack = set(), [model]
    while stack:
        obj = stack.pop()
        if hasattr(obj, "get_params"):
            params = obj.get_params(deep=True)
            found |= {v for k, v in params.items() if k.split("__")[-1] == "memory"}
            stack += [v for v in vars(obj).values() if hasattr(v, "get_params")]
            stack += [m for v in vars(obj).values() if isinstance(v, list) for m in v]
    return found


def test_fit_memory_caches_the_fit_and_stays_out_of_the_model_file(tmp_path, capsys):
    argv = [*OLD_FIT, "--memory", str(tmp_path / "cache"), "--output", str(tmp_path / "m.npz")]
    assert main(argv) == 0
    assert list((tmp_path / "cache").rglob("output.pkl"))  # the cache was used
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no note: the file sets no folder
        assert load_model(tmp_path / "m.npz").memory is None


def test_npz_records_format_and_versions(fitted, tmp_path):
    save_model(fitted["eulerian"], tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as archive:
        record = json.loads(str(archive[RECORD_NAME]))
    assert record["format_version"] == MODEL_FORMAT and record["skgranular_version"] == __version__
    assert {"sklearn_version", "numpy_version", "python_version"} <= set(record)


def no_guard(step):
    """A guard of the user's own: a function, which only a pickle holds."""
    return None


def write_record(path, tree, **header):
    record = {"format": "skgranular model", "format_version": MODEL_FORMAT}
    record.update({"skgranular_version": __version__, "model": tree, **header})
    np.savez(path, **{RECORD_NAME: np.array(json.dumps(record))})


@pytest.mark.parametrize(
    "cls",
    [
        "os:system",
        "builtins:eval",
        "subprocess:Popen",
        "skgranular._legacy:install",
        "sklearn.utils:check_array",
        "antigravity:geohash",
    ],
)
def test_npz_builds_no_class_outside_the_allow_list_and_imports_nothing(tmp_path, cls):
    write_record(tmp_path / "evil.npz", {"__object__": cls, "state": {}})
    with pytest.raises(ValueError, match=r"evil\.npz.*is not (one|a class) the npz model"):
        load_model(tmp_path / "evil.npz")
    assert "antigravity" not in sys.modules


@pytest.mark.parametrize(
    "cls",
    [
        "skgranular.__main__:main",  # importing it runs the command line
        "sklearn.experimental.enable_iterative_imputer:IterativeImputer",  # patches sklearn
        "sklearn.utils._testing:MinimalRegressor",
        "skgranular.experiments:ExperimentSettings",
    ],
)
def test_npz_imports_no_module_the_file_names(tmp_path, cls):
    module = cls.partition(":")[0]
    imported = module in sys.modules
    write_record(tmp_path / "evil.npz", {"__object__": cls, "state": {}})
    with pytest.raises(ValueError, match=r"evil\.npz.*is not (one|a class) the npz model"):
        load_model(tmp_path / "evil.npz")
    assert imported or module not in sys.modules


def test_npz_builds_a_scikit_learn_estimator_whose_module_is_not_yet_imported(tmp_path):
    X = np.random.default_rng(0).normal(size=(40, 3))
    pipe = make_pipeline(StandardScaler(), Ridge(alpha=0.5)).fit(X, X @ [1.0, 2.0, 3.0])
    save_model(pipe, tmp_path / "p.npz")
    code = (
        "import sys; from skgranular import load_model\n"
        "assert 'sklearn.linear_model' not in sys.modules\n"
        f"print(type(load_model({str(tmp_path / 'p.npz')!r})[-1]).__name__)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "Ridge", done.stderr


def test_npz_checks_the_trajectories_it_holds(fitted, tmp_path):
    save_model(fitted["eulerian"], tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as archive:
        arrays = dict(archive)
    record = json.loads(str(arrays[RECORD_NAME]))
    # find a trajectory's h in the record and make it negative
    state = dict(record["model"]["state"])
    trajectories = dict(state["training_trajectories_"][0]["state"])
    arrays[trajectories["h"]["__array__"]] = -arrays[trajectories["h"]["__array__"]]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=r"bad\.npz.*CollapseTrajectory"):
        load_model(tmp_path / "bad.npz")


def test_npz_refuses_what_it_cannot_hold_and_writes_nothing(fitted, tmp_path):
    model = small(extra_guards=[no_guard])
    model.__dict__.update({k: v for k, v in vars(fitted["eulerian"]).items() if k.endswith("_")})
    with pytest.raises(
        TypeError,
        match=r"model\.extra_guards\[0\] is a builtins\.function.*"
        r"format='pickle'",
    ):
        save_model(model, tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()
    save_model(model, tmp_path / "m.pkl", format="pickle")
    assert load_model(tmp_path / "m.pkl", allow_pickle=True).extra_guards[0](None) is None


@pytest.mark.parametrize("format", ["npz", "pickle"])
@pytest.mark.parametrize("what", ["none", "forecast", "forecasts", "class"])
def test_what_is_not_a_model_is_refused_naming_it_and_writes_nothing(
    fitted, tmp_path, format, what
):
    # save_model(forecaster.predict(...)) by mistake: the npz format wrote it and
    # load_model gave the forecast back as a "model"; the pickle format crashed in setattr
    [traj] = forecast(fitted["eulerian"], [0.75])
    obj = {"none": None, "forecast": traj, "forecasts": [traj], "class": CollapseForecaster}
    shown = {"none": "NoneType", "forecast": "CollapseTrajectory", "forecasts": "list"}
    with pytest.raises(
        TypeError,
        match=r"model must be an estimator.*got "
        + shown.get(what, r"CollapseForecaster \(a class"),
    ):
        save_model(obj[what], tmp_path / "m.npz", format=format)
    assert os.listdir(tmp_path) == []


def test_pickles_load_only_on_request(fitted, tmp_path):
    save_model(fitted["eulerian"], tmp_path / "m.joblib", format="pickle")
    with pytest.raises(ValueError, match=r"m\.joblib' is a pickle.*allow_pickle=True"):
        load_model(tmp_path / "m.joblib")
    back = load_model(tmp_path / "m.joblib", allow_pickle=True)
    assert not hasattr(back, "_skgranular_model_file") and not hasattr(
        fitted["eulerian"], "_skgranular_model_file"
    )
    np.testing.assert_array_equal(
        forecast(back, [0.75])[0].h, forecast(fitted["eulerian"], [0.75])[0].h
    )


@pytest.mark.parametrize("flag", ["no", "False", 0, 1, None, "yes"])
def test_allow_pickle_is_true_or_false_not_any_truthy_value(tmp_path, flag):
    # allow_pickle="no" (a config file's text) was truthy, and ran the pickle's code
    ran = tmp_path / "ran"
    path = tmp_path / "m.joblib"
    joblib.dump(RunsCode(str(ran)), path)
    with pytest.raises(TypeError, match=rf"allow_pickle must be True or False, got {flag!r}"):
        load_model(path, allow_pickle=flag)
    assert not ran.exists()


@pytest.mark.parametrize("path", [None, 3, ["m.npz"]])
def test_load_model_names_a_path_that_is_no_path(path):
    with pytest.raises(TypeError, match=r"path must be a str or path-like, got"):
        load_model(path)


class RunsCode:
    """A pickle that writes a file when it is loaded."""

    def __init__(self, mark: str):
        self.mark = mark

    def __reduce__(self):
        return (open, (self.mark, "w"))


def test_a_newer_format_is_refused_and_an_older_version_warned_of(tmp_path):
    write_record(tmp_path / "new.npz", None, format_version=MODEL_FORMAT + 1)
    with pytest.raises(ValueError, match=f"model format {MODEL_FORMAT + 1}.*upgrade skgranular"):
        load_model(tmp_path / "new.npz")
    write_record(tmp_path / "old.npz", {"__tuple__": [1, 2.5]}, skgranular_version="0.0.1")
    with pytest.warns(UserWarning, match=f"skgranular 0.0.1, this is skgranular {__version__}"):
        assert load_model(tmp_path / "old.npz") == (1, 2.5)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "is empty"),
        (b"PK\x03\x04 truncated", "is a damaged or truncated npz archive"),
        (b"\x80\x04 not a pickle", "not a model file written by skgranular"),
        (b"t,x,h\n0,0.1,1\n", "neither an npz archive nor a pickle"),
    ],
)
def test_bad_files_are_one_line_errors_naming_them(tmp_path, content, match):
    path = tmp_path / "bad model.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=match) as info:
        load_model(path, allow_pickle=True)
    assert "bad model.npz" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ValueError, match="does not exist"):
        load_model(tmp_path / "missing.npz")


def test_writes_are_refused_over_a_file_and_bad_formats_named(fitted, tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(b"old")
    with pytest.raises(FileExistsError):
        save_model(fitted["eulerian"], path)
    assert path.read_bytes() == b"old"
    save_model(fitted["eulerian"], path, overwrite=True)
    assert isinstance(load_model(path), CollapseForecaster)
    with pytest.raises(ValueError, match=r"format must be one of \('npz', 'pickle'\), got 'zip'"):
        save_model(fitted["eulerian"], tmp_path / "z.npz", format="zip")


def test_a_model_file_of_skgranular_0_1_still_loads_and_forecasts_the_same(tmp_path, capsys):
    raw = gzip.open(OLD_MODEL).read()  # its pickle names the modules of the flat layout
    assert b"skgranular.forecaster" in raw and b"skgranular.frameworks.eulerian" in raw
    old = load_model(OLD_MODEL, allow_pickle=True)
    assert type(old) is CollapseForecaster
    # the same command now writes the npz format; the two forecast the same bits
    assert main([*OLD_FIT, "--output", str(tmp_path / "now.npz")]) == 0
    now = load_model(tmp_path / "now.npz")
    np.testing.assert_array_equal(forecast(old, [0.75])[0].h, forecast(now, [0.75])[0].h)
    # and the command line forecasts from the old file as it did
    out = tmp_path / "f.npz"
    argv = ["forecast", "--model", str(OLD_MODEL), "--aspect-ratio", "0.75", "--output", str(out)]
    assert main([*argv, "--quiet"]) == 0 and os.path.exists(out)


def test_fit_writes_a_pickle_only_when_asked(tmp_path):
    assert main([*OLD_FIT, "--output", str(tmp_path / "m.joblib"), "--format", "pickle"]) == 0
    with pytest.raises(ValueError, match="is a pickle"):
        load_model(tmp_path / "m.joblib")
    assert main([*OLD_FIT, "--output", str(tmp_path / "m.npz")]) == 0
    with np.load(tmp_path / "m.npz", allow_pickle=False) as archive:
        assert RECORD_NAME in archive.files


@pytest.mark.parametrize(
    "tree",
    [
        {"__dict__": [[[1, 2], 3]]},  # a list as a dict key
        {"__array__": "a9"},  # an array the file lacks
        {"__object__": "skgranular.forecasting.forecaster:CollapseForecaster"},  # no state
        {"__what__": 1},
        [[[[0]]]] * 3 + [{"__tuple__": [{"__scalar__": "<f8"}]}],  # a scalar with no value
        {"__float__": "abc"},  # not a float
        {"__scalar__": "<f8", "value": "abc"},
        {"__scalar__": "|i1", "value": 1000},  # out of range
        {"__scalar__": "V1000000000", "value": 0},  # not a number type (1 GB of bytes)
        {"__scalar__": {"names": ["a"], "formats": ["f8"]}, "value": 1},  # a structured type
        {"__scalar__": "O", "value": 5},
        {"__dict__": [[1]]},  # a pair of one
        {"__object__": "skgranular.forecasting.forecaster:CollapseForecaster", "state": {}},
    ],
)
def test_a_tampered_record_is_a_one_line_error(tmp_path, tree):
    write_record(tmp_path / "t.npz", tree)
    with pytest.raises(ValueError, match=r"t\.npz") as info:
        load_model(tmp_path / "t.npz")
    assert "\n" not in str(info.value)


def test_a_forecaster_with_parameters_added_since_its_file_loads_as_it_was_fitted(fitted, tmp_path):
    save_model(fitted["conservative"], tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as archive:
        arrays = dict(archive)
    record = json.loads(str(arrays[RECORD_NAME]))
    # as a file written before extrapolation_share and flux_baseline existed
    del record["model"]["state"]["extrapolation_share"]
    for step in record["model"]["state"]["pipeline_"]["state"]["steps"]:
        step["__tuple__"][1]["state"].pop("flux_baseline", None)
    arrays[RECORD_NAME] = np.array(json.dumps(record))
    np.savez(tmp_path / "old.npz", **arrays)
    back = load_model(tmp_path / "old.npz")
    assert back.get_params()["extrapolation_share"] == 0.1
    assert back.pipeline_[0].flux_baseline == "none"


def test_a_record_nested_beyond_the_stack_is_an_error_not_a_crash(tmp_path):
    depth = 100_000
    text = '{"format": "skgranular model", "format_version": 2, "model": ' + "[" * depth
    text += "]" * depth + "}"
    np.savez(tmp_path / "deep.npz", **{RECORD_NAME: np.array(text)})
    with pytest.raises(ValueError, match=r"deep\.npz"):
        load_model(tmp_path / "deep.npz")


def damaged_copies(path, tmp_path):
    """Copies of the model file at ``path``, each with one attribute of one estimator or
    value of its fitted pipeline and forecaster taken out: (what was removed, copy)."""
    arrays = dict(np.load(path, allow_pickle=False))
    record = json.loads(str(arrays[RECORD_NAME]))
    model = record["model"]
    objects = [("forecaster", model), ("training_range_", model["state"]["training_range_"])]
    for k, step in enumerate(model["state"]["pipeline_"]["state"]["steps"]):
        objects.append((f"pipeline_ step {k}", step["__tuple__"][1]))
    objects.append(("pipeline_", model["state"]["pipeline_"]))
    for where, node in objects:
        for key in list(node["state"]):
            if key in ("training_trajectories_", "cond_warning") or key in _ADDED_PARAMETERS:
                continue  # not read by a forecast, or given its default (an older file's)
            value = node["state"].pop(key)
            arrays[RECORD_NAME] = np.array(json.dumps(record))
            copy = tmp_path / "damaged.npz"
            np.savez(copy, **arrays)
            node["state"][key] = value
            yield f"{where}.{key}", copy


def test_a_damaged_model_is_one_line_naming_its_file_whatever_it_lacks(fitted, tmp_path, capsys):
    """Each parameter and fitted attribute of the forecaster, its pipeline and its steps
    taken out in turn: ``forecast`` refuses the file in one line naming it (exit 2), or,
    for what a forecast does not need (scores of the fit, counts), forecasts the same."""
    from skgranular.io import load_profiles

    save_model(fitted["eulerian"], tmp_path / "m.npz")
    argv = ["forecast", "--aspect-ratio", "0.75", "--quiet", "--force"]
    out = tmp_path / "out.npz"
    assert main([*argv, "--model", str(tmp_path / "m.npz"), "--output", str(out)]) in (0, 3)
    intact = load_profiles(out)
    refused, used = [], []
    for removed, copy in damaged_copies(tmp_path / "m.npz", tmp_path):
        out.unlink(missing_ok=True)
        code = main([*argv, "--model", str(copy), "--output", str(out)])
        err = capsys.readouterr().err
        errors = [line for line in err.splitlines() if "warning:" not in line]
        assert "Traceback" not in err and code in (0, 2, 3), removed
        if code == 2:
            assert len(errors) == 1 and "damaged.npz" in errors[0], (removed, err)
            assert not out.exists()
            refused.append(removed)
        else:
            np.testing.assert_array_equal(load_profiles(out).h, intact.h, err_msg=removed)
            used.append(removed)
    assert len(refused) > 40 and len(used) < 20  # every parameter, every fitted array
    for needed in ("pipeline_ step 1.scale_", "pipeline_ step 2.centers_", "forecaster.t_end_"):
        assert needed in refused


@pytest.mark.parametrize("allow_pickle", [False, True])
def test_a_truncated_npz_model_is_named_truncated_not_a_pickle(fitted, tmp_path, allow_pickle):
    # a model file cut short is no longer a zip archive; it was taken for a pickle: refused
    # with advice to pass allow_pickle=True, and unpickled when it was passed
    save_model(fitted["eulerian"], tmp_path / "m.npz")
    data = (tmp_path / "m.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.npz' is a damaged or truncated npz archive"):
        load_model(tmp_path / "cut.npz", allow_pickle=allow_pickle)
    assert not is_pickle(tmp_path / "cut.npz")
    assert is_pickle(OLD_MODEL)  # a gzipped joblib pickle still is one


@pytest.mark.parametrize("fmt", ["npz", "pickle"])
def test_an_unfitted_model_is_refused_and_nothing_is_written(tmp_path, fmt):
    # it was written, and 'skgranular forecast --model' then called the file damaged
    from sklearn.exceptions import NotFittedError

    path = tmp_path / "m.npz"
    with pytest.raises(NotFittedError, match="unfitted CollapseForecaster: fit it before"):
        save_model(CollapseForecaster(), path, format=fmt)
    assert not path.exists() and not list(tmp_path.iterdir())
