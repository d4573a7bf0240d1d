"""The DEM benchmark's learned model: the one-call recipe against the physics baselines.

For every material of the benchmark (:func:`skgranular.io.dem_benchmark.load_dem_benchmark_split`):

1. **The recipe** (:func:`skgranular.fit_recipe`) on the training columns alone (A = 0.5,
   1, 2, 4, 8, one run each), every choice by leave-one-column-out; its wall time.
2. **Forecasts of the held-out columns** (A = 0.75, 1.5, 3, 6), each from the first
   profile of the replicas' mean, scored on the DEM's 5 mm bins and 5 ms frames:

   * RMSE/h0 of eq. 18 against the replica mean and against each replica, the DEM's
     deposit held until the forecast ends (:func:`skgranular.metrics.data_rmse`, as the
     baselines are scored); the replicas' own RMSE against their mean is the noise floor;
   * the runout ``(L - l0) / l0`` of the fronts with 95 % and 99 % of the mass behind
     them (:func:`skgranular.core.quantities.mass_fronts`), robust to lone discs; the
     1e-2 h0 front, beside the replicas' range of it;
   * the final height at the wall, and the stop time (the first frame from which the
     deposit moves slower than 0.02 wherever h > 0.05, as the recipe's rest hold
     judges it; a forecast held at rest by decree has none);
   * the forecast's wall time, beside the DEM's for the same column;
   * when the recipe returned an average of models that differ in their centres
     (:class:`skgranular.AveragedForecaster`), each member's own forecast in the same
     terms (``"members"``; the first, ``"single_member"``, is the model the search
     scored): the ablation of the average.

3. **Accuracy against cost**: the solver with the calibrated angles of
   ``results/benchmark_baselines.json`` swept over dx (scaled 0.04 to 0.0025), each
   run's RMSE/h0 against the replica mean and its wall time, beside the learned model's.
4. **Tall columns**: the log-log slope of the runout between A = 3 and 6 (the held-out
   tall columns), learned and DEM.

The physics baselines themselves (fitted on the same training columns) come from
``benchmark_baselines.py``; run it first.

Usage: ``python benchmarks/dem/benchmark_recipe.py [--materials glass sand beads]``;
``--folds all``, ``--criterion rmse``, ``--scaling calibrated`` (the data scaled with the
angles fitted to the training columns, for the hybrid: ``--flux-baselines
none,rusanov,solver,solver_flux`` lets the recipe choose a learned correction of the
calibrated solver's step), ``--no-calibrate`` (the recipe does not fit the angles itself
and so cannot learn in their units; by default it fits them, the data being in metres)
``--min-column-cells 4`` (the grid that follows narrow columns, imposed), ``--one-grid``
(no second grid for the narrowest columns, ``fit_recipe(narrow_grid=False)``) or
``--rest-tolerances none,0.002,0.005,0.01,0.02,0.05`` (the rest holds searched) or
``--members 1`` (no average, ``fit_recipe(n_members=1)``) runs a
variant of the recipe, kept apart in the results' ``"variants"``; ``--plot-only`` draws
the figures and prints which columns meet each target, from the results file alone.
(writes ``benchmarks/dem/results/benchmark_recipe.json`` and the figures
``docs/figures/dem_runout.png`` and ``docs/figures/dem_accuracy_cost.png``; a few
minutes a material on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from dataclasses import asdict, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

from skgranular import fit_recipe, simulate_collapse  # noqa: E402
from skgranular.core.quantities import (  # noqa: E402
    final_wall_height,
    mass_fronts,
    runout_distance,
    stopping_time,
)
from skgranular.forecasting.averaging import mean_forecast  # noqa: E402
from skgranular.forecasting.recipe import SEARCH_SPACE, START  # noqa: E402
from skgranular.io.dem_benchmark import (  # noqa: E402
    dem_benchmark_materials,
    load_dem_benchmark,
    load_dem_benchmark_split,
)
from skgranular.metrics import data_rmse  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "benchmark_recipe.json"
BASELINES = HERE / "results" / "benchmark_baselines.json"
FIGURES = ROOT / "docs" / "figures"
SOLVER_DX = (0.04, 0.02, 0.01, 0.005, 0.0025)
#: The stop time's speed and height (as the recipe's rest hold: 0.02 where h > 0.05).
REST = (0.02, 0.05)


def runout(traj, share: float) -> float:
    """``(L - l0) / l0`` of the final front with ``share`` of the mass behind it."""
    return float((mass_fronts(traj, share)[-1] - traj.column_width) / traj.column_width)


def front_runout(traj) -> float:
    """``(L - l0) / l0`` of the final 1e-2 h0 front."""
    return float((runout_distance(traj, 0.01) - traj.column_width) / traj.column_width)


def quantities(traj) -> dict:
    stop = stopping_time(traj, *REST)
    seconds = float(traj.to_physical().t[-1] / traj.t[-1])  # per scaled time unit
    return {
        "runout_95": runout(traj, 0.95),
        "runout_99": runout(traj, 0.99),
        "runout_front": front_runout(traj),
        "wall_height": final_wall_height(traj),
        "stop_time_s": None if stop is None else float(stop) * seconds,
    }


def slope(a: list[float], values: list[float]) -> float:
    """The log-log slope through the first and last points."""
    return float(math.log(values[-1] / values[0]) / math.log(a[-1] / a[0]))


def solver_sweep(column, angles: dict) -> list[dict]:
    """The calibrated solver at every dx of ``SOLVER_DX``: RMSE/h0 and wall time."""
    phi, delta = angles["internal"], angles["basal"]
    [col] = load_dem_benchmark(
        column.material,
        [column.aspect_ratio],
        internal_friction_angle=phi,
        basal_friction_angle=delta,
    )
    out = []
    for dx in SOLVER_DX:
        if col.mean.column_width < 8 * dx:  # the solver needs 8 cells across the column
            continue
        t0 = time.perf_counter()
        sol = simulate_collapse(
            column_width=col.mean.column_width,
            dx=dx,
            output_interval=0.01,
            internal_friction_angle=phi,
            basal_friction_angle=delta,
        )
        seconds = time.perf_counter() - t0
        rmse = data_rmse(sol, col.mean)
        out.append({"dx": dx, "rmse_vs_mean": rmse, "seconds": seconds})
    return out


def learned_entry(forecaster, forecast, column, seconds: float, caught) -> dict:
    """A held-out column's scores of a recipe's forecast: the grid that forecast it, RMSE/h0
    against the replicas' mean and each replica, the quantities (of a rollout that
    completed), the wall time, the status, the mass drift and the warnings ``caught``."""
    mean = column.mean
    mass = forecast.mass()
    return {
        "grid": forecaster.models_for([mean])[0] if hasattr(forecaster, "models_for") else "wide",
        "rmse_vs_mean": data_rmse(forecast, mean),
        "rmse_vs_replicas": [data_rmse(forecast, r) for r in column.replicas],
        **(quantities(forecast) if forecast.rollout_status.ok else {}),
        "seconds": seconds,
        "status": forecast.rollout_status.cause,
        "mass_drift": float(np.max(np.abs(mass - mass[0])) / mass[0]),
        "warnings": sorted({str(w.message) for w in caught}),
    }


def recipe_record(forecaster) -> dict:
    """The recipe's record without its candidates' tables (its choice, scores, times, and
    the second grid's)."""
    record = forecaster.recipe_
    return {
        **{k: v for k, v in record.items() if k not in ("candidates", "narrow")},
        "narrow": None
        if record["narrow"] is None
        else {k: v for k, v in record["narrow"].items() if k != "candidates"},
    }


def score_material(
    material: str, baselines: dict, n_jobs: int, scaling: str = "default", **options
) -> dict:
    angles = baselines["calibrated_angles_deg"]
    if scaling == "calibrated":  # the data scaled with the angles fitted to the training
        train, held = load_dem_benchmark_split(
            material,
            internal_friction_angle=angles["internal"],
            basal_friction_angle=angles["basal"],
        )
    else:
        train, held = load_dem_benchmark_split(material)
    t0 = time.perf_counter()
    forecaster = fit_recipe([c.mean for c in train], n_jobs=n_jobs, **options)
    recipe_seconds = time.perf_counter() - t0
    rows = []
    for column in held:
        mean = column.mean
        simulate_collapse(column_width=0.5, dx=0.05)  # compiled kernels warm
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t1 = time.perf_counter()
            [forecast] = forecaster.predict([mean], on_failure="flag")
            seconds = time.perf_counter() - t1
        replicas = [quantities(r) for r in column.replicas]
        other = None
        # an average's members (the first is the model the search scored), or the model
        members = getattr(forecaster, "members_", [forecaster])
        if getattr(members[0], "narrow_", None) is not None:
            # the part that did not forecast it, for the ablation of the routing
            name = {"wide": "narrow", "narrow": "wide"}[forecaster.models_for([mean])[0]]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                runs = [getattr(m, f"{name}_").predict([mean], on_failure="flag")[0]
                        for m in members]  # fmt: skip
            ok = [run for run in runs if run.rollout_status.ok]
            guess = mean_forecast(ok) if ok else runs[0]
            other = {
                "grid": name,
                "rmse_vs_mean": data_rmse(guess, mean) if guess.rollout_status.ok else None,
                "status": guess.rollout_status.cause,
                **(quantities(guess) if guess.rollout_status.ok else {}),
            }
        alone = []
        if len(members) > 1:  # each member alone, for the ablation of the average
            for member in members:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    [run] = member.predict([mean], on_failure="flag")
                alone.append(
                    {
                        "rmse_vs_mean": data_rmse(run, mean) if run.rollout_status.ok else None,
                        "status": run.rollout_status.cause,
                        **(quantities(run) if run.rollout_status.ok else {}),
                    }
                )
        rows.append(
            {
                "A": column.aspect_ratio,
                "n_replicas": column.n_replicas,
                "noise_floor_rmse": float(np.mean(column.replica_rmse)),
                "dem": quantities(mean),
                "dem_replicas": replicas,
                "dem_seconds": float(np.mean([r["wall_seconds"] for r in column.records])),
                "learned": learned_entry(forecaster, forecast, column, seconds, caught),
                "other_grid": other,
                # the first member is the model the search scored
                "single_member": alone[0] if alone else None,
                "members": alone,
                "solver_sweep": solver_sweep(column, angles),
            }
        )
    tall = [r for r in rows if r["A"] >= 3]
    a = [r["A"] for r in tall]
    return {
        "train_aspect_ratios": [c.aspect_ratio for c in train],
        "held_out_aspect_ratios": [c.aspect_ratio for c in held],
        "recipe": recipe_record(forecaster),
        "candidates": forecaster.recipe_["candidates"],
        "narrow_candidates": (forecaster.recipe_["narrow"] or {}).get("candidates", []),
        "recipe_seconds": recipe_seconds,
        "tall_slope": {
            "aspect_ratios": a,
            "learned_99": slope(a, [r["learned"]["runout_99"] for r in tall]),
            "dem_99": slope(a, [r["dem"]["runout_99"] for r in tall]),
            "learned_95": slope(a, [r["learned"]["runout_95"] for r in tall]),
            "dem_95": slope(a, [r["dem"]["runout_95"] for r in tall]),
        },
        "rows": rows,
    }


#: The targets of the benchmark: RMSE/h0 against the replica mean at most this, and at most
#: this share of the best physics baseline's; runout and wall height within the
#: replicas' range, or within this share of their mean where the range is narrower.
RMSE_TARGET, RATIO_TARGET, CLOSE = 0.03, 0.8, 0.05


def _within(value: float, replicas: list[float], mean: float) -> bool:
    return min(replicas) <= value <= max(replicas) or abs(value - mean) <= CLOSE * abs(mean)


def targets(result: dict, baselines: dict) -> dict:
    """Which held-out columns meet each target, by A."""
    base = {r["A"]: r for r in baselines["rows"]}
    met: dict[str, list[float]] = {
        "rmse": [],
        "runout": [],
        "runout_95": [],
        "wall_height": [],
        "rolled_out": [],
    }
    for r in result["rows"]:
        learned = r["learned"]
        best = min(m["rmse_vs_mean"] for m in base[r["A"]]["models"].values())
        rmse = learned["rmse_vs_mean"]
        if rmse <= RMSE_TARGET and rmse <= RATIO_TARGET * best:
            met["rmse"].append(r["A"])
        # the runout at 99 % of the mass is the target's; at 95 %, a second reading
        for key, name in (
            ("runout_99", "runout"),
            ("runout_95", "runout_95"),
            ("wall_height", "wall_height"),
        ):
            replicas = [q[key] for q in r["dem_replicas"]]
            if _within(learned[key], replicas, r["dem"][key]):
                met[name].append(r["A"])
        if learned["status"] == "ok":
            met["rolled_out"].append(r["A"])
    s = result["tall_slope"]
    return {
        **met,
        "n_columns": len(result["rows"]),
        "slope_within_0.1": abs(s["learned_99"] - s["dem_99"]) <= 0.1,
    }


def print_targets(name: str, results: dict, baselines: dict) -> None:
    """One line per material: the held-out columns that meet each target."""
    for material, result in results.items():
        t = targets(result, baselines[material])
        print(
            f"{name} {material}: RMSE {t['rmse']}, runout {t['runout']} (at 95 % of the "
            f"mass {t['runout_95']}), wall height "
            f"{t['wall_height']}, rolled out {len(t['rolled_out'])}/{t['n_columns']}, tall "
            f"slope within 0.1: {t['slope_within_0.1']}"
        )


def print_table(material: str, result: dict, baselines: dict) -> None:
    rec = result["recipe"]
    print(
        f"\n{material}: recipe {result['recipe_seconds']:.0f} s, validation RMSE/h0 "
        f"{rec['validation_rmse']:.4f}, choice {rec['choice']}"
    )
    print(
        "| A | floor | learned vs mean | best physics | ratio | runout 99 % learned / DEM "
        "[range] | wall height learned / DEM | forecast s | DEM s |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    base = {r["A"]: r for r in baselines["rows"]}
    for r in result["rows"]:
        physics = min(m["rmse_vs_mean"] for m in base[r["A"]]["models"].values())
        learned = r["learned"]
        spread = [q["runout_99"] for q in r["dem_replicas"]]
        print(
            f"| {r['A']:g} | {r['noise_floor_rmse']:.4f} | {learned['rmse_vs_mean']:.4f} | "
            f"{physics:.4f} | {learned['rmse_vs_mean'] / physics:.2f} | "
            f"{learned['runout_99']:.2f} / {r['dem']['runout_99']:.2f} [{min(spread):.2f}, "
            f"{max(spread):.2f}] | {learned['wall_height']:.3f} / {r['dem']['wall_height']:.3f} "
            f"| {learned['seconds']:.2f} | {r['dem_seconds']:.0f} |"
        )
    s = result["tall_slope"]
    print(
        f"tall-column slope (A = 3 to 6, 99 % mass): learned {s['learned_99']:.2f}, "
        f"DEM {s['dem_99']:.2f}"
    )


def plot_runout(out: dict, baselines: dict) -> None:
    """Runout against A on log-log axes: the experimental laws, the DEM replicas, the
    calibrated solver and the learned model, one panel a material."""
    materials = list(out["materials"])
    fig, axes = plt.subplots(1, len(materials), figsize=(4.2 * len(materials), 3.8), sharey=True)
    axes = np.atleast_1d(axes)
    a = np.geomspace(0.4, 10, 100)
    for ax, material in zip(axes, materials, strict=True):
        rows = out["materials"][material]["rows"]
        base = {r["A"]: r for r in baselines["materials"][material]["rows"]}
        law = np.where(a < 2.3, 1.2 * a, 1.9 * a ** (2 / 3))
        ax.plot(a, law, color="0.6", lw=1, label="experiments: 1.2 a, 1.9 a$^{2/3}$")
        for r in rows:
            spread = [q["runout_99"] for q in r["dem_replicas"]]
            ax.plot([r["A"]] * len(spread), spread, "k.", ms=4)
        ax.plot(
            [r["A"] for r in rows],
            [r["dem"]["runout_99"] for r in rows],
            "ko",
            mfc="none",
            label="DEM replicas and mean",
        )
        ax.plot(
            [r["A"] for r in rows],
            [base[r["A"]]["models"]["solver, calibrated angles"]["runout"] for r in rows],
            "s--",
            color="C3",
            label="calibrated solver",
        )
        ax.plot(
            [r["A"] for r in rows],
            [r["learned"]["runout_99"] for r in rows],
            "^-",
            color="C0",
            label="learned (recipe)",
        )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(material)
        ax.set_xlabel("aspect ratio a")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("(L - l0) / l0, 99 % of the mass")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIGURES / "dem_runout.png", dpi=120)
    plt.close(fig)


def plot_cost(out: dict) -> None:
    """Each held-out column's error against wall time: the solver over dx and the
    learned model, one panel a material."""
    materials = list(out["materials"])
    fig, axes = plt.subplots(1, len(materials), figsize=(4.2 * len(materials), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, material in zip(axes, materials, strict=True):
        for k, r in enumerate(out["materials"][material]["rows"]):
            sweep = r["solver_sweep"]
            ax.plot(
                [s["seconds"] for s in sweep],
                [s["rmse_vs_mean"] for s in sweep],
                "s--",
                color=f"C{k}",
                ms=4,
                label=f"solver over dx, A = {r['A']:g}",
            )
            ax.plot(
                r["learned"]["seconds"],
                r["learned"]["rmse_vs_mean"],
                "*",
                color=f"C{k}",
                ms=12,
                label=f"learned, A = {r['A']:g}",
            )
            ax.axhline(r["noise_floor_rmse"], color=f"C{k}", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # the decades alone are labelled
        ax.set_title(material)
        ax.set_xlabel("wall time per column [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMSE/h0 (eq. 18) vs replica mean")
    axes[0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(FIGURES / "dem_accuracy_cost.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", nargs="+", default=None, help="default: every one")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument(
        "--folds", default=None, help="fit_recipe's folds (a variant, kept apart from the default)"
    )
    parser.add_argument("--criterion", default=None, help="fit_recipe's criterion (a variant)")
    parser.add_argument(
        "--plot-only", action="store_true", help="draw the figures from the results file alone"
    )
    parser.add_argument(
        "--no-calibrate",
        action="store_true",
        help="fit_recipe(calibrate=False): the angles not tried (a variant)",
    )
    parser.add_argument(
        "--scaling",
        choices=("default", "calibrated"),
        default="default",
        help="scale the data with the package's angles or those fitted to the training columns",
    )
    parser.add_argument(
        "--flux-baselines", default=None, help="the flux_baseline values searched (comma separated)"
    )
    parser.add_argument(
        "--min-column-cells", type=float, default=None, help="fix min_column_cells (a variant)"
    )
    parser.add_argument(
        "--one-grid",
        action="store_true",
        help="fit_recipe(narrow_grid=False): no second grid for the narrow columns (a variant)",
    )
    parser.add_argument(
        "--rest-tolerances",
        default=None,
        help="the rest_tolerance values searched, comma separated, 'none' for no hold (a variant)",
    )
    parser.add_argument(
        "--members",
        type=int,
        default=None,
        help="fit_recipe(n_members=...): 1 for the single model, no average (a variant)",
    )
    args = parser.parse_args(argv)
    options = {k: v for k, v in (("folds", args.folds), ("criterion", args.criterion)) if v}
    if args.members is not None:
        options["n_members"] = args.members
    space = dict(SEARCH_SPACE)
    if args.rest_tolerances:
        space["rest_tolerance"] = tuple(
            None if v.strip().lower() == "none" else float(v)
            for v in args.rest_tolerances.split(",")
        )
        options["search_space"] = space
    if args.flux_baselines:
        space["flux_baseline"] = tuple(args.flux_baselines.split(","))
        options["search_space"] = space
    if args.min_column_cells is not None:
        space.pop("min_column_cells")
        options["search_space"] = space
        options["start"] = replace(START, min_column_cells=args.min_column_cells)
    if args.scaling != "default":
        options["scaling"] = args.scaling
    if args.no_calibrate:
        options["calibrate"] = False
    if args.one_grid:
        options["narrow_grid"] = False
    baselines = json.loads(BASELINES.read_text())
    if args.plot_only:
        out = json.loads(args.output.read_text())
        plot_runout(out, baselines)
        plot_cost(out)
        print(f"drew the figures in {FIGURES.relative_to(ROOT)}")
        base = baselines["materials"]
        print_targets("default", out["materials"], base)
        for name, results in out.get("variants", {}).items():
            print_targets(name, results, base)
        return
    materials = args.materials or dem_benchmark_materials()
    out = json.loads(args.output.read_text()) if args.output.exists() else {}
    out["description"] = (
        "the recipe (fit_recipe, chosen by leave-one-column-out on the training columns) "
        "on the DEM benchmark (benchmark_recipe.py): held-out columns scored on the DEM's "
        "bins against the replica mean and each replica"
    )
    out["start"] = asdict(START)
    out.setdefault("materials", {})
    name = ", ".join(
        f"{k}={v}"
        for k, v in (
            ("folds", args.folds),
            ("criterion", args.criterion),
            ("scaling", args.scaling if args.scaling != "default" else None),
            ("flux_baseline", args.flux_baselines),
            ("min_column_cells", args.min_column_cells),
            ("calibrate", False if args.no_calibrate else None),
            ("narrow_grid", False if args.one_grid else None),
            ("rest_tolerance", args.rest_tolerances),
            ("n_members", args.members),
        )
        if v is not None
    )
    for material in materials:
        result = score_material(material, baselines["materials"][material], args.n_jobs, **options)
        if options:  # a variant of the recipe: kept beside the default's results
            out.setdefault("variants", {}).setdefault(name, {})[material] = result
        else:
            out["materials"][material] = result
        print_table(material, result, baselines["materials"][material])
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(out, indent=1) + "\n")
    if not options and out["materials"]:
        plot_runout(out, baselines)
        plot_cost(out)
    print(f"\nwrote {args.output} and the figures in {FIGURES.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
