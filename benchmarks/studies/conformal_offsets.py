"""Why the member-paired conformal intervals over-cover: a diagnostic of their scores.

With ``pairing="member"`` (the default of ``CollapseEnsemble(interval="conformal")``) a
quantity's paired value for training column ``j`` on a new column ``x`` is
``v_j(x)``, the median over the members that skipped ``j`` of their value on ``x`` plus
their own residual on ``j``; the interval is centred on the median of the ``v_j`` and
its half-width is a conformal quantile of the scores ``|v_j - median of the other v|``.
It is calibrated when the held-out column's error behaves like one more ``v_j``'s.

This study fits the ensembles of ``conformal.py`` (36 members, three folds, the 12
evenly spread columns; ``random_state`` 0 and 1), forecasts its 30 held-out columns, and
splits the offsets ``C[x, j] = v_j(x) - truth(x)`` into a part per training column
``a_j``, a part per held-out column ``b_x`` and the rest (two-way means).  The scores
measure the spread of the ``a_j`` (plus the rest); a held-out column's error, that of
``b_x`` (plus the median of the rest): where the ``a_j`` spread more, the scores are too
large for the errors and the interval over-covers.  Second, the errors of each member
less its mean error, on the columns it skipped and on the held-out ones, binned by the
distance (in log L) to the nearest column it learned from: a skipped column is on average
farther from its members' columns than a held-out one, so a score that grew with that
distance would explain the gap (and a distance-scaled score would mend it).

    python benchmarks/studies/conformal_offsets.py    # about 1.5 minutes on 2 cores

Writes ``conformal_offsets.json`` into ``--output-dir`` (default
``docs/figures/calibration``) and prints Markdown tables.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import numpy as np
from _common import ROOT, markdown_table
from conformal import SETUP, held_out_columns, member

from skgranular import CollapseEnsemble, simulate_collapse

QUANTITIES = ("runout_distance", "stopping_time", "final_wall_height")
SEEDS = (0, 1)
#: distance bins in log L to a member's nearest learned column
BINS = (0.0, 0.06, 0.1, 0.15, 0.3)


def offsets(calibration, forecasts, references, name: str) -> np.ndarray:
    """``C[x, j] = v_j(x) - truth(x)`` (n_held_out, n_training)."""
    rows = []
    for f, ref in zip(forecasts, references, strict=True):
        truth = f._function(name)(ref)
        v = calibration._paired(name, f._fold_medians(name))
        rows.append(v - (np.nan if truth is None else truth))
    return np.array(rows, dtype=float)


def decompose(C: np.ndarray) -> dict:
    """The spreads of the two-way parts of ``C``, the held-out errors and the scores."""
    a = np.nanmean(C, axis=0)
    b = np.nanmean(C, axis=1) - np.nanmean(C)
    rest = C - a[None, :] - b[:, None]
    errors = np.abs(np.nanmedian(C, axis=1))
    scores = [
        np.median([abs(row[j] - np.nanmedian(np.delete(row, j))) for j in range(row.size)])
        for row in C
    ]
    return {
        "std_training_columns": float(np.nanstd(a)),
        "std_held_out_columns": float(np.nanstd(b)),
        "std_rest": float(np.nanstd(rest)),
        "mean_abs_error": float(np.nanmean(errors)),
        "mean_median_score": float(np.nanmean(scores)),
    }


def by_distance(calibration, forecasts, references, name: str) -> dict:
    """Per distance bin, the RMS of the members' errors less each member's mean error,
    on the columns they skipped and on the held-out columns (and the counts)."""
    widths = np.log(np.asarray(calibration.column_widths, dtype=float))
    n = widths.size
    members = sorted({m for group in calibration.column_members for m in group})
    learned = {m: [c for c in range(n) if m not in calibration.column_members[c]] for m in members}

    def distance(m: int, log_width: float) -> float:
        return float(np.min(np.abs(log_width - widths[learned[m]])))

    skipped = {m: [] for m in members}
    for j in range(n):
        for m, r in zip(
            calibration.column_members[j], calibration.member_residuals[name][j], strict=True
        ):
            skipped[m].append((float(r), distance(m, widths[j])))
    held = {m: [] for m in members}
    for f, ref in zip(forecasts, references, strict=True):
        truth = f._function(name)(ref)
        if truth is None:
            continue
        log_width = float(np.log(f.members[0].column_width))
        for m, value in f._fold_medians(name).items():
            held[m].append((truth - value, distance(m, log_width)))
    out = {"skipped": [], "held_out": []}
    for key, source in (("skipped", skipped), ("held_out", held)):
        errors, distances = [], []
        for m in members:
            pairs = np.array(source[m], dtype=float).reshape(-1, 2)
            if not np.isfinite(pairs[:, 0]).any():
                continue
            errors += list(pairs[:, 0] - np.nanmean(pairs[:, 0]))
            distances += list(pairs[:, 1])
        errors, distances = np.array(errors), np.array(distances)
        for lo, hi in zip(BINS[:-1], BINS[1:], strict=True):
            inside = (distances >= lo) & (distances < hi) & np.isfinite(errors)
            rms = float(np.sqrt(np.mean(errors[inside] ** 2))) if inside.any() else None
            out[key].append({"bin": [lo, hi], "rms": rms, "count": int(inside.sum())})
    return out


def _bin_cell(entry: dict) -> str:
    """A distance bin's RMS and count, or a dash for an empty bin."""
    return "-" if entry["rms"] is None else f"{entry['rms']:.4f} ({entry['count']})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=os.path.join(ROOT, "docs", "figures",
                                                             "calibration"))  # fmt: skip
    args = parser.parse_args()
    start = time.perf_counter()
    test = held_out_columns(30)
    references = [
        simulate_collapse(aspect_ratio=a, dx=SETUP["solver_dx"], output_interval=SETUP["dt"])
        for a in test
    ]
    results = {name: {"decomposition": [], "distance": []} for name in QUANTITIES}
    for seed in SEEDS:
        ensemble = CollapseEnsemble(
            member(),
            n_members=SETUP["members_per_column"] * len(SETUP["train"]),
            random_state=seed,
            interval="conformal",
            calibration_folds=SETUP["calibration_folds"],
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the members' extrapolation notes: not scored here
            ensemble.fit(SETUP["train"])
            forecasts = ensemble.predict(test)
        calibration = ensemble.calibration_
        for name in QUANTITIES:
            C = offsets(calibration, forecasts, references, name)
            results[name]["decomposition"].append(decompose(C))
            results[name]["distance"].append(by_distance(calibration, forecasts, references, name))
    rows = []
    for name in QUANTITIES:
        for seed, d in zip(SEEDS, results[name]["decomposition"], strict=True):
            ratio = d["std_training_columns"] / d["std_held_out_columns"]
            rows.append([name, str(seed), f"{d['std_training_columns']:.4f}",
                         f"{d['std_held_out_columns']:.4f}", f"{ratio:.2f}",
                         f"{d['std_rest']:.4f}", f"{d['mean_abs_error']:.4f}",
                         f"{d['mean_median_score']:.4f}"])  # fmt: skip
    print(markdown_table(["quantity", "seed", "std a_j (training)", "std b_x (held out)",
                          "ratio", "std rest", "mean |error|", "median score"], rows))  # fmt: skip
    rows = []
    for name in QUANTITIES:
        for seed, d in zip(SEEDS, results[name]["distance"], strict=True):
            cells = [name, str(seed)]
            for s, h in zip(d["skipped"], d["held_out"], strict=True):
                cells.append(f"{_bin_cell(s)} / {_bin_cell(h)}")
            rows.append(cells)
    edges = zip(BINS[:-1], BINS[1:], strict=True)
    bins = [f"log-distance {lo}-{hi}: skipped / held out" for lo, hi in edges]
    print()
    print(markdown_table(["quantity", "seed", *bins], rows))
    seconds = time.perf_counter() - start
    print(f"\n{seconds:.0f} s")
    os.makedirs(args.output_dir, exist_ok=True)
    with open(os.path.join(args.output_dir, "conformal_offsets.json"), "w") as fh:
        json.dump({"setup": SETUP, "seeds": list(SEEDS), "held_out": test, "bins": list(BINS),
                   "results": results, "seconds": seconds}, fh, indent=1)  # fmt: skip


if __name__ == "__main__":
    main()
