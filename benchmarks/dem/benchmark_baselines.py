"""The DEM benchmark's floor and physics baselines: what a learned model must beat.

For every material of the benchmark (:func:`skgranular.io.dem_benchmark.load_dem_benchmark`):

* **Noise floor**: each held-out column's replicas against their mean, RMSE/h0 of eq. 18
  on their common bins and frames (``DEMColumn.replica_rmse``), the mean over replicas.
  A forecast cannot be judged more finely than the replicas agree.
* **Bundled solver, default angles** (27.4, 22 deg), and **calibrated**: both friction
  angles fitted on the training columns alone (A = 0.5, 1, 2, 4, 8: a coarse grid, then
  Nelder-Mead on the mean training RMSE/h0), the columns scaled with the trial angles so
  that data and solver share eq. 3, as ``calibrate_solver.py`` does for the first
  dataset. The held-out columns (0.75, 1.5, 3, 6) are scored against their replica mean.
* **Runout by mass**: the front with 99 % of the mass behind it
  (:func:`skgranular.core.quantities.mass_fronts`), as ``(L - l0) / l0``, for the
  replicas (mean and range), their mean, and the solvers; the 1e-2 h0 front moves with
  lone discs.

Usage: ``python benchmarks/dem/benchmark_baselines.py [--materials glass sand beads]``
(writes ``benchmarks/dem/results/benchmark_baselines.json``, prints the table; a few
minutes a material).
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

from skgranular import simulate_collapse  # noqa: E402
from skgranular.core.quantities import final_wall_height, mass_fronts  # noqa: E402
from skgranular.core.scaling import (  # noqa: E402
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
)
from skgranular.io.dem_benchmark import (  # noqa: E402
    dem_benchmark_materials,
    load_dem_benchmark,
    load_dem_benchmark_metadata,
)
from skgranular.metrics import rollout_rmse  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "benchmark_baselines.json"
#: The share of the mass behind the runout front.
MASS_SHARE = 0.99


def runout_ratio(traj, l0: float) -> float:
    """``(L - l0) / l0`` of the final front by mass (scaled units, l0 the scaled width)."""
    return float((mass_fronts(traj, MASS_SHARE)[-1] - l0) / l0)


def solver_on(column, phi: float, delta: float, dx: float):
    """The solver's collapse of a column scaled with ``phi`` and ``delta``."""
    mean = column.mean
    return simulate_collapse(
        column_width=mean.column_width,
        dx=min(dx, 0.5 * mean.dx),
        output_interval=0.01,
        internal_friction_angle=phi,
        basal_friction_angle=delta,
    )


def columns(material: str, ratios, phi: float, delta: float):
    return load_dem_benchmark(
        material, ratios, internal_friction_angle=phi, basal_friction_angle=delta
    )


def objective(angles, material: str, train, dx: float) -> float:
    phi, delta = (float(a) for a in angles)
    if not (0.5 < delta < phi - 0.1 and phi < 80.0):
        return 10.0
    return float(
        np.mean(
            [
                rollout_rmse(solver_on(c, phi, delta, dx), c.mean)
                for c in columns(material, train, phi, delta)
            ]
        )
    )


def calibrate(material: str, train, dx: float) -> dict:
    """Coarse grid, then Nelder-Mead from its best point, on the training columns."""
    best = (math.inf, None)
    for phi in np.arange(20.0, 62.5, 5.0):
        for delta in np.arange(5.0, phi, 5.0):
            f = objective((phi, delta), material, train, dx)
            best = min(best, (f, (float(phi), float(delta))), key=lambda b: b[0])
    res = minimize(
        objective,
        x0=np.array(best[1]),
        args=(material, train, dx),
        method="Nelder-Mead",
        options={"xatol": 0.05, "fatol": 1e-5, "maxiter": 200},
    )
    return {"internal": float(res.x[0]), "basal": float(res.x[1]), "train_rmse": float(res.fun)}


def score_material(material: str, dx: float) -> dict:
    meta = load_dem_benchmark_metadata(material)
    held = [float(a) for a in meta["held_out"]]
    train = [float(a) for a in meta["aspect_ratios"] if float(a) not in held]
    t0 = time.perf_counter()
    fitted = calibrate(material, train, dx)
    t_fit = time.perf_counter() - t0
    models = {
        "solver, default angles": (DEFAULT_INTERNAL_FRICTION_ANGLE, DEFAULT_BASAL_FRICTION_ANGLE),
        "solver, calibrated angles": (fitted["internal"], fitted["basal"]),
    }
    rows = []
    for a in held:
        [column] = columns(
            material, [a], DEFAULT_INTERNAL_FRICTION_ANGLE, DEFAULT_BASAL_FRICTION_ANGLE
        )
        mean, l0 = column.mean, column.mean.column_width
        floor = column.replica_rmse
        runouts = [runout_ratio(r, r.column_width) for r in column.replicas]
        row = {
            "A": a,
            "n_replicas": column.n_replicas,
            "noise_floor_rmse": float(np.mean(floor)),
            "noise_floor_rmse_max": float(np.max(floor)),
            "dem_runout": runout_ratio(mean, l0),
            "dem_runout_range": [float(min(runouts)), float(max(runouts))],
            "dem_wall_height": final_wall_height(mean),
            "models": {},
        }
        for name, (phi, delta) in models.items():
            [col] = columns(material, [a], phi, delta)
            t1 = time.perf_counter()
            sol = solver_on(col, phi, delta, dx)
            seconds = time.perf_counter() - t1
            row["models"][name] = {
                "rmse_vs_mean": rollout_rmse(sol, col.mean),
                "rmse_vs_replicas": [rollout_rmse(sol, r) for r in col.replicas],
                "runout": runout_ratio(sol, sol.column_width),
                "wall_height": final_wall_height(sol),
                "seconds": seconds,
            }
        rows.append(row)
    return {
        "train_aspect_ratios": train,
        "held_out_aspect_ratios": held,
        "calibrated_angles_deg": fitted,
        "calibration_seconds": t_fit,
        "rows": rows,
    }


def print_table(material: str, result: dict) -> None:
    angles = result["calibrated_angles_deg"]
    print(
        f"\n{material}: calibrated on A = {result['train_aspect_ratios']}: phi = "
        f"{angles['internal']:.1f} deg, delta = {angles['basal']:.1f} deg (train RMSE/h0 "
        f"{angles['train_rmse']:.4f}, {result['calibration_seconds']:.0f} s)"
    )
    print(
        "| A | replicas | noise floor RMSE/h0 | default solver | calibrated solver | "
        f"runout (L-l0)/l0 at {MASS_SHARE:.0%} mass: DEM mean [range] | default | calibrated |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in result["rows"]:
        d, c = r["models"]["solver, default angles"], r["models"]["solver, calibrated angles"]
        lo, hi = r["dem_runout_range"]
        print(
            f"| {r['A']:g} | {r['n_replicas']} | {r['noise_floor_rmse']:.4f} | "
            f"{d['rmse_vs_mean']:.4f} | {c['rmse_vs_mean']:.4f} | {r['dem_runout']:.2f} "
            f"[{lo:.2f}, {hi:.2f}] | {d['runout']:.2f} | {c['runout']:.2f} |"
        )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", nargs="+", default=None, help="default: every one")
    parser.add_argument("--dx", type=float, default=0.005, help="the solver's cell (scaled)")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    materials = args.materials or dem_benchmark_materials()
    out = json.loads(args.output.read_text()) if args.output.exists() else {}
    out["description"] = (
        "noise floor and physics baselines of the DEM benchmark (benchmark_baselines.py): "
        "RMSE/h0 of eq. 18 against the replica mean; runout (L - l0)/l0 of the front with "
        f"{MASS_SHARE:.0%} of the mass behind it"
    )
    out.setdefault("materials", {})
    for material in materials:
        out["materials"][material] = score_material(material, args.dx)
        print_table(material, out["materials"][material])
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(out, indent=1) + "\n")
    print(f"\nwrote {args.output}")


if __name__ == "__main__":
    main()
