"""The command line starts at once: ``--help``, ``--version`` and a mistyped flag answer
without importing the numerics, the package root imports its names on first use, and
Ctrl-C from the first instant is one line and exit status 130 (issue 22).

Each check runs in a fresh interpreter, where nothing is imported yet.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import skgranular

#: The folder the package under test sits in: the subprocesses import it, not another copy.
ROOT = Path(skgranular.__file__).resolve().parents[1]
#: What parsing must not import.
HEAVY = ("numpy", "scipy", "sklearn", "matplotlib", "numba", "joblib")
#: Run the command line as the console script does (``skgranular = skgranular.cli:main``)
#: and say what it imported.
CLI = f"""
import sys
from skgranular.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print("imported:", sorted(m for m in {HEAVY!r} if m in sys.modules))
sys.exit(code)
"""


def python(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, timeout=120, **kwargs
    )


def cli(*argv: str) -> subprocess.CompletedProcess:
    done = python("-c", CLI, *argv)
    assert done.stdout.splitlines()[-1] == "imported: []", done.stdout + done.stderr
    return done


COMMANDS = ["simulate", "reproduce", "fit", "forecast"]


@pytest.mark.parametrize("argv", [["--help"], *([c, "--help"] for c in COMMANDS)])
def test_help_imports_no_numerics(argv):
    done = cli(*argv)
    assert done.returncode == 0 and done.stdout.startswith("usage: skgranular")
    assert done.stderr == ""


def test_version_imports_no_numerics():
    done = cli("--version")
    assert done.returncode == 0
    assert done.stdout.splitlines()[0] == f"skgranular {skgranular.__version__}"


@pytest.mark.parametrize(
    ("argv", "prog", "named"),
    [
        (["--bogus"], "skgranular", "--bogus"),
        (["simulate", "--bogus"], "skgranular simulate", "--bogus"),
        # a required flag mistyped: the typo is named, not the flag it was meant to be
        (
            ["simulate", "--aspect-ration", "1"],
            "skgranular simulate",
            "did you mean --aspect-ratio?",
        ),
        (["simulate", "--aspect-ratio", "1", "--bogus"], "skgranular simulate", "--bogus"),
        (["fit", "--trajectory", "a.csv", "--output", "m.npz"], "skgranular fit", "--trajectory"),
        (["forecast", "--modle", "m.npz"], "skgranular forecast", "--modle"),
        (["reproduce", "--fulll"], "skgranular reproduce", "--fulll"),
        (["simulate", "--aspect-ratio", "one"], "skgranular simulate", "--aspect-ratio: invalid"),
        (["fit", "--framework", "nope", "--output", "m"], "skgranular fit", "'nope'"),
        (["simulate"], "skgranular simulate", "--aspect-ratio"),
        (["nope"], "skgranular", "'nope'"),
        ([], "skgranular", "command"),
    ],
)
def test_a_usage_error_is_one_line_exit_2_and_imports_no_numerics(argv, prog, named):
    done = cli(*argv)
    assert done.returncode == 2
    [line] = done.stderr.splitlines()
    assert line.startswith(f"{prog}: error: ") and named in line, line


def test_a_negative_number_is_a_value_not_a_flag():
    done = cli("simulate", "--aspect-ratio", "-1", "--dx", "-.5", "--bogus")
    assert done.returncode == 2
    [line] = done.stderr.splitlines()
    assert "unrecognized arguments: --bogus (" in line, line


def test_every_public_name_imports_from_a_fresh_package_root():
    code = f"""
import sys
import skgranular
assert not [m for m in {HEAVY!r} if m in sys.modules], "import skgranular imported numerics"
listed = dir(skgranular)
for name in skgranular.__all__:
    assert name in listed, name
    exec(f"from skgranular import {{name}}")
    assert getattr(skgranular, name) is eval(name)
    assert getattr(skgranular, name) is getattr(skgranular, name)
ns = {{}}
exec("from skgranular import *", ns)
assert set(skgranular.__all__) <= set(ns), set(skgranular.__all__) - set(ns)
assert "forecasting" in listed and skgranular.forecasting.CollapseForecaster is CollapseForecaster
try:
    skgranular.no_such_name
except AttributeError as exc:
    assert "no_such_name" in str(exc)
else:
    raise AssertionError("skgranular.no_such_name")
print("ok")
"""
    done = python("-c", code)
    assert done.stdout == "ok\n", done.stdout + done.stderr


def test_the_lazy_maps_are_the_names_exported():
    from skgranular import _NAMES
    from skgranular.core import __all__ as core_all

    assert sorted(n for names in _NAMES.values() for n in names) == sorted(skgranular.__all__)
    for name in core_all:
        assert name in dir(skgranular.core) and getattr(skgranular.core, name) is not None


@pytest.mark.parametrize(
    "first",
    [
        "import skgranular.forecaster",
        "import skgranular.frameworks.eulerian",
        "from skgranular import physical",
        "import skgranular; skgranular.quantities",
        "from skgranular.forecaster import CollapseForecaster",
    ],
)
def test_an_old_path_imports_first_in_a_fresh_process_and_registers_them_all(first):
    code = f"""
import importlib, sys
{first}
import skgranular
from skgranular._legacy import MOVED
for old, new in MOVED.items():
    assert sys.modules[old] is importlib.import_module(new), old
    parent, _, name = old.rpartition(".")
    assert getattr(sys.modules[parent], name) is sys.modules[new], old
import skgranular.forecaster
assert skgranular.forecaster.CollapseForecaster is skgranular.CollapseForecaster
print("ok")
"""
    done = python("-c", code)
    assert done.stdout == "ok\n", done.stdout + done.stderr


def test_a_pickle_naming_an_old_path_loads_in_a_fresh_process():
    # a model file of skgranular 0.1 names its classes by the flat layout's paths
    import pickle

    from skgranular.core.scaling import Scales

    data = pickle.dumps(Scales, protocol=0)  # the class by its module's name, as text
    assert b"skgranular.core.scaling" in data
    old = data.replace(b"skgranular.core.scaling", b"skgranular.scaling")
    code = f"""
import pickle
loaded = pickle.loads({old!r})
import skgranular.core.scaling
assert loaded is skgranular.core.scaling.Scales
print("ok")
"""
    done = python("-c", code)
    assert done.stdout == "ok\n", done.stdout + done.stderr


def test_the_parsers_lists_are_those_of_the_modules_it_does_not_import():
    code = """
from skgranular.cli.parser import BUILTIN_FRAMEWORKS, FORMATS, framework_choices
assert framework_choices() == list(BUILTIN_FRAMEWORKS)  # the registry is not imported
from skgranular.forecasting import persistence
from skgranular.learning.frameworks import FRAMEWORKS
assert FORMATS == persistence.FORMATS, (FORMATS, persistence.FORMATS)
assert list(BUILTIN_FRAMEWORKS) == sorted(FRAMEWORKS), (BUILTIN_FRAMEWORKS, sorted(FRAMEWORKS))
assert framework_choices() == sorted(FRAMEWORKS)
print("ok")
"""
    done = python("-c", code)
    assert done.stdout == "ok\n", done.stdout + done.stderr


# -- Ctrl-C from the first instant ---------------------------------------------------------

#: The console script, and ``python -m skgranular``.
ENTRY_POINTS = {
    "console script": ["-c", "import sys; from skgranular.cli import main; sys.exit(main())"],
    "python -m": ["-m", "skgranular"],
}
SIMULATE = ["simulate", "--aspect-ratio", "1", "--dx", "0.002", "--output-interval", "0.01"]


def interrupt(entry: list[str], argv: list[str], when: tuple, delay: float) -> tuple[int, list]:
    """Run the command line under ``-X importtime`` (each import finished is a line on
    stderr, ending with the module's name), send SIGINT ``delay`` seconds after the import
    lines ending with each of ``when`` in turn ("": any), and return the exit status and
    stderr without the import lines."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-X", "importtime", *entry, *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # a SIGINT that this process ignores (started in the background) the child would
        # ignore too: it starts with the default, as a command started from a terminal
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    lines, waiting = [], list(when)
    try:
        for line in proc.stderr:
            lines.append(line)
            if line.startswith("import time:") and line.rstrip().endswith(waiting[0]):
                waiting.pop(0)
                if not waiting:
                    break
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=120)
    finally:
        proc.kill()
        proc.wait()
    lines += rest.splitlines(keepends=True)
    return proc.returncode, [line for line in lines if not line.startswith("import time:")]


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT")
@pytest.mark.parametrize("entry", sorted(ENTRY_POINTS))
@pytest.mark.parametrize(
    ("when", "delay"),
    [
        # the first module main imports, once the command line's own are imported (the
        # instant between them is the console script's, calling main, not ours)
        ((" skgranular.cli", ""), 0.0),
        ((" skgranular.cli",), 0.05),  # main has parsed, the command is importing
        ((" numpy",), 0.0),  # the command is importing its numerics, and has more to import
        ((" sklearn",), 0.0),
    ],
)
def test_ctrl_c_from_the_first_instant_is_one_line_and_130(tmp_path, entry, when, delay):
    out = tmp_path / "a.npz"
    code, err = interrupt(ENTRY_POINTS[entry], [*SIMULATE, "--output", str(out)], when, delay)
    assert code == 130, "".join(err)
    assert len(err) == 1 and "Traceback" not in err[0], "".join(err)
    assert err[0].startswith("skgranular") and "interrupted; no partial output written" in err[0]
    assert list(tmp_path.iterdir()) == []
