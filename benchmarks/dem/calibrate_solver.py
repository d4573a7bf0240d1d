"""The physics baseline on the DEM columns: the bundled solver with calibrated friction angles.

The scaled solver has no material parameter besides the column's scaled width, so the
two friction angles (internal ``phi`` and basal ``delta``) enter through
``L = tan(delta) / (K A)`` and through the scales of eq. 3 that take the solution to
metres and seconds.  For every trial ``(phi, delta)`` each DEM column is loaded with
:func:`skgranular.io.dem.load_dem_collapses` (``load_profiles(path, h0=..., column_width=l0,
...)``, scaled with those angles) and the solver is run on the same scaled column
(``simulate_collapse(column_width=L, internal_friction_angle=phi,
basal_friction_angle=delta)``, ``L = l0 tan(delta) / (h0 K)``), so data and solver share
the scaling: the error is that of the solver in metres.

Error: :func:`skgranular.metrics.rollout_rmse` (paper eq. 18, RMSE of heights over h0
over the whole process), evaluated on the DEM's grid (5 mm bins) and output times
(every 5 ms until the DEM deposit is at rest), the solver's profiles remapped onto it,
the solver's deposit standing for times after it has stopped.  Fit: the mean RMSE/h0
over the training columns A = 0.5 and 1.5, minimised over ``(phi, delta)`` with
``0 < delta < phi < 80`` degrees by a coarse grid search followed by Nelder-Mead
(scipy.optimize.minimize).  Report on the held-out columns (A = 0.75, 1.0, 1.25, 2.0):
the calibrated solver, the uncalibrated one (27.4, 22 degrees) and the still column
(the initial DEM profile held for all times): RMSE/h0 and the final runout
(:func:`skgranular.core.quantities.runout_distance`, default threshold 1e-2 h0) in metres
against the DEM's.

Usage: ``python benchmarks/dem/calibrate_solver.py`` (writes
``benchmarks/dem/results/baseline.json`` and prints the table).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from skgranular import (  # noqa: E402
    CollapseTrajectory,
    experiments,
    simulate_collapse,
)
from skgranular.core.quantities import runout_distance  # noqa: E402
from skgranular.core.scaling import (  # noqa: E402
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
)
from skgranular.io.dem import load_dem_collapses  # noqa: E402
from skgranular.metrics import rollout_rmse  # noqa: E402

#: the DEM columns split as the solver's in skgranular.experiments, with A = 2 held out too
TRAIN = tuple(experiments.TRAIN)
TEST = (*experiments.TEST, 2.0)
#: a second front threshold (over h0), above a single layer of discs (~0.03 h0), so that
#: lone discs rolled ahead of the deposit do not set the runout
THICK = 0.05
RESULTS = Path(__file__).resolve().parent / "results" / "baseline.json"


def solver_on(dem: CollapseTrajectory, phi: float, delta: float, dx: float):
    """The solver's collapse of the DEM column (scaled with ``phi`` and ``delta``)."""
    return simulate_collapse(
        column_width=dem.column_width,
        dx=dx,
        output_interval=0.01,
        internal_friction_angle=phi,
        basal_friction_angle=delta,
    )


def evaluate(aspect_ratio: float, phi: float, delta: float, dx: float) -> dict:
    """RMSE/h0 and runouts (m) of the solver with ``(phi, delta)`` on one DEM column."""
    [dem] = load_dem_collapses(
        [aspect_ratio], internal_friction_angle=phi, basal_friction_angle=delta
    )
    # the solver's cells no coarser than half the DEM's bins (the error remaps onto those)
    sol = solver_on(dem, phi, delta, min(dx, 0.5 * dem.dx))
    # on the DEM's grid and times: the solver is the reference remapped onto them
    return scores(sol, dem)


def scores(model: CollapseTrajectory, dem: CollapseTrajectory) -> dict:
    """RMSE/h0 of ``model`` against the DEM column, and both runouts in metres."""
    metres = dem.settings["scaling"]["length_m"]
    return {
        "rmse": rollout_rmse(model, dem),
        "runout": runout_distance(model) * metres,
        "dem_runout": runout_distance(dem) * metres,
        "runout_thick": runout_distance(model, THICK) * metres,
        "dem_runout_thick": runout_distance(dem, THICK) * metres,
    }


def still(aspect_ratio: float) -> dict:
    """The still column: the initial DEM profile held for all times."""
    [dem] = load_dem_collapses([aspect_ratio])
    held = CollapseTrajectory(
        t=dem.t,
        x=dem.x,
        h=np.repeat(dem.h[:1], dem.t.size, axis=0),
        u=np.zeros_like(dem.h),
        column_width=dem.column_width,
    )
    return scores(held, dem)


def objective(angles, dx: float) -> float:
    phi, delta = (float(a) for a in angles)
    if not (0.5 < delta < phi - 0.1 and phi < 80.0):
        return 10.0
    return float(np.mean([evaluate(a, phi, delta, dx)["rmse"] for a in TRAIN]))


def calibrate(dx: float) -> tuple[float, float, float, int, list]:
    """Coarse grid, then Nelder-Mead from its best point."""
    best = (math.inf, None)
    grid = []
    for phi in np.arange(20.0, 62.5, 5.0):
        for delta in np.arange(5.0, phi, 5.0):
            f = objective((phi, delta), dx)
            grid.append({"internal": float(phi), "basal": float(delta), "train_rmse": f})
            best = min(best, (f, (phi, delta)), key=lambda b: b[0])
    res = minimize(
        objective,
        x0=np.array(best[1]),
        args=(dx,),
        method="Nelder-Mead",
        options={"xatol": 0.02, "fatol": 1e-6, "initial_simplex": None, "maxiter": 300},
    )
    n_eval = len(grid) + int(res.nfev)
    return float(res.x[0]), float(res.x[1]), float(res.fun), n_eval, grid


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dx", type=float, default=0.005, help="the solver's cell (scaled)")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    phi, delta, train_rmse, n_eval, grid = calibrate(args.dx)
    t_fit = time.perf_counter() - t0
    models = {
        "calibrated solver": (phi, delta),
        "uncalibrated solver": (DEFAULT_INTERNAL_FRICTION_ANGLE, DEFAULT_BASAL_FRICTION_ANGLE),
    }
    rows = []
    for split, ratios in (("train", TRAIN), ("test", TEST)):
        for a in ratios:
            for name, (p, d) in models.items():
                rows.append({"split": split, "A": a, "model": name, **evaluate(a, p, d, args.dx)})
            rows.append({"split": split, "A": a, "model": "still column", **still(a)})
    for row in rows:
        row["runout_error"] = abs(row["runout"] - row["dem_runout"])
        row["runout_thick_error"] = abs(row["runout_thick"] - row["dem_runout_thick"])
    summary = {}
    for name in (*models, "still column"):
        test = [r for r in rows if r["model"] == name and r["split"] == "test"]
        summary[name] = {
            "mean_test_rmse": float(np.mean([r["rmse"] for r in test])),
            "mean_test_runout_error_m": float(np.mean([r["runout_error"] for r in test])),
            "mean_test_runout_thick_error_m": float(
                np.mean([r["runout_thick_error"] for r in test])
            ),
        }
    out = {
        "description": "bundled solver vs 2D DEM columns (skgranular.io.dem); RMSE of heights over "
        "h0 (eq. 18) on the DEM grid and times; runout at threshold 1e-2 h0, metres",
        "train_aspect_ratios": list(TRAIN),
        "test_aspect_ratios": list(TEST),
        "calibrated_angles_deg": {"internal": phi, "basal": delta},
        "uncalibrated_angles_deg": {
            "internal": DEFAULT_INTERNAL_FRICTION_ANGLE,
            "basal": DEFAULT_BASAL_FRICTION_ANGLE,
        },
        "train_mean_rmse": train_rmse,
        "objective_evaluations": n_eval,
        "calibration_seconds": t_fit,
        "solver_dx": args.dx,
        "thick_threshold": THICK,
        "rows": rows,
        "grid": grid,
        "summary": summary,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=1) + "\n")
    print(
        f"calibrated on A = {TRAIN}: phi = {phi:.2f} deg, delta = {delta:.2f} deg "
        f"(train RMSE/h0 {train_rmse:.4f}; {n_eval} evaluations, {t_fit:.0f} s)\n"
    )
    print(
        "| split | A | model | RMSE/h0 | runout DEM [m] | runout model [m] | error [m] | "
        f"at {THICK:g} h0: DEM [m] | model [m] | error [m] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['split']} | {r['A']:g} | {r['model']} | {r['rmse']:.4f} | "
            f"{r['dem_runout']:.3f} | {r['runout']:.3f} | {r['runout_error']:.3f} | "
            f"{r['dem_runout_thick']:.3f} | {r['runout_thick']:.3f} | "
            f"{r['runout_thick_error']:.3f} |"
        )
    print()
    for name, s in summary.items():
        print(
            f"{name}: mean test RMSE/h0 {s['mean_test_rmse']:.4f}, mean runout error "
            f"{s['mean_test_runout_error_m']:.3f} m ({s['mean_test_runout_thick_error_m']:.3f} m "
            f"at {THICK:g} h0)"
        )
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
