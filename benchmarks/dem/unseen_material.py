"""The recipe on DEM materials that no choice, default or test of the package has seen.

The three materials of the benchmark (``run_dem.py --benchmark``) raise friction and
rolling resistance together, and share the dataset's damping.  This study runs others
(:data:`MATERIALS`) with the same discs, stiffness and procedure: ``lively``, nearly
elastic (normal damping rate 2000 /s against 8000: restitution about 0.84 against 0.54),
with friction and rolling resistance between glass's and beads' (0.35 and 0.15); and
``grippy``, rough but round (friction 0.9, rolling resistance 0.1).  The columns are the
benchmark's (its ``COLUMN_RULE``): trained on A = 0.5, 1, 2, 4 and 8 (one run each), held
out at A = 0.75, 1.5, 3 and 6 (two runs each, other seeds).  Nothing in the package was
chosen on them: each material was fixed, and its runs made, after every default of
:func:`skgranular.fit_recipe`.

The study then does what a newcomer with their own DEM runs in metres would do: reads
the profiles with :func:`skgranular.load_profiles` (h0 and l0 of each run), calls
:func:`skgranular.fit_recipe` on the training runs, and forecasts every held-out column
from the first profile of its replicas' mean; beside it, the bundled solver at the
package's angles and with both angles fitted to the training runs
(:func:`skgranular.calibrate_friction_angles`).  Scores as ``benchmark_recipe.py``
reads them: eq. 18 (RMSE/h0) against the replicas' mean, the replicas' own RMSE against
their mean (the noise floor), the runout at 99 % and 95 % of the mass as (L - l0)/l0,
the final height at the wall, each beside the replicas' values, and the tall columns'
log-log runout slope.

    python benchmarks/dem/unseen_material.py --generate --jobs 2 [--material grippy]
    python benchmarks/dem/unseen_material.py [--material grippy]      # the scores

``--generate`` (LAMMPS: ``pip install ".[dem]"``) writes the profiles (the dataset's
layout, SI units) and a ``metadata.json`` into ``benchmarks/dem/results/unseen/<material>/``
(runs on disk are skipped), the particle frames into ``benchmarks/dem/runs/unseen/`` (not
committed); the scores go to ``benchmarks/dem/results/unseen_<material>.json``.

    python benchmarks/dem/unseen_material.py --cross --material lively   # or glass, ...

forecasts every material's held-out columns with the material's model (also a benchmark
material's, trained as ``benchmark_recipe.py`` trains it), to see which of the
forecaster's checks warn (``results/unseen_<material>_cross.json``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
import traceback
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
import run_dem  # noqa: E402

#: the materials: the dataset's discs and procedure with other contacts
MATERIALS = {
    # nearly elastic contacts; friction and rolling resistance between glass's (0.5, 0.3)
    # and beads' (0.2, 0.05)
    "lively": {
        **run_dem.PARAMETERS,
        "normal_damping_rate_1_s": 2.0e3,
        "friction_coefficient": 0.35,
        "rolling_friction_coefficient": 0.15,
        "base_friction_coefficient": 0.35,
        "base_rolling_friction_coefficient": 0.15,
        "side_walls": "smooth (frictionless) wall at x = 0, gate at x = l0, far wall at l0 + 12 h0",
    },
    # rough but round: sand's friction and more (0.9), little rolling resistance (0.1);
    # the three benchmark materials raise the two together
    "grippy": {
        **run_dem.PARAMETERS,
        "friction_coefficient": 0.9,
        "rolling_friction_coefficient": 0.1,
        "base_friction_coefficient": 0.9,
        "base_rolling_friction_coefficient": 0.1,
        "side_walls": "smooth (frictionless) wall at x = 0, gate at x = l0, far wall at l0 + 12 h0",
    },
}
#: distance of the far wall beyond the gate, in target h0
FAR_WALL_H0 = 12.0
TRAIN = (0.5, 1.0, 2.0, 4.0, 8.0)
HELD_OUT = (0.75, 1.5, 3.0, 6.0)
REPLICAS = 2


def out_dir(name: str) -> Path:
    """Where a material's profiles and ``metadata.json`` are (committed)."""
    return HERE / "results" / "unseen" / name


def runs_dir(name: str) -> Path:
    """Where a material's particle frames and run records are (not committed)."""
    return HERE / "runs" / "unseen" / name


def results_path(name: str) -> Path:
    """The scores of a material."""
    return HERE / "results" / f"unseen_{name}.json"


def tasks(name: str) -> list[tuple[str, float, int]]:
    """(material, A, replica) of every run: the training columns, then the held-out ones."""
    runs = [(a, 0) for a in TRAIN] + [(a, k) for k in range(REPLICAS) for a in HELD_OUT]
    return [(name, a, k) for a, k in runs]


def _stem(a: float, replica: int) -> str:
    return f"A{a:.2f}_r{replica}"


def run_one(task: tuple[str, float, int]) -> dict:
    """One run in a worker process: profiles into :func:`out_dir`; returns its record."""
    name, a, replica = task
    start = time.perf_counter()
    seed = run_dem.benchmark_seed(name, a, replica)
    head = {"material": name, "aspect_ratio_nominal": a, "replica": replica, "seed": seed}
    try:
        run = run_dem.run_column(
            run_dem.load_lammps(),
            a,
            seed,
            MATERIALS[name],
            h_target=run_dem.benchmark_h0(a, MATERIALS[name]),
            far_wall_h0=FAR_WALL_H0,
            tag=_stem(a, replica),
            runs=runs_dir(name),
        )
        centres, h, u = run_dem.run_profiles(run)
        record = {**head, **{k: v for k, v in run.items() if not isinstance(v, np.ndarray)}}
        record.update(
            split="held_out" if a in HELD_OUT else "train",
            file=f"collapse_{_stem(a, replica)}.npz",
            aspect_ratio=run["h0"] / run["l0"],
            duration_s=float(run["t"][-1]),
            wall_seconds=time.perf_counter() - start,
        )
        run_dem._write_atomic(
            out_dir(name) / record["file"],
            lambda fh: np.savez_compressed(fh, t=run["t"], x=centres, h=h, u=u),
        )
        run_dem._write_json(runs_dir(name) / f"collapse_{_stem(a, replica)}.json", record)
        return record
    except Exception:
        return {**head, "error": traceback.format_exc()}


def generate(name: str, jobs: int) -> int:
    """Every run of material ``name`` not on disk, ``jobs`` at a time; returns the number
    that failed."""
    out, runs = out_dir(name), runs_dir(name)
    todo = [t for t in tasks(name) if not (out / f"collapse_{_stem(*t[1:])}.npz").exists()]
    print(f"{len(tasks(name))} runs, {len(todo)} to run on {jobs} worker(s)", flush=True)
    os.environ["OMP_NUM_THREADS"] = "1"
    start = time.perf_counter()
    if jobs > 1 and len(todo) > 1:
        pool = multiprocessing.get_context("spawn").Pool(jobs, maxtasksperchild=1)
        results = pool.imap_unordered(run_one, todo, chunksize=1)
    else:
        pool, results = None, map(run_one, todo)
    failed = 0
    for rec in results:
        label = f"{name} A={rec['aspect_ratio_nominal']:g} r{rec['replica']}"
        if "error" in rec:
            failed += 1
            print(f"{label}: FAILED\n{rec['error']}", flush=True)
            continue
        print(
            f"{label}: {rec['n_discs']} discs, h0={rec['h0']:.4f} m, l0={rec['l0']:.4f} m, "
            f"to t={rec['duration_s']:.3f} s ({'at rest' if rec['at_rest'] else 'NOT at rest'}),"
            f" wall {rec['wall_seconds']:.0f} s; elapsed {time.perf_counter() - start:.0f} s",
            flush=True,
        )
    if pool is not None:
        pool.close()
        pool.join()
    # each run's record: beside its frames when this machine ran it, else as metadata.json
    # holds it (the frames are not committed; a checkout has the profiles and the metadata)
    old = out / "metadata.json"
    kept = {r["file"]: r for r in json.loads(old.read_text())["runs"]} if old.exists() else {}
    records = []
    for t in tasks(name):
        stem = _stem(*t[1:])
        side = runs / f"collapse_{stem}.json"
        if side.exists():
            records.append(json.loads(side.read_text()))
        elif (out / f"collapse_{stem}.npz").exists() and f"collapse_{stem}.npz" in kept:
            records.append(kept[f"collapse_{stem}.npz"])
    meta = {
        "description": f"2D DEM collapses of one material ({name}) that no choice of the "
        f"package saw (benchmarks/dem/unseen_material.py --generate --material {name})",
        "material": name,
        "parameters": MATERIALS[name],
        "far_wall_distance_h0": FAR_WALL_H0,
        "column_rule": run_dem.COLUMN_RULE,
        "train": list(TRAIN),
        "held_out": list(HELD_OUT),
        "runs": records,
    }
    run_dem._write_json(out / "metadata.json", meta)
    print(f"total wall time {time.perf_counter() - start:.0f} s, {failed} failed")
    return failed


def _columns(name: str, ratios) -> list:
    from skgranular.io.dem_benchmark import _columns_of

    meta = json.loads((out_dir(name) / "metadata.json").read_text())
    angles = {"internal_friction_angle": 27.4, "basal_friction_angle": 22.0, "g": 9.81}
    return _columns_of(meta, str(out_dir(name)), ratios, angles)


def _solver(column, phi: float, delta: float):
    """The bundled solver on the column's h0 and l0 at the angles ``phi``, ``delta``, in
    the scaled units of those angles."""
    from skgranular import PhysicalColumn, simulate_collapse

    h0, l0 = column.mean.settings["h0"], column.mean.settings["l0"]
    return simulate_collapse(
        column=PhysicalColumn(h0, l0, phi, delta), dx=SOLVER_DX, output_interval=0.01
    )


#: the solver's cell for the baselines, in scaled units (the recipe's calibration's)
SOLVER_DX = 0.005


def score(name: str, n_jobs: int, train_ratios=TRAIN, held_ratios=HELD_OUT, output=None) -> dict:
    """The recipe and the solver baselines on the held-out columns; prints a table and
    writes ``output``."""
    import benchmark_recipe as br

    from skgranular import fit_recipe
    from skgranular.forecasting.calibration import (
        calibrate_friction_angles,
        with_friction_angles,
    )
    from skgranular.metrics import data_rmse

    train = [c.replicas[0] for c in _columns(name, train_ratios)]  # as load_profiles reads
    held = _columns(name, held_ratios)
    t0 = time.perf_counter()
    forecaster = fit_recipe(train, n_jobs=n_jobs)
    recipe_seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    fit = calibrate_friction_angles(train, dx=SOLVER_DX)
    angles = {"internal": fit.internal_friction_angle, "basal": fit.basal_friction_angle}
    print(
        f"recipe {recipe_seconds:.0f} s; fitted angles {angles['internal']:.1f}, "
        f"{angles['basal']:.1f} deg ({time.perf_counter() - t0:.0f} s)",
        flush=True,
    )
    rows = []
    for column in held:
        mean = column.mean
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            t1 = time.perf_counter()
            [forecast] = forecaster.predict([mean], on_failure="flag")
            seconds = time.perf_counter() - t1
        default = _solver(column, 27.4, 22.0)
        scaled = with_friction_angles(mean, angles["internal"], angles["basal"])
        fitted = _solver(column, angles["internal"], angles["basal"])
        rows.append(
            {
                "A": column.aspect_ratio,
                "noise_floor_rmse": float(np.mean(column.replica_rmse)),
                "dem": br.quantities(mean),
                "dem_replicas": [br.quantities(r) for r in column.replicas],
                "dem_seconds": float(np.mean([r["wall_seconds"] for r in column.records])),
                "learned": br.learned_entry(forecaster, forecast, column, seconds, caught),
                "solver_default": {"rmse_vs_mean": data_rmse(default, mean),
                                   **br.quantities(default)},
                "solver_fitted": {"rmse_vs_mean": data_rmse(fitted, scaled),
                                  **br.quantities(fitted)},
            }
        )  # fmt: skip
    record = br.recipe_record(forecaster)
    narrow = record.pop("narrow")
    out = {
        "material": name,
        "parameters": MATERIALS[name],
        "train": list(train_ratios),
        "held_out": list(held_ratios),
        "recipe": record,
        "narrow": narrow,
        "recipe_seconds": recipe_seconds,
        "fitted_angles_deg": angles,
        "rows": rows,
    }
    tall = [r for r in rows if r["A"] >= 3]
    who_keys = (("dem", "dem"), ("learned", "learned"), ("fitted", "solver_fitted"))
    if len(tall) > 1:  # the runout's log-log slope over the tall columns, as the benchmark's
        ratios = [r["A"] for r in tall]
        out["tall_slope"] = {
            "aspect_ratios": ratios,
            **{
                f"{who}_{share}": br.slope(ratios, [r[key][f"runout_{share}"] for r in tall])
                for who, key in who_keys
                for share in (99, 95)
                if all(r[key].get(f"runout_{share}") is not None for r in tall)
            },
        }  # fmt: skip
    run_dem._write_json(Path(output or results_path(name)), out)
    print_table(out)
    return out


def print_table(out: dict) -> None:
    """The held-out columns: RMSE/h0 of each method against the replicas' mean, the
    noise floor, and the runouts and wall heights against the replicas' range."""
    import benchmark_recipe as br

    print(f"\n{out['material']}: trained on A = {out['train']}; recipe {out['recipe_seconds']:.0f}"
          f" s; solver fitted at {out['fitted_angles_deg']['internal']:.1f} / "
          f"{out['fitted_angles_deg']['basal']:.1f} deg\n")  # fmt: skip
    print("| A | noise floor | learned | solver (default) | solver (fitted) | runout 99 % "
          "DEM (range) | learned | fitted | runout 95 % DEM (range) | learned | fitted |"
          " wall DEM (range) | learned | fitted | forecast s | DEM s |")  # fmt: skip
    print("|" + "---|" * 17)
    for r in out["rows"]:
        cells = [f"{r['A']:g}", f"{r['noise_floor_rmse']:.3f}"]
        cells += [f"{r[k]['rmse_vs_mean']:.3f}" for k in ("learned", "solver_default",
                                                           "solver_fitted")]  # fmt: skip
        for q in ("runout_99", "runout_95", "wall_height"):
            reps = [x[q] for x in r["dem_replicas"]]
            cells.append(f"{r['dem'][q]:.2f} ({min(reps):.2f}-{max(reps):.2f})")
            for k in ("learned", "solver_fitted"):
                v = r[k].get(q)
                mark = "" if v is None or not br._within(v, reps, r["dem"][q]) else " *"
                cells.append("-" if v is None else f"{v:.2f}{mark}")
        cells += [f"{r['learned']['seconds']:.2f}", f"{r['dem_seconds']:.0f}"]
        print("| " + " | ".join(cells) + " |")
    print("\n* within the replicas' range or 5 % of their mean")
    if "tall_slope" in out:
        slopes = {k: v if isinstance(v, list) else round(v, 2)
                  for k, v in out["tall_slope"].items()}  # fmt: skip
        print("tall columns' log-log runout slope:", slopes)
    for r in out["rows"]:
        for w in r["learned"]["warnings"]:
            print(f"A={r['A']:g} warned: {w}")


#: the columns the material check is tried on, and the other materials' sources
CROSS_COLUMNS = (0.75, 1.5, 3.0)
#: columns (aspect ratios, 0.1 m high) forecast to see the training range's warning
RANGE_COLUMNS = (0.3, 0.6, 5.0, 10.0)
BENCHMARK_MATERIALS = ("glass", "sand", "beads")


#: the shares of a column's record (of its duration) the check is tried on as partial
#: records, as a measurement stopped early would give them
PARTIAL_SHARES = (0.25, 0.5)


def _one_step_warning(caught) -> bool:
    """Whether a caught warning is the one-step material check's."""
    from skgranular.exceptions import DataMismatchWarning, ExtrapolationWarning

    return (
        issubclass(caught.category, ExtrapolationWarning)
        and caught.category is not DataMismatchWarning
        and "unlike the material" in str(caught.message)
    )


def _partial_records(model, part, data) -> dict:
    """The error check on the first frames of ``data`` (``PARTIAL_SHARES`` of its
    duration, not known to be at rest): per share, the error compared, the tolerance at
    its end and whether it warned."""
    from skgranular import CollapseTrajectory
    from skgranular.exceptions import DataMismatchWarning
    from skgranular.forecasting.extrapolation import ERROR_KEY, tolerance_at

    out = {}
    for share in PARTIAL_SHARES:
        n = int(np.searchsorted(data.t, share * float(data.t[-1]), side="right"))
        cut = CollapseTrajectory(
            t=data.t[:n], x=data.x, h=data.h[:n], u=data.u[:n],
            column_width=data.column_width, settings=dict(data.settings),
        )  # fmt: skip
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            [forecast] = model.predict([cut], on_failure="flag")
        out[str(share)] = {
            "until": float(cut.t[-1]),
            "checked_error": forecast.settings.get(ERROR_KEY),
            "error_tolerance": tolerance_at(part.error_tolerance, float(cut.t[-1])),
            "error_warned": any(w.category is DataMismatchWarning for w in caught),
        }
    return out


def cross_check(name: str, output=None) -> dict:
    """The material checks on other materials: the recipe fitted on ``name``'s training
    runs forecasts the held-out columns of every material (the other unseen ones and the
    benchmark's), and per column reports RMSE/h0, the relative one-step error of the part
    that forecasts it against its ``material_tolerance`` and whether that warned, and
    whether the forecast's error against the column's frames warned (its
    ``error_tolerance``, a ``DataMismatchWarning``); writes
    ``results/unseen_<name>_cross.json``."""
    from skgranular import fit_recipe
    from skgranular.exceptions import DataMismatchWarning
    from skgranular.forecasting.extrapolation import ERROR_KEY, compared_frames, tolerance_for
    from skgranular.io.dem_benchmark import load_dem_benchmark
    from skgranular.metrics import data_rmse

    if name in BENCHMARK_MATERIALS:  # as benchmark_recipe.py trains it
        train = [c.mean for c in load_dem_benchmark(name, list(TRAIN))]
    else:
        train = [c.replicas[0] for c in _columns(name, TRAIN)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fit's notes: not the subject here
        model = fit_recipe(train)
    first = getattr(model, "members_", [model])[0]
    sources = {m: _columns(m, CROSS_COLUMNS) for m in MATERIALS}
    sources |= {m: load_dem_benchmark(m, list(CROSS_COLUMNS)) for m in BENCHMARK_MATERIALS}
    rows = []
    for other, columns in sources.items():
        for column in columns:
            part = first
            if hasattr(first, "models_for"):
                part = getattr(first, f"{first.models_for([column.mean])[0]}_")
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                [forecast] = model.predict([column.mean], on_failure="flag")
                error = part._material_error(column.mean, part.pipeline_)
            _, end = compared_frames(forecast, column.mean)
            rows.append(
                {
                    "material": other,
                    "A": column.aspect_ratio,
                    "rmse_vs_mean": data_rmse(forecast, column.mean),
                    "one_step_error": error,
                    "material_tolerance": part.material_tolerance,
                    "warned": any(_one_step_warning(w) for w in caught),
                    # the error the check compares (to the forecast's end) and its limit
                    "checked_error": forecast.settings.get(ERROR_KEY),
                    "error_tolerance": tolerance_for(part.error_tolerance, column.mean, end),
                    "error_warned": any(w.category is DataMismatchWarning for w in caught),
                    "partial": _partial_records(model, part, column.mean),
                }
            )
    from skgranular import PhysicalColumn
    from skgranular.exceptions import ExtrapolationWarning, UnresolvedColumnError

    ranges = []
    for a in RANGE_COLUMNS:  # columns in metres, 0.1 m high, inside and outside the range
        refused = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model.predict([PhysicalColumn(0.1, 0.1 / a)], on_failure="flag")
            except UnresolvedColumnError as exc:  # narrower than one of the model's cells
                refused = str(exc)
        warned = any(
            issubclass(w.category, ExtrapolationWarning) and "training range" in str(w.message)
            for w in caught
        )
        ranges.append({"A": a, "warned_outside_range": warned, "refused": refused})
    out = {"trained_on": name, "train": list(TRAIN), "rows": rows, "range": ranges}
    run_dem._write_json(Path(output or HERE / "results" / f"unseen_{name}_cross.json"), out)
    print(f"\nthe {name} model on every material's held-out columns")
    print("| material | A | RMSE/h0 | checked | tolerance | warned | first 25 % / 50 %: "
          "checked, tolerance, warned | one-step error | tolerance | warned |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        part = " / ".join(f"{p['checked_error']:.3f}, {p['error_tolerance']:.3f}, "
                          f"{'yes' if p['error_warned'] else 'no'}"
                          for p in r["partial"].values())  # fmt: skip
        print(f"| {r['material']} | {r['A']:g} | {r['rmse_vs_mean']:.3f} | "
              f"{r['checked_error']:.3f} | {r['error_tolerance']:.3f} | "
              f"{'yes' if r['error_warned'] else 'no'} | {part} | "
              f"{r['one_step_error']:.3f} | {r['material_tolerance']:.3f} | "
              f"{'yes' if r['warned'] else 'no'} |")  # fmt: skip
    print("outside the training range, warned:", {r["A"]: r["warned_outside_range"]
                                                   for r in ranges})  # fmt: skip
    print("refused (narrower than a cell):", [r["A"] for r in ranges if r["refused"]])
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generate", action="store_true", help="run the DEM (LAMMPS)")
    parser.add_argument("--jobs", type=int, default=1, help="DEM worker processes")
    parser.add_argument("--n-jobs", type=int, default=1, help="the recipe's n_jobs")
    parser.add_argument(
        "--train",
        type=float,
        nargs="+",
        default=list(TRAIN),
        help="training columns (default: %(default)s)",
    )
    parser.add_argument(
        "--held-out",
        type=float,
        nargs="+",
        default=list(HELD_OUT),
        help="held-out columns (default: %(default)s)",
    )
    parser.add_argument(
        "--material",
        choices=[*MATERIALS, *BENCHMARK_MATERIALS],
        default="lively",
        help="the material (with --cross, also a benchmark material's model)",
    )
    parser.add_argument(
        "--cross",
        action="store_true",
        help="the material check: the material's model on every material's held-out columns",
    )
    parser.add_argument("--output", default=None, help="the results file (default: "
                        "results/unseen_<material>.json)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.generate and args.material not in MATERIALS:
        parser.error(f"--material {args.material} is a benchmark material: only with --cross")
    if args.generate:
        raise SystemExit(1 if generate(args.material, args.jobs) else 0)
    warnings.simplefilter("default")
    if args.cross:
        cross_check(args.material, args.output)
        return
    if args.material not in MATERIALS:
        parser.error(f"--material {args.material} is a benchmark material: only with --cross")
    score(args.material, args.n_jobs, args.train, args.held_out, args.output)


if __name__ == "__main__":
    main()
