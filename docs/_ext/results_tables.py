"""Tables of the docs printed from the committed results files at build time.

``.. results-table:: KIND`` reads the JSON file(s) its options name (paths relative to
the docs' source directory) and renders one table, so no number of these tables is typed
by hand and none can drift from its file.  The renderers below are plain Python (no
docutils), so ``tests/test_docs_tables.py`` checks them without a Sphinx build.

Kinds and their options (every kind takes ``:caption:``):

``hyperparameters``, ``columns``, ``sensitivity``
    ``:file:`` ``figures/results.json`` of ``skgranular reproduce``.  ``columns`` takes
    ``:experiment:`` (``validation`` or ``generalisation``) and ``:metrics:`` (comma
    separated keys of the per-column records); ``sensitivity`` takes ``:sweep:`` (``dx``
    or ``dt``).
``ablation``
    ``:file:`` ``figures/levers/ablation.json``; ``:rows:`` (names separated by ``;``, in
    the order shown; default every row); ``:coarse-solver:`` an ``accuracy_speed.json``
    whose solver run on the ablation's grid is added as the last row.
``flux-screen``
    ``:file:`` the screen's JSON lines; the validation records with 1e4 centres.
``accuracy-speed``
    ``:file:`` ``figures/levers/accuracy_speed.json``.
``correction-signal``
    ``:file:`` ``figures/levers/correction_signal.json``.
``centres``
    ``:file:`` ``figures/levers/centres.json`` of ``benchmarks/studies/centres.py``: accuracy
    against the number and choice of centres.
``surrogate``
    ``:file:`` ``figures/levers/surrogate.json`` of ``benchmarks/bench_surrogate.py``: the
    rollouts and the solver timed in turns, with their errors.
``dem-benchmark``
    ``:file:`` ``benchmark_recipe.json`` and ``:baselines:`` ``benchmark_baselines.json``
    of ``benchmarks/dem``: materials x held-out columns x methods.
``dem-recipe``
    ``:file:`` ``benchmark_recipe.json``: the recipe's choice per material, and its
    variants.
``dem-candidates``
    ``:file:`` ``benchmark_recipe.json`` and ``:material:``: every candidate of the search
    (with ``:narrow:``, of the second grid's search).
``dem-grids``
    ``:file:`` ``benchmark_recipe.json``: each held-out column forecast by both parts of
    a two-grid model, the one the routing picked marked.
``coverage``, ``coverage-sharpness``
    ``:file:`` ``figures/calibration/conformal.json`` of ``benchmarks/studies/conformal.py``
    (the solver's held-out columns) or ``benchmarks/dem/results/band_coverage.json`` of
    ``benchmarks/dem/band_coverage.py`` (the DEM replicas); ``:rows:`` the entries shown
    (``;``-separated, default all): nominal against measured coverage per quantity, and
    the 90 % runout interval's width against the estimate's error.
``sweep``
    The ten points of the sensitivity sweeps (A = 2) as rows, one column per line of
    ``:columns:``: ``LABEL = PATH`` or ``LABEL = PATH | FLAGS``, where FLAGS (comma
    separated) are ``pair`` (the chosen epsilon and alpha), ``radius``, or one of
    ``validation`` (the validation error), ``hindsight`` (the candidate best on A = 2)
    and ``coarse`` (the bundled solver alone on that grid).
"""

from __future__ import annotations

import json
import os
import re

#: The sweep points in the order of the docs' tables (the dx sweep at dt/t_end = 1/400,
#: then the dt sweep at dx/l0 = 1/50; the shared point is in both).
SWEEP_POINTS = (
    "dx 1/10",
    "dx 1/20",
    "dx 1/30",
    "dx 1/50",
    "dx 1/80",
    "dt 1/100",
    "dt 1/150",
    "dt 1/250",
    "dt 1/400",
    "dt 1/600",
)

_POINT_NAMES = {"dx": "dx/l0", "dt": "dt/t_end"}


class TableError(ValueError):
    """A results file or a directive's options that cannot make the table."""


def load(path: str):
    """A JSON file, or a JSON-lines file (``.jsonl``) as a list of records."""
    try:
        with open(path, encoding="utf-8") as fh:
            if path.endswith(".jsonl"):
                return [json.loads(line) for line in fh if line.strip()]
            return json.load(fh)
    except OSError as exc:
        raise TableError(f"cannot read results file {path}: {exc.strerror}") from exc


def failure(status: str | None) -> str:
    """A rollout's failure status, shortened for a table cell."""
    status = status or ""
    if status.startswith("mass drifted"):
        return "failed (mass guard)"
    if "below zero" in status:
        return "failed (negative height)"
    if status.startswith("runaway growth"):
        return "failed (runaway growth)"
    if "end of the domain" in status:
        return "failed (end of domain)"
    return "failed"


def _num(value, spec: str, status: str | None = None) -> str:
    return failure(status) if value is None else format(value, spec)


def _fraction(ratio: float) -> str:
    return f"1/{round(1 / ratio)}"


# -- figures/results.json ------------------------------------------------------------


def _frameworks(results: dict) -> list[tuple[str, str]]:
    """(key, display name) of the reproduction's frameworks, the paper's first."""
    names = [("eulerian", "Eulerian"), ("lagrangian", "Lagrangian")]
    names += [(key, key) for key in results.get("beyond_paper", {})]
    return [(key, name) for key, name in names if key in results["hyperparameters"]]


def hyperparameters(results: dict, opts: dict):
    header = [
        "framework",
        "epsilon",
        "alpha",
        "validation RMSE/h0",
        "candidates rolling out",
        "training rows",
    ]
    rows = []
    for key, name in _frameworks(results):
        h = results["hyperparameters"][key]
        ran = sum(1 for g in h["grid"] if not g["failed_rollouts"])
        paper = " (beyond the paper)" if key in results.get("beyond_paper", {}) else ""
        rows.append(
            [
                name + paper,
                f"{h['epsilon']:g}",
                f"{h['alpha']:g}",
                f"{h['validation_rmse']:.4f}",
                f"{ran} of {len(h['grid'])}",
                f"{h['n_training_rows']:,}",
            ]
        )
    return header, rows


_METRICS = {
    "rmse": ("eq. 18", ".4f"),
    "final_profile_error": ("final profile", ".4f"),
    "runout_error": ("runout error", ".3f"),
    "mass_drift": ("mass drift", ".1e"),
}


def columns(results: dict, opts: dict):
    experiment = opts.get("experiment", "generalisation")
    metrics = [m.strip() for m in opts.get("metrics", "rmse").split(",")]
    for m in metrics:
        if m not in _METRICS:
            raise TableError(f"unknown metric {m!r}; one of {', '.join(_METRICS)}")
    frameworks = _frameworks(results)
    records = results[experiment]
    aspect = [r["aspect_ratio"] for r in records[frameworks[0][0]]]
    header = ["framework"] + [f"A = {a:g}" for a in aspect]
    rows = []
    for m in metrics:
        label, spec = _METRICS[m]
        for key, name in frameworks:
            cells = [_num(r[m], spec, r["rollout_status"]) for r in records[key]]
            rows.append([f"{name}, {label}" if len(metrics) > 1 else name, *cells])
    return header, rows


def sensitivity(results: dict, opts: dict):
    sweep = opts.get("sweep", "dx")
    s = results["sensitivity"]
    if sweep == "dx":
        ratio, fixed = "dx_over_l0", f"dx/l0 (dt/t_end = {_fraction(s['fixed_dt'])})"
    elif sweep == "dt":
        ratio, fixed = "dt_over_t_end", f"dt/t_end (dx/l0 = {_fraction(s['fixed_dx'])})"
    else:
        raise TableError(f"sweep is dx or dt, not {sweep!r}")
    points = s[sweep]
    header = [fixed] + [_fraction(p[ratio]) for p in points]
    rows = [
        ["RMSE/h0"] + [_num(p["rmse"], ".4f", p["rollout_status"]) for p in points],
        ["Courant number"] + [f"{p['courant_number']:.2f}" for p in points],
    ]
    return header, rows


# -- figures/levers ------------------------------------------------------------------


def _ablation_cells(r: dict) -> list[str]:
    runout = _num(r["runout_error_percent"], ".1f")
    return [
        r["row"],
        f"{r['epsilon']:g}, {r['alpha']:g}",
        _num(r["rmse"], ".4f"),
        _num(r["final_rms"], ".4f"),
        runout if runout.startswith("failed") else f"{runout} %",
        f"{r['mass_drift']:.1e}",
        f"{r['rollout_seconds']:.2f}",
        f"{round(len(r['grid']) * r['candidates_rolling_out'])} of {len(r['grid'])}",
    ]


def ablation(results: list, opts: dict):
    """The table of ``benchmarks/studies/ablation.py --rst``, or some of its rows."""
    header = [
        "configuration",
        "epsilon, alpha",
        "RMSE/h0 (eq. 18)",
        "final-profile RMS",
        "runout error",
        "mass drift",
        "rollout [s]",
        "candidates rolling out",
    ]
    measured = {r["row"]: r for r in results}
    names = opts.get("rows")
    names = [n.strip() for n in names.split(";") if n.strip()] if names else list(measured)
    missing = [n for n in names if n not in measured]
    if missing:
        raise TableError(f"rows not in the results file: {'; '.join(missing)}")
    rows = [_ablation_cells(measured[n]) for n in names]
    if opts.get("coarse_solver") is not None:
        dx, dt = 0.01, 0.005  # the ablation's grid
        solver = [
            c for c in opts["coarse_solver"]["coarse_solver"] if (c["dx"], c["dt"]) == (dx, dt)
        ]
        if not solver:
            raise TableError(f"no run of the solver at dx = {dx:g}, dt = {dt:g}")
        label = f"the bundled solver alone (dx {dx:g}, dt {dt:g})"
        rmse, seconds = f"{solver[0]['mean_rmse']:.4f}", f"{solver[0]['mean_seconds']:.3f}"
        rows.append([label, "", rmse, "", "", "", seconds, ""])
    return header, rows


def flux_screen(records: list, opts: dict):
    """The validation records (1e4 centres) of ``benchmarks/archive/flux_screen.py``, by
    radius, features and variant."""
    header = [
        "variant",
        "radius",
        "features",
        "epsilon, alpha",
        "RMSE/h0",
        "runout error",
        "failed",
    ]
    records = [r for r in records if r["split"] == "validate" and r["n_centers"] == 10_000]
    records.sort(key=lambda r: (r["radius"], r["features"], r["name"], r["epsilon"], r["alpha"]))
    rows = [
        [
            r["name"],
            str(r["radius"]),
            r["features"],
            f"{r['epsilon']:g}, {r['alpha']:g}",
            f"{r['rmse']:.4f}",
            f"{r['runout_abs_pct']:.1f} %",
            str(r["failed"]),
        ]
        for r in records
    ]
    return header, rows


def accuracy_speed(results: dict, opts: dict):
    """The table of ``benchmarks/studies/accuracy_speed.py --rst``."""
    header = [
        "configuration (framework dx/dt, radius, centres)",
        "epsilon, alpha",
        "radius (C)",
        "RMSE/h0",
        "runout error",
        "rollout [s]",
        "solver dx 0.005, in turns [s]",
        "solver at this dx: RMSE/h0, [s]",
    ]
    coarse = {(c["dx"], c["dt"]): c for c in results.get("coarse_solver", [])}
    rows = []
    for r in results["configurations"]:
        c = coarse.get((r["dx"], r["dt"]))
        rows.append(
            [
                r["name"],
                f"{r['epsilon']:g}, {r['alpha']:g}",
                f"{r['radius']} ({r['courant_number']:.2f})",
                _num(r["rmse"], ".4f"),
                _num(r["mean_runout_error"] if r["rmse"] is not None else None, ".2f"),
                f"{r['mean_rollout_seconds']:.3f}",
                f"{r['mean_solver_seconds']:.3f}",
                "" if c is None else f"{c['mean_rmse']:.4f}, {c['mean_seconds']:.3f}",
            ]
        )
    return header, rows


def centres(results: dict, opts: dict):
    """The table of ``benchmarks/studies/centres.py``, fewest centres first."""
    header = [
        "centres (choice, system)",
        "epsilon, alpha",
        "validation RMSE/h0",
        "RMSE/h0 A = 0.75 / 1 / 1.25",
        "mean",
        "runout error (mean)",
        "kernel terms per rollout",
    ]
    ordered = sorted(
        results["configurations"],
        key=lambda r: (r["n_centers_used"], r["center_selection"], r["n_fit_rows"] or 0),
    )
    rows = []
    for r in ordered:
        system = "square" if r["n_fit_rows"] is None else f"least squares, {r['n_fit_rows']} rows"
        failed = any(s != "ok" for s in r["rollout_status"])
        rows.append(
            [
                f"{r['n_centers_used']} {r['center_selection']} ({system})",
                f"{r['epsilon']:g}, {r['alpha']:g}",
                _num(r["validation_rmse"], ".4f"),
                " / ".join(_num(v, ".4f") for v in r["test_rmse"]),
                _num(r["rmse"], ".4f", None if not failed else "failed"),
                _num(r["mean_runout_error"], ".3f"),
                f"{r['mean_kernel_work']:.2g}" if r.get("mean_kernel_work") else "",
            ]
        )
    return header, rows


def surrogate(results: dict, opts: dict):
    """The table of ``benchmarks/bench_surrogate.py --output``."""
    header = [
        "rollout of A = 1",
        "fit [s]",
        "median [s]",
        "x solver dx 0.005",
        "kernel s / rollout s (kernel clocked on the framework's steps), GFLOP/s",
        "RMSE/h0 A = 0.75 / 1 / 1.25",
        "runout error (mean)",
    ]
    rows_in = results["results"]
    solver = rows_in["solver 0.005"]["rollout_seconds"]
    rows = []
    for name, r in rows_in.items():
        if "rollout_seconds" not in r or "rmse" not in r:
            continue
        learned = "kernel_seconds" in r
        rows.append(
            [
                name if learned else name.replace("solver ", "bundled solver, dx = "),
                f"{r['fit_seconds']:.1f}" if learned else "",
                f"{r['rollout_seconds']:.3f}",
                f"{r['rollout_seconds'] / solver:.1f}",
                f"{r['kernel_share']:.0%}, {r['kernel_gflops']:.0f}" if learned else "",
                " / ".join(f"{v:.4f}" for v in r["rmse"]),
                f"{sum(r['runout_error']) / len(r['runout_error']):.3f}",
            ]
        )
    return header, rows


def _extremes(values: list[float]) -> tuple[float, float]:
    return min(values), max(values)


def _rollout_cell(r: dict) -> str:
    return _num(r["rmse"], ".5f", r["status"])


def correction_signal(results: dict, opts: dict):
    """The solver-flux correction at each point of ``benchmarks/archive/correction_signal.py``."""
    points = results["points"]

    def label(point: str) -> str:
        kind, ratio = point.split()
        return f"{_POINT_NAMES[kind]} {ratio}"

    header = ["A = 2"] + [label(p["point"]) for p in points]
    rbf = [[f for f in p["fits"] if f["model"].startswith("rbf")] for p in points]
    knn = [[f for f in p["fits"] if f["model"].startswith("knn")] for p in points]
    rows = [
        ["rows (held out)"] + [f"{p['n_rows']:,} ({p['n_test_rows']:,})" for p in points],
        ["correction RMS (median, largest)"]
        + [
            f"{p['correction_rms']:.1e} ({p['correction_abs_quantiles']['0.5']:.1e}, "
            f"{p['correction_abs_quantiles']['1.0']:.1e})"
            for p in points
        ],
        [f"RBF, {len(rbf[0])} pairs: held-out R^2"]
        + ["{:.2f} to {:.2f}".format(*_extremes([f["held_out_r2"] for f in fits])) for fits in rbf],
        ["RBF pairs worse than zero on their own training rows"]
        + [f"{sum(f['in_sample_r2'] < 0 for f in fits)} of {len(fits)}" for fits in rbf],
    ]
    for k, f in enumerate(knn[0]):
        name = f["model"].replace("knn", "").strip()
        rows.append(
            [f"{name} nearest neighbours: held-out R^2"]
            + [f"{fits[k]['held_out_r2']:.2f}" for fits in knn]
        )
    for key in points[0]["rollout"]:
        name = {"zero": "no correction (the coarse solver)"}.get(key, key)
        name = name.replace("knn 5", "5 nearest neighbours").replace("rbf ", "RBF ")
        rows.append([f"rollout: {name}"] + [_rollout_cell(p["rollout"][key]) for p in points])
    for k, first in enumerate(points[0]["purely_learned"]):
        name = first["framework"]
        if first.get("flux_baseline"):
            name += f", {first['flux_baseline']} baseline"
        rows.append(
            [f"purely learned, the neighbours as regressor: {name}"]
            + [
                f"r {q['radius']}: {_rollout_cell(q)}"
                for q in (p["purely_learned"][k] for p in points)
            ]
        )
    return header, rows


# -- the sensitivity sweeps ------------------------------------------------------------


def sweep_points(results: dict) -> dict:
    """Point name ("dx 1/50") -> record, for both layouts of ``sensitivity.py``'s output:
    ``points`` (``--tune``) or the ``dx`` and ``dt`` lists (one fixed pair)."""
    if "points" in results:
        return {p["point"]: p for p in results["points"]}
    out = {}
    for kind, ratio in (("dx", "dx_over_l0"), ("dt", "dt_over_t_end")):
        for p in results[kind]:
            out[f"{kind} {_fraction(p[ratio])}"] = p
    return out


def _sweep_cell(p: dict, flags: set[str]) -> str:
    tuned = "candidates" in p
    if "coarse" in flags:
        return _num(p.get("coarse_solver_rmse"), ".4f")
    if "validation" in flags:
        return _num(p["validation_rmse"], ".4f", p["rollout_status"]) if tuned else ""
    if "hindsight" in flags:
        ran = [c for c in p["candidates"] if c["test_rmse"] is not None]
        if not ran:
            return "every candidate failed"
        best = min(ran, key=lambda c: c["test_rmse"])
        return f"{best['test_rmse']:.4f} ({best['epsilon']:g}, {best['alpha']:g})"
    cell = _num(p["rmse"], ".4f", p["rollout_status"])
    prefix = []
    if "radius" in flags:
        prefix.append(f"r {p['radius']}")
    if "pair" in flags and tuned:
        prefix.append(f"{p['epsilon']:g}, {p['alpha']:g}")
    if prefix:
        cell = f"{', '.join(prefix)}: {cell}"
    if tuned and all(c["validation_rmse"] is None for c in p["candidates"]):
        cell = f"none validated; {cell}"
    return cell


def parse_columns(text: str) -> list[tuple[str, str, set[str]]]:
    """``LABEL = PATH [| FLAGS]`` lines as (label, path, flags)."""
    out = []
    for line in text.splitlines():
        if not line.strip():
            continue
        label, sep, rest = line.rpartition("=")
        if not sep:
            raise TableError(f"a column is LABEL = PATH [| FLAGS], not {line.strip()!r}")
        path, _, flags = rest.partition("|")
        flags = {f.strip() for f in flags.split(",") if f.strip()}
        unknown = flags - {"pair", "radius", "validation", "hindsight", "coarse"}
        if unknown:
            raise TableError(f"unknown flags {', '.join(sorted(unknown))}")
        out.append((label.strip(), path.strip(), flags))
    return out


def sweep(files: list[tuple[str, dict, set[str]]], opts: dict):
    """One row per sweep point, one column per (label, results, flags)."""
    header = ["point (C)"] + [label for label, _, _ in files]
    tables = [(sweep_points(results), flags) for _, results, flags in files]
    rows = []
    for name in SWEEP_POINTS:
        cells = [
            _sweep_cell(points[name], flags) if name in points else "" for points, flags in tables
        ]
        courant = next(points[name]["courant_number"] for points, _ in tables if name in points)
        kind, ratio = name.split()
        rows.append([f"{_POINT_NAMES[kind]} {ratio} ({courant:.2f})", *cells])
    return header, rows


# -- benchmarks/dem/results/benchmark_recipe.json --------------------------------------


def _physics(baseline_row: dict) -> dict[str, float]:
    """Each physics baseline's RMSE/h0 against the replica mean, by name."""
    return {name: m["rmse_vs_mean"] for name, m in baseline_row["models"].items()}


def _range(values: list[float], spec: str) -> str:
    return f"[{format(min(values), spec)}, {format(max(values), spec)}]"


def _stop(seconds) -> str:
    """A stop time, or "-" for a trajectory not at rest (or held at rest by decree)."""
    return "-" if seconds is None else f"{seconds:.2f}"


def dem_benchmark(results: dict, opts: dict):
    """Materials x held-out columns: the noise floor, every physics baseline, the
    recipe's forecast and its ratio to the best baseline, runout and wall height beside
    the replicas' range, and the forecast's and the DEM's wall times."""
    baselines = opts["baselines"]["materials"]
    names = None
    rows = []
    for material, result in results["materials"].items():
        base = {r["A"]: r for r in baselines[material]["rows"]}
        for r in result["rows"]:
            physics = _physics(base[r["A"]])
            if names is None:
                names = list(physics)
            learned = r["learned"]
            best = min(physics.values())
            runouts = [q["runout_99"] for q in r["dem_replicas"]]
            walls = [q["wall_height"] for q in r["dem_replicas"]]
            stops = [q["stop_time_s"] for q in r["dem_replicas"] if q["stop_time_s"] is not None]
            status = "" if learned["status"] == "ok" else f" ({failure(learned['status'])})"
            if learned.get("grid") == "narrow":
                status += " (narrow grid)"
            rows.append(
                [
                    material,
                    f"{r['A']:g}",
                    f"{r['noise_floor_rmse']:.4f}",
                    *(f"{physics[n]:.4f}" for n in names),
                    f"{learned['rmse_vs_mean']:.4f}{status}",
                    f"{learned['rmse_vs_mean'] / best:.2f}",
                    f"{learned['runout_99']:.2f} / {r['dem']['runout_99']:.2f} "
                    f"{_range(runouts, '.2f')}",
                    f"{learned['wall_height']:.3f} / {r['dem']['wall_height']:.3f} "
                    f"{_range(walls, '.3f')}",
                    f"{_stop(learned['stop_time_s'])} / {_stop(r['dem']['stop_time_s'])} "
                    f"{_range(stops, '.2f') if stops else '[-]'}",
                    f"{learned['seconds']:.2f} / {r['dem_seconds']:.0f}",
                    _single(r.get("single_member")),
                ]
            )
    header = [
        "material",
        "A",
        "noise floor",
        *(names or []),
        "learned (recipe)",
        "learned / best physics",
        "runout (L-l0)/l0, 99 % mass: learned / DEM mean [replicas]",
        "wall height: learned / DEM mean [replicas]",
        "stop time [s]: learned / DEM mean [replicas]",
        "wall time [s]: forecast / DEM",
        "the average's first member alone: RMSE/h0, runout",
    ]
    return header, rows


def _single(part: dict | None) -> str:
    """The first member of an averaged recipe model alone (the model its search scored);
    a dash for a model that is no average."""
    if part is None:
        return "-"
    if part.get("rmse_vs_mean") is None:
        return failure(part["status"])
    return f"{part['rmse_vs_mean']:.4f}, {part['runout_99']:.2f}"


def _choice_value(value) -> str:
    """A choice's value; fitted angles to a tenth of a degree."""
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(f"{v:.1f}" for v in value) + ")"
    return str(value)


def dem_recipe(results: dict, opts: dict):
    """Per material: the recipe's choice, its validation score, time, the tall-column
    slopes, and the default's variants (``"variants"``) in the same terms."""
    header = [
        "recipe",
        "material",
        "choice (differences from the search's start)",
        "validation: score, RMSE/h0",
        "held-out RMSE/h0: mean, worst",
        "runout slope A = 3-6: learned / DEM",
        "second grid: score / main choice's on its folds",
        "average of the members: its score / theirs on the folds",
        "selection [s]",
    ]
    start = results.get("start", {})
    runs = [("default", results["materials"])]
    runs += list(results.get("variants", {}).items())
    rows = []
    for name, materials in runs:
        for material, result in materials.items():
            rec = result["recipe"]
            changed = [
                f"{k}={_choice_value(v)}"
                for k, v in rec["choice"].items()
                if k not in start or start[k] != v
            ]
            rmse = [r["learned"]["rmse_vs_mean"] for r in result["rows"]]
            slope = result["tall_slope"]
            narrow = rec.get("narrow")
            if narrow is None:
                second = "not tried"
            else:
                diffs = [
                    f"{k}={_choice_value(v)}"
                    for k, v in narrow["choice"].items()
                    if rec["choice"].get(k) != v
                ]
                second = (
                    f"{narrow['score']:.4f} / {narrow['wide_score']:.4f}: "
                    + ("used" if narrow["used"] else "not used")
                    + (f" ({', '.join(diffs)})" if diffs else "")
                )
            rows.append(
                [
                    name,
                    material,
                    ", ".join(changed) or "the start",
                    f"{rec['score']:.4f}, {rec['validation_rmse']:.4f}",
                    f"{sum(rmse) / len(rmse):.4f}, {max(rmse):.4f}",
                    f"{slope['learned_99']:.2f} / {slope['dem_99']:.2f}",
                    second,
                    _averaging(rec.get("averaging")),
                    f"{result['recipe_seconds']:.0f}",
                ]
            )
    return header, rows


def _averaging(averaging: dict | None) -> str:
    """The recipe's test of the mean of its members on its folds (not run before the
    recipe had one)."""
    if averaging is None:
        return "not tried"
    verdict = "used" if averaging["used"] else "not used"
    return (
        f"{averaging['score']:.4f} / {averaging['members_score']:.4f} "
        f"({averaging['n_members']} members): {verdict}"
    )


def _grid_cell(part: dict, used: bool) -> str:
    if part.get("rmse_vs_mean") is None:
        text = failure(part["status"])
    else:
        text = f"{part['rmse_vs_mean']:.4f}, {part['runout_99']:.2f}"
    return text + (" (used)" if used else "")


def dem_grids(results: dict, opts: dict):
    """Held-out columns of the materials whose recipe chose a second grid: RMSE/h0 and
    runout of either part, the one that forecast the column marked."""
    header = ["material", "A", "wide grid: RMSE/h0, runout", "narrow grid: RMSE/h0, runout",
              "DEM runout"]  # fmt: skip
    rows = []
    for material, result in results["materials"].items():
        for r in result["rows"]:
            other = r.get("other_grid")
            if other is None:
                continue
            mine = r["learned"]
            parts = {mine["grid"]: mine, other["grid"]: other}

            rows.append(
                [
                    material,
                    f"{r['A']:g}",
                    _grid_cell(parts["wide"], used=mine["grid"] == "wide"),
                    _grid_cell(parts["narrow"], used=mine["grid"] == "narrow"),
                    f"{r['dem']['runout_99']:.2f}",
                ]
            )
    return header, rows


def dem_candidates(results: dict, opts: dict):
    """Every candidate the recipe's search scored for one material (``:material:``), in
    the order tried: the ablation that comes with the model."""
    material = opts["material"]
    result = results["materials"][material]
    start = results.get("start", {})
    candidates = result["candidates"]
    if "narrow" in opts:  # the second grid's search, from the main choice
        candidates = result.get("narrow_candidates", [])
        start = result["recipe"]["choice"]
    header = [
        "candidate (differences from the start)",
        "score",
        "RMSE/h0 by fold",
        "runout error by fold",
    ]
    rows = []
    for c in candidates:
        changed = [f"{k}={_choice_value(v)}" for k, v in c["choice"].items() if start.get(k) != v]
        score = c["score"]
        rows.append(
            [
                ", ".join(changed) or "the start",
                "failed a fold" if score == float("inf") or score is None else f"{score:.4f}",
                ", ".join(
                    "failed" if f is None or f == float("inf") else f"{f:.4f}"
                    for f in c["fold_rmse"]
                ),
                ", ".join(
                    "failed" if f is None or f == float("inf") else f"{f:.3f}"
                    for f in c["fold_runout_error"]
                ),
            ]
        )
    return header, rows


# -- the conformal coverage studies -----------------------------------------------------

#: The quantities of a coverage table, by their key in the studies' results.
_COVERED = (
    ("heights", "heights h(x, t)"),
    ("runout_distance", "runout"),
    ("stopping_time", "stop time"),
    ("final_wall_height", "final wall height"),
)


def _coverage_entries(results: dict, opts: dict) -> list[tuple[str, str, dict, float | None]]:
    """(data, calibration, pooled record, highest level calibrated) of every entry
    ``:rows:`` names (``;``-separated; default all), from ``benchmarks/studies/conformal.py``'s
    file (entries: its intervals and ``INTERVAL: VARIANT``) or ``benchmarks/dem/
    band_coverage.py``'s (entries: ``ENSEMBLE / VARIANT``, over all materials)."""
    if "ensembles" in results:
        available = {
            f"{label} / {name}": (
                "DEM replicas",
                per["all"]["smoothed"] | {"raw_heights": per["all"]["raw"]["heights"]},
                min(per[m]["max_level"] for m in per if m != "all"),
            )
            for label, ens in results["ensembles"].items()
            for name, per in ens["results"].items()
        }
    else:
        groups = {**results["results"], **results.get("variants", {})}
        available = {name: ("solver", g["pooled"], None) for name, g in groups.items()}
    names = [n.strip() for n in opts.get("rows", "").split(";") if n.strip()] or list(available)
    missing = [n for n in names if n not in available]
    if missing:
        raise TableError(f"no entry {missing[0]!r}; the file has {', '.join(available)}")
    return [(available[n][0], n, available[n][1], available[n][2]) for n in names]


def coverage(results: dict, opts: dict):
    """Nominal against measured coverage: one row per entry and quantity, one column per
    level; a DEM entry's heights give the raw replicas' share in parentheses, and a
    level above the highest its columns calibrate is marked (its intervals unbounded)."""
    levels = results["levels"]
    header = ["data", "calibration", "quantity", *(f"{lv:.0%}" for lv in levels)]
    rows = []
    for data, name, record, top in _coverage_entries(results, opts):
        for key, label in _COVERED:
            cells = []
            for lv in levels:
                value = record[key][str(lv)]
                cell = "-" if value is None else f"{value:.3f}" if key == "heights" else (
                    f"{value:.2f}")  # fmt: skip
                if key == "heights" and "raw_heights" in record:
                    cell += f" ({record['raw_heights'][str(lv)]:.3f})"
                if top is not None and lv > top + 1e-9:
                    cell += " (unbounded)"
                cells.append(cell)
            rows.append([data, name, label, *cells])
    return header, rows


def coverage_sharpness(results: dict, opts: dict):
    """Per entry: the mean width of the 90 % runout interval against the mean error of
    the runout's point estimate (and, for the solver, of the members' median)."""
    header = [
        "data",
        "calibration",
        "mean 90 % runout width",
        "mean error of the estimate",
        "width / error",
        "mean error of the members' median",
    ]
    rows = []
    for data, name, record, _ in _coverage_entries(results, opts):
        if data == "solver":
            width, error = record["runout_width_90"], record["runout_error_estimate"]
            median = f"{record['runout_error_median']:.3f}"
        else:
            width, error, median = record["runout_width_90%"], record["runout_error"], ""
            unbounded = record["runout_unbounded_90%"]
            if unbounded:
                median = f"{unbounded:g} of the columns' intervals unbounded"
        if width is None:
            ratio = ""
        elif error < 1e-9:  # the estimate lands on the truth's grid cell, to round-off
            ratio = "error 0 (to round-off)"
        else:
            ratio = f"{width / error:.1f}"
        rows.append([data, name, "unbounded" if width is None else f"{width:.3f}",
                     f"{error:.3f}", ratio, median])  # fmt: skip
    return header, rows


def coverage_draws(results: dict, opts: dict):
    """``benchmarks/studies/conformal_draws.py``: per calibration, its distance from
    nominal on the selection draws (the choice marked) and on the report draws, and on
    the report draws the coverage of each quantity at 50 %, 70 % and 90 % (the 90 % with
    its standard error over the draws; with ``--mass-runout`` also the runout at 99 % of
    the mass, with ``--counted`` the runout and stop time counted in cells and outputs),
    and the 90 % runout half-width against the estimate's error."""
    covered = list(_COVERED)
    first = next(iter(results["report"].values()))
    extras = (("runout_mass_99", "runout at 99 % of the mass"),
              ("runout_counted", "runout counted in cells"),
              ("stopping_time_counted", "stop time counted in outputs"))  # fmt: skip
    covered += [(key, label) for key, label in extras if key in first]
    sharp = [("runout_halfwidth_over_error", "90 % runout half-width / error (report)")]
    if "runout_counted_halfwidth_over_error" in first:
        sharp.append(("runout_counted_halfwidth_over_error", "the same, counted (report)"))
    header = ["calibration", "distance (selection)", "distance (report)"]
    header += [f"{label} (report)" for _, label in covered]
    header += [label for _, label in sharp]
    rows = []
    for name, sel in results["selection"].items():
        rep = results["report"][name]
        cells = [name + (" (chosen)" if name == results["chosen"] else ""),
                 f"{sel['distance']:.3f}", f"{rep['distance']:.3f}"]  # fmt: skip
        for key, _ in covered:
            low = " / ".join(f"{rep[key][str(lv)]:.2f}" for lv in (0.5, 0.7))
            cells.append(f"{low} / {rep[key]['0.9']:.2f} +/- {rep[key + '_se']['0.9']:.2f}")
        cells += [f"{rep[key]:.1f}" for key, _ in sharp]
        rows.append(cells)
    return header, rows


RENDERERS = {
    "coverage": coverage,
    "coverage-sharpness": coverage_sharpness,
    "coverage-draws": coverage_draws,
    "dem-benchmark": dem_benchmark,
    "dem-recipe": dem_recipe,
    "dem-candidates": dem_candidates,
    "dem-grids": dem_grids,
    "hyperparameters": hyperparameters,
    "columns": columns,
    "sensitivity": sensitivity,
    "ablation": ablation,
    "flux-screen": flux_screen,
    "accuracy-speed": accuracy_speed,
    "correction-signal": correction_signal,
    "centres": centres,
    "surrogate": surrogate,
}

#: Options naming a results file, read before the renderer runs.
FILE_OPTIONS = ("file", "coarse-solver", "baselines")


def render(kind: str, options: dict, srcdir: str) -> tuple[list[str], list[list[str]], list[str]]:
    """(header, rows, files read) of a ``results-table`` directive's table."""
    opts = {k.replace("-", "_"): v for k, v in options.items() if k not in FILE_OPTIONS}
    read = []

    def data(path):
        full = os.path.join(srcdir, path)
        read.append(full)
        return load(full)

    if kind == "sweep":
        if "columns" not in options:
            raise TableError("a sweep table needs :columns:")
        files = [
            (label, data(path), flags) for label, path, flags in parse_columns(options["columns"])
        ]
        header, rows = sweep(files, opts)
    elif kind in RENDERERS:
        if "file" not in options:
            raise TableError(f"a {kind} table needs :file:")
        for option in FILE_OPTIONS[1:]:
            if option in options:
                opts[option.replace("-", "_")] = data(options[option])
        header, rows = RENDERERS[kind](data(options["file"]), opts)
    else:
        raise TableError(f"unknown table {kind!r}; one of sweep, {', '.join(RENDERERS)}")
    if any(len(row) != len(header) for row in rows):
        raise TableError("a row has not as many cells as the header")
    return header, rows, read


DIRECTIVE = re.compile(r"^(?P<indent> *)\.\. results-table:: *(?P<kind>\S+)\s*$")


def directives_in(path: str) -> list[tuple[str, dict]]:
    """(kind, options) of every ``results-table`` directive of an rst file (for the test)."""
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    out = []
    for k, line in enumerate(lines):
        m = DIRECTIVE.match(line)
        if not m:
            continue
        indent, options, key = len(m["indent"]), {}, None
        for body in lines[k + 1 :]:
            if not body.strip() or len(body) - len(body.lstrip()) <= indent:
                break  # the options end at the first blank or unindented line
            opt = re.match(r"^ +:(?P<key>[\w-]+):(?P<value>.*)$", body)
            if opt:
                key = opt["key"]
                options[key] = opt["value"].strip()
            elif key is not None:
                options[key] = (options[key] + "\n" + body.strip()).strip()
        out.append((m["kind"], options))
    return out


def setup(app):
    from docutils import nodes
    from docutils.parsers.rst import Directive, directives

    class ResultsTable(Directive):
        """``.. results-table:: KIND`` (module docstring)."""

        required_arguments = 1
        has_content = False
        option_spec = {
            "caption": directives.unchanged,
            "file": directives.unchanged,
            "coarse-solver": directives.unchanged,
            "rows": directives.unchanged,
            "columns": directives.unchanged,
            "experiment": directives.unchanged,
            "metrics": directives.unchanged,
            "sweep": directives.unchanged,
            "baselines": directives.unchanged,
            "material": directives.unchanged,
            "narrow": directives.flag,
        }

        def run(self):
            env = self.state.document.settings.env
            try:
                header, rows, read = render(self.arguments[0], self.options, env.srcdir)
            except (TableError, KeyError, ValueError) as exc:
                raise self.error(f"results-table {self.arguments[0]}: {exc}") from exc
            for path in read:
                env.note_dependency(path)
            table = nodes.table(classes=["colwidths-auto", "results-table"])
            if "caption" in self.options:
                table += nodes.title(text=self.options["caption"])
            group = nodes.tgroup(cols=len(header))
            table += group
            group.extend(nodes.colspec(colwidth=1) for _ in header)

            def row_of(cells):
                row = nodes.row()
                for cell in cells:
                    entry = nodes.entry()
                    if cell:
                        entry += nodes.paragraph(text=cell)
                    row += entry
                return row

            head = nodes.thead()
            head += row_of(header)
            body = nodes.tbody()
            body.extend(row_of(cells) for cells in rows)
            group += head
            group += body
            return [table]

    def add_static(app, config):
        config.html_static_path.append(os.path.join(os.path.dirname(__file__), "static"))

    app.connect("config-inited", add_static)
    app.add_css_file("results_tables.css")
    app.add_directive("results-table", ResultsTable)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
