"""Coverage of the conformal intervals over draws of the training columns: which
calibration to default to, chosen on some draws, and its coverage on fresh ones.

``conformal.py`` measures the intervals of ensembles trained on one set of columns
(12 evenly spread over A = 0.5 to 2): every held-out column is scored against the
same 12 calibration columns, so its coverages are those of one calibration, which
conformal prediction does not promise (its guarantee is over draws of the calibration
columns too).  Here each *draw* trains on its own 12 aspect ratios, drawn uniformly in
[0.5, 2], and forecasts 10 held-out aspect ratios drawn uniformly inside their range;
the coverage is pooled over the draws, and its standard error is that of the mean of
the draws' coverages.

Per draw, four conformal ensembles of 36 members (the configuration of
``conformal.py``), in two folds and in three, each with one partition of the columns into
folds and with 18 or 12 (``calibration_partitions``), and on their members' forecasts
every calibration of ``CANDIDATES``: the residuals paired with their fold (``"fold"``, the
default before this study) or scored as the error of the estimate pooled over the folds
(``"fold-pooled"``), its pooling factor measured on the probes (the ensemble's), set
for folds that err independently (``1 / sqrt(F)``) or alike (1); with every calibration
column or the interior ones alone.

* *Selection*: on the draws ``SELECTION`` (seeds 0 to 7), the candidate whose
  coverage of the runout, stop time and wall height lies closest to nominal (the mean
  absolute difference over the levels 50 % to 90 %) is chosen.
* *Report*: every candidate on the draws ``REPORT`` (seeds 100 to 115), none of
  which the selection saw.

    python benchmarks/studies/conformal_draws.py --mass-runout --counted  # 14 min, 2 cores
    python benchmarks/studies/conformal_draws.py --quick    # 2 + 2 draws

Writes ``conformal_draws.json`` (``conformal_draws_mass_counted.json`` with both flags)
into ``--output-dir`` (default ``docs/figures/calibration``) and prints Markdown tables.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import warnings
from dataclasses import fields, replace

import conformal
import numpy as np
from _common import ROOT, add_quiet, markdown_table, progress
from conformal import LEVELS, QUANTITIES, SETUP, member, score

from skgranular import CollapseEnsemble, simulate_collapse
from skgranular.core.quantities import mass_fronts
from skgranular.forecasting.conformal import (
    CALIBRATED_QUANTITIES,
    ConformalCalibration,
    quantity_functions,
)

#: ``--mass-runout``: a runout that is not counted in cells, the front with 99 % of the
#: mass behind it (interpolated within a cell), calibrated beside the others.
MASS_RUNOUT = "runout_mass_99"


def _mass_runout(trajectory) -> float:
    return float(mass_fronts(trajectory, 0.99)[-1])


#: ``--counted``: the runout and the stop time counted in whole cells and output
#: intervals (``interpolate=False``, what the ensembles calibrated before), calibrated
#: beside the interpolated ones.
COUNTED = {
    "runout_counted": quantity_functions("counted")["runout_distance"],
    "stopping_time_counted": quantity_functions("counted")["stopping_time"],
}
#: The quantities whose 90 % half-width is set beside the estimate's error.
SHARPNESS = ("runout_distance", "runout_counted", MASS_RUNOUT)


def sharpness(forecasts, references) -> dict:
    """Per quantity of ``SHARPNESS`` calibrated here: the mean 90 % width and the mean
    absolute error of the calibrated estimate."""
    out = {}
    for q in SHARPNESS:
        if q not in CALIBRATED_QUANTITIES:
            continue
        truth = np.array([CALIBRATED_QUANTITIES[q](r) for r in references], dtype=float)
        lo_hi = np.array([f.quantity_band(q, 0.9) for f in forecasts])
        estimate = np.array([f.quantity_estimate(q) for f in forecasts])
        out[q] = {
            "width_90": float(np.mean(lo_hi[:, 1] - lo_hi[:, 0])),
            "error_estimate": float(np.mean(np.abs(estimate - truth))),
        }
    return out


#: Seeds of the draws the default is chosen on, and of the draws it is reported on.
SELECTION = tuple(range(8))
REPORT = tuple(range(100, 116))
N_TRAIN, N_TEST, RANGE, MIN_GAP = 12, 10, (0.5, 2.0), 0.04
#: How a ``"fold-pooled"`` calibration's pooling factor is set: measured on the probes
#: (the ensemble's own), the folds taken to err independently (``1 / sqrt(F)``), or
#: alike (1).
POOLING = ("measured", "independent", "alike")
#: Members of each ensemble.
N_MEMBERS = 36
#: The calibrations compared: name -> (calibration folds, partitions, pairing, pooling,
#: columns).  One partition: column ``j`` in fold ``j mod F``; ``N_MEMBERS // F``
#: partitions: every member of a column's group learned from other columns
#: (``CollapseEnsemble(calibration_partitions=...)``), paired by that group.
CANDIDATES = {
    **{
        f"{folds} folds, {pairing}{'' if pooling is None else f' ({pooling})'}, {columns}": (
            folds, 1, pairing, pooling, columns)
        for folds in (2, 3)
        for pairing, pooling in (("fold", None), *(("fold-pooled", p) for p in POOLING))
        for columns in ("all", "interior")
    },
    **{
        f"{folds} folds, member, {columns}": (folds, 1, "member", None, columns)
        for folds in (2, 3)
        for columns in ("all", "interior")
    },
    **{
        f"{folds} folds x {N_MEMBERS // folds} partitions, {pairing}, {columns}": (
            folds, N_MEMBERS // folds, pairing, None, columns)
        for folds in (2, 3)
        for pairing in ("fold", "member")
        for columns in ("all", "interior")
    },
}  # fmt: skip


class _Independent(ConformalCalibration):
    """The folds taken to err independently: the pooling factor ``1 / sqrt(F)``."""

    def _factor(self, name, errors, n_folds):
        return 1.0 / math.sqrt(max(n_folds, 1))


def calibration(cal: ConformalCalibration, pairing: str, pooling, columns: str):
    """One candidate's calibration from the ensemble's (fitted with the probes)."""
    if pooling == "independent":
        cal = _Independent(**{f.name: getattr(cal, f.name) for f in fields(cal)})
    elif pooling == "alike":
        cal = replace(cal, probe_fold_estimates=None)
    return cal.with_options(pairing=pairing, columns=columns)


def draw(seed: int) -> tuple[list[float], list[float]]:
    """The training and the held-out aspect ratios of one draw."""
    rng = np.random.default_rng(seed)
    while True:
        train = np.sort(np.round(rng.uniform(*RANGE, size=N_TRAIN), 4))
        if np.diff(train).min() >= MIN_GAP:
            break
    test = []
    while len(test) < N_TEST:
        a = float(np.round(rng.uniform(train[0], train[-1]), 4))
        if np.abs(train - a).min() > 0.01:
            test.append(a)
    return [float(a) for a in train], sorted(test)


def run_draw(seed: int, candidates=None, build=None) -> dict:
    """Every candidate's scores on one draw: ``candidates`` (:data:`CANDIDATES` by
    default) maps names to (folds, partitions, pairing, pooling, columns), and ``build``
    (:func:`calibration` by default) makes each one's calibration from the ensemble's."""
    candidates = CANDIDATES if candidates is None else candidates
    build = calibration if build is None else build
    train, test = draw(seed)
    references = [
        simulate_collapse(aspect_ratio=a, dx=SETUP["solver_dx"], output_interval=SETUP["dt"])
        for a in test
    ]
    out = {"seed": seed, "train": train, "test": test, "candidates": {}}
    for folds, partitions in sorted({c[:2] for c in candidates.values()}):
        ensemble = CollapseEnsemble(
            member(),
            n_members=N_MEMBERS,
            random_state=seed,
            interval="conformal",
            calibration_folds=folds,
            calibration_partitions=partitions,
            pairing="fold-pooled" if partitions == 1 else "fold",
        )
        start = time.perf_counter()
        ensemble.fit(train)
        seconds = time.perf_counter() - start
        spent = ensemble.calibration_seconds_ or 0.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the members' warnings are counted
            forecasts = ensemble.predict(test)
        for name, (f_folds, f_partitions, pairing, pooling, columns) in candidates.items():
            if (f_folds, f_partitions) != (folds, partitions):
                continue
            cal = build(ensemble.calibration_, pairing, pooling, columns)
            for f in forecasts:
                f.calibration = cal
            result = score(forecasts, references)
            result["sharpness"] = sharpness(forecasts, references)
            result["calibration_cost"] = spent / (seconds - spent)
            result["runout_pooling_factor"] = (
                cal.pooling_factor("runout_distance") if pairing == "fold-pooled" else 1.0
            )
            out["candidates"][name] = result
    return out


def summary(draws: list[dict], candidates=None) -> dict:
    """Per candidate (of ``candidates``, :data:`CANDIDATES` by default): the mean over
    draws of each coverage, its standard error, the mean 90 % runout width and errors,
    and the distance from nominal."""
    out = {}
    for name in CANDIDATES if candidates is None else candidates:
        runs = [d["candidates"][name] for d in draws]
        row = {}
        for key in ("heights", *conformal.QUANTITIES):
            cover = np.array([[r[key][str(lv)] for lv in LEVELS] for r in runs])
            row[key] = {str(lv): float(m) for lv, m in zip(LEVELS, cover.mean(axis=0), strict=True)}
            se = cover.std(axis=0, ddof=1) / np.sqrt(len(runs)) if len(runs) > 1 else cover[0] * 0
            row[f"{key}_se"] = {str(lv): float(s) for lv, s in zip(LEVELS, se, strict=True)}
        for key in ("runout_width_90", "runout_error_estimate", "runout_error_median",
                    "failed_members", "calibration_cost", "runout_pooling_factor"):  # fmt: skip
            row[key] = float(np.mean([r[key] for r in runs]))
        row["runout_halfwidth_over_error"] = (
            row["runout_width_90"] / 2 / row["runout_error_estimate"]
        )
        for q in runs[0].get("sharpness", {}):
            width = float(np.mean([r["sharpness"][q]["width_90"] for r in runs]))
            error = float(np.mean([r["sharpness"][q]["error_estimate"] for r in runs]))
            row[f"{q}_halfwidth_over_error"] = width / 2 / error
        row["distance"] = float(
            np.mean([abs(row[q][str(lv)] - lv) for q in QUANTITIES for lv in LEVELS])
        )
        out[name] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 selection and 2 report draws")
    parser.add_argument("--output-dir", default=None)
    parser.add_argument(
        "--mass-runout",
        action="store_true",
        help="also calibrate the front with 99 %% of the mass behind it (not counted in cells)",
    )
    parser.add_argument(
        "--counted",
        action="store_true",
        help="also calibrate the runout and the stop time counted in whole cells and output "
        "intervals (interpolate=False)",
    )
    add_quiet(parser)
    args = parser.parse_args()
    if args.mass_runout:  # for this study only: the ensembles calibrate one more quantity
        CALIBRATED_QUANTITIES[MASS_RUNOUT] = _mass_runout
        conformal.QUANTITIES = (*conformal.QUANTITIES, MASS_RUNOUT)
    if args.counted:
        CALIBRATED_QUANTITIES.update(COUNTED)
        conformal.QUANTITIES = (*conformal.QUANTITIES, *COUNTED)
    extras = tuple(q for q in conformal.QUANTITIES if q not in QUANTITIES)
    output_dir = args.output_dir or (
        os.path.join(ROOT, "build", "conformal-draws-quick")
        if args.quick
        else os.path.join(ROOT, "docs", "figures", "calibration")
    )
    os.makedirs(output_dir, exist_ok=True)
    selection, report = (SELECTION[:2], REPORT[:2]) if args.quick else (SELECTION, REPORT)
    start = time.perf_counter()
    bar = progress(args, len(selection) + len(report), "draws", unit="draw")
    done = {"selection": [], "report": []}
    for part, seeds in (("selection", selection), ("report", report)):
        for seed in seeds:
            done[part].append(run_draw(seed))
            bar.update(what=f"{part} draw {seed}")
    bar.close()
    chosen_on = summary(done["selection"])
    chosen = min(chosen_on, key=lambda n: chosen_on[n]["distance"])
    reported = summary(done["report"])
    out = {
        "command": "python benchmarks/studies/conformal_draws.py"
        + (" --quick" if args.quick else "")
        + (" --mass-runout" if args.mass_runout else "")
        + (" --counted" if args.counted else ""),
        "setup": {
            **{k: v for k, v in SETUP.items() if k not in ("train", "outside")},
            "n_train": N_TRAIN,
            "n_test": N_TEST,
            "range": list(RANGE),
            "min_gap": MIN_GAP,
            "n_members": N_MEMBERS,
        },  # fmt: skip
        "levels": list(LEVELS),
        "selection_seeds": list(selection),
        "report_seeds": list(report),
        "chosen": chosen,
        "selection": chosen_on,
        "report": reported,
        "draws": done,
        "run_seconds": time.perf_counter() - start,
    }
    name = "conformal_draws" + ("_mass" if args.mass_runout else "")
    name += ("_counted" if args.counted else "") + ".json"
    with open(os.path.join(output_dir, name), "w") as fh:
        json.dump(out, fh, indent=1)
    head = ("candidate", "part", "distance", "runout 50/70/90", "stop 50/70/90",
            "wall 50/70/90", "heights 90", "half-width/error")  # fmt: skip
    rows = []
    for name in CANDIDATES:
        for part, table in (("selection", chosen_on), ("report", reported)):
            r = table[name]
            rows.append((name + (" (chosen)" if name == chosen else ""), part,
                         f"{r['distance']:.3f}",
                         *("/".join(f"{r[q][str(lv)]:.2f}" for lv in (0.5, 0.7, 0.9))
                           for q in QUANTITIES),
                         f"{r['heights']['0.9']:.3f}",
                         f"{r['runout_halfwidth_over_error']:.2f}"))  # fmt: skip
    print(markdown_table(head, rows))
    for q in extras:
        for name in CANDIDATES:
            r = reported[name][q]
            se = reported[name][f"{q}_se"]["0.9"]
            shares = " / ".join(f"{r[str(lv)]:.2f}" for lv in LEVELS)
            sharp = reported[name].get(f"{q}_halfwidth_over_error")
            sharp = "" if sharp is None else f", half-width/error {sharp:.2f}"
            print(f"{name}: {q}, report draws, {shares} (90 %: +/- {se:.2f}){sharp}")
    print(f"chosen on the selection draws: {chosen}; total {out['run_seconds']:.0f} s")


if __name__ == "__main__":
    main()
