"""The command line covers the workflow: simulate, fit, forecast, with clean errors."""

import numpy as np
import pytest

from skgranular import CollapseTrajectory
from skgranular.cli import main


def test_simulate_fit_forecast(tmp_path, capsys):
    traj = tmp_path / "a05.npz"
    assert main(["simulate", "--aspect-ratio", "0.5", "--dx", "0.01", "--output-interval",
                 "0.01", "--output", str(traj), "--figure", str(tmp_path / "a.png")]) == 0  # fmt: skip
    saved = CollapseTrajectory.load(traj)
    assert saved.aspect_ratio == 0.5 and saved.t_rest is not None
    out = capsys.readouterr().out
    assert f"at rest at t = {saved.t_rest:.4g}" in out
    model = tmp_path / "m.joblib"
    assert main(["fit", "--trajectories", str(traj), "--aspect-ratios", "1.5", "--dx", "0.04",
                 "--dt", "0.01", "--n-centers", "800", "--epsilon", "100", "--solver-dx",
                 "0.01", "--output", str(model), "--quiet"]) == 0  # fmt: skip
    csv = tmp_path / "a05.csv"
    assert main(["simulate", "--aspect-ratio", "0.5", "--dx", "0.02", "--output", str(csv),
                 "--quiet"]) == 0  # fmt: skip
    assert csv.read_text().splitlines()[0] == "t,x,h,u"
    fc = tmp_path / "f.npz"
    status = main(["forecast", "--model", str(model), "--aspect-ratio", "1.0", "--output",
                   str(fc), "--figure", str(tmp_path / "f.png"), "--on-failure", "flag"])  # fmt: skip
    forecast = CollapseTrajectory.load(fc)
    assert status == (0 if forecast.settings["rollout_status"] == "ok" else 3)
    assert forecast.aspect_ratio == 1.0 and np.all(forecast.h >= 0)
    assert (tmp_path / "f.png").stat().st_size > 1000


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
