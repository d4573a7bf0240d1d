"""The paper's experiments in quick mode: they run, write their outputs, and give
numbers a data-driven collapse model should reach."""

import json

import pytest

from skgranular.cli import main
from skgranular.experiments import results_table


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    status = main(["reproduce", "--output-dir", str(out), "--quiet"])
    assert status == 0
    return out, json.loads((out / "results.json").read_text())


def test_reproduce_writes_figures_and_tables(quick_run):
    out, results = quick_run
    for name in [
        "fig3_validation.png",
        "fig4_generalisation.png",
        "fig5_dx.png",
        "fig6_dt.png",
        "results.md",
    ]:
        assert (out / name).stat().st_size > 1000, name
    assert (out / "results.md").read_text() == results_table(results)


def test_grid_search_picks_the_best_validated_setting(quick_run):
    _, results = quick_run
    for name, chosen in results["hyperparameters"].items():
        finite = [row for row in chosen["grid"] if row["rmse"] is not None]
        best = min(finite, key=lambda row: row["rmse"])
        assert (chosen["epsilon"], chosen["alpha"]) == (best["epsilon"], best["alpha"]), name
        assert chosen["validation_rmse"] == pytest.approx(best["rmse"])


def test_forecasts_of_unseen_columns_are_close_to_the_solver(quick_run):
    """Quick mode (dx = 0.02, 1500 centres): RMSE/h0 of eq. 18 within 5 % of h0 and the
    mass kept within 10 % for every unseen column, in both frameworks."""
    _, results = quick_run
    for name in ["eulerian", "lagrangian"]:
        for row in results["generalisation"][name]:
            assert row["rollout_status"] == "ok", row
            assert row["rmse"] < 0.05, row
            assert row["mass_drift"] < 0.1, row
