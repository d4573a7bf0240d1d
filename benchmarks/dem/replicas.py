"""How far the DEM's own runout moves between runs: replicas of a column with other seeds.

Every committed DEM column is one run with one random packing (``run_dem.py``, seeds 13
to 18).  This script reruns chosen columns with other seeds (the same model, only the
order in which the discs of random size are laid on the lattice changes, and so the
packing) and reports, per column, the final runout in metres at the two front thresholds
of ``learn_dem.py``: 1e-2 h0 (less than one disc in a bin, 0.016 h0: the farthest lone
disc) and 0.05 h0 (the thick front).  The spread of the replicas is how well a single
DEM run pins the runout down at all, and so the floor under any model's runout error on
that column.  The committed dataset is not touched; the results go to
``results/replicas.json`` (one record per run, written after every run, so an
interrupted run keeps what it finished and a rerun skips it).

Usage::

    python benchmarks/dem/replicas.py --aspect-ratios 1.0 1.25 2.0 --seeds 101 102 103
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1]))

from run_dem import PARAMETERS, load_lammps, run_column, run_profiles  # noqa: E402

from skgranular.io.dem import load_dem_collapses  # noqa: E402

RESULTS = HERE / "results" / "replicas.json"
THRESHOLDS = {"runout_m": 1e-2, "runout_thick_m": 0.05}


def runouts(x: np.ndarray, h: np.ndarray, h0: float, bin_width: float) -> dict:
    """Final runouts in metres: the right face of the last bin above each threshold
    (times ``h0``), as :meth:`skgranular.CollapseTrajectory.front_position`.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([0.0025, 0.0075, 0.0125])
    >>> runouts(x, np.array([[0.08, 0.002, 0.0005]]), h0=0.08, bin_width=0.005)
    {'runout_m': 0.01, 'runout_thick_m': 0.005}
    """
    out = {}
    for key, tau in THRESHOLDS.items():
        wet = np.flatnonzero(h[-1] > tau * h0)
        out[key] = float(x[wet[-1]] + 0.5 * bin_width) if wet.size else 0.0
    return out


def committed(aspect_ratio: float) -> dict:
    """The committed run's runouts, from the shipped dataset."""
    [traj] = load_dem_collapses([aspect_ratio])
    metres = traj.settings["scaling"]["length_m"]  # x is scaled by L, heights by h0
    h0 = traj.settings["dem"]["h0"]
    x, h = traj.x * metres, traj.h * h0
    return {"seed": traj.settings["dem"]["seed"], **runouts(x, h, h0, traj.dx * metres)}


def replica(lammps, aspect_ratio: float, seed: int) -> dict:
    """One run of the column with ``seed``, reduced as the dataset is."""
    start = time.perf_counter()
    run = run_column(lammps, aspect_ratio, seed)
    b = PARAMETERS["bin_width_m"]
    centres, h, _ = run_profiles(run)
    return {
        "aspect_ratio_nominal": aspect_ratio,
        "seed": seed,
        "h0": run["h0"],
        "n_discs": int(run["radius"].size),
        "duration_s": float(run["t"][-1]),
        "seconds": time.perf_counter() - start,
        **runouts(centres, h, run["h0"], b),
    }


def summary(records: list[dict], aspect_ratio: float) -> dict:
    """Committed run and replicas of one column: the runouts, their range as a percentage
    of the committed one, and their coefficient of variation."""
    base = committed(aspect_ratio)
    runs = [r for r in records if r["aspect_ratio_nominal"] == aspect_ratio]
    out = {"committed": base, "replicas": runs}
    for key in THRESHOLDS:
        values = np.array([base[key]] + [r[key] for r in runs])
        out[key] = {
            "values": values.tolist(),
            "range_pct_of_committed": 100 * float(values.max() - values.min()) / base[key],
            "largest_departure_from_committed_pct": 100
            * float(np.abs(values / base[key] - 1).max()),
            "cv_pct": 100 * float(values.std(ddof=1) / values.mean()) if values.size > 1 else None,
        }
    return out


def against_replicas(columns: dict, learning: dict, baseline: dict) -> list[dict]:
    """Runout errors (%) of the example's default and of the calibrated solver on every
    held-out column, against the committed run and against the mean of all its runs.

    ``columns`` is the ``"columns"`` part of this script's output; ``learning`` and
    ``baseline`` are ``learn_dem.py``'s and ``calibrate_solver.py``'s results.
    """
    [default] = [v for v in learning["variants"] if v["name"] == "default"]
    learned = {r["A"]: r for r in default["rows"]["test"]}
    solver = {
        r["A"]: r
        for r in baseline["rows"]
        if r["split"] == "test" and r["model"] == "calibrated solver"
    }
    out = []
    for a, column in columns.items():
        a = float(a)
        if a not in learned or a not in solver:
            continue
        for key, thresh, solver_key in (("runout_m", "1e-2", "runout"),):
            values = np.array(column[key]["values"])
            mean = float(values.mean())
            row = {"A": a, "threshold": thresh, "committed_m": values[0], "mean_m": mean}
            row["n_runs"] = int(values.size)
            for name, forecast in (
                ("learned", learned[a][key]),
                ("calibrated solver", solver[a][solver_key]),
            ):
                row[f"{name} m"] = forecast
                row[f"{name} vs committed %"] = 100 * abs(forecast / values[0] - 1)
                row[f"{name} vs mean %"] = 100 * abs(forecast / mean - 1)
            out.append(row)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--aspect-ratios", type=float, nargs="+", default=[1.0, 1.25, 2.0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103])
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    records = []
    if args.output.exists():
        records = json.loads(args.output.read_text())["runs"]
    done = {(r["aspect_ratio_nominal"], r["seed"]) for r in records}
    lammps = None
    for a in args.aspect_ratios:
        for seed in args.seeds:
            if (a, seed) in done:
                continue
            lammps = lammps or load_lammps()
            record = replica(lammps, a, seed)
            records.append(record)
            print(
                f"A={a:g} seed {seed}: runout {record['runout_m']:.3f} m at 1e-2 h0, "
                f"{record['runout_thick_m']:.3f} m at 0.05 h0 ({record['seconds']:.0f} s)",
                flush=True,
            )
            _write(args.output, records, args.aspect_ratios)
    out = _write(args.output, records, args.aspect_ratios)
    learning = json.loads((HERE / "results" / "learning.json").read_text())
    baseline = json.loads((HERE / "results" / "baseline.json").read_text())
    out["against_replicas"] = against_replicas(out["columns"], learning, baseline)
    args.output.write_text(json.dumps(out, indent=1) + "\n")  # the runs are written above
    for a, s in out["columns"].items():
        thin, thick = s["runout_m"], s["runout_thick_m"]
        print(
            f"A={a}: 1e-2 h0 {_metres(thin['values'])} m (largest departure from "
            f"the committed run {thin['largest_departure_from_committed_pct']:.1f} %); 0.05 h0 "
            f"{_metres(thick['values'])} m "
            f"({thick['largest_departure_from_committed_pct']:.1f} %)"
        )
    for r in out["against_replicas"]:
        print(
            f"A={r['A']:g}: DEM {r['committed_m']:.3f} m (mean of {r['n_runs']} runs "
            f"{r['mean_m']:.3f}); learned {r['learned m']:.3f} m, "
            f"{r['learned vs committed %']:.1f} % off the committed run, "
            f"{r['learned vs mean %']:.1f} % off the mean; calibrated solver "
            f"{r['calibrated solver m']:.3f} m, {r['calibrated solver vs committed %']:.1f} % "
            f"and {r['calibrated solver vs mean %']:.1f} %"
        )


def _metres(values) -> str:
    return ", ".join(f"{v:.3f}" for v in values)


def _write(path: Path, records: list[dict], aspect_ratios) -> dict:
    """All runs and the per-column summaries, written atomically."""
    columns = sorted({r["aspect_ratio_nominal"] for r in records} | set(aspect_ratios))
    out = {
        "description": "final runouts of the committed DEM runs and of replicas with other "
        "seeds (m); thresholds 1e-2 h0 and 0.05 h0",
        "runs": records,
        "columns": {f"{a:g}": summary(records, a) for a in columns},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    os.replace(tmp, path)
    return out


if __name__ == "__main__":
    main()
