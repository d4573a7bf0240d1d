"""Nothing lost: atomic writes, no silent overwrite, exact paths, CSVs that show truncation.

Every writer of skgranular (``CollapseTrajectory.save``, ``io.save_profiles``, the
command line's outputs and model files, ``experiments.reproduce``) goes through
:mod:`skgranular._atomic`; these tests kill writers mid-write, make them fail, and
feed them odd paths.
"""

import builtins
import os
import select
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings

import joblib
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import skgranular.experiments as experiments
from skgranular import CollapseTrajectory
from skgranular._atomic import TEMP_MARKER, atomic_path, check_destination
from skgranular.cli import main
from skgranular.experiments import ExperimentSettings, reproduce
from skgranular.io import load_profiles, save_profiles

REPRODUCE_FILES = [
    "fig3_validation.png",
    "fig4_generalisation.png",
    "fig5_dx.png",
    "fig6_dt.png",
    "results.json",
    "results.md",
]


def make_trajectory(n_times=40, n_cells=60, level=1.0, width=0.5):
    """A synthetic trajectory (no solver): distinct ``level`` tells old from new."""
    x = (np.arange(n_cells) + 0.5) * 0.02
    t = np.arange(n_times) * 0.05
    h = level * np.where(x[None, :] < width + 0.01 * t[:, None], 1.0, 0.0)
    return CollapseTrajectory(t=t, x=x, h=h, u=0.1 * h, column_width=width)


OLD = make_trajectory(level=1.0)
NEW = make_trajectory(n_times=120, n_cells=150, level=0.5)


def listing(folder):
    return sorted(os.listdir(folder))


def temp_files(folder):
    return [n for n in os.listdir(folder) if TEMP_MARKER in n]


# -- writers, each given (object, path, overwrite) and a reader back ------------------------


def write_npz(traj, path, overwrite):
    traj.save(path, overwrite=overwrite)


def write_csv(traj, path, overwrite):
    save_profiles(traj, path, overwrite=overwrite)


def write_joblib(traj, path, overwrite):  # what ``skgranular fit --output`` does
    with atomic_path(path, overwrite) as tmp:
        joblib.dump({"h": traj.h, "t": traj.t}, tmp)


def heights(kind, path):
    if kind == "npz":
        return CollapseTrajectory.load(path).h
    if kind == "csv":
        return load_profiles(path, dx=0.02, column_width=0.5).h
    return joblib.load(path)["h"]


def holds(kind, path, ref):
    """Whether the file at ``path`` holds the heights of ``ref`` (a CSV is read back on
    the grid of its samples, which ends half a cell before the last sample)."""
    h = heights(kind, path)
    return h.shape[0] == ref.n_times and np.array_equal(h, ref.h[:, : h.shape[1]])


WRITERS = {
    "npz": (write_npz, "out.npz"),
    "csv": (write_csv, "out.csv"),
    "joblib": (write_joblib, "model.joblib"),
}


def is_old_or_new(kind, path):
    return holds(kind, path, OLD) or holds(kind, path, NEW)


class SlowFile:
    """A file whose every write is flushed to disk, reported on a pipe, then paused: a
    writer killed while it sleeps leaves a genuinely partial file behind."""

    def __init__(self, fh, pipe):
        self._fh, self._pipe = fh, pipe

    def write(self, data):
        self._fh.flush()
        os.write(self._pipe, b".")
        time.sleep(0.002)
        return self._fh.write(data)

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def fork_slow_writer(write):
    """Run ``write()`` in a forked child whose file writes are slow; return the child's
    pid and the read end of its progress pipe (one byte per write)."""
    read_end, write_end = os.pipe()
    with warnings.catch_warnings():  # fork of a threaded process: the child only writes
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 1
        try:
            os.close(read_end)
            real_open = builtins.open

            def slow_open(file, mode="r", *args, **kwargs):
                fh = real_open(file, mode, *args, **kwargs)
                return SlowFile(fh, write_end) if set(mode) & set("wax+") else fh

            builtins.open = slow_open
            write()
            code = 0
        finally:
            os._exit(code)
    os.close(write_end)
    return pid, read_end


def read_progress(fd, n, timeout=30.0):
    """Read up to ``n`` progress bytes from ``fd``, stopping at its end; a writer that
    makes no progress for ``timeout`` seconds fails the test instead of hanging it."""
    got = b""
    while len(got) < n:
        ready, _, _ = select.select([fd], [], [], timeout)
        assert ready, f"the writer made no progress in {timeout} s"
        chunk = os.read(fd, n - len(got))
        if not chunk:
            break  # the writer finished first
        got += chunk
    return got


def kill_after(pid, pipe, n_writes):
    """SIGKILL the child once it has begun ``n_writes`` writes (or let it finish)."""
    try:
        read_progress(pipe, n_writes)
    finally:
        os.kill(pid, signal.SIGKILL)
    os.close(pipe)
    _, status = os.waitpid(pid, 0)
    return status


needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")


@needs_fork
@given(kind=st.sampled_from(sorted(WRITERS)), n_writes=st.integers(0, 60))
def test_kill_during_write_leaves_the_old_file_or_the_complete_new_one(kind, n_writes):
    write, name = WRITERS[kind]
    with tempfile.TemporaryDirectory() as folder:
        dest = os.path.join(folder, name)
        write(OLD, dest, False)
        pid, pipe = fork_slow_writer(lambda: write(NEW, dest, True))
        status = kill_after(pid, pipe, n_writes)
        assert os.WIFSIGNALED(status) or os.WEXITSTATUS(status) == 0
        assert is_old_or_new(kind, dest)
        if os.WIFEXITED(status):  # the write finished before the kill: the new file
            assert holds(kind, dest, NEW)
        # whatever a kill leaves behind is a hidden temporary file, never a second output
        assert [n for n in listing(folder) if TEMP_MARKER not in n] == [name]


SCRIPT = textwrap.dedent(
    """
    import builtins, os, sys, time
    real_open = builtins.open

    class Slow:
        def __init__(self, fh):
            self._fh = fh
        def write(self, data):
            self._fh.flush()
            os.write(1, b".")
            time.sleep(0.002)
            return self._fh.write(data)
        def __getattr__(self, name):
            return getattr(self._fh, name)
        def __enter__(self):
            return self
        def __exit__(self, *exc):
            self._fh.close()

    def slow_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        return Slow(fh) if "w" in mode and str(file).endswith(".csv") else fh

    from skgranular.cli import main
    builtins.open = slow_open
    sys.exit(main(sys.argv[1:]))
    """
)


@needs_fork
def test_kill_during_the_command_lines_write_in_a_subprocess(tmp_path):
    """``skgranular simulate --output big.csv --force`` killed while it writes: the old
    CSV survives whole (the failure of issue 11 was a truncated CSV loading as valid)."""
    dest = tmp_path / "big.csv"
    write_csv(OLD, dest, False)
    argv = "simulate --column-width 0.5 --dx 0.02 --output-interval 0.1 --quiet --force"
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, *argv.split(), "--output", str(dest)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:  # once 50 rows of the new CSV are on disk (in the temporary file)
        first = read_progress(proc.stdout.fileno(), 50)
    finally:
        proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert first == b"." * 50 and proc.returncode == -signal.SIGKILL
    assert holds("csv", dest, OLD)


# -- a failing writer (an error, Ctrl-C) keeps the old file and leaves no temporary ---------


class Interrupted(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("kind", sorted(WRITERS))
@pytest.mark.parametrize("error", [Interrupted, OSError])
def test_a_failed_write_keeps_the_old_file_and_cleans_up(tmp_path, monkeypatch, kind, error):
    write, name = WRITERS[kind]
    dest = tmp_path / name
    write(OLD, dest, False)
    before = dest.read_bytes()
    real_open = builtins.open

    def failing_open(file, mode="r", *args, **kwargs):
        fh = real_open(file, mode, *args, **kwargs)
        if set(mode) & set("wax+"):
            fh.write(b"partial" if "b" in mode else "partial")
            fh.close()
            raise error("interrupted mid-write")
        return fh

    monkeypatch.setattr(builtins, "open", failing_open)
    with pytest.raises(error):
        write(NEW, dest, True)
    monkeypatch.undo()
    assert dest.read_bytes() == before
    assert listing(tmp_path) == [name]


def test_the_command_lines_figure_is_atomic_too(tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    png = tmp_path / "f.png"
    png.write_bytes(b"old figure")

    def broken(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"half a png")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    cmd = ["simulate", "--column-width", "0.5", "--dx", "0.02", "--output-interval", "0.5"]
    assert main([*cmd, "--figure", str(png), "--force", "--quiet"]) == 2
    assert "disk full" in capsys.readouterr().err
    assert png.read_bytes() == b"old figure" and listing(tmp_path) == ["f.png"]


# -- reproduce writes its files together, or not at all -----------------------------------


@pytest.fixture
def fake_experiments(monkeypatch):
    """``reproduce`` with its experiments replaced by stubs that write what the real ones
    write (the four figures), so its writing is tested in milliseconds."""
    calls = []

    def figure(name):
        def write(*args, **kwargs):
            out = args[-1] if args[-1] is not None else None
            calls.append(name)
            if out is not None:
                for fname in name.split("+"):
                    with open(os.path.join(out, fname), "wb") as fh:
                        fh.write(b"new " + fname.encode())
            return {"stub": name}

        return write

    # reproduce calls the private forms, which count their steps on its progress bar
    monkeypatch.setattr(experiments, "_choose_hyperparameters", lambda *a: {"epsilon": 1.0})
    monkeypatch.setattr(
        experiments, "_fitted", lambda *a: (type("F", (), {"n_training_rows_": 1})(), 0.0)
    )
    monkeypatch.setattr(experiments, "validation", figure("fig3_validation.png"))
    monkeypatch.setattr(experiments, "generalisation", figure("fig4_generalisation.png"))
    sweeps = figure("fig5_dx.png+fig6_dt.png")
    # _sensitivity(settings, params, memory, output_dir, ..., progress)
    monkeypatch.setattr(experiments, "_sensitivity", lambda *a: sweeps(a[3]))
    monkeypatch.setattr(experiments, "results_table", lambda results: "new table\n")
    return calls


def run_reproduce(folder, **kwargs):
    return reproduce(output_dir=str(folder), settings=ExperimentSettings.tiny(), log=None, **kwargs)


def test_reproduce_writes_all_its_files_and_nothing_else(tmp_path, fake_experiments):
    run_reproduce(tmp_path / "out")
    assert listing(tmp_path / "out") == sorted(REPRODUCE_FILES)
    assert (tmp_path / "out" / "results.md").read_text() == "new table\n"
    monkeypatch_free = reproduce(settings=ExperimentSettings.tiny(), log=None)  # no folder
    assert monkeypatch_free["validation"] == {"stub": "fig3_validation.png"}
    assert listing(tmp_path) == ["out"]


@pytest.mark.parametrize("old", REPRODUCE_FILES)
def test_reproduce_refuses_a_folder_holding_any_of_its_files(tmp_path, fake_experiments, old):
    (tmp_path / old).write_bytes(b"old")
    with pytest.raises(FileExistsError, match=rf"{old}.*overwrite=True.*--force"):
        run_reproduce(tmp_path)
    assert fake_experiments == []  # refused before any work
    assert listing(tmp_path) == [old]
    run_reproduce(tmp_path, overwrite=True)
    assert listing(tmp_path) == sorted(REPRODUCE_FILES)
    assert (tmp_path / old).read_bytes() != b"old"


def test_an_interrupted_reproduce_leaves_the_folder_as_it_was(
    tmp_path, fake_experiments, monkeypatch
):
    for name in REPRODUCE_FILES:
        (tmp_path / name).write_bytes(b"old " + name.encode())

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiments, "_sensitivity", interrupted)  # after Figs. 3-4 are drawn
    with pytest.raises(KeyboardInterrupt):
        run_reproduce(tmp_path, overwrite=True)
    assert fake_experiments == ["fig3_validation.png", "fig4_generalisation.png"]
    assert listing(tmp_path) == sorted(REPRODUCE_FILES)  # no staging folder left behind
    for name in REPRODUCE_FILES:  # no new figure next to old results
        assert (tmp_path / name).read_bytes() == b"old " + name.encode()


def test_reproduce_on_the_command_line_needs_force(tmp_path, fake_experiments, capsys):
    (tmp_path / "results.json").write_text("{}")
    assert main(["reproduce", "--output-dir", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "results.json" in err[0] and "--force" in err[0]
    assert main(["reproduce", "--output-dir", str(tmp_path), "--quiet", "--force"]) == 0
    assert listing(tmp_path) == sorted(REPRODUCE_FILES)


# -- no silent overwrite ------------------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_existing_files_are_replaced_only_when_asked(tmp_path, kind):
    write, name = WRITERS[kind]
    dest = tmp_path / name
    write(OLD, dest, False)
    before = dest.read_bytes()
    with pytest.raises(FileExistsError, match=rf"{name}' already exists; pass overwrite=True"):
        write(NEW, dest, False)
    assert dest.read_bytes() == before and listing(tmp_path) == [name]
    write(NEW, dest, True)
    assert holds(kind, dest, NEW)
    assert listing(tmp_path) == [name]


def test_replacing_keeps_the_old_files_permissions(tmp_path):
    dest = tmp_path / "p.npz"
    OLD.save(dest)
    os.chmod(dest, 0o640)
    NEW.save(dest, overwrite=True)
    assert os.stat(dest).st_mode & 0o777 == 0o640


@pytest.mark.parametrize("value", ["yes", 1, None])
def test_overwrite_must_be_true_or_false(tmp_path, value):
    with pytest.raises(TypeError, match=rf"overwrite must be True or False, got {value!r}"):
        OLD.save(tmp_path / "p.npz", overwrite=value)
    assert listing(tmp_path) == []


SIMULATE = "simulate --column-width 0.5 --dx 0.02 --output-interval 0.5"


@pytest.mark.parametrize(
    "argv",
    [
        SIMULATE + " --output {old}",
        SIMULATE + " --figure {old}",
        "forecast --model missing.joblib --aspect-ratio 1 --output {old}",
        "forecast --model missing.joblib --aspect-ratio 1 --figure {old}",
        "fit --aspect-ratios 1.5 --output {old}",
    ],
    ids=["simulate-output", "simulate-figure", "forecast-output", "forecast-figure", "fit"],
)
def test_the_command_line_refuses_existing_outputs_before_any_work(tmp_path, capsys, argv):
    suffix = ".png" if "--figure" in argv else (".joblib" if "fit" in argv else ".npz")
    old = tmp_path / ("old" + suffix)
    old.write_bytes(b"keep me")
    start = time.perf_counter()
    assert main(argv.format(old=old).split()) == 2
    assert time.perf_counter() - start < 1.0  # no simulation, fit or model load first
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and repr(str(old)) in err[0] and "use --force to replace it" in err[0]
    assert old.read_bytes() == b"keep me"


def test_force_replaces_and_says_so(tmp_path, capsys):
    out, fig = tmp_path / "c.csv", tmp_path / "c.png"
    write_csv(OLD, out, False)
    fig.write_bytes(b"old")
    argv = f"{SIMULATE} --output {out} --figure {fig} --force".split()
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (replaced the old file)" in printed
    assert f"wrote {fig} (replaced the old file)" in printed
    assert load_profiles(out).n_times > 1 and fig.read_bytes()[:4] == b"\x89PNG"
    assert listing(tmp_path) == ["c.csv", "c.png"]


# -- exact paths --------------------------------------------------------------------------

SUFFIXES = [".npz", ".NPZ", ".Npz", ".csv", ".CSV", "", ".txt", ".npz.bak", ".json", ".", ".np"]
stems = st.text(alphabet="abcXYZ019_-. ", min_size=1, max_size=12).filter(
    lambda s: s.strip(". ") == s and s not in ("", ".", "..")
)


@given(stem=stems, suffix=st.sampled_from(SUFFIXES))
def test_save_profiles_writes_exactly_the_path_named_or_refuses_it(stem, suffix):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, stem + suffix)
        ext = os.path.splitext(path)[1].lower()
        if ext in (".npz", ".csv"):
            save_profiles(OLD, path)
            assert listing(folder) == [stem + suffix]
            back = load_profiles(path, dx=0.02)
            np.testing.assert_array_equal(back.h[:, : OLD.x.size - 1], OLD.h[:, :-1])
        else:
            with pytest.raises(ValueError, match=r"path must end in \.csv or \.npz") as info:
                save_profiles(OLD, path)
            assert repr(path) in str(info.value)
            assert listing(folder) == []


@given(stem=stems, suffix=st.sampled_from(SUFFIXES))
def test_trajectory_save_writes_exactly_the_path_named_or_refuses_it(stem, suffix):
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, stem + suffix)
        if os.path.splitext(path)[1].lower() == ".npz":
            OLD.save(path)
            assert listing(folder) == [stem + suffix]
            np.testing.assert_array_equal(CollapseTrajectory.load(path).h, OLD.h)
        else:
            with pytest.raises(ValueError, match=r"path must end in \.npz") as info:
                OLD.save(path)
            assert repr(path) in str(info.value)
            assert listing(folder) == []


def test_the_examples_of_issue_11(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="path must end in .npz.*got 'a1'"):
        OLD.save("a1")
    assert listing(tmp_path) == []
    assert main(f"{SIMULATE} --output R.NPZ".split()) == 0
    assert "wrote R.NPZ" in capsys.readouterr().out
    assert listing(tmp_path) == ["R.NPZ"]
    assert CollapseTrajectory.load("R.NPZ").n_times > 1
    assert load_profiles("R.NPZ").n_times > 1


@pytest.mark.parametrize(
    ("flag", "path", "message"),
    [
        ("--output", "a1", "--output must end in .npz or .csv (in any case), got 'a1'"),
        ("--output", "p.txt", "--output must end in .npz or .csv (in any case), got 'p.txt'"),
        ("--figure", "f", "--figure must end in one of "),
        ("--figure", "f.txt", "got 'f.txt'"),
        ("--output", "nowhere/p.csv", "of path 'nowhere/p.csv' does not exist"),
        ("--output", "sub.npz", "path 'sub.npz' names a folder"),
    ],
)
def test_the_command_line_refuses_odd_paths_with_the_reason(
    tmp_path, monkeypatch, capsys, flag, path, message
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub.npz").mkdir()
    assert main([*SIMULATE.split(), flag, path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert listing(tmp_path) == ["sub.npz"]


def test_exact_suffixes_on_the_command_line(tmp_path, capsys):
    fig = tmp_path / "F.PNG"
    assert main([*SIMULATE.split(), "--figure", str(fig), "--quiet"]) == 0
    assert listing(tmp_path) == ["F.PNG"] and fig.read_bytes()[:4] == b"\x89PNG"


def test_a_model_path_needs_no_suffix_and_keeps_joblibs_compression(tmp_path):
    write_joblib(OLD, tmp_path / "model", False)
    write_joblib(OLD, tmp_path / "model.gz", False)
    assert listing(tmp_path) == ["model", "model.gz"]
    assert (tmp_path / "model.gz").read_bytes()[:2] == b"\x1f\x8b"  # gzip, as joblib names it
    np.testing.assert_array_equal(joblib.load(tmp_path / "model")["h"], OLD.h)


def test_destination_checks_name_the_problem(tmp_path):
    with pytest.raises(IsADirectoryError, match="names a folder"):
        check_destination(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_destination(tmp_path / "missing" / "p.npz")
    with pytest.raises(ValueError, match="path must name a file"):
        check_destination("")
    assert check_destination(tmp_path / "p.npz") == str(tmp_path / "p.npz")


# -- a CSV written by skgranular tells complete from truncated ----------------------------


@pytest.fixture(scope="module")
def complete_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("csv") / "complete.csv"
    # a column within its domain of 20 cells (0.4): a wider one is refused on reading
    save_profiles(make_trajectory(n_times=6, n_cells=20, width=0.3), path)
    return path.read_bytes()


@given(cut=st.floats(0.0, 1.0))
def test_a_truncated_skgranular_csv_is_refused_in_one_line(complete_csv, cut):
    n = int(cut * (len(complete_csv) - 2))  # anything short of the last line's newline
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "cut.csv")
        with open(path, "wb") as fh:
            fh.write(complete_csv[:n])
        with pytest.raises(ValueError) as info:
            load_profiles(path)
    message = str(info.value)
    assert repr(path) in message and "\n" not in message


def test_the_trailer_is_checked_and_an_intact_file_loads(tmp_path, complete_csv):
    whole, no_newline = tmp_path / "whole.csv", tmp_path / "no_newline.csv"
    whole.write_bytes(complete_csv)
    no_newline.write_bytes(complete_csv[:-1])
    np.testing.assert_array_equal(load_profiles(whole).h, load_profiles(no_newline).h)
    lines = complete_csv.decode().splitlines(keepends=True)
    assert lines[0] == "t,x,h,u\n" and lines[-1] == f"# end: {len(lines) - 3} rows\n"
    cut_rows = tmp_path / "cut_rows.csv"  # whole rows lost before the trailer
    cut_rows.write_text("".join(lines[:-4] + lines[-1:]))
    with pytest.raises(ValueError, match=rf"says {len(lines) - 3} rows, it holds {len(lines) - 6}"):
        load_profiles(cut_rows)
    at_a_row = tmp_path / "at_a_row.csv"  # truncated exactly at the end of a row
    at_a_row.write_text("".join(lines[:-1]))
    with pytest.raises(ValueError, match="is incomplete .truncated.*ends with '0.25,"):
        load_profiles(at_a_row)


def test_truncated_training_data_on_the_command_line(tmp_path, complete_csv, capsys):
    path = tmp_path / "cut.csv"
    path.write_bytes(complete_csv[: len(complete_csv) // 2])
    assert main(["fit", "--trajectories", str(path), "--output", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and repr(str(path)) in err[0] and "incomplete" in err[0]
    assert listing(tmp_path) == ["cut.csv"]


# -- long file names: the error names the user's path, never the temporary file ---------

NAME_MAX = os.pathconf(tempfile.gettempdir(), "PC_NAME_MAX")


@given(
    n_chars=st.integers(100, 330),
    char=st.sampled_from(["a", "é", "字"]),  # one, two and three bytes in UTF-8
    kind=st.sampled_from(sorted(WRITERS)),
)
def test_a_long_file_name_is_written_as_named_or_refused_naming_it(n_chars, char, kind):
    write, name = WRITERS[kind]
    suffix = os.path.splitext(name)[1]
    stem = char * n_chars
    while len(os.fsencode(stem + suffix)) > 330:
        stem = stem[:-1]
    name = stem + suffix
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, name)
        if len(os.fsencode(name)) <= NAME_MAX:
            write(OLD, path, False)  # up to the longest name the filesystem takes
            assert listing(folder) == [name] and holds(kind, path, OLD)
        else:
            with pytest.raises(ValueError) as info:
                write(OLD, path, False)
            message = str(info.value)
            assert repr(path) in message and TEMP_MARKER not in message
            assert f"{len(os.fsencode(name))} bytes" in message and "\n" not in message
            assert listing(folder) == []


def test_the_longest_name_and_a_long_suffix_are_written_exactly(tmp_path):
    for name in ["a" * (NAME_MAX - 4) + ".npz", "x." + "n" * (NAME_MAX - 2)]:
        with atomic_path(tmp_path / name) as tmp:
            assert len(os.fsencode(os.path.basename(tmp))) <= NAME_MAX
            with open(tmp, "wb") as fh:
                fh.write(b"complete")
        assert (tmp_path / name).read_bytes() == b"complete"
    assert len(listing(tmp_path)) == 2


def test_the_command_line_names_a_long_output_as_given(tmp_path, capsys):
    out = str(tmp_path / ("a" * 300 + ".npz"))
    assert main(["simulate", "--aspect-ratio", "1", "--dx", "0.05", "--output", out]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"skgranular simulate: error: --output: path {out!r} has a file name")
    assert TEMP_MARKER not in err and err.count("\n") == 1 and listing(tmp_path) == []


@pytest.mark.parametrize("where", ["mkstemp", "link", "replace"])
def test_a_failing_filesystem_call_names_the_destination_not_the_temporary_file(
    tmp_path, monkeypatch, where
):
    import errno

    def refuse(*args, **kwargs):  # as the OS does: naming the temporary file
        raise OSError(errno.EACCES, "Permission denied", str(tmp_path / ".out.npz.tmp-x.npz"))

    if where == "mkstemp":
        monkeypatch.setattr(tempfile, "mkstemp", refuse)
    else:
        monkeypatch.setattr(os, "link", refuse)  # no hard links: the rename is the fallback
        if where == "replace":
            monkeypatch.setattr(os, "replace", refuse)
    dest = tmp_path / "out.npz"
    if where == "link":  # the fallback renames: the file lands
        save_profiles(OLD, dest)
        assert listing(tmp_path) == ["out.npz"]
        return
    with pytest.raises(PermissionError) as info:
        save_profiles(OLD, dest)
    assert repr(str(dest)) in str(info.value) and TEMP_MARKER not in str(info.value)
    assert listing(tmp_path) == []
