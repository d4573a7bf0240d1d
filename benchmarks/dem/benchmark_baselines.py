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
* **Calibrated angles + inertial friction**: the solver with the linearised mu(I) basal
  friction ``1 + c |u| / h^1.5`` (``simulate_collapse(inertial_friction=c)``), three
  parameters fitted on the training columns alone with the same objective: the two angles
  and one material constant, the inertial length ``lam`` in grain diameters ``d``, from
  which every column gets ``c = lam d sqrt(K) / (h0 tan(delta))`` (``mu = mu_s + b I``
  with the Bagnold profile's ``I = 5 d |u| / (2 sqrt(phi_v g) h^1.5)`` gives ``lam = 5 b /
  (2 sqrt(phi_v))``), so that ``c`` falls as ``1 / h0`` from the short columns (h0 = 0.08
  m) to the tall ones (0.32 m) as the rheology has it.  Fit: a coarse grid in ``(phi,
  delta, log10 lam)`` about the two-angle calibration, ``lam = 0`` (the nested model)
  included, then Nelder-Mead.  With it, the inertial friction's profile at the
  two-angle calibration's angles: for ``lam`` from 0 to 3 d the training objective, and
  the held-out RMSE/h0 and runouts.
* **The error** of every fit and score is :func:`skgranular.metrics.data_rmse`: eq. 18 on
  the DEM's bins and frames, the DEM's deposit held at rest until the solver's run ends,
  so that flow after the material stopped is charged (scored at the DEM's frames alone, a
  solver still flowing was never compared with the deposit, and the fit preferred angles
  that match the DEM's rest to the solver's mid-flow, with twice the runout).  The fits'
  runs last :data:`FIT_WINDOW` times the DEM's duration; the held-out runs go to rest.
* **Runout by mass**: the front with 99 % (and 95 %) of the mass behind it
  (:func:`skgranular.core.quantities.mass_fronts`), as ``(L - l0) / l0``, for the
  replicas (mean and range), their mean, and the solvers; the 1e-2 h0 front moves with
  lone discs.  With it the final wall height (over h0) and the stop time in seconds
  (:func:`skgranular.core.quantities.stopping_time`, ``|u| <= 1e-3`` wherever ``h >
  1e-2``, and the trajectory's ``t_rest``) of the DEM mean, each replica and each model.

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
from skgranular.core.defaults import default_domain_length  # noqa: E402
from skgranular.core.quantities import final_wall_height, mass_fronts, stopping_time  # noqa: E402
from skgranular.core.scaling import (  # noqa: E402
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    earth_pressure_coefficient,
)
from skgranular.forecasting.calibration import minimise_over_angles  # noqa: E402
from skgranular.io.dem_benchmark import (  # noqa: E402
    dem_benchmark_materials,
    load_dem_benchmark,
    load_dem_benchmark_metadata,
)
from skgranular.metrics import data_rmse  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "benchmark_baselines.json"
#: The share of the mass behind the runout front, and a second one.
MASS_SHARE = 0.99
MASS_SHARE_2 = 0.95
#: The solver's output interval (scaled time).
OUTPUT_INTERVAL = 0.01
#: How long (scaled time) a run with inertial friction may take to rest: the drag makes
#: the last creep towards the yield slope slow.
INERTIAL_MAX_TIME = 400.0
#: The fits' runs last this many times the DEM column's duration.
FIT_WINDOW = 3.0
#: ``log10 lam`` at or below which the fit's inertial length is zero (the nested model).
LOG_LAM_ZERO = -4.0
#: The inertial lengths (grain diameters) of :func:`lam_profile`.
PROFILE_LAMS = (0.0, 0.01, 0.1, 0.3, 1.0, 3.0)
#: The names of the three baselines.
DEFAULT, CALIBRATED, INERTIAL = (
    "solver, default angles",
    "solver, calibrated angles",
    "solver, calibrated angles + inertial friction",
)


def runout_ratio(traj, l0: float, share: float = MASS_SHARE) -> float:
    """``(L - l0) / l0`` of the final front by mass (scaled units, l0 the scaled width)."""
    return float((mass_fronts(traj, share)[-1] - l0) / l0)


def solver_on(
    column,
    phi: float,
    delta: float,
    dx: float,
    inertial_friction: float = 0.0,
    t_end: float | None = None,
    max_time: float = 20.0,
):
    """The solver's collapse of a column scaled with ``phi`` and ``delta`` (to rest, or to
    ``t_end``), with the rate-dependent friction ``inertial_friction`` (none by default).

    The domain is that of a run to rest with Coulomb friction alone, whatever ``t_end``:
    the error of eq. 18 counts the bins that the solver's remapped profiles wet, and the
    conservative remap onto the DEM's bins leaves round-off (~1e-15) in the dry cells, so
    the footprint, and with it the error, depends on the domain's length."""
    mean = column.mean
    cell = min(dx, 0.5 * mean.dx)
    return simulate_collapse(
        column_width=mean.column_width,
        dx=cell,
        output_interval=OUTPUT_INTERVAL,
        internal_friction_angle=phi,
        basal_friction_angle=delta,
        inertial_friction=inertial_friction,
        t_end=t_end,
        max_time=max_time,
        domain_length=default_domain_length(mean.column_width, cell),
    )


def grain_diameter(material: str) -> float:
    """The mean disc diameter of the material's DEM runs, in metres."""
    low, high = load_dem_benchmark_metadata(material)["parameters"]["diameter_range_m"]
    return 0.5 * (float(low) + float(high))


def inertial_friction_of(column, phi: float, delta: float, lam: float, d: float) -> float:
    """The scaled ``c`` of a column for the inertial length ``lam`` grain diameters:
    ``c = lam d sqrt(K) / (h0 tan(delta))`` with the column's mean h0."""
    k = earth_pressure_coefficient(phi, delta)
    h0 = float(column.mean.settings["h0"])
    return float(lam * d * math.sqrt(k) / (h0 * math.tan(math.radians(delta))))


def fit_window(column) -> float:
    """How long the fits' runs last: :data:`FIT_WINDOW` times the DEM column's duration
    (an output time of the solver).  The error holds the DEM's deposit until the run
    ends (:func:`skgranular.metrics.data_rmse`), so flow after the DEM came to rest is
    charged; the window bounds the cost of runs that creep towards rest."""
    t = FIT_WINDOW * float(column.mean.t[-1])
    return OUTPUT_INTERVAL * (math.ceil(t / OUTPUT_INTERVAL - 1e-9) + 1)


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
                data_rmse(solver_on(c, phi, delta, dx, t_end=fit_window(c)), c.mean)
                for c in columns(material, train, phi, delta)
            ]
        )
    )


def lam_of(log_lam: float) -> float:
    """The inertial length (grain diameters) of the fit's coordinate ``log10 lam``; at or
    below :data:`LOG_LAM_ZERO` it is zero: the nested model, Coulomb friction alone."""
    return 0.0 if log_lam <= LOG_LAM_ZERO else 10.0**log_lam


def objective_inertial(params, material: str, train, dx: float, d: float) -> float:
    """The mean training RMSE/h0 of the solver with inertial friction; ``params`` is
    ``(phi, delta, log10 lam)``.  The runs last :func:`fit_window`."""
    phi, delta, log_lam = (float(p) for p in params)
    if not (0.5 < delta < phi - 0.1 and phi < 80.0 and LOG_LAM_ZERO - 2.0 < log_lam < 3.0):
        return 10.0
    lam = lam_of(log_lam)
    errors = []
    for c in columns(material, train, phi, delta):
        coefficient = inertial_friction_of(c, phi, delta, lam, d)
        sol = solver_on(c, phi, delta, dx, coefficient, t_end=fit_window(c))
        errors.append(data_rmse(sol, c.mean))
    return float(np.mean(errors))


def calibrate(material: str, train, dx: float) -> dict:
    """Coarse grid, then Nelder-Mead from its best point, on the training columns
    (:func:`skgranular.forecasting.calibration.minimise_over_angles`)."""
    phi, delta, value, _ = minimise_over_angles(lambda a: objective(a, material, train, dx))
    return {"internal": phi, "basal": delta, "train_rmse": value}


def calibrate_inertial(material: str, train, dx: float, start: dict) -> dict:
    """Three parameters, ``(phi, delta, log10 lam)``, ``lam >= 0``: a coarse grid about the
    two-angle calibration ``start`` (phi +- 10 deg, delta times 0.5 to 4, lam 0 and 1e-3
    to 30 grain diameters), then Nelder-Mead from its best point.  The nested model
    (``lam = 0``) is on the grid, so the fit is never worse than the two angles' on it."""
    d = grain_diameter(material)
    phi0, delta0 = start["internal"], start["basal"]
    best = (math.inf, None)
    n_grid = 0
    for phi in (phi0 - 10.0, phi0, phi0 + 10.0):
        for delta in (0.5 * delta0, delta0, 2.0 * delta0, 4.0 * delta0):
            for log_lam in (LOG_LAM_ZERO - 1.0, -3.0, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5):
                x = (float(phi), float(delta), log_lam)
                f = objective_inertial(x, material, train, dx, d)
                n_grid += 1
                best = min(best, (f, x), key=lambda b: b[0])
    x0 = np.array(best[1])
    # from the nested model, a step that reaches lam > 0
    step = 2.0 if x0[2] <= LOG_LAM_ZERO else 0.5
    simplex = np.array([x0, x0 + [5.0, 0, 0], x0 + [0, 0.5 * x0[1], 0], x0 + [0, 0, step]])
    res = minimize(
        objective_inertial,
        x0=x0,
        args=(material, train, dx, d),
        method="Nelder-Mead",
        options={"xatol": 0.02, "fatol": 1e-5, "maxiter": 300, "initial_simplex": simplex},
    )
    phi, delta, log_lam = (float(v) for v in res.x)
    lam = lam_of(log_lam)
    per_column = {
        f"{c.aspect_ratio:g}": inertial_friction_of(c, phi, delta, lam, d)
        for c in columns(material, train, phi, delta)
    }
    return {
        "internal": phi,
        "basal": delta,
        "inertial_length_grains": lam,
        "grain_diameter_m": d,
        "train_rmse": float(res.fun),
        "train_rmse_nested": float(start["train_rmse"]),
        "train_inertial_friction": per_column,
        "grid_start": {
            "internal": best[1][0],
            "basal": best[1][1],
            "inertial_length_grains": lam_of(best[1][2]),
        },
        "grid_rmse": float(best[0]),
        "objective_evaluations": n_grid + int(res.nfev),
    }


def lam_profile(material: str, train, held, dx: float, angles: dict) -> list[dict]:
    """What the inertial friction does at the two-angle calibration's angles: for every
    ``lam`` of :data:`PROFILE_LAMS`, the training objective and, run to rest, each
    held-out column's RMSE/h0 against its replica mean and its runout at 99 % mass."""
    d = grain_diameter(material)
    phi, delta = angles["internal"], angles["basal"]
    out = []
    for lam in PROFILE_LAMS:
        fit = [
            data_rmse(
                solver_on(
                    c, phi, delta, dx, inertial_friction_of(c, phi, delta, lam, d), fit_window(c)
                ),
                c.mean,
            )
            for c in columns(material, train, phi, delta)
        ]
        rmse, runout = [], []
        for c in columns(material, held, phi, delta):
            coefficient = inertial_friction_of(c, phi, delta, lam, d)
            sol = solver_on(c, phi, delta, dx, coefficient, max_time=INERTIAL_MAX_TIME)
            rmse.append(data_rmse(sol, c.mean))
            runout.append(runout_ratio(sol, sol.column_width))
        out.append(
            {
                "inertial_length_grains": lam,
                "train_rmse": float(np.mean(fit)),
                "held_out_rmse_vs_mean": rmse,
                "held_out_runout": runout,
            }
        )
    return out


def rest_scores(traj, l0: float, seconds_per_unit: float) -> dict:
    """Runouts at both shares of the mass, the final wall height (over h0), and the stop
    time (``stopping_time``) and ``t_rest`` in seconds (``None``: not at rest)."""
    stop = stopping_time(traj)
    rest = traj.t_rest
    return {
        "runout": runout_ratio(traj, l0, MASS_SHARE),
        "runout_95": runout_ratio(traj, l0, MASS_SHARE_2),
        "wall_height": final_wall_height(traj),
        "stop_time_s": None if stop is None else float(stop * seconds_per_unit),
        "t_rest_s": None if rest is None else float(rest * seconds_per_unit),
    }


def score_material(material: str, dx: float) -> dict:
    meta = load_dem_benchmark_metadata(material)
    held = [float(a) for a in meta["held_out"]]
    train = [float(a) for a in meta["aspect_ratios"] if float(a) not in held]
    t0 = time.perf_counter()
    fitted = calibrate(material, train, dx)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    inertial = calibrate_inertial(material, train, dx, fitted)
    t_fit_inertial = time.perf_counter() - t0
    profile = lam_profile(material, train, held, dx, fitted)
    d = inertial["grain_diameter_m"]
    models = {
        DEFAULT: (DEFAULT_INTERNAL_FRICTION_ANGLE, DEFAULT_BASAL_FRICTION_ANGLE, None),
        CALIBRATED: (fitted["internal"], fitted["basal"], None),
        INERTIAL: (inertial["internal"], inertial["basal"], inertial["inertial_length_grains"]),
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
            "dem": {
                "mean": rest_scores(mean, l0, mean.settings["scaling"]["time_s"]),
                "replicas": [
                    rest_scores(r, r.column_width, r.settings["scaling"]["time_s"])
                    for r in column.replicas
                ],
            },
            "models": {},
        }
        for name, (phi, delta, lam) in models.items():
            [col] = columns(material, [a], phi, delta)
            coefficient = 0.0 if lam is None else inertial_friction_of(col, phi, delta, lam, d)
            t1 = time.perf_counter()
            if lam is None:
                sol = solver_on(col, phi, delta, dx)
            else:
                sol = solver_on(col, phi, delta, dx, coefficient, max_time=INERTIAL_MAX_TIME)
            seconds = time.perf_counter() - t1
            scores = rest_scores(sol, sol.column_width, col.mean.settings["scaling"]["time_s"])
            row["models"][name] = {
                "rmse_vs_mean": data_rmse(sol, col.mean),
                "rmse_vs_replicas": [data_rmse(sol, r) for r in col.replicas],
                "runout": scores.pop("runout"),
                "wall_height": scores.pop("wall_height"),
                "seconds": seconds,
                **scores,
            }
            if lam is not None:
                row["models"][name]["inertial_friction"] = coefficient
        rows.append(row)
    return {
        "train_aspect_ratios": train,
        "held_out_aspect_ratios": held,
        "calibrated_angles_deg": fitted,
        "calibration_seconds": t_fit,
        "calibrated_inertial": inertial,
        "calibration_inertial_seconds": t_fit_inertial,
        "inertial_profile_at_calibrated_angles": profile,
        "rows": rows,
    }


def _s(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def print_table(material: str, result: dict) -> None:
    angles = result["calibrated_angles_deg"]
    inertial = result["calibrated_inertial"]
    print(
        f"\n{material}: calibrated on A = {result['train_aspect_ratios']}: phi = "
        f"{angles['internal']:.1f} deg, delta = {angles['basal']:.1f} deg (train RMSE/h0 "
        f"{angles['train_rmse']:.4f}, {result['calibration_seconds']:.0f} s); with inertial "
        f"friction: phi = {inertial['internal']:.1f} deg, delta = {inertial['basal']:.1f} deg, "
        f"lam = {inertial['inertial_length_grains']:.3g} d (train RMSE/h0 "
        f"{inertial['train_rmse']:.4f}, {result['calibration_inertial_seconds']:.0f} s)"
    )
    print(
        "| A | replicas | noise floor RMSE/h0 | default solver | calibrated solver | "
        "+ inertial friction (c) | "
        f"runout (L-l0)/l0 at {MASS_SHARE:.0%} mass: DEM mean [range] | default | calibrated | "
        "+ inertial |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in result["rows"]:
        d, c, i = (r["models"][name] for name in (DEFAULT, CALIBRATED, INERTIAL))
        lo, hi = r["dem_runout_range"]
        print(
            f"| {r['A']:g} | {r['n_replicas']} | {r['noise_floor_rmse']:.4f} | "
            f"{d['rmse_vs_mean']:.4f} | {c['rmse_vs_mean']:.4f} | {i['rmse_vs_mean']:.4f} "
            f"({i['inertial_friction']:.3g}) | {r['dem_runout']:.2f} [{lo:.2f}, {hi:.2f}] | "
            f"{d['runout']:.2f} | {c['runout']:.2f} | {i['runout']:.2f} |"
        )
    print(
        f"\n| A | runout at {MASS_SHARE_2:.0%} mass: DEM mean | default | calibrated | "
        "+ inertial | wall height / h0: DEM mean | default | calibrated | + inertial | "
        "stop time [s]: DEM mean (replicas) | default | calibrated | + inertial |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in result["rows"]:
        dem = r["dem"]["mean"]
        models = [r["models"][name] for name in (DEFAULT, CALIBRATED, INERTIAL)]
        replicas = ", ".join(_s(x["stop_time_s"]) for x in r["dem"]["replicas"])
        print(
            f"| {r['A']:g} | {dem['runout_95']:.2f} | "
            + " | ".join(f"{m['runout_95']:.2f}" for m in models)
            + f" | {dem['wall_height']:.3f} | "
            + " | ".join(f"{m['wall_height']:.3f}" for m in models)
            + f" | {_s(dem['stop_time_s'])} ({replicas}) | "
            + " | ".join(_s(m["stop_time_s"]) for m in models)
            + " |"
        )
    held = result["held_out_aspect_ratios"]
    print(
        "\nInertial friction at the calibrated angles: | lam [d] | train RMSE/h0 | held-out "
        "RMSE/h0 (" + ", ".join(f"A = {a:g}" for a in held) + ") | runout at 99 % mass |"
    )
    print("| --- | --- | --- | --- |")
    for p in result["inertial_profile_at_calibrated_angles"]:
        print(
            f"| {p['inertial_length_grains']:g} | {p['train_rmse']:.4f} | "
            + ", ".join(f"{v:.4f}" for v in p["held_out_rmse_vs_mean"])
            + " | "
            + ", ".join(f"{v:.2f}" for v in p["held_out_runout"])
            + " |"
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
