"""Ablation of the rollout levers: frameworks, stencil radius, dry depth, training noise.

Every row uses the same setup (the paper's generalisation experiment): learn from
the solver's A = 0.5 and 1.5 at dx = 0.01, dt = 0.005 with 1e4 centres, choose
epsilon and alpha on a fixed grid of 12 candidates (epsilon in {3, 10, 30, 100} x
alpha in {1e-6, 1e-4, 1e-2}) by the RMSE of eq. 18 on the validation columns
A = 0.625 and 1.125, refit with the best pair and forecast the unseen columns
A = 0.75, 1.0 and 1.25.  Columns: RMSE/h0 (eq. 18), final-profile RMS, runout
error (% of the solver's runout, front at h = 1e-2), largest mass drift, rollout
time per column, and the fraction of the 12 candidates whose validation rollouts
all ran.  Means over the three unseen columns.

    python benchmarks/studies/ablation.py --output ablation.json [--n-centers 10000] [--rows "a;b"]

A row ``name`` is one entry of ``ROWS`` below; ``--rows`` runs a subset.  The
results are printed as a Markdown table and written as JSON; rows already in the
output file are kept, not rerun.  The docs render their table from the committed file
(``docs/_ext/results_tables.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import numpy as np
from _common import ALPHAS, EPSILONS, add_quiet, markdown_table, progress
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
)
from skgranular.experiments import TEST, TRAIN, VALIDATE
from skgranular.forecasting.configurations import solve_configurations
from skgranular.metrics import failed_rollouts, final_profile_error, mass_drift, rollout_rmse

#: The conservative framework learning the whole flux (its first rows, before baselines).
WHOLE = {"flux_baseline": "none"}

#: name -> (framework class, its keyword arguments, training noise)
ROWS = {
    "eulerian (paper)": (EulerianStencilTransformer, {}, 0.0),
    "lagrangian (paper)": (LagrangianStencilTransformer, {}, 0.0),
    "eulerian, radius 2": (EulerianStencilTransformer, {"radius": 2}, 0.0),
    "eulerian, radius 3": (EulerianStencilTransformer, {"radius": 3}, 0.0),
    "eulerian, dry depth 1e-4": (EulerianStencilTransformer, {"dry_depth": 1e-4}, 0.0),
    "lagrangian, radius 2": (LagrangianStencilTransformer, {"radius": 2}, 0.0),
    "conservative, whole flux, radius 1": (
        ConservativeStencilTransformer,
        {"radius": 1, **WHOLE},
        0.0,
    ),
    "conservative, whole flux, radius 2": (
        ConservativeStencilTransformer,
        {"radius": 2, **WHOLE},
        0.0,
    ),
    "conservative, whole flux, radius 3": (
        ConservativeStencilTransformer,
        {"radius": 3, **WHOLE},
        0.0,
    ),
    "conservative, Rusanov baseline, radius 1": (
        ConservativeStencilTransformer,
        {"radius": 1, "flux_baseline": "rusanov"},
        0.0,
    ),
    "conservative, Rusanov baseline, radius 2": (
        ConservativeStencilTransformer,
        {"radius": 2, "flux_baseline": "rusanov"},
        0.0,
    ),
    "conservative, Rusanov baseline, radius 3": (
        ConservativeStencilTransformer,
        {"radius": 3, "flux_baseline": "rusanov"},
        0.0,
    ),
    "conservative, HLL baseline, radius 2": (
        ConservativeStencilTransformer,
        {"radius": 2, "flux_baseline": "hll"},
        0.0,
    ),
    "conservative, solver baseline, radius 1": (
        ConservativeStencilTransformer,
        {"radius": 1, "flux_baseline": "solver"},
        0.0,
    ),
    "conservative, solver flux baseline, radius 1": (
        ConservativeStencilTransformer,
        {"radius": 1, "flux_baseline": "solver_flux"},
        0.0,
    ),
    "eulerian, input noise 1e-3": (EulerianStencilTransformer, {}, 1e-3),
}


class NoisyRows(EulerianStencilTransformer):
    """Training lever: Gaussian noise of standard deviation ``noise`` (in height and
    speed units) added to the heights and velocities of the collected rows, as the
    graph-network simulators do, so the model learns to map slightly-off states back
    onto the data's."""

    def __init__(self, dx=0.01, dt=0.005, *, noise=1e-3, seed=0, **kwargs):
        super().__init__(dx=dx, dt=dt, **kwargs)
        self.noise = noise
        self.seed = seed

    def _collect_one(self, traj):
        rows, targets = super()._collect_one(traj)
        rng = np.random.default_rng(self.seed)
        wet = self._wet_sites(rows)
        noisy = rows[wet] + rng.normal(scale=self.noise, size=(int(wet.sum()), rows.shape[1]))
        width = rows.shape[1] // 2
        noisy[:, :width] = np.maximum(noisy[:, :width], 0.0)
        return np.concatenate((rows, noisy)), np.concatenate((targets, targets[wet]))


def pipeline(row: str, epsilon: float, alpha: float, n_centers: int):
    cls, kwargs, noise = ROWS[row]
    framework = NoisyRows(noise=noise, **kwargs) if noise else cls(dx=0.01, dt=0.005, **kwargs)
    regressor = MultiquadricRBFRegressor(
        epsilon=epsilon, n_centers=n_centers, alpha=alpha, random_state=0
    )
    return make_pipeline(framework, StandardScaler(), regressor)


def forecaster(pipe, memory):
    return CollapseForecaster(pipe, solver_dx=0.005, memory=memory, on_failure="flag")


def run_row(row: str, n_centers: int, memory) -> dict:
    grid = []
    for epsilon in EPSILONS:
        for alpha in ALPHAS:
            f = forecaster(pipeline(row, epsilon, alpha, n_centers), memory).fit(TRAIN)
            preds, refs = f.forecast_with_reference(VALIDATE)
            failed = failed_rollouts(preds)
            pairs = zip(refs, preds, strict=True)
            rmse = None if failed else float(np.mean([rollout_rmse(r, p) for r, p in pairs]))
            grid.append({"epsilon": epsilon, "alpha": alpha, "rmse": rmse, "failed": failed})
    working = [g for g in grid if g["rmse"] is not None]
    best = min(working, key=lambda g: g["rmse"]) if working else grid[0]
    f = forecaster(pipeline(row, best["epsilon"], best["alpha"], n_centers), memory)
    start = time.perf_counter()
    f.fit(TRAIN)
    fit_seconds = time.perf_counter() - start
    f.predict([TEST[0]])  # compile the kernels of this width
    start = time.perf_counter()
    preds = f.predict(TEST)
    rollout_seconds = (time.perf_counter() - start) / len(TEST)
    refs = solve_configurations(TEST, dx=0.005, output_interval=0.005, memory=memory)
    out = {"row": row, "epsilon": best["epsilon"], "alpha": best["alpha"], "grid": grid}
    out["candidates_rolling_out"] = len(working) / len(grid)
    out["fit_seconds"] = fit_seconds
    out["rollout_seconds"] = rollout_seconds
    out["failed"] = failed_rollouts(preds)
    pairs = zip(refs, preds, strict=True)
    ok = [(r, p) for r, p in pairs if p.settings["rollout_status"] == "ok"]
    runout = [
        abs(p.front_position(1e-2)[-1] - r.front_position(1e-2)[-1])
        / (r.front_position(1e-2)[-1] - r.column_width)
        for r, p in ok
    ]
    out["rmse"] = float(np.mean([rollout_rmse(r, p) for r, p in ok])) if ok else None
    out["final_rms"] = float(np.mean([final_profile_error(r, p) for r, p in ok])) if ok else None
    out["runout_error_percent"] = 100 * float(np.mean(runout)) if ok else None
    out["mass_drift"] = float(max(mass_drift(p) for p in preds))
    return out


def _cells(r: dict, percent: str = "") -> tuple:
    """One row's cells; ``percent`` follows a runout error (the docs' table: " %")."""

    def f(v, spec, unit=""):
        return "failed" if v is None else format(v, spec) + unit

    return (
        r["row"],
        f"{r['epsilon']:g}, {r['alpha']:g}",
        f(r["rmse"], ".4f"),
        f(r["final_rms"], ".4f"),
        f(r["runout_error_percent"], ".1f", percent),
        f"{r['mass_drift']:.1e}",
        f"{r['rollout_seconds']:.2f}",
        f"{round(12 * r['candidates_rolling_out'])} of 12",
    )


def table(results: list[dict]) -> str:
    head = (
        "configuration",
        "epsilon, alpha",
        "RMSE/h0",
        "final RMS",
        "runout error [%]",
        "mass drift",
        "rollout [s]",
        "candidates rolling out",
    )
    return markdown_table(head, [_cells(r) for r in results])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="ablation.json")
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--rows", default=";".join(ROWS), help="row names separated by ';'")
    parser.add_argument("--memory", default=None, help="cache of the solver's runs")
    add_quiet(parser)
    args = parser.parse_args()
    results = []
    if os.path.exists(args.output):  # resume: keep the rows already measured
        with open(args.output) as fh:
            results = [r for r in json.load(fh) if r["row"] in ROWS]
    done = {r["row"] for r in results}
    todo = [row for row in args.rows.split(";") if row not in done]
    with progress(args, len(todo), "ablation", unit="row") as bar:
        for row in todo:
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the grid visits unstable settings on purpose
                results.append(run_row(row, args.n_centers, args.memory))
            bar.update(what=row)
            bar.write(f"{row}: {time.perf_counter() - start:.0f} s")
            with open(args.output, "w") as fh:
                json.dump(results, fh, indent=2)
    print(table(results))


if __name__ == "__main__":
    main()
