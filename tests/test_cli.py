"""The command line covers the workflow: simulate, fit, forecast, with clean errors."""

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
    assert f"at rest at t = {saved.t_rest:.4g}" in out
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


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--aspect-ratio", "-1"], "aspect_ratio must be a positive finite number"),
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


@pytest.mark.parametrize("command", ["simulate", "fit", "forecast", "reproduce"])
def test_every_subcommand_that_writes_takes_force(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "--force" in capsys.readouterr().out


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
