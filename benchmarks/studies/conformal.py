"""Coverage of CollapseEnsemble's conformal intervals on held-out columns of the solver.

Learn from the solver's columns at 12 aspect ratios evenly spread over A = 0.5 to 2
(conservative framework, dx = 0.04, dt = 0.02, 500 centres, epsilon 10, alpha 1e-4,
solver dx = 0.02) with ``CollapseEnsemble(interval="conformal")`` of 36 members in
three folds (12 members skip each column), and forecast 30 held-out aspect ratios
drawn uniformly inside that range (none of them a training column; no calibration step
sees them).  Against the
solver at the same dx, for each nominal level:

* heights: the share of the solver's heights inside the band over the wet points (the
  solver or the ensemble mean above 1e-2, every time after the first), pooled;
* runout, stop time (at ``REST_TOLERANCE``), final wall height: the share of columns
  whose solver value lies inside the interval;
* the mean width of the 90 % runout interval against the mean error of the runout
  estimate (the members' median, and the median corrected by the calibration);
* the cost: the calibration's wall time against the members' fit.

The same is measured for the members' spread (``interval="spread"``, the same members'
configuration fitted on all 12 columns), for conformal ensembles of two folds (18
members skip each column) and of twelve (leave one column out: 3 members skip each
column, each learning from 11), and for columns outside the training range.  Both conformal
ensembles pair each column's residuals with the whole ensemble's median
(``pairing="ensemble"``); on the same members' forecasts the study also measures the
other calibrations (``VARIANTS``): residuals scaled by the estimate or by the members'
spread, the interior columns alone, residuals paired with their fold's members
(``pairing="fold"``, the ensemble's default), and each member's residual paired with that
member's own forecast (``pairing="member"``).  Three ensembles of each kind
(``random_state`` 0, 1, 2) are pooled.

    python benchmarks/studies/conformal.py              # 590 s on the shared 2 cores
    python benchmarks/studies/conformal.py --quick      # one ensemble, 10 held-out columns
    python benchmarks/studies/conformal.py --plot-only  # the figure from the JSON

Writes ``conformal.json`` and ``reliability.png`` into ``--output-dir`` (default
``docs/figures/calibration``) and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import ROOT, add_quiet, markdown_table, progress  # noqa: E402

from skgranular import CollapseEnsemble, CollapseForecaster, simulate_collapse  # noqa: E402
from skgranular.forecasting.conformal import CALIBRATED_QUANTITIES, WET_HEIGHT  # noqa: E402
from skgranular.forecasting.forecaster import rbf_pipeline  # noqa: E402
from skgranular.metrics import reference_on  # noqa: E402

LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9)
#: The calibrations measured on the same conformal members' forecasts: (scale, columns[,
#: pairing]) of
#: :class:`~skgranular.forecasting.conformal.ConformalCalibration`.
VARIANTS = {
    "absolute": ("absolute", "all"),
    "relative": ("relative", "all"),
    "spread": ("spread", "all"),
    "absolute, interior": ("absolute", "interior"),
    "relative, interior": ("relative", "interior"),
    "spread, interior": ("spread", "interior"),
    "fold-paired": ("absolute", "all", "fold"),
    "fold-paired, interior": ("absolute", "interior", "fold"),
    "member-paired": ("absolute", "all", "member"),
    "member-paired, interior": ("absolute", "interior", "member"),
}
#: The ensembles fitted per seed: name -> (interval, calibration folds).  Two folds put
#: 18 members on each left-out column (three: 12; twelve: 3), each learning from 6
#: columns (three: 8; twelve: 11).  Both
#: conformal ensembles pair residuals with the whole ensemble's median
#: (``pairing="ensemble"``); the variants below measure the fold and member pairings on their
#: members.
INTERVALS = {"spread": ("spread", None), "conformal": ("conformal", 3),
             "conformal, 2 folds": ("conformal", 2),
             "conformal, 12 folds": ("conformal", 12)}  # fmt: skip
QUANTITIES = tuple(CALIBRATED_QUANTITIES)
SETUP = {
    "framework": "conservative",
    "dx": 0.04,
    "dt": 0.02,
    "epsilon": 10.0,
    "n_centers": 500,
    "alpha": 1e-4,
    "solver_dx": 0.02,
    "train": [float(a) for a in np.round(np.linspace(0.5, 2.0, 12), 4)],
    "members_per_column": 3,
    "calibration_folds": 3,
    "outside": [0.35, 0.45, 2.2, 2.5, 3.0],
}


def held_out_columns(n: int, seed: int = 12345) -> list[float]:
    """``n`` aspect ratios drawn uniformly in the training range, none within 0.01 of a
    training column."""
    rng = np.random.default_rng(seed)
    train = np.array(SETUP["train"])
    out = []
    while len(out) < n:
        a = float(np.round(rng.uniform(train.min(), train.max()), 4))
        if np.abs(train - a).min() > 0.01:
            out.append(a)
    return sorted(out)


def member() -> CollapseForecaster:
    keys = ("framework", "dx", "dt", "epsilon", "n_centers", "alpha")
    pipe = rbf_pipeline(*(SETUP[k] for k in keys))
    return CollapseForecaster(pipe, solver_dx=SETUP["solver_dx"])


def score(forecasts, references) -> dict:
    """Coverage per level of heights and quantities, and the runout's widths and errors."""
    out = {"heights": {}, **{q: {} for q in QUANTITIES}}
    # each truth read as the forecast's band reads it: calibrated, as its calibration
    # (the runout within a cell); the members' spread, as EnsembleForecast.quantity
    truths = {
        q: [f._function(q)(r) for f, r in zip(forecasts, references, strict=True)]
        for q in QUANTITIES
    }
    for level in LEVELS:
        hits, count = 0, 0
        for f, ref in zip(forecasts, references, strict=True):
            h = reference_on(f.members[0], ref)
            wet = (h > WET_HEIGHT) | (f.mean > WET_HEIGHT)
            wet[0] = False
            lower, upper = f.band(level)
            hits += int(((h >= lower) & (h <= upper))[wet].sum())
            count += int(wet.sum())
        out["heights"][str(level)] = hits / count
        for q in QUANTITIES:
            inside = []
            for f, truth in zip(forecasts, truths[q], strict=True):
                lo, hi = f.quantity_band(q, level)
                inside.append(truth is not None and bool(lo <= truth <= hi))
            out[q][str(level)] = float(np.mean(inside))
    lo_hi = np.array([f.quantity_band("runout_distance", 0.9) for f in forecasts])
    truth = np.array(truths["runout_distance"], dtype=float)
    median = np.array([np.nanmedian(f.quantity(f._function("runout_distance"))) for f in forecasts])
    estimate = np.array([f.quantity_estimate("runout_distance") for f in forecasts])
    out["runout_width_90"] = float(np.mean(lo_hi[:, 1] - lo_hi[:, 0]))
    out["runout_error_median"] = float(np.mean(np.abs(median - truth)))
    out["runout_error_estimate"] = float(np.mean(np.abs(estimate - truth)))
    out["failed_members"] = int(sum(f.n_failed for f in forecasts))
    return out


def pooled(runs: list[dict]) -> dict:
    """The mean over the ensembles of every coverage and width."""
    out = {}
    for key, value in runs[0].items():
        if isinstance(value, dict):
            out[key] = {k: float(np.mean([r[key][k] for r in runs])) for k in value}
        else:
            out[key] = float(np.mean([r[key] for r in runs]))
    return out


def reliability(results: dict, variants: dict, path: str) -> None:
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.4), sharey=True)
    names = {"heights": "heights h(x, t)", "runout_distance": "runout",
             "stopping_time": "stop time", "final_wall_height": "final wall height"}  # fmt: skip
    for ax, (key, title) in zip(axes, names.items(), strict=True):
        ax.plot([0.4, 1], [0.4, 1], color="grey", ls=":", label="nominal")
        for interval, style in (("conformal", "o-"), ("spread", "s--"),
                                ("conformal: fold-paired", "^-"),
                                ("conformal, 2 folds: fold-paired", "d-.")):  # fmt: skip
            group = results[interval] if interval in results else variants[interval]
            cover = group["pooled"][key]
            ax.plot(LEVELS, [cover[str(lv)] for lv in LEVELS], style, label=interval)
        ax.set_title(title)
        ax.set_xlabel("nominal level")
        ax.set_xlim(0.45, 0.95)
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("measured coverage (held-out columns)")
    axes[0].legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one ensemble, 10 held-out")
    parser.add_argument("--output-dir", default=None)
    parser.add_argument(
        "--plot-only", action="store_true", help="redraw reliability.png from conformal.json"
    )
    add_quiet(parser)
    args = parser.parse_args()
    output_dir = args.output_dir or (
        os.path.join(ROOT, "build", "conformal-quick")
        if args.quick
        else os.path.join(ROOT, "docs", "figures", "calibration")
    )
    os.makedirs(output_dir, exist_ok=True)
    if args.plot_only:
        with open(os.path.join(output_dir, "conformal.json")) as fh:
            done = json.load(fh)
        reliability(done["results"], done["variants"], os.path.join(output_dir, "reliability.png"))
        return
    seeds = (0,) if args.quick else (0, 1, 2)
    test = held_out_columns(10 if args.quick else 30)
    start_all = time.perf_counter()
    references = [
        simulate_collapse(aspect_ratio=a, dx=SETUP["solver_dx"], output_interval=SETUP["dt"])
        for a in test
    ]
    n_members = SETUP["members_per_column"] * len(SETUP["train"])
    results = {name: {"runs": []} for name in INTERVALS}
    variants = {f"{i}: {v}": {"runs": []} for i in INTERVALS if i != "spread" for v in VARIANTS}
    outside = []
    bar = progress(args, len(INTERVALS) * len(seeds), "conformal", unit="ensemble")
    for seed in seeds:
        for name, (interval, folds) in INTERVALS.items():
            ensemble = CollapseEnsemble(
                member(),
                n_members=n_members,
                random_state=seed,
                interval=interval,
                calibration_folds=folds if interval == "conformal" else None,
                pairing="ensemble",
            )
            start = time.perf_counter()
            ensemble.fit(SETUP["train"])
            seconds = time.perf_counter() - start
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the members' warnings are counted
                start = time.perf_counter()
                forecasts = ensemble.predict(test)
                predict_seconds = time.perf_counter() - start
                run = score(forecasts, references)
                if name == "conformal":
                    for a in SETUP["outside"]:
                        [f] = ensemble.predict([a])
                        lo, hi = f.quantity_band("runout_distance", 0.9)
                        outside.append({"seed": seed, "aspect_ratio": a,
                                        "refusal": f.refusal, "runout_90": [lo, hi],
                                        "failed": f.n_failed, "members": n_members})  # fmt: skip
                if interval == "conformal":
                    for variant, (scale, columns, *pairing) in VARIANTS.items():
                        cal = ensemble.calibration_.with_options(
                            scale=scale, columns=columns, pairing=(pairing or ["ensemble"])[0]
                        )
                        for f in forecasts:
                            f.calibration = cal
                        variants[f"{name}: {variant}"]["runs"].append(score(forecasts, references))
            calibration = ensemble.calibration_seconds_ or 0.0
            run.update(seed=seed, fit_seconds=seconds, predict_seconds=predict_seconds,
                       calibration_seconds=calibration,
                       calibration_cost=calibration / (seconds - calibration))  # fmt: skip
            results[name]["runs"].append(run)
            bar.update(what=f"seed {seed} {name}")
            bar.write(f"seed {seed} {name}: fit {seconds:.1f} s (calibration "
                      f"{calibration:.1f} s), forecasts {predict_seconds:.1f} s")  # fmt: skip
    bar.close()
    for group in (results, variants):
        for name in group:
            group[name]["pooled"] = pooled(group[name]["runs"])
    total = time.perf_counter() - start_all
    out = {
        "command": "python benchmarks/studies/conformal.py" + (" --quick" if args.quick else ""),
        "setup": SETUP,
        "test": test,
        "seeds": list(seeds),
        "n_members": n_members,
        "levels": list(LEVELS),
        "wet_threshold": WET_HEIGHT,
        "run_seconds": total,
        "results": results,
        "variants": variants,
        "outside": outside,
    }
    with open(os.path.join(output_dir, "conformal.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    reliability(results, variants, os.path.join(output_dir, "reliability.png"))
    head = ("interval", "level", "heights", "runout", "stop time", "wall height")
    rows = []
    every = {**results, **{f"conformal ({v})": r for v, r in variants.items()}}
    for interval in every:
        p = every[interval]["pooled"]
        for lv in LEVELS:
            rows.append((interval, f"{lv:.0%}", *(f"{p[k][str(lv)]:.3f}" for k in
                         ("heights", *QUANTITIES))))  # fmt: skip
    print(markdown_table(head, rows))
    for interval in every:
        p = every[interval]["pooled"]
        print(f"{interval}: mean 90 % runout width {p['runout_width_90']:.3f}, mean runout "
              f"error of the median {p['runout_error_median']:.3f}, of the estimate "
              f"{p['runout_error_estimate']:.3f}; failed members {p['failed_members']:.1f}"
              + (f"; calibration cost {p['calibration_cost']:.2f} of the fit"
                 if "calibration_cost" in p else ""))  # fmt: skip
    for row in outside:
        print(f"  outside, seed {row['seed']}, A = {row['aspect_ratio']}: {row['refusal']}")
    print(f"total {total:.0f} s")


if __name__ == "__main__":
    main()
