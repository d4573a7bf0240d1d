"""Coverage of CollapseEnsemble's conformal bands on the DEM benchmark's replicas.

For every material of the benchmark (:func:`skgranular.io.dem_benchmark.load_dem_benchmark_split`),
or of ``unseen_material.py`` (``--materials lively grippy``: their runs, the configurations
their recipes chose, and the calibrations pooled over those materials alone):

1. **The ensemble**, on the five training columns alone (A = 0.5, 1, 2, 4, 8): 20 members
   of the configuration the recipe chose (``results/benchmark_recipe.json``; the search
   itself is not rerun; its main, one-grid choice: the second grid the recipe keeps for
   the narrowest columns is not in the ensemble), each with centres of its own, in five
   folds (each column left out of 4 members, the others forecasting it from its first
   profile):
   ``CollapseEnsemble(interval="conformal", calibration_folds=5)``.  The training columns
   are prepared as the recipe prepares them (its smoothing and rest hold).
2. **Forecasts of the held-out columns** (A = 0.75, 1.5, 3, 6), each from the first
   profile of the replicas' mean, as ``benchmark_recipe.py`` forecasts them.
3. **Coverage**, per nominal level: the share of each replica's wet heights (the replica
   or the ensemble mean above 1e-2, every time after the first) inside the band, pooled
   over the replicas; the share of the replicas whose runout, stop time (at speed 5e-2)
   and final wall height lie inside the interval.  The replicas are scored smoothed as the
   training columns were (the data the calibration scored against), and raw.

Each calibration is measured as the ensemble makes it (``"material"``), and with each
column's residual added to the forecast of the members of its own fold
(``pairing="fold"``, CV+) or each member's residual to that member's own forecast
(``pairing="member"``).  Five columns calibrate levels up to 5/6 alone.  So the
calibration is also measured
*pooled* over the materials' training columns (the benchmark's three: 15 columns, up to
15/16; no held-out column of any material in it), in absolute units and with each
quantity's residual divided by its estimate (``scale="relative"``), and with the interior
columns alone (``columns="interior"``: those inside the range their members learned, 3 a
material).

    python benchmarks/dem/band_coverage.py            # about 3 min here
    python benchmarks/dem/band_coverage.py --quick    # 10 members, 2 levels

Writes ``results/band_coverage.json`` (``--output``) and the reliability diagram
``docs/figures/calibration/reliability_dem.png`` (``--figure``), and prints a Markdown
table; with ``--materials lively grippy``, ``results/band_coverage_unseen.json`` and
``reliability_dem_unseen.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
import unseen_material  # noqa: E402

from skgranular import CollapseEnsemble, CollapseForecaster  # noqa: E402
from skgranular._progress import Progress, terminal_verbose  # noqa: E402
from skgranular.exceptions import ShortReferenceWarning  # noqa: E402
from skgranular.forecasting.conformal import (  # noqa: E402
    CALIBRATED_QUANTITIES,
    WET_HEIGHT,
    pool_calibrations,
)
from skgranular.forecasting.recipe import (  # noqa: E402
    RecipeChoice,
    _prepared,
    _spacing,
    recipe_pipeline,
)
from skgranular.io.dem_benchmark import (  # noqa: E402
    dem_benchmark_materials,
    load_dem_benchmark_split,
)
from skgranular.metrics import reference_on  # noqa: E402

RECIPE = HERE / "results" / "benchmark_recipe.json"
LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9)
QUANTITIES = tuple(CALIBRATED_QUANTITIES)
#: The calibrations measured: (name, pooled over the materials, scale, columns, pairing).
VARIANTS = (
    ("material", False, "absolute", "all", "ensemble"),
    ("material, fold-paired", False, "absolute", "all", "fold"),
    ("material, member-paired", False, "absolute", "all", "member"),
    ("material, relative", False, "relative", "all", "ensemble"),
    ("pooled", True, "absolute", "all", "ensemble"),
    ("pooled, relative", True, "relative", "all", "ensemble"),
    ("pooled, relative, interior", True, "relative", "interior", "ensemble"),
)


def recipe_choice(material: str) -> RecipeChoice:
    """The configuration the recipe chose for ``material`` (benchmark_recipe.json, or for a
    material of ``unseen_material.py`` its results file)."""
    if material in unseen_material.MATERIALS:
        with open(unseen_material.results_path(material)) as fh:
            choice = dict(json.load(fh)["recipe"]["choice"])
    else:
        with open(RECIPE) as fh:
            choice = dict(json.load(fh)["materials"][material]["recipe"]["choice"])
    if choice["friction_angles"] is not None:
        choice["friction_angles"] = tuple(choice["friction_angles"])
    return RecipeChoice(**choice)


def recipe_template(choice: RecipeChoice, trajs, n_centers: int) -> CollapseForecaster:
    """An unfitted forecaster of ``choice`` on the grid the recipe gives ``trajs``."""
    dx, dt = _spacing(trajs, choice.friction_angles)
    pipe = recipe_pipeline(choice, choice.dx_bins * dx, choice.dt_bins * dt, n_centers, 0)
    return CollapseForecaster(
        pipe,
        start_smoothing=choice.smoothing,
        min_column_cells=choice.min_column_cells,
        friction_angles=choice.friction_angles,
    )


def height_hits(forecast, truth, level: float) -> tuple[int, int]:
    """(points inside the band, wet points) of one replica.  A replica that ends before
    the forecast stands at its last profile (the DEM ran until at rest or 2 s), as the
    calibration's training columns do."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShortReferenceWarning)
        h = reference_on(forecast.members[0], truth)
    wet = (h > WET_HEIGHT) | (forecast.mean > WET_HEIGHT)
    wet[0] = False
    lower, upper = forecast.band(level)
    return int(((h >= lower) & (h <= upper))[wet].sum()), int(wet.sum())


def score(cases: list[dict], levels) -> dict:
    """Coverage per level of heights and quantities over ``cases`` (forecast, replicas;
    a replica with no value of a quantity is left out, a forecast with none misses), the
    mean width of the bounded 80 % and 90 % runout intervals (and how many are
    unbounded) and the estimate's mean error."""
    out = {}
    for kind in ("smoothed", "raw"):
        res = {"heights": {}, **{q: {} for q in QUANTITIES}}
        for level in levels:
            hits = count = 0
            for case in cases:
                for truth in case[kind]:
                    a, b = height_hits(case["forecast"], truth, level)
                    hits, count = hits + a, count + b
            res["heights"][str(level)] = hits / count
            for q in QUANTITIES:
                inside = []
                for case in cases:
                    lo, hi = case["forecast"].quantity_band(q, level)
                    for truth in case[kind]:
                        value = CALIBRATED_QUANTITIES[q](truth)
                        if value is not None:
                            inside.append(bool(lo <= value <= hi))
                res[q][str(level)] = float(np.mean(inside)) if inside else None
                res[q]["n"] = len(inside)
        errors = []
        for case in cases:
            estimate = case["forecast"].quantity_estimate("runout_distance")
            truths = [CALIBRATED_QUANTITIES["runout_distance"](t) for t in case[kind]]
            errors.extend(abs(estimate - t) for t in truths)
        res["runout_error"] = float(np.mean(errors))
        for level in (0.8, 0.9):
            widths = [np.subtract(*case["forecast"].quantity_band("runout_distance", level)[::-1])
                      for case in cases]  # fmt: skip
            bounded = [w for w in widths if np.isfinite(w)]
            res[f"runout_width_{level:.0%}"] = float(np.mean(bounded)) if bounded else None
            res[f"runout_unbounded_{level:.0%}"] = len(widths) - len(bounded)
        out[kind] = res
    return out


#: The ensembles measured: name -> (centres, members).  At the recipe's 2000 centres every
#: training row is a centre (about 1300 rows a material), so the members of a fold are one
#: model and the ensemble is the five leave-one-column-out models; with 600 random centres
#: the members of a fold differ in their centres.
ENSEMBLES = {
    "recipe (all rows as centres)": (2000, 5, (0,)),
    "600 random centres": (600, 20, (0, 1, 2)),
}


def mean_of(runs: list):
    """The mean over runs of every number of nested dicts (None if any run has none)."""
    first = runs[0]
    if isinstance(first, dict):
        return {k: mean_of([r[k] for r in runs]) for k in first}
    if any(r is None for r in runs):
        return None
    return float(np.mean(runs))


def split(material: str) -> tuple[list, list]:
    """The training and the held-out columns of a benchmark material, or of a material of
    ``unseen_material.py`` (its columns read as the benchmark's are: the training columns
    as the means of their one run, on the loader's grid)."""
    if material in unseen_material.MATERIALS:
        return (
            unseen_material._columns(material, unseen_material.TRAIN),
            unseen_material._columns(material, unseen_material.HELD_OUT),
        )
    return load_dem_benchmark_split(material)


def fit_material(material: str, n_centers: int, members: int, seed: int) -> dict:
    """The conformal ensemble of one material and its forecasts of the held-out columns."""
    choice = recipe_choice(material)
    train, held = split(material)
    trajs = [c.mean for c in train]
    ensemble = CollapseEnsemble(
        recipe_template(choice, trajs, n_centers),
        n_members=members,
        random_state=seed,
        n_jobs=1,
        interval="conformal",
        calibration_folds=len(trajs),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the members' failures are counted
        t0 = time.perf_counter()
        ensemble.fit(_prepared(trajs, choice))
        fit_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        forecasts = ensemble.predict([c.mean for c in held])
        predict_seconds = time.perf_counter() - t0
    cases = [
        {
            "A": c.aspect_ratio,
            "forecast": f,
            "raw": list(c.replicas),
            "smoothed": _prepared(list(c.replicas), choice),
        }
        for c, f in zip(held, forecasts, strict=True)
    ]
    return {
        "ensemble": ensemble,
        "cases": cases,
        "fit_seconds": fit_seconds,
        "calibration_seconds": ensemble.calibration_seconds_,
        "predict_seconds": predict_seconds,
        "failed": {str(c["A"]): c["forecast"].n_failed for c in cases},
        "calibration_failed": list(ensemble.calibration_.failed),
        "interior": [bool(v) for v in ensemble.calibration_.interior],
    }


def measure(fitted: dict, levels) -> dict:
    """Coverage of every calibration variant, per material and over all."""
    pooled = pool_calibrations([m["ensemble"].calibration_ for m in fitted.values()])
    results = {}
    for name, pool, scale, columns, pairing in VARIANTS:
        per = {}
        for material, m in fitted.items():
            own = pooled if pool else m["ensemble"].calibration_
            cal = own.with_options(scale=scale, columns=columns, pairing=pairing)
            for case in m["cases"]:
                case["forecast"].calibration = cal
            per[material] = score(m["cases"], levels)
            per[material]["max_level"] = cal.max_level
        per["all"] = score([case for m in fitted.values() for case in m["cases"]], levels)
        results[name] = per
    return results


#: The entries of the reliability diagram: (ensemble, calibration variant).
DIAGRAM = (
    ("recipe (all rows as centres)", "material"),
    ("recipe (all rows as centres)", "material, fold-paired"),
    ("600 random centres", "material, fold-paired"),
    ("600 random centres", "pooled, relative, interior"),
)


def reliability(out: dict, path: str) -> None:
    """Nominal against measured coverage over every material's replicas, per quantity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    levels = out["levels"]
    names = {"heights": "heights h(x, t)", "runout_distance": "runout",
             "stopping_time": "stop time", "final_wall_height": "final wall height"}  # fmt: skip
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6), sharey=True)
    for ax, (key, title) in zip(axes, names.items(), strict=True):
        ax.plot([0.4, 1], [0.4, 1], color="grey", ls=":", label="nominal")
        for (label, name), style in zip(DIAGRAM, ("o-", "s--", "^-", "d-."), strict=True):
            per = out["ensembles"][label]["results"][name]
            cover = per["all"]["smoothed"][key]
            ax.plot(levels, [cover[str(lv)] for lv in levels], style, label=f"{label}: {name}")
        ax.set_title(title)
        ax.set_xlabel("nominal level")
        ax.set_xlim(0.45, 0.95)
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("measured coverage (DEM replicas)")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=3,
               fontsize="small")  # fmt: skip
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--materials",
        nargs="+",
        choices=[*dem_benchmark_materials(), *unseen_material.MATERIALS],
        default=dem_benchmark_materials(),
        help="benchmark materials, or those of unseen_material.py (lively, grippy), whose "
        "calibrations are then pooled among themselves",
    )
    parser.add_argument("--quick", action="store_true", help="levels 0.5 and 0.8 alone")
    parser.add_argument(
        "--output",
        default=None,
        help="the results file (default: results/band_coverage.json for the benchmark's "
        "materials, results/band_coverage_unseen.json for those of unseen_material.py, else "
        "results/band_coverage_<materials>.json)",
    )
    parser.add_argument(
        "--figure",
        default=None,
        help="the reliability diagram, or 'none' (default: docs/figures/calibration/"
        "reliability_dem.png, reliability_dem_unseen.png, or reliability_dem_<materials>.png)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    levels = (0.5, 0.8) if args.quick else LEVELS
    # each set of materials its own files: the benchmark's results are not overwritten
    if args.materials == dem_benchmark_materials():
        suffix = ""
    elif set(args.materials) <= set(unseen_material.MATERIALS):
        suffix = "_unseen"
    else:
        suffix = "_" + "_".join(args.materials)
    given = [f" --{k} {v}" for k, v in (("output", args.output), ("figure", args.figure)) if v]
    args.output = args.output or str(HERE / "results" / f"band_coverage{suffix}.json")
    args.figure = args.figure or str(
        HERE.parents[1] / "docs" / "figures" / "calibration" / f"reliability_dem{suffix}.png"
    )
    start_all = time.perf_counter()
    out = {
        "command": "python benchmarks/dem/band_coverage.py"
        + (" --quick" if args.quick else "")
        + (
            ""
            if args.materials == dem_benchmark_materials()
            else " --materials " + " ".join(args.materials)
        )
        + "".join(given),
        "levels": list(levels),
        "wet_threshold": WET_HEIGHT,
        "variants": [list(v) for v in VARIANTS],
        "ensembles": {},
    }
    total = sum(len(seeds) for _, _, seeds in ENSEMBLES.values()) * len(args.materials)
    verbose = terminal_verbose(args.quiet)
    with Progress(total, "coverage", verbose=verbose, unit="ensemble") as bar:
        for label, (n_centers, members, seeds) in ENSEMBLES.items():
            runs, records = [], []
            for seed in seeds:
                fitted = {}
                for material in args.materials:
                    fitted[material] = fit_material(material, n_centers, members, seed)
                    bar.update(what=f"{label}, seed {seed}, {material}")
                runs.append(measure(fitted, levels))
                records.append(
                    {
                        material: {k: v for k, v in m.items() if k not in ("ensemble", "cases")}
                        | {
                            "held_out": [c["A"] for c in m["cases"]],
                            "replicas": [len(c["raw"]) for c in m["cases"]],
                        }  # fmt: skip
                        for material, m in fitted.items()
                    }
                )
            out["ensembles"][label] = {
                "n_centers": n_centers,
                "members": members,
                "seeds": list(seeds),
                "calibration_folds": 5,
                "runs": records,
                "results": mean_of(runs),
            }
    out["run_seconds"] = time.perf_counter() - start_all
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    with open(args.output, "w") as fh:
        json.dump(out, fh, indent=1)
    if not args.quick and args.figure != "none":
        reliability(out, args.figure)
    report(out)


def report(out: dict) -> None:
    """The Markdown table of every ensemble, variant and material."""
    levels = out["levels"]
    print("| ensemble | calibration | material | level | heights (raw) | runout | stop time "
          "| wall height |")  # fmt: skip
    print("| --- " * 8 + "|")
    for label, ens in out["ensembles"].items():
        for name, per in ens["results"].items():
            for material, res in per.items():
                s, r = res["smoothed"], res["raw"]
                for lv in levels:
                    cells = [f"{s['heights'][str(lv)]:.3f} ({r['heights'][str(lv)]:.3f})"]
                    for q in QUANTITIES:
                        v = s[q][str(lv)]
                        cells.append("-" if v is None else f"{v:.2f}")
                    print(f"| {label} | {name} | {material} | {lv:.0%} | " + " | ".join(cells)
                          + " |")  # fmt: skip
            a = per["all"]["smoothed"]
            print(f"  {label}, {name}: mean bounded 80 % / 90 % runout width "
                  f"{a['runout_width_80%']} / {a['runout_width_90%']} (unbounded "
                  f"{a['runout_unbounded_80%']} / {a['runout_unbounded_90%']}), mean error "
                  f"of the estimate {a['runout_error']:.3f}")  # fmt: skip
        for k, record in enumerate(ens["runs"]):
            for material, m in record.items():
                print(f"  {label}, seed {ens['seeds'][k]}, {material}: fit "
                      f"{m['fit_seconds']:.1f} s (calibration {m['calibration_seconds']:.1f} s), "
                      f"failed members {m['failed']}, in calibration "
                      f"{m['calibration_failed']}")  # fmt: skip
    print(f"total {out['run_seconds']:.0f} s")


if __name__ == "__main__":
    main()
