"""The command line covers the workflow: simulate, fit, forecast, with clean errors."""

import os
import tempfile
import warnings

import joblib
import numpy as np
import pytest
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.pipeline import make_pipeline

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    EulerianStencilTransformer,
    load_model,
)
from skgranular.cli import main
from skgranular.core.quantities import stopping_time


def run(command: str, **paths) -> int:
    """``main`` on a command line written as one string, with ``{name}`` paths filled in."""
    return main([word.format(**{k: str(v) for k, v in paths.items()}) for word in command.split()])


def test_simulate_fit_forecast(tmp_path, capsys):
    traj, png = tmp_path / "a05.npz", tmp_path / "a.png"
    cmd = "simulate --aspect-ratio 0.5 --dx 0.01 --output-interval 0.01"
    cmd += " --output {traj} --figure {png}"
    assert run(cmd, traj=traj, png=png) == 0
    saved = CollapseTrajectory.load(traj)
    assert saved.aspect_ratio == 0.5 and saved.t_rest is not None
    out = capsys.readouterr().out
    # one stop time in scaled and physical units alike: stopping_time's, as the physical
    # summary's (the scaled line printed the solver's t_rest alone, 1.95 against 1.86 at A = 1)
    stop, rest = stopping_time(saved), saved.t_rest
    assert f"stops at t = {stop:.4g} (the solver at rest at t = {rest:.4g})" in out
    assert out.startswith("simulated A = 0.5 (L = 1.003; scaled units of eq. 3): ")
    model = tmp_path / "m.joblib"
    cmd = "fit --trajectories {traj} --aspect-ratios 1.5 --dx 0.04 --dt 0.01 --n-centers 800"
    cmd += " --epsilon 100 --solver-dx 0.01 --output {model} --quiet"
    assert run(cmd, traj=traj, model=model) == 0
    csv = tmp_path / "a05.csv"
    assert run("simulate --aspect-ratio 0.5 --dx 0.02 --output {csv} --quiet", csv=csv) == 0
    assert csv.read_text().splitlines()[0] == "t,x,h,u"
    fc, fig = tmp_path / "f.npz", tmp_path / "f.png"
    cmd = "forecast --model {model} --aspect-ratio 1.0 --output {fc} --figure {fig}"
    assert run(cmd, model=model, fc=fc, fig=fig) == 0
    forecast = CollapseTrajectory.load(fc)
    assert forecast.settings["rollout_status"] == "ok"
    assert forecast.aspect_ratio == 1.0 and np.all(forecast.h >= 0)
    assert fig.stat().st_size > 1000


class Leaky(RegressorMixin, BaseEstimator):
    """A 'model' that loses a tenth of every height each step: the mass guard trips."""

    def fit(self, X, y):
        self.fitted_ = True
        return self

    def predict(self, rows):
        return np.column_stack((0.9 * rows[:, 1], rows[:, 4]))


def test_forecast_that_fails_its_guards_exits_3(tmp_path, capsys):
    pipe = make_pipeline(EulerianStencilTransformer(dx=0.02, dt=0.01), Leaky())
    pipe.fit(np.zeros((3, 6)), np.zeros((3, 2)))
    model = tmp_path / "leaky.joblib"
    joblib.dump(CollapseForecaster(pipe, t_end=0.5), model)
    fc = tmp_path / "f.npz"
    cmd = "forecast --model {model} --aspect-ratio 1.0 --on-failure flag --output {fc}"
    assert run(cmd, model=model, fc=fc) == 3
    assert CollapseTrajectory.load(fc).settings["rollout_failed_step"] == 3
    captured = capsys.readouterr()
    assert "status: mass drifted" in captured.out
    # it said "3 steps": the profiles at steps 0, 1 and 2, which are 2 steps of dt
    assert "2 steps to t = 0.02 (scaled)" in captured.out
    # the front where the rollout stopped was printed as the runout
    assert "runout" not in captured.out and "failed: front" in captured.out
    # the warning is one line of the command's own, not a Python warning with a source line
    assert "skgranular forecast: warning: rollout of configuration 0" in captured.err
    assert "RolloutWarning" not in captured.err


def test_reproduce_help_shows_the_default_output_folder(capsys):
    from skgranular.cli.parser import _parser

    parser = _parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["reproduce", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    default = parser.commands["reproduce"].get_default("output_dir")
    assert f"(default {default})" in help_text and default == "paper-results"


def test_the_figure_of_a_failed_forecast_says_so_and_is_closed(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    import skgranular.plotting

    pipe = make_pipeline(EulerianStencilTransformer(dx=0.02, dt=0.01), Leaky())
    pipe.fit(np.zeros((3, 6)), np.zeros((3, 2)))
    model = tmp_path / "leaky.joblib"
    joblib.dump(CollapseForecaster(pipe, t_end=0.5), model)
    drawn = []
    plot = skgranular.plotting.plot_profiles
    monkeypatch.setattr(
        skgranular.plotting, "plot_profiles", lambda *a: drawn.append(plot(*a)) or drawn[-1]
    )
    before = plt.get_fignums()
    fig = tmp_path / "f.png"
    cmd = "forecast --model {model} --aspect-ratio 1.0 --on-failure flag --figure {fig} --quiet"
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the command said it: no Python warning
        assert run(cmd, model=model, fig=fig) == 3
    [ax] = drawn
    title = ax.get_title().replace("\n", " ")
    assert title.startswith("Forecast of A = 1 (rollout failed: mass drifted by ")
    assert title.endswith("beyond mass_tolerance=0.2)")
    assert ax.get_legend().get_texts()[-1].get_text().endswith(", rollout failed")
    assert plt.get_fignums() == before  # closed once written


def test_a_long_figure_title_is_wrapped_within_the_figure(tmp_path, monkeypatch):
    import skgranular.plotting

    pipe = make_pipeline(EulerianStencilTransformer(dx=0.02, dt=0.01), Leaky())
    pipe.fit(np.zeros((3, 6)), np.zeros((3, 2)))
    model = tmp_path / "leaky.joblib"
    joblib.dump(CollapseForecaster(pipe, t_end=0.5), model)
    drawn = []
    plot = skgranular.plotting.plot_profiles
    monkeypatch.setattr(
        skgranular.plotting, "plot_profiles", lambda *a: drawn.append(plot(*a)) or drawn[-1]
    )
    fig = tmp_path / "f.png"
    cmd = "forecast --model {model} --height 0.25 --width 0.125 --friction 32.5 24.5"
    cmd += " --on-failure flag --figure {fig} --quiet"
    assert run(cmd, model=model, fig=fig) == 3
    title = drawn[0].get_title()
    assert max(len(line) for line in title.splitlines()) <= 70  # it was cut at the edges
    assert title.replace("\n", " ").startswith(
        "Forecast of 0.25 m x 0.125 m column (A = 2, phi = 32.5 deg, delta = 24.5 deg)"
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--aspect-ratio", "-1"], "--aspect-ratio must be a positive finite number"),
        (["simulate", "--column-width", "1", "--dx", "2"], "too coarse"),
        (["fit", "--output", "x.joblib"], "give --aspect-ratios or --trajectories"),
        (["fit", "--trajectories", "missing.csv", "--output", "x"], "does not exist"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert "Traceback" not in err[0]


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--n-centers", "0", "must be a positive integer, got '0'"),
        ("--n-centers", "2.5", "must be a positive integer, got '2.5'"),
        ("--epsilon", "-3", "must be a positive finite number, got '-3'"),
        ("--epsilon", "nan", "must be a positive finite number, got 'nan'"),
        ("--alpha", "-0.5", "must be a finite number at least 0, got '-0.5'"),
        ("--alpha", "inf", "must be a finite number at least 0, got 'inf'"),
        ("--solver-dx", "0", "must be a positive finite number, got '0'"),
        # refused after the columns were simulated, as "dx == 0.0, must be > 0.0."
        ("--dx", "0", "must be a positive finite number, got '0'"),
        ("--dt", "-0.01", "must be a positive finite number, got '-0.01'"),
        ("--dt", "nan", "must be a positive finite number, got 'nan'"),
    ],
)
def test_fit_refuses_a_bad_model_size_when_parsed_naming_the_flag(flag, value, message, capsys):
    # these were refused after the training columns were simulated, as "n_centers == 0"
    argv = ["fit", "--aspect-ratios", "0.5", "1.5", "--output", "x.npz", flag, value]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"argument {flag}: {message}" in err[0]


@pytest.mark.parametrize(
    "flag, value", [("--dx", "0"), ("--t-end", "-1"), ("--output-interval", "nan")]
)
def test_simulate_refuses_a_bad_grid_when_parsed_naming_the_flag(flag, value, capsys):
    # refused by the solver, as "dx must be a positive finite number, got 0.0.", naming no flag
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--aspect-ratio", "1", flag, value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert f"argument {flag}: must be a positive finite number, got '{value}'" in err[0]


@pytest.mark.parametrize("command", ["simulate", "fit", "forecast", "reproduce"])
def test_every_subcommand_that_writes_takes_force(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "--force" in capsys.readouterr().out


def test_the_fit_summary_names_the_model_file_not_joblib(capsys):
    # 'fit a forecaster and save it with joblib', though fit writes the npz format unless
    # --format pickle is given
    with pytest.raises(SystemExit):
        main(["--help"])
    [line] = [line for line in capsys.readouterr().out.splitlines() if line.split()[:1] == ["fit"]]
    assert "joblib" not in line and "model file" in line


@pytest.mark.parametrize(
    "command, flags",
    [
        ("simulate", ["--dx", "--t-end", "--output-interval"]),
        ("fit", ["--dx", "--dt", "--solver-dx"]),
    ],
)
def test_grid_and_time_options_say_they_are_scaled(command, flags, capsys):
    # with --height a newcomer reads --t-end 0.2 as seconds; it is 0.2 scaled units
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for flag in flags:
        entry = f"{flag} {flag[2:].upper().replace('-', '_')} "
        help_text = out.rsplit(entry, 1)[1].split(" --")[0]
        assert "in the scaled units of eq. 3" in help_text, (flag, help_text)


def test_ctrl_c_is_one_line_exit_130_and_leaves_no_file(tmp_path, capsys, monkeypatch):
    import skgranular.solver

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(skgranular.solver, "simulate_collapse", interrupted)
    out = tmp_path / "a.csv"
    assert run("simulate --aspect-ratio 1 --output {out}", out=out) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["skgranular simulate: interrupted; no partial output written"]
    assert list(tmp_path.iterdir()) == []


def test_fit_takes_the_conservative_framework_and_an_auto_radius(tmp_path):

    model = tmp_path / "m.joblib"
    cmd = "fit --framework conservative --radius auto --aspect-ratios 0.5 1.5 --dx 0.04"
    cmd += " --dt 0.02 --n-centers 300 --epsilon 10 --solver-dx 0.02 --output {model} --quiet"
    assert run(cmd, model=model) == 0
    stencil = load_model(model).pipeline_[0]
    assert type(stencil).__name__ == "ConservativeStencilTransformer"
    assert stencil.radius_ == max(1, int(np.ceil(stencil.courant_number_)))


def test_a_bad_radius_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["fit", "--radius", "0", "--aspect-ratios", "1", "--output", "x"])
    assert exit_info.value.code == 2
    assert "must be a positive integer or 'auto', got '0'" in capsys.readouterr().err


# -- every option given is used or refused, in one line (issue 23) ------------------------


def one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"skgranular {command}: error: ") and "Traceback" not in err[0]
    assert "[Errno" not in err[0], err[0]
    return err[0]


def path_options():
    """Every option of every subcommand that takes a path, as (command, flag, kind)."""
    from skgranular.cli.parser import _file, _folder, _parser

    parser = _parser()
    found = []
    for command, sub in parser.commands.items():
        for action in sub._actions:
            if action.option_strings and action.type in (_file, _folder):
                found.append((command, action.option_strings[0], action.type.__name__[1:]))
    return found


def test_every_option_that_takes_text_is_a_path_checked_as_one():
    from skgranular.cli.parser import _parser

    parser = _parser()
    for command, sub in parser.commands.items():
        for action in sub._actions:
            takes_text = action.option_strings and action.nargs != 0 and action.type is None
            assert not (takes_text and action.choices is None), (command, action.option_strings)
    assert len(path_options()) == 10


@pytest.mark.parametrize(("command", "flag", "kind"), path_options())
def test_an_empty_path_is_refused_naming_the_option(
    tmp_path, monkeypatch, capsys, command, flag, kind
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main([command, flag, ""])
    assert exit_info.value.code == 2
    line = one_line_error(capsys, command)
    assert f"argument {flag}: an empty path names no {kind}" in line and "''" in line
    assert list(tmp_path.iterdir()) == []


def test_simulate_with_an_empty_output_writes_nothing_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        run("simulate --aspect-ratio 1 --dx 0.02 --output=")
    assert exit_info.value.code == 2
    assert "argument --output:" in one_line_error(capsys, "simulate")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("options", "named"),
    [
        # issue 23: simulate and forecast refuse --friction and --gravity without --height;
        # fit took them, and --h0, without --trajectories, and trained with the defaults
        ("--friction 40 10 --gravity 3 --h0 0.5", "--h0 0.5, --friction 40 10, --gravity 3"),
        ("--h0 0.5", "--h0 0.5 scales"),
        ("--friction 40 10", "--friction 40 10 scales"),
        ("--gravity 3", "--gravity 3 scales"),
    ],
)
def test_fit_refuses_the_scaling_options_without_trajectories(tmp_path, capsys, options, named):
    model = tmp_path / "m.npz"
    assert run(f"fit --aspect-ratios 1 {options} --output {{model}}", model=model) == 2
    line = one_line_error(capsys, "fit")
    assert named in line and "--trajectories" in line and "--aspect-ratios" in line
    assert list(tmp_path.iterdir()) == []


def test_simulate_and_forecast_refuse_the_same_combination(capsys):
    # the rule fit now follows: an angle or g with no dimensional column is an error
    assert run("simulate --aspect-ratio 1 --friction 40 10 --gravity 3") == 2
    assert "give --height too" in one_line_error(capsys, "simulate")
    assert run("forecast --model m.npz --aspect-ratio 1 --friction 40 10") == 2
    assert "give --height too" in one_line_error(capsys, "forecast")


def test_fit_refuses_angles_without_h0_before_reading_anything(tmp_path, capsys):
    # the file does not exist: the options are refused first, naming them, not the file
    cmd = "fit --trajectories {csv} --friction 40 10 --gravity 3 --output {model}"
    assert run(cmd, csv=tmp_path / "no.csv", model=tmp_path / "m.npz") == 2
    assert "--friction 40 10 and --gravity 3 scale dimensional profiles: give --h0 too" in (
        one_line_error(capsys, "fit")
    )


@pytest.mark.parametrize(
    ("command", "flag"),
    [
        ("reproduce", "--output-dir"),
        ("reproduce", "--memory"),
        ("fit --aspect-ratios 1 --output {out}", "--memory"),
    ],
)
def test_a_folder_option_naming_a_file_is_one_line(tmp_path, monkeypatch, capsys, command, flag):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("not a folder")
    cmd = f"{command} {flag} FILE"
    assert run(cmd, out=tmp_path / "m.npz") == 2
    line = one_line_error(capsys, command.split()[0])
    assert f"{flag} 'FILE' exists and is not a folder" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]  # nothing made, no output dir


@pytest.mark.parametrize("flag", ["--output-dir", "--memory"])
def test_a_folder_option_inside_a_file_is_one_line(tmp_path, monkeypatch, capsys, flag):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("not a folder")
    assert run(f"reproduce {flag} FILE/sub") == 2
    line = one_line_error(capsys, "reproduce")
    assert f"{flag} 'FILE/sub' is inside" in line and "which is not a folder" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


@pytest.mark.parametrize("flag", ["--output-dir", "--memory"])
@pytest.mark.parametrize("inside", [False, True])
def test_a_folder_option_where_nothing_can_be_made_is_one_line(
    tmp_path, monkeypatch, capsys, flag, inside
):
    # it was "[Errno 2] No such file or directory: '/proc/res'", without the flag
    import skgranular.experiments

    def no_work(*args, **kwargs):
        raise AssertionError("the work ran before the folder was checked")

    monkeypatch.setattr(skgranular.experiments, "reproduce", no_work)
    folder = _unwritable_folder(tmp_path)
    path = os.path.join(folder, "res") if inside else folder
    assert run(f"reproduce {flag} {path}") == 2
    line = one_line_error(capsys, "reproduce")
    assert f"{flag} {path!r}: the folder {folder!r} takes no new file or folder" in line


def test_a_bad_output_path_names_its_option(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a.npz").write_text("old")
    assert run("simulate --aspect-ratio 1 --dx 0.02 --output a.npz") == 2
    line = one_line_error(capsys, "simulate")
    assert "--output: 'a.npz' already exists; use --force to replace it" in line
    assert run("simulate --aspect-ratio 1 --dx 0.02 --figure nowhere/f.png") == 2
    assert "--figure: the folder" in one_line_error(capsys, "simulate")


def _unwritable_folder(tmp_path):
    """A folder that takes no new file, for root too where there is /proc."""
    if os.path.isdir("/proc"):
        try:
            fd, tmp = tempfile.mkstemp(dir="/proc")
        except OSError:
            return "/proc"
        os.close(fd)
        os.unlink(tmp)
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    if os.access(folder, os.W_OK):
        pytest.skip("no folder here refuses new files (root without /proc)")
    return str(folder)


@pytest.mark.parametrize("command", ["simulate", "fit", "forecast"])
def test_an_output_folder_that_takes_no_file_is_refused_before_the_work(
    tmp_path, monkeypatch, capsys, command
):
    # the column was simulated (or the model fitted) first, then the write failed
    import skgranular.forecasting
    import skgranular.solver

    def no_work(*args, **kwargs):
        raise AssertionError("the work ran before the output path was checked")

    monkeypatch.setattr(skgranular.solver, "simulate_collapse", no_work)
    monkeypatch.setattr(skgranular.forecasting, "CollapseForecaster", no_work)
    monkeypatch.setattr("skgranular.cli.commands._load_model", no_work)
    folder = _unwritable_folder(tmp_path)
    output = os.path.join(folder, "out.npz")
    argv = {
        "simulate": "simulate --aspect-ratio 1 --dx 0.02 --output {out}",
        "fit": "fit --aspect-ratios 0.5 1.5 --output {out}",
        "forecast": "forecast --model m.npz --aspect-ratio 1 --output {out}",
    }[command]
    assert run(argv, out=output) == 2
    line = one_line_error(capsys, command)
    assert line.startswith(f"skgranular {command}: error: --output: ")
    assert f"cannot write {output!r}: its folder" in line
    assert not os.path.exists(output)


def test_fit_defaults_follow_the_framework(tmp_path):
    # the default configuration's values for its framework, the paper's for the others
    from skgranular.core.defaults import PAPER_PIPELINE, PIPELINE_DEFAULTS

    def fitted(*flags):
        model = tmp_path / f"m{len(list(tmp_path.iterdir()))}.npz"
        cmd = "fit --aspect-ratios 1.0 --dx 0.05 --dt 0.025 --n-centers 40 --solver-dx 0.05"
        assert run(f"{cmd} {' '.join(flags)} --output {{model}} --quiet", model=model) == 0
        return load_model(model).pipeline_

    default = fitted()
    assert type(default[0]).__name__ == "ConservativeStencilTransformer"
    assert default[0].radius == PIPELINE_DEFAULTS["framework_params"]["radius"] == 3
    assert default[-1].epsilon == PIPELINE_DEFAULTS["epsilon"]
    assert default[-1].center_selection == "farthest"
    paper = fitted("--framework", "eulerian")
    assert paper[0].radius == 1 and paper[-1].epsilon == PAPER_PIPELINE["epsilon"]
    assert paper[-1].alpha == PAPER_PIPELINE["alpha"] and paper[-1].center_selection == "random"
    given = fitted("--epsilon", "3", "--centers", "kmeans", "--radius", "2")
    assert given[-1].epsilon == 3 and given[-1].center_selection == "kmeans"
    assert given[0].radius == 2


def test_forecast_takes_a_two_grid_model_and_ensembles_the_part_of_the_column(tmp_path, capsys):
    from skgranular import TwoGridForecaster, save_model
    from skgranular.core.scaling import column_width_from_aspect_ratio
    from skgranular.forecasting.forecaster import rbf_pipeline

    def part(dx, dt):
        pipe = rbf_pipeline("conservative", dx=dx, dt=dt, epsilon=3.0, n_centers=300)
        return CollapseForecaster(pipe, solver_dx=0.01, extrapolation_share=None)

    model = TwoGridForecaster(
        part(0.08, 0.02), part(0.02, 0.01),
        narrow_width=float(column_width_from_aspect_ratio(3.0)),
        narrow_training_width=float(column_width_from_aspect_ratio(2.0)),
    ).fit([1.0, 2.0, 3.0, 4.0])  # fmt: skip
    path = tmp_path / "two.npz"
    save_model(model, path)
    for a, dx in (("3.5", 0.02), ("1.5", 0.08)):
        fc = tmp_path / f"f{a}.npz"
        cmd = "forecast --model {model} --aspect-ratio " + a + " --on-failure flag --output {fc}"
        assert run(cmd, model=path, fc=fc) == 0
        saved = CollapseTrajectory.load(fc)
        assert saved.dx == pytest.approx(dx)  # the part its width routes it to
        [expected] = model.predict([float(a)])
        np.testing.assert_array_equal(saved.h, expected.h)
    # --ensemble: members like the part the column's width routes it to, refitted on
    # that part's training columns (the narrow part's: A = 2, 3 and 4), as in Python
    from sklearn.base import clone

    from skgranular import CollapseEnsemble

    capsys.readouterr()
    fc = tmp_path / "ens.npz"
    cmd = "forecast --model {model} --aspect-ratio 3.5 --ensemble 3 --output {fc}"
    assert run(cmd, model=path, fc=fc) == 0
    out = capsys.readouterr().out
    assert "narrow part forecasts A = 3.5" in out and "on its 3 training columns" in out
    assert "90 % interval unbounded" in out  # three columns calibrate at most 75 %
    narrow = model.narrow_
    ensemble = CollapseEnsemble(clone(narrow), n_members=3, random_state=0,
                                interval="conformal")  # fmt: skip
    [expected] = ensemble.fit(narrow.training_trajectories_).predict([3.5])
    saved = CollapseTrajectory.load(fc)
    assert saved.dx == pytest.approx(0.02)
    np.testing.assert_allclose(saved.h, expected.mean, rtol=0, atol=1e-12)


def test_forecast_takes_an_averaged_model_and_ensembles_like_its_first_member(tmp_path, capsys):
    from sklearn.base import clone

    from skgranular import AveragedForecaster, CollapseEnsemble, save_model
    from skgranular.forecasting.forecaster import rbf_pipeline

    pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, epsilon=3.0, n_centers=200)
    member = CollapseForecaster(pipe, solver_dx=0.02, extrapolation_share=None)
    model = AveragedForecaster(member, n_members=3, random_state=0).fit([0.5, 1.0, 2.0])
    path = tmp_path / "averaged.npz"
    save_model(model, path)
    fc = tmp_path / "f.npz"
    assert run("forecast --model {model} --aspect-ratio 1.5 --output {fc}", model=path, fc=fc) == 0
    [expected] = model.predict([1.5])
    np.testing.assert_array_equal(CollapseTrajectory.load(fc).h, expected.h)
    capsys.readouterr()
    fc = tmp_path / "ensemble.npz"
    cmd = "forecast --model {model} --aspect-ratio 1.5 --ensemble 3 --output {fc}"
    assert run(cmd, model=path, fc=fc) == 0
    assert "averages 3 members" in capsys.readouterr().out
    first = model.members_[0]
    ensemble = CollapseEnsemble(clone(first), n_members=3, random_state=0, interval="conformal")
    [expected] = ensemble.fit(first.training_trajectories_).predict([1.5])
    np.testing.assert_allclose(CollapseTrajectory.load(fc).h, expected.mean, rtol=0, atol=1e-12)


def test_forecast_ensemble_of_two_members_calibrates_on_two_folds(tmp_path, capsys):
    """``--ensemble 2`` was refused with the Python arguments of CollapseEnsemble
    (calibration_folds=3 and n_members=2) after the command line had said 2 or more
    would do; ``--ensemble 1`` said from 1."""
    model = tmp_path / "m.npz"
    fit = "fit --aspect-ratios 0.5 1 2 --dx 0.04 --dt 0.02 --solver-dx 0.02 --n-centers 200"
    assert run(fit + " --output {model} --quiet", model=model) == 0
    cmd = "forecast --model {model} --aspect-ratio 1.0 --ensemble 2"
    assert run(cmd, model=model) == 0
    out = capsys.readouterr().out
    # the calibrated estimate, then the members' mean profile, each named as what it is
    assert "calibrated on" in out and "\nthe members' mean profile A = 1: " in out
    assert run("forecast --model {model} --aspect-ratio 1.0 --ensemble 1", model=model) == 2
    err = capsys.readouterr().err
    assert "--ensemble must be a number of members from 2 to" in err and "got 1." in err


def test_forecast_takes_the_training_materials_angles_unless_given(tmp_path, capsys):
    """A model fitted on columns of one material (34 / 26 degrees) forecasts a column in
    metres in that material's angles when the command line gives none, and says so; the
    package's 27.4 / 22 would put the column at another scaled width (and the runout
    elsewhere).  --friction overrides; a model of aspect ratios records no material."""
    from skgranular import PhysicalColumn, simulate_collapse
    from skgranular.io import save_profiles

    files = []
    for a in (1.0, 1.5, 2.0):
        run_ = simulate_collapse(column=PhysicalColumn(0.1, 0.1 / a, 34, 26), dx=0.01)
        files.append(tmp_path / f"a{a}.csv")
        save_profiles(run_, files[-1], units="physical")
    fit = (
        "fit --trajectories {a} {b} {c} --h0 0.1 --friction 34 26 --dx 0.04 --dt 0.02 "
        "--n-centers 300 --epsilon 10 --alpha 1e-4 --output {m}"
    )
    assert run(fit, a=files[0], b=files[1], c=files[2], m=tmp_path / "m.npz") == 0
    capsys.readouterr()
    forecast = "forecast --model {m} --height 0.1 --width 0.08"
    run(forecast, m=tmp_path / "m.npz")
    out = capsys.readouterr().out
    assert "training columns record phi = 34 deg, delta = 26 deg" in out
    assert "(A = 1.25, phi = 34 deg, delta = 26 deg)" in out
    # with --gravity the note said the training columns record g = 3.7, which they do not
    run(forecast + " --gravity 3.7", m=tmp_path / "m.npz")
    out = capsys.readouterr().out
    assert (
        "training columns record phi = 34 deg, delta = 26 deg: the column takes them "
        "(--friction overrides), with g = 3.7 of --gravity" in out
    )
    assert "g = 3.7:" not in out
    run(forecast + " --friction 27.4 22", m=tmp_path / "m.npz")
    out = capsys.readouterr().out
    assert "training columns record" not in out and "phi = 27.4 deg, delta = 22 deg" in out
    run("fit --aspect-ratios 1 1.5 --dx 0.04 --dt 0.02 --n-centers 300 --output {m}",
        m=tmp_path / "a.npz")  # fmt: skip
    capsys.readouterr()
    run(forecast, m=tmp_path / "a.npz")
    out = capsys.readouterr().out
    assert "training columns record" not in out and "phi = 27.4 deg, delta = 22 deg" in out


def test_fit_names_the_flag_of_a_stencil_finer_than_the_data(tmp_path, capsys):
    from skgranular import simulate_collapse
    from skgranular.io import save_profiles

    save_profiles(simulate_collapse(aspect_ratio=1.0, dx=0.01, output_interval=0.02),
                  tmp_path / "a.csv")  # fmt: skip
    code = run("fit --trajectories {a} --dt 0.005 --dx 0.04 --output {m}",
               a=tmp_path / "a.csv", m=tmp_path / "m.npz")  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert "dt=0.005 is finer than the trajectory's output interval 0.02" in err
    assert "(the stencil's dt is --dt)" in err


def _csv_in_metres(path, aspect_ratio, h0=0.1):
    """A CSV of profiles in metres from elsewhere (no skgranular records)."""
    from skgranular import simulate_collapse

    traj = simulate_collapse(aspect_ratio, dx=0.02, output_interval=0.01)
    rows = [
        f"{t * 0.1:.6g},{x * h0:.6g},{h * h0:.6g}"
        for t, hs in zip(traj.t, traj.h, strict=True)
        for x, h in zip(traj.x, hs, strict=True)
    ]
    path.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    return path


def test_fit_warnings_are_one_line_on_stderr_also_with_quiet(tmp_path, capsys):
    # they were printed on stdout, dropped with --quiet (whose help says "nothing but
    # warnings and errors"), and the readers' were Python warnings with a source line
    a = _csv_in_metres(tmp_path / "a.csv", 1.0)
    cmd = "fit --trajectories {a} --h0 0.04 --dx 0.04 --dt 0.02 --n-centers 30"
    cmd += " --solver-dx 0.02 --output {m} --quiet"
    assert run(cmd, a=a, m=tmp_path / "m.npz") == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    [line] = [ln for ln in captured.err.splitlines() if "same units" in ln]
    assert line.startswith("skgranular fit: warning: ") and "a.csv" in line
    assert "UserWarning" not in captured.err


def test_fit_prints_the_warnings_that_led_to_its_error(tmp_path, capsys):
    # h0 in other units than the file's: the warning says so, before the error it causes
    a = _csv_in_metres(tmp_path / "a.csv", 1.0)
    cmd = "fit --trajectories {a} --h0 10 --output {m} --quiet"
    assert run(cmd, a=a, m=tmp_path / "m.npz") == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("skgranular fit: warning: ") and "same units" in err[0]
    assert err[-1].startswith("skgranular fit: error: ")
    assert not (tmp_path / "m.npz").exists()


def test_fit_names_the_solver_dx_flag_for_the_solvers_error(capsys):
    # the solver's refusal of dx=1e-09 was said to be "the stencil's dx", --dx
    argv = ["fit", "--aspect-ratios", "0.5", "--solver-dx", "1e-9", "--output", "x.npz"]
    assert main(argv) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert "dx=1e-09" in line and line.endswith("(the solver's dx is --solver-dx)")
    assert "--dx)" not in line


def test_the_ensemble_summary_says_why_an_interval_is_unbounded():
    """Twelve columns calibrate 90 %; two whose truth never came to rest score as infinite,
    and the stop time's interval is unbounded: the summary said "12 training columns
    calibrate at most 92%", which does not forbid 90 %."""
    from skgranular import EnsembleForecast
    from skgranular.cli._columns import ensemble_summary
    from skgranular.forecasting.conformal import ConformalCalibration

    x = np.array([0.25, 0.75])
    members = [CollapseTrajectory(t=[0.0, 1.0], x=x, h=[[1.0, 0.0], [0.5, c]],
                                  u=np.zeros((2, 2)), column_width=0.5)
               for c in (0.1, 0.3)]  # fmt: skip
    n = 12
    residuals = np.linspace(-0.01, 0.01, n)
    stop = residuals.copy()
    stop[:2] = np.nan  # their truths never came to rest
    scores = {"runout_distance": residuals, "stopping_time": stop, "final_wall_height": residuals}
    cal = ConformalCalibration([np.full(3, 0.1)] * n, scores, np.linspace(0.5, 2.0, n), [0] * n,
                               quantity_definitions="interpolated")  # fmt: skip
    forecast = EnsembleForecast(members, calibration=cal)
    assert np.isfinite(forecast.quantity_band("runout_distance", 0.9)).all()
    assert forecast.quantity_band("stopping_time", 0.9) == (-np.inf, np.inf)
    text = ensemble_summary(forecast, None)
    assert "(90 % interval unbounded: too many of the 12 training columns have no score" in text
    assert "calibrate at most" not in text
    five = {k: v[:5] for k, v in scores.items()}
    few = ConformalCalibration([np.full(3, 0.1)] * 5, five, np.linspace(0.5, 2.0, 5), [0] * 5)
    text = ensemble_summary(EnsembleForecast(members, calibration=few), None)
    assert "90 % interval unbounded: 5 training columns calibrate at most 83%" in text
    refused = EnsembleForecast(members, calibration=cal, refusal="A=9: outside the training range")
    assert "90 % interval unbounded, refused: A=9: outside the training range" in ensemble_summary(
        refused, None
    )


@pytest.mark.parametrize(
    "args, message",
    [
        ("--aspect-ratio -1", "--aspect-ratio must be a positive finite number, got -1.0."),
        ("--aspect-ratio nan", "--aspect-ratio must be a positive finite number, got nan."),
        ("--column-width -2", "--column-width must be a positive finite number, got -2.0."),
        ("--column-width 0", "--column-width must be a positive finite number, got 0.0."),
    ],
)
def test_simulate_names_the_flag_of_a_bad_column(args, message, capsys):
    # they were "aspect_ratio must be ..." and "column_width must be ...": the solver's names
    assert main(["simulate", *args.split()]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line == f"skgranular simulate: error: {message}"


@pytest.mark.parametrize(
    "args, named",
    [
        ("--aspect-ratio 1000", "(dx is --dx)"),  # too coarse a cell for the column
        ("--aspect-ratio 1 --dx 3e-5", "(dx is --dx)"),  # too many cell updates
        ("--aspect-ratio 1 --output-interval 1e-7", "(output_interval is --output-interval)"),
    ],
)
def test_simulate_names_the_flags_of_the_solvers_refusals(args, named, capsys):
    # the solver's errors name dx= and output_interval=, which the command line has not
    assert main(["simulate", *args.split()]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("skgranular simulate: error: ") and line.endswith(named)


def test_fit_says_the_flags_that_scale_a_csv_in_metres(tmp_path, capsys):
    """A CSV in metres refused for its scaling was told to be loaded with h0= and
    internal_friction_angle=, load_profiles' arguments: the command line's are said too."""
    from skgranular import PhysicalColumn, simulate_collapse
    from skgranular.io import save_profiles

    csv = tmp_path / "sand.csv"
    traj = simulate_collapse(column=PhysicalColumn(0.1, 0.05, 34, 26, g=3.7), dx=0.02)
    save_profiles(traj, csv, units="physical")
    hint = "For this file, on the command line: --h0 0.1 --friction 34 26 --gravity 3.7."
    for flags in ("", " --h0 0.1", " --h0 0.2 --friction 34 26 --gravity 3.7"):
        code = run("fit --trajectories {csv} --output {m}" + flags, csv=csv, m=tmp_path / "m")
        [line] = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and line.endswith(hint), line
    # another refusal of the same file gets no such hint
    csv.write_text("\n".join(csv.read_text().splitlines()[:-1]) + "\n")  # the trailer cut
    code = run("fit --trajectories {csv} --h0 0.2 --output {m}", csv=csv, m=tmp_path / "m")
    [line] = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "incomplete" in line and "on the command line" not in line


def test_fit_warns_of_a_file_in_metres_read_without_h0(tmp_path, capsys):
    # a CSV in metres from elsewhere, without --h0, was learnt as a column 0.1 high in the
    # model's units, in silence; the second file is missing, so nothing is fitted
    a = _csv_in_metres(tmp_path / "a.csv", 1.0, h0=0.1)
    code = run("fit --trajectories {a} {b} --output {m}", a=a, b=tmp_path / "b.csv",
               m=tmp_path / "m.npz")  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 2
    assert err[0].startswith("skgranular fit: warning: --trajectories ") and "a.csv" in err[0]
    assert "no --h0" in err[0] and "tallest height is 0.1:" in err[0]
    assert err[1].startswith("skgranular fit: error: --trajectories: ") and "b.csv" in err[1]
    # a file in the model's units starts 1 high: no warning
    scaled = tmp_path / "s.npz"
    assert run("simulate --aspect-ratio 1 --dx 0.02 --output {s} --quiet", s=scaled) == 0
    code = run("fit --trajectories {s} {b} --output {m}", s=scaled, b=tmp_path / "b.csv",
               m=tmp_path / "m.npz")  # fmt: skip
    [line] = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and line.startswith("skgranular fit: error: ")


def test_fit_warns_of_a_file_given_twice(tmp_path, capsys, monkeypatch):
    # the same file twice (once by another spelling of its path) was learnt from twice,
    # in silence; the third file is missing, so nothing is fitted
    scaled = tmp_path / "s.npz"
    assert run("simulate --aspect-ratio 1 --dx 0.02 --output {s} --quiet", s=scaled) == 0
    monkeypatch.chdir(tmp_path)
    code = run("fit --trajectories {s} s.npz {b} --output {m}", s=scaled, b=tmp_path / "b.csv",
               m=tmp_path / "m.npz")  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 2, err
    assert err[0].startswith("skgranular fit: warning: --trajectories 's.npz' is the file ")
    assert str(scaled) in err[0] and "forecast --ensemble refuses" in err[0]
    assert err[1].startswith("skgranular fit: error: --trajectories: ") and "b.csv" in err[1]
    # two different files: no warning
    other = tmp_path / "o.npz"
    assert run("simulate --aspect-ratio 2 --dx 0.02 --output {o} --quiet", o=other) == 0
    code = run("fit --trajectories {s} {o} {b} --output {m}", s=scaled, o=other,
               b=tmp_path / "b.csv", m=tmp_path / "m.npz")  # fmt: skip
    [line] = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and line.startswith("skgranular fit: error: ")


def test_fit_does_not_warn_of_a_scaled_file_that_starts_low(tmp_path, capsys):
    # a skgranular file in the model's units may start at any height (a mound 0.3 high);
    # the warning's advice, --h0, is refused for it, so it must not be given
    from skgranular.io.writing import save_profiles
    from skgranular.solver import simulate_flow

    x = (np.arange(40) + 0.5) * 0.05
    flow = simulate_flow(np.where(x < 0.5, 0.3, 0.0), dx=0.05, t_end=0.2, output_interval=0.05)
    paths = [tmp_path / "flow.npz", tmp_path / "flow.csv"]
    flow.save(paths[0])
    save_profiles(flow, paths[1])
    for path in paths:
        code = run("fit --trajectories {f} {b} --output {m}", f=path, b=tmp_path / "b.csv",
                   m=tmp_path / "m.npz")  # fmt: skip
        [line] = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and line.startswith("skgranular fit: error: ") and "b.csv" in line
    # the same heights in a CSV from elsewhere (no record of its units) are warned of
    plain = tmp_path / "plain.csv"
    rows = [f"{float(t)!r},{float(xx)!r},{float(hh)!r}" for t, h in zip(flow.t, flow.h, strict=True)
            for xx, hh in zip(flow.x, h, strict=True)]  # fmt: skip
    plain.write_text("t,x,h\n" + "\n".join(rows) + "\n")
    code = run("fit --trajectories {f} {b} --output {m}", f=plain, b=tmp_path / "b.csv",
               m=tmp_path / "m.npz")  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 2 and "tallest height is 0.3" in err[0]


def test_help_states_the_defaults_each_command_uses(capsys):
    from skgranular.cli.parser import _parser

    parser = _parser()
    texts = {}
    for command in ("simulate", "fit", "forecast"):
        with pytest.raises(SystemExit):
            parser.parse_args([command, "--help"])
        texts[command] = " ".join(capsys.readouterr().out.split())
    # simulate's --friction and --gravity are the package's defaults; forecast's those of
    # the model's training material (its --gravity said 9.81 alone)
    simulate = "DELTA < PHI (default 27.4 22) --gravity GRAVITY g in m/s^2 (default 9.81)"
    assert simulate in texts["simulate"]
    assert "training columns" not in texts["simulate"]
    assert (
        "--gravity GRAVITY g in m/s^2 (default that of the model's training columns when they "
        "all record one material and --friction is not given, else 9.81)" in texts["forecast"]
    )
    # the reference solver runs at min(solver_dx, dx)
    assert "it runs at the smaller of this and --dx (default 0.005)" in texts["fit"]
    assert "(exit status 2)" in texts["forecast"] and "exit status 3)" in texts["forecast"]
