"""Accuracy against rollout time: learned rollouts on coarse grids next to the solver.

The paper's generalisation setup (learn from the solver's A = 0.5 and 1.5, forecast
the unseen columns A = 0.75, 1.0 and 1.25) for configurations of framework, dx, dt,
stencil radius and number of centres.  For each configuration epsilon and alpha are
chosen by the RMSE/h0 of eq. 18 on the validation columns A = 0.625 and 1.125 (the test
columns play no part): the whole grid epsilon in {3, 10, 30, 100} x alpha in {1e-6,
1e-4, 1e-2} for up to ``GRID_CENTERS`` centres, and above that, where a fit takes tens
of seconds, a coordinate search (every epsilon at alpha = 1e-4, then every alpha at the
best epsilon; 6 fits), then the unseen columns are forecast and scored by
:func:`skgranular.metrics.rollout_rmse` against the solver at dx = 0.005.  Rollout
time: the median over ``--repeats`` runs of ``CollapseForecaster.predict`` of one
column (after a warm-up call, so numba compilation is not counted; the extrapolation
check is off, as it is no part of the rollout), next to the median over as many runs
of ``simulate_collapse(A, dx=0.005)`` (after a warm-up) on the same column, timed in
turns with the rollouts so that both see the same load on a shared machine
(``--numba-threads 1`` runs the compiled kernels on one thread, like the serial
solver).  A configuration meets the stretch target when its RMSE/h0 is at most 0.01
and its rollout is faster than the solver, both in the solver's own timing and in the
turns.

    python benchmarks/studies/accuracy_speed.py --memory cache --numba-threads 1 \\
        [--output docs/figures/levers/accuracy_speed.json] [--configs "a;b"] [--repeats 3]

A configuration ``name`` is one entry of ``CONFIGS`` below; ``--configs`` runs a subset,
and configurations already in the output file are kept, not rerun.  The figure
(``--figure``, default next to the JSON) plots RMSE/h0 against the rollout seconds on a
log-log axes, with the solver's time as a vertical line and the target 0.01 as a
horizontal one; grey crosses are the solver itself at each configuration's dx (outputs
every dt), timed and scored the same way, the fair baseline of a coarse grid (eq. 18
compares on the forecast's grid, to which the reference is remapped).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

import numpy as np
from _common import ALPHAS, EPSILONS, add_quiet, progress
from matplotlib.figure import Figure

from skgranular import CollapseForecaster, simulate_collapse
from skgranular.experiments import TEST, TRAIN, VALIDATE
from skgranular.forecasting.configurations import solve_configurations
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.metrics import mass_drift, rollout_rmse, runout_error

SOLVER_DX = 0.005
TARGET = 0.01
#: the whole grid is searched up to this many centres, a coordinate search above
GRID_CENTERS = 3_000

RUSANOV = {"flux_baseline": "rusanov"}
SUBSTEPPED = {"flux_baseline": "rusanov_substepped"}
SOLVER = {"flux_baseline": "solver_flux"}

#: name -> (framework, dx, dt, radius, n_centers[, framework parameters])
CONFIGS = {
    "eulerian 0.01/0.005 r1 10k (paper)": ("eulerian", 0.01, 0.005, 1, 10_000),
    "eulerian 0.01/0.005 r1 3k": ("eulerian", 0.01, 0.005, 1, 3_000),
    "eulerian 0.01/0.02 auto 3k": ("eulerian", 0.01, 0.02, "auto", 3_000),
    "eulerian 0.02/0.01 auto 3k": ("eulerian", 0.02, 0.01, "auto", 3_000),
    "eulerian 0.02/0.02 auto 3k": ("eulerian", 0.02, 0.02, "auto", 3_000),
    "eulerian 0.02/0.04 auto 3k": ("eulerian", 0.02, 0.04, "auto", 3_000),
    "eulerian 0.02/0.02 auto 1k": ("eulerian", 0.02, 0.02, "auto", 1_000),
    "eulerian 0.04/0.04 auto 1k": ("eulerian", 0.04, 0.04, "auto", 1_000),
    "eulerian 0.04/0.08 auto 1k": ("eulerian", 0.04, 0.08, "auto", 1_000),
    "eulerian 0.04/0.04 auto 300": ("eulerian", 0.04, 0.04, "auto", 300),
    "conservative 0.02/0.02 auto 3k": ("conservative", 0.02, 0.02, "auto", 3_000),
    "conservative 0.04/0.04 auto 1k": ("conservative", 0.04, 0.04, "auto", 1_000),
    # the conservative framework correcting the Rusanov flux (a sixth entry: parameters)
    "conservative rusanov 0.02/0.01 r3 3k": ("conservative", 0.02, 0.01, 3, 3_000, RUSANOV),
    "conservative rusanov 0.02/0.02 r3 3k": ("conservative", 0.02, 0.02, 3, 3_000, RUSANOV),
    "conservative rusanov 0.04/0.04 r3 1k": ("conservative", 0.04, 0.04, 3, 1_000, RUSANOV),
    "conservative rusanov 0.04/0.08 r3 1k": ("conservative", 0.04, 0.08, 3, 1_000, SUBSTEPPED),
    # the model correcting the bundled solver's fluxes on the coarse grid
    "conservative solver-flux 0.04/0.04 r1 300": ("conservative", 0.04, 0.04, 1, 300, SOLVER),
    "conservative solver-flux 0.02/0.02 r1 1k": ("conservative", 0.02, 0.02, 1, 1_000, SOLVER),
}

#: The first conservative rows were measured before the framework corrected a flux
#: baseline; they keep learning the whole flux, so that they rerun as documented.
FRAMEWORK_PARAMS = {"conservative": {"flux_baseline": "none"}}


def _forecaster(config, epsilon, alpha, memory) -> CollapseForecaster:
    framework, dx, dt, radius, n_centers, *extra = config
    params = {**FRAMEWORK_PARAMS.get(framework, {}), **(extra[0] if extra else {})}
    pipe = rbf_pipeline(framework, dx, dt, epsilon, n_centers, alpha, framework_params=params)
    pipe[0].set_params(radius=radius)
    return CollapseForecaster(
        pipe, solver_dx=SOLVER_DX, memory=memory, on_failure="flag", extrapolation_share=None
    )


def _errors(forecaster, columns, error=rollout_rmse) -> list:
    """``error`` (RMSE/h0 of eq. 18) per column; None where the rollout failed."""
    preds, refs = forecaster.forecast_with_reference(columns)
    return [
        error(r, p) if p.settings["rollout_status"] == "ok" else None
        for r, p in zip(refs, preds, strict=True)
    ]


def _mean(values):
    return None if any(v is None for v in values) else float(np.mean(values))


def median_seconds(func, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``func``.

    Parameters
    ----------
    func : callable
        Called with no arguments.
    repeats : int
        Number of timed calls.

    Returns
    -------
    float
    """
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run_config(name: str, memory, repeats: int) -> dict:
    """Choose epsilon and alpha by validation, forecast the unseen columns and time them.

    Parameters
    ----------
    name : str
        A key of ``CONFIGS``.
    memory : str or None
        Cache folder of the solver's runs.
    repeats : int
        Timed rollouts per column.

    Returns
    -------
    dict
        The configuration, every candidate's validation error, the chosen pair, the
        test errors per column, their mean and the median rollout seconds per column.
    """
    config = CONFIGS[name]
    tried: dict[tuple, dict] = {}

    def validate(epsilon, alpha):
        if (epsilon, alpha) not in tried:
            forecaster = _forecaster(config, epsilon, alpha, memory).fit(TRAIN)
            errors = _errors(forecaster, VALIDATE)
            failed = sum(e is None for e in errors)
            rmse = None if failed else float(np.mean(errors))
            tried[(epsilon, alpha)] = {
                "epsilon": epsilon, "alpha": alpha, "rmse": rmse, "failed": failed
            }  # fmt: skip
        return tried[(epsilon, alpha)]

    def rank(g):
        return np.inf if g["rmse"] is None else g["rmse"]

    if config[4] <= GRID_CENTERS:
        search = "grid"
        for epsilon in EPSILONS:
            for alpha in ALPHAS:
                validate(epsilon, alpha)
    else:
        search = "coordinate"
        first = min((validate(epsilon, 1e-4) for epsilon in EPSILONS), key=rank)
        for alpha in ALPHAS:
            validate(first["epsilon"], alpha)
    grid = list(tried.values())
    working = [g for g in grid if g["rmse"] is not None]
    best = min(working, key=lambda g: g["rmse"]) if working else grid[0]
    forecaster = _forecaster(config, best["epsilon"], best["alpha"], memory).fit(TRAIN)
    test = _errors(forecaster, TEST)
    runout = _errors(forecaster, TEST, runout_error)
    drift = [mass_drift(p) for p in forecaster.predict(TEST)]
    seconds, solver = [], []
    for column in TEST:
        forecaster.predict([column])  # warm-up: compile the kernels of this width
        simulate_collapse(column, dx=SOLVER_DX)
        # the rollout and the solver are timed in turns, so both see the same load
        roll, solve = [], []
        for _ in range(repeats):
            roll.append(median_seconds(lambda c=column: forecaster.predict([c]), 1))
            solve.append(median_seconds(lambda c=column: simulate_collapse(c, dx=SOLVER_DX), 1))
        seconds.append(statistics.median(roll))
        solver.append(statistics.median(solve))
    framework, dx, dt, radius, n_centers, *_ = config
    failed = sum(e is None for e in test)
    return {
        "name": name,
        "framework": framework,
        "dx": dx,
        "dt": dt,
        "radius_setting": radius,
        "radius": forecaster.pipeline_[0].stencil_radius(),
        "courant_number": forecaster.pipeline_[0].courant_number_,
        "n_centers": n_centers,
        "n_training_rows": forecaster.n_training_rows_,
        "epsilon": best["epsilon"],
        "alpha": best["alpha"],
        "validation_rmse": best["rmse"],
        "search": search,
        "grid": grid,
        "test_rmse": test,
        "rmse": None if failed else float(np.mean(test)),
        "runout_error": runout,
        "mean_runout_error": _mean(runout),
        "max_mass_drift": float(max(drift)),
        "failed": failed,
        "rollout_seconds": seconds,
        "mean_rollout_seconds": float(np.mean(seconds)),
        "solver_seconds": solver,
        "mean_solver_seconds": float(np.mean(solver)),
    }


def solver_seconds(repeats: int) -> dict:
    """Median wall time of the solver at dx = 0.005 per test column, after a warm-up.

    Parameters
    ----------
    repeats : int
        Timed runs per column.

    Returns
    -------
    dict
        Seconds per column and their mean.
    """
    simulate_collapse(TEST[0], dx=SOLVER_DX)  # warm-up: numba compilation
    per_column = [
        median_seconds(lambda a=a: simulate_collapse(a, dx=SOLVER_DX), repeats) for a in TEST
    ]
    return {"dx": SOLVER_DX, "seconds": per_column, "mean_seconds": float(np.mean(per_column))}


def coarse_solver(dx: float, dt: float, repeats: int, memory) -> dict:
    """The solver itself at a configuration's ``dx`` (outputs every ``dt``): its median
    wall time per test column and its RMSE/h0 (eq. 18) against the solver at dx = 0.005.

    Parameters
    ----------
    dx, dt : float
        Cell size and output interval.
    repeats : int
        Timed runs per column (after a warm-up).
    memory : str or None
        Cache folder of the reference runs.

    Returns
    -------
    dict
        Seconds and RMSE/h0 per column and their means.
    """
    refs = solve_configurations(TEST, dx=SOLVER_DX, output_interval=dt, memory=memory)
    simulate_collapse(TEST[0], dx=dx, output_interval=dt)  # warm-up
    seconds, rmse = [], []
    for a, ref in zip(TEST, refs, strict=True):
        seconds.append(
            median_seconds(lambda a=a: simulate_collapse(a, dx=dx, output_interval=dt), repeats)
        )
        rmse.append(rollout_rmse(ref, simulate_collapse(a, dx=dx, output_interval=dt)))
    return {
        "dx": dx,
        "dt": dt,
        "seconds": seconds,
        "mean_seconds": float(np.mean(seconds)),
        "rmse": rmse,
        "mean_rmse": float(np.mean(rmse)),
    }


def figure(results: dict, path: str) -> None:
    """RMSE/h0 against the rollout seconds (log-log); the solver's time and the target.

    Parameters
    ----------
    results : dict
        As written to the JSON: ``"configurations"`` and ``"solver"``.
    path : str
        The image file.
    """
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    colours = {
        "eulerian": "C0",
        "conservative": "C2",
        "conservative, Rusanov baseline": "C3",
        "conservative, solver-flux baseline": "C4",
        "lagrangian": "C1",
    }

    def kind(r):
        if "rusanov" in r["name"]:
            return f"{r['framework']}, Rusanov baseline"
        if "solver-flux" in r["name"]:
            return f"{r['framework']}, solver-flux baseline"
        return r["framework"]

    for r in results["configurations"]:
        if r["rmse"] is None:
            continue
        ax.scatter(r["mean_rollout_seconds"], r["rmse"], color=colours.get(kind(r), "k"))
        label = f"{r['dx']:g}/{r['dt']:g} r{r['radius']} {r['n_centers'] / 1000:g}k"
        ax.annotate(
            label, (r["mean_rollout_seconds"], r["rmse"]), fontsize=6, xytext=(3, 3),
            textcoords="offset points",
        )  # fmt: skip
    labelled = set()
    for c in results.get("coarse_solver", []):
        ax.scatter(c["mean_seconds"], c["mean_rmse"], color="0.5", marker="x")
        if c["dx"] not in labelled:  # one label per dx: the output interval barely matters
            labelled.add(c["dx"])
            ax.annotate(
                f"solver dx {c['dx']:g}", (c["mean_seconds"], c["mean_rmse"]), fontsize=6,
                color="0.4", xytext=(3, -8), textcoords="offset points",
            )  # fmt: skip
    if results.get("coarse_solver"):
        ax.scatter([], [], color="0.5", marker="x", label="solver at the configuration's dx")
    solver = results["solver"]["mean_seconds"]
    ax.axvline(solver, color="k", ls="--", lw=1, label=f"solver, dx = {SOLVER_DX:g}")
    ax.axhline(TARGET, color="r", ls=":", lw=1, label=f"target RMSE/h0 = {TARGET:g}")
    for framework, colour in colours.items():
        if any(kind(r) == framework for r in results["configurations"]):
            ax.scatter([], [], color=colour, label=framework)
    ax.set_xscale("log")
    ax.set_yscale("log")  # errors from 1e-3 to 0.2: the region round the target is what matters
    ax.set_xlabel("rollout seconds per column (median of repeats, mean over A = 0.75, 1, 1.25)")
    ax.set_ylabel("RMSE/h0 (eq. 18), mean over A = 0.75, 1, 1.25")
    ax.set_title("Accuracy against rollout time (labels: dx/dt, radius, centres)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="docs/figures/levers/accuracy_speed.json")
    parser.add_argument("--figure", default=None, help="default: the output's .png")
    parser.add_argument("--configs", default=";".join(CONFIGS), help="names separated by ';'")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--memory", default=None, help="cache of the solver's runs")
    parser.add_argument(
        "--numba-threads", type=int, default=None, help="threads of the compiled kernels"
    )
    add_quiet(parser)
    args = parser.parse_args()
    if args.numba_threads is not None:
        import numba

        numba.set_num_threads(args.numba_threads)
    results = {"configurations": [], "solver": None}
    if os.path.exists(args.output):  # resume: keep the configurations already measured
        with open(args.output) as fh:
            results = json.load(fh)
        results["configurations"] = [r for r in results["configurations"] if r["name"] in CONFIGS]
    done = {r["name"] for r in results["configurations"]}
    if results.get("solver") is None:
        results["solver"] = solver_seconds(args.repeats)
    todo = [name for name in args.configs.split(";") if name not in done]
    with progress(args, len(todo), "accuracy and speed", unit="configuration") as bar:
        for name in todo:
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the grid visits unstable settings on purpose
                results["configurations"].append(run_config(name, args.memory, args.repeats))
            r = results["configurations"][-1]
            rmse = "failed" if r["rmse"] is None else f"{r['rmse']:.4f}"
            bar.update(what=name)
            bar.write(
                f"{name}: epsilon {r['epsilon']:g}, alpha {r['alpha']:g}, radius {r['radius']}, "
                f"RMSE/h0 {rmse}, rollout {r['mean_rollout_seconds']:.3f} s "
                f"({time.perf_counter() - start:.0f} s)"
            )
            with open(args.output, "w") as fh:
                json.dump(results, fh, indent=2)
    coarse = {(c["dx"], c["dt"]) for c in results.get("coarse_solver", [])}
    for r in results["configurations"]:
        if (r["dx"], r["dt"]) not in coarse:
            coarse.add((r["dx"], r["dt"]))
            baseline = coarse_solver(r["dx"], r["dt"], args.repeats, args.memory)
            results.setdefault("coarse_solver", []).append(baseline)
    with open(args.output, "w") as fh:
        json.dump(results, fh, indent=2)
    for c in results["coarse_solver"]:
        print(
            f"solver at dx = {c['dx']:g} (outputs every {c['dt']:g}): RMSE/h0 "
            f"{c['mean_rmse']:.4f}, {c['mean_seconds']:.3f} s"
        )
    solver = results["solver"]["mean_seconds"]
    print(f"solver at dx = {SOLVER_DX:g}: {solver:.3f} s per column")
    met = [
        r["name"]
        for r in results["configurations"]
        if r["rmse"] is not None
        and r["rmse"] <= TARGET
        and r["mean_rollout_seconds"] < min(solver, r["mean_solver_seconds"])
    ]
    print("stretch target met by: " + (", ".join(met) if met else "none"))
    figure(results, args.figure or os.path.splitext(args.output)[0] + ".png")


if __name__ == "__main__":
    main()
