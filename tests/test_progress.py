"""Progress of long work (issue 24): a bar with the time left on a terminal, plain lines
for a verbose library call elsewhere, and nothing when not a terminal from the command
line, with ``--quiet`` or with ``verbose=0``."""

import io
import re
import sys

import numpy as np
import pytest

from skgranular import CollapseEnsemble, CollapseForecaster, save_model, simulate_collapse
from skgranular._progress import Progress, iterate, terminal_verbose
from skgranular.cli import main
from skgranular.experiments import ExperimentSettings, choose_hyperparameters
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.forecasting.recipe import fit_recipe

#: tqdm's "elapsed<left" as it draws them, e.g. 00:01<00:03.
BAR_TIMES = re.compile(r"\d\d:\d\d<\d\d:\d\d")


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self):
        return True


def rows(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 4)), rng.normal(size=(n, 2))


def test_progress_on_a_terminal_draws_a_bar_with_the_count_and_the_time_left():
    stream = Terminal()
    with Progress(3, "members", verbose=1, file=stream) as progress:
        for k in range(3):
            progress.update(what=f"member {k}")
    out = stream.getvalue()
    assert "\r" in out and "members" in out and "3/3" in out and "member 2" in out
    assert BAR_TIMES.search(out), out


@pytest.mark.parametrize("stream", [io.StringIO(), Terminal()], ids=["file", "terminal"])
def test_progress_with_verbose_0_writes_nothing(stream):
    with Progress(3, "members", verbose=0, file=stream) as progress:
        progress.update(3)
        progress.extend(2)
        progress.write("a message", log=lambda m: None)
    assert list(iterate(range(3), "squares", verbose=0, file=stream)) == [0, 1, 2]
    assert stream.getvalue() == ""


def test_progress_elsewhere_writes_a_plain_line_per_step_for_a_verbose_call():
    stream = io.StringIO()
    with Progress(2, "members", verbose=2, file=stream) as progress:
        progress.update(what="member 0")
        progress.extend(1)
        progress.update(2)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and len(lines) == 2
    assert lines[0].startswith("[members] 1/2 member 0 (") and "left)" in lines[0]
    assert lines[1].startswith("[members] 3/3 (")


def test_a_shells_verbose_is_1_on_a_terminal_only_and_never_when_quiet():
    assert terminal_verbose(file=Terminal()) == 1
    assert terminal_verbose(quiet=True, file=Terminal()) == 0
    assert terminal_verbose(file=io.StringIO()) == 0
    assert terminal_verbose(file=object()) == 0  # no isatty at all


def test_a_message_written_during_a_bar_reaches_its_log_whole():
    stream, said = Terminal(), []
    with Progress(2, "reproduce", verbose=1, file=stream) as progress:
        progress.update()
        progress.write("[2/2] the next stage", log=said.append)
        progress.update()
    assert said == ["[2/2] the next stage"]
    assert "2/2" in stream.getvalue()


def test_ensemble_fit_is_silent_by_default(capsys):
    X, y = rows()
    CollapseEnsemble(n_members=2, random_state=0).fit(X, y)
    assert capsys.readouterr() == ("", "")


def test_ensemble_fit_counts_its_members_with_verbose(capsys, monkeypatch):
    X, y = rows()
    CollapseEnsemble(n_members=2, random_state=0, verbose=1).fit(X, y)
    out, err = capsys.readouterr()
    assert out == ""
    assert [line.split(" (")[0] for line in err.splitlines()] == [
        "[ensemble] 1/2 member 0 fitted",
        "[ensemble] 2/2 member 1 fitted",
    ]
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    CollapseEnsemble(n_members=2, random_state=0, verbose=1).fit(X, y)
    assert "2/2" in terminal.getvalue() and BAR_TIMES.search(terminal.getvalue())


def test_a_grid_search_counts_its_candidates_with_verbose(capsys):
    tiny = ExperimentSettings.tiny()
    choose_hyperparameters("eulerian", tiny)
    assert capsys.readouterr().err == ""
    choose_hyperparameters("eulerian", tiny, verbose=1)
    [line] = capsys.readouterr().err.splitlines()
    assert line.startswith("[grid search, eulerian] 1/1 grid search, eulerian: epsilon 30")


def test_the_recipe_counts_its_candidates_with_verbose(capsys):
    runs = [
        simulate_collapse(column_width=w, dx=0.02, output_interval=0.02) for w in (0.3, 0.5, 0.8)
    ]
    space = {"epsilon": (3.0, 30.0)}
    fit_recipe(runs, search_space=space, n_centers=300, n_rounds=1)
    assert capsys.readouterr() == ("", "")
    fit_recipe(runs, search_space=space, n_centers=300, n_rounds=1, verbose=1)
    out, err = capsys.readouterr()
    assert out == ""
    assert [line.split(": score")[0] for line in err.splitlines()] == [
        "[recipe] 1/3 the start",
        "[recipe] 2/3 epsilon=3.0",
        "[recipe] 3/3 epsilon=30.0",
        "[recipe] 4/4 the mean of 8 members",  # the average, after the search
    ]


def test_the_recipe_s_second_grid_says_so_with_verbose(capsys):
    # its candidates' lines read as the main search's, and the main choice scored on its
    # columns as a candidate of the start's
    runs = [
        simulate_collapse(column_width=w, dx=0.0125 if w < 0.5 else 0.04, output_interval=0.04)
        for w in (0.15, 0.2, 0.3, 0.6, 1.0)
    ]
    fit_recipe(runs, search_space={}, n_centers=100, n_rounds=1, n_members=1, verbose=1)
    lines = [line.split(": score")[0] for line in capsys.readouterr()[1].splitlines()]
    assert lines == [
        "[recipe] 1/1 the start",
        "[recipe] 2/3 second grid: the start",
        "[recipe] 3/3 second grid's columns, main choice: the start",
    ]


@pytest.fixture
def tiny_reproduce(monkeypatch):
    """``skgranular reproduce`` at the toy sizes of the doctests (seconds)."""
    monkeypatch.setattr(ExperimentSettings, "quick", classmethod(lambda cls: cls.tiny()))


def test_cli_reproduce_quiet_writes_nothing_even_on_a_terminal(
    tiny_reproduce, tmp_path, capsys, monkeypatch
):
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["reproduce", "--output-dir", str(tmp_path / "out"), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert terminal.getvalue() == ""


def test_cli_reproduce_shows_no_progress_when_stderr_is_not_a_terminal(
    tiny_reproduce, tmp_path, capsys
):
    assert main(["reproduce", "--output-dir", str(tmp_path / "out")]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    from skgranular.experiments import REPRODUCED

    stages = len(REPRODUCED) + 3  # a grid search per configuration, then three experiments
    assert f"[1/{stages}] grid search" in out and "done in" in out  # the stages, on stdout


def test_ensemble_predict_counts_its_members_with_verbose(capsys, monkeypatch):
    member = CollapseForecaster(rbf_pipeline("eulerian", 0.04, 0.02, 10, 100, 1e-3),
                                solver_dx=0.04, t_end=0.2)  # fmt: skip
    quiet = CollapseEnsemble(member, n_members=2, random_state=0).fit([0.5, 1.0])
    capsys.readouterr()
    quiet.predict([0.75])
    assert capsys.readouterr() == ("", "")  # verbose=0: nothing, terminal or not
    loud = quiet.set_params(verbose=1)
    loud.predict([0.75, 0.8])
    out, err = capsys.readouterr()
    assert out == ""
    assert [line.split(" (")[0] for line in err.splitlines()] == [
        "[ensemble predict] 1/2 member 0 rolled out 2 configuration(s)",
        "[ensemble predict] 2/2 member 1 rolled out 2 configuration(s)",
    ]
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    loud.predict([0.75])
    assert "2/2" in terminal.getvalue() and BAR_TIMES.search(terminal.getvalue())


def test_cli_forecast_ensemble_shows_no_progress_when_stderr_is_not_a_terminal(tmp_path, capsys):
    member = CollapseForecaster(rbf_pipeline("eulerian", 0.04, 0.02, 10, 100, 1e-3),
                                solver_dx=0.04, t_end=0.2)  # fmt: skip
    model = tmp_path / "model.npz"
    save_model(member.fit([0.5, 0.75, 1.0]), str(model))
    capsys.readouterr()
    code = main(["forecast", "--model", str(model), "--aspect-ratio", "0.8",
                 "--ensemble", "3", "--output", str(tmp_path / "f.npz")])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0 and "ensemble of 3 members" in out
    # the members' warnings alone: no progress line, no bar
    assert err and all(
        line.startswith("skgranular forecast: warning:") for line in err.splitlines()
    )
    assert "\r" not in err and "[ensemble" not in err
