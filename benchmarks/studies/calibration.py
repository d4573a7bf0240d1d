"""Calibration of CollapseEnsemble's bands on the paper's generalisation experiment.

Learn from the solver's A = 0.5 and 1.5 with the default CollapseForecaster (Eulerian
stencils at dx = 0.01, dt = 0.005, 1e4 centres, epsilon 10, alpha 1e-4), as an
ensemble of 20 members that differ in their random centres (random_state=0), and
forecast the unseen A = 0.75, 1.0 and 1.25.  The first 5, 10 and all 20 members are
ensembles of 5, 10 and 20 (one fit, reused).  Against the solver's heights
(solver dx = 0.005, outputs every dt, block-averaged onto the forecast's cells):

* coverage: the fraction of the solver's heights inside the pointwise 90% band over
  the footprint (space-time points wet, h > 1e-2, in the solver or the ensemble mean,
  every step after the first), pooled over the three columns, and at a few times;
* the Spearman and Pearson correlation of band width and |mean - solver| there;
* the 90% band of the members' runouts against the solver's runout;
* RMSE/h0 (eq. 18) of the mean against the median of the members' RMSE/h0;
* the factor by which the band would have to be widened (about its centre) for
  90% coverage.

    python benchmarks/studies/calibration.py            # the paper's sizes, ~10 min here
    python benchmarks/studies/calibration.py --quick    # dx = 0.02, dt = 0.01, 1500 centres

Writes ``calibration.json`` and figures into ``--output-dir`` (default
``docs/figures/calibration``, or ``build/calibration-quick`` with ``--quick``) and prints
a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _common import add_quiet, markdown_table  # noqa: E402
from scipy.stats import pearsonr, spearmanr  # noqa: E402

from skgranular import CollapseEnsemble, CollapseForecaster, EnsembleForecast  # noqa: E402
from skgranular._progress import terminal_verbose  # noqa: E402
from skgranular.core.quantities import runout_distance  # noqa: E402
from skgranular.experiments import TEST, TRAIN  # noqa: E402
from skgranular.forecasting.forecaster import rbf_pipeline  # noqa: E402
from skgranular.metrics import rollout_rmse  # noqa: E402
from skgranular.plotting import plot_band  # noqa: E402

COUNTS, LEVEL, WET = (5, 10, 20), 0.9, 1e-2
TIMES = (0.25, 0.5, 1.0, 1.5)
SIZES = {
    "full": {"dx": 0.01, "dt": 0.005, "n_centers": 10_000, "solver_dx": 0.005},
    "quick": {"dx": 0.02, "dt": 0.01, "n_centers": 1500, "solver_dx": 0.01},
}


def reference_on(forecast: EnsembleForecast, ref) -> np.ndarray:
    """The solver's heights at the forecast's times (linear in time between stored
    profiles, the last one after the end) and on its cells (block averages of the
    solver's finer cells, both grids starting at the wall)."""
    r = int(round(forecast.x[1] - forecast.x[0], 12) / round(ref.dx, 12) + 0.5)
    t = np.minimum(forecast.t, ref.t[-1])
    j = np.clip(np.searchsorted(ref.t, t, side="right") - 1, 0, ref.t.size - 2)
    w = np.clip((t - ref.t[j]) / (ref.t[j + 1] - ref.t[j]), 0.0, 1.0)[:, None]
    h = (1 - w) * ref.h[j] + w * ref.h[j + 1]
    n = forecast.x.size
    h = np.pad(h, ((0, 0), (0, max(0, n * r - h.shape[1]))))[:, : n * r]
    return h.reshape(h.shape[0], n, r).mean(axis=2)


def rmse_by_hand(h: np.ndarray, truth: np.ndarray) -> float:
    """Eq. 18 on the footprint of ``rollout_rmse`` (wet at some time in either), a
    check of :func:`reference_on` against the library's remapping."""
    footprint = (truth > 0).any(axis=0) | (h > 0).any(axis=0)
    return float(np.sqrt(np.mean((h[1:] - truth[1:])[:, footprint] ** 2)))


def subset(forecast: EnsembleForecast, k: int) -> EnsembleForecast:
    """The forecast of the ensemble of the first k members."""
    keep = [(m, i) for m, i in zip(forecast.members, forecast.member_ids, strict=True) if i < k]
    failed = {i: c for i, c in forecast.failed.items() if i < k}
    return EnsembleForecast([m for m, _ in keep], [i for _, i in keep], failed)


def finite_or_none(value) -> float | None:
    """JSON has no infinity: a band of zero width that misses needs infinite widening."""
    return float(value) if np.isfinite(value) else None


def evaluate(forecasts, references, k: int) -> dict:
    inside, widths, errors, z = [], [], [], []
    per_time = {t: [] for t in (*TIMES, "final")}
    per_step = np.zeros((2, forecasts[0].t.size))
    columns = []
    for a, full, ref in zip(TEST, forecasts, references, strict=True):
        f = subset(full, k)
        lower, upper = f.band(LEVEL)
        truth = reference_on(f, ref)
        mask = (truth > WET) | (f.mean > WET)
        mask[0] = False
        hit = (truth >= lower) & (truth <= upper)
        inside.append(hit[mask])
        widths.append((upper - lower)[mask])
        errors.append(np.abs(f.mean - truth)[mask])
        half, mid = 0.5 * (upper - lower)[mask], 0.5 * (upper + lower)[mask]
        miss = np.abs(truth[mask] - mid)
        z.append(np.divide(miss, half, out=np.full_like(miss, np.inf), where=half > 0))
        z[-1][(miss == 0) & (half == 0)] = 0.0
        for key in per_time:
            n = f.t.size - 1 if key == "final" else int(np.argmin(np.abs(f.t - key)))
            per_time[key].append(hit[n][mask[n]])
        per_step += np.array([(hit & mask).sum(axis=1), mask.sum(axis=1)])
        lo, up = f.quantity_band("runout_distance", LEVEL)
        solver_runout = runout_distance(ref)
        member_rmse = [rollout_rmse(ref, m) for m in f.members]
        columns.append(
            {
                "aspect_ratio": a,
                "members_ran": f.n_members,
                "failed": {str(i): c for i, c in f.failed.items()},
                "coverage": float(hit[mask].mean()),
                "runout_band": [lo, up],
                "solver_runout": solver_runout,
                "runout_inside": bool(lo <= solver_runout <= up),
                "mean_runout": runout_distance(f.mean_trajectory()),
                "rmse_mean": rollout_rmse(ref, f.mean_trajectory()),
                "rmse_members_median": float(np.median(member_rmse)),
                "rmse_members_range": [float(min(member_rmse)), float(max(member_rmse))],
                "rmse_mean_by_hand": rmse_by_hand(f.mean, truth),
            }
        )
    inside, widths, errors, z = (np.concatenate(v) for v in (inside, widths, errors, z))
    return {
        "n_members": k,
        "coverage": float(inside.mean()),
        "coverage_at": {str(t): float(np.concatenate(v).mean()) for t, v in per_time.items()},
        "coverage_per_step": (per_step[0] / np.maximum(per_step[1], 1)).tolist(),
        "spearman_width_error": float(spearmanr(widths, errors)[0]),
        "pearson_width_error": float(pearsonr(widths, errors)[0]),
        "mean_band_width": float(widths.mean()),
        "mean_abs_error": float(errors.mean()),
        "widening_for_90": finite_or_none(np.quantile(z, 0.9, method="inverted_cdf")),
        "columns": columns,
    }


def table(results: list[dict]) -> str:
    head = (
        "members",
        "coverage",
        "at t=0.25, 0.5, 1, 1.5, final",
        "Spearman (Pearson)",
        "runout inside",
        "RMSE/h0 mean vs median member",
        "widening for 90%",
    )
    rows = []
    for r in results:
        at = ", ".join(f"{v:.2f}" for v in r["coverage_at"].values())
        runout = sum(c["runout_inside"] for c in r["columns"])
        rmse = np.mean([c["rmse_mean"] for c in r["columns"]])
        med = np.mean([c["rmse_members_median"] for c in r["columns"]])
        widening = r["widening_for_90"]
        rows.append(
            (
                str(r["n_members"]),
                f"{r['coverage']:.3f}",
                at,
                f"{r['spearman_width_error']:.2f} ({r['pearson_width_error']:.2f})",
                f"{runout} of {len(r['columns'])}",
                f"{rmse:.4f} vs {med:.4f}",
                "inf" if widening is None else format(widening, ".1f"),
            )
        )
    return markdown_table(head, rows)


def figures(forecasts, references, results, output_dir: str, mode: str) -> None:
    k = 1 if len(TEST) > 1 else 0  # A = 1.0
    f, ref = forecasts[k], references[k]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, t in zip(axes, (0.5, float(f.t[-1])), strict=True):
        plot_band(f, t, ax=ax, reference=ref, level=LEVEL)
        ax.set_xlim(0, 1.1 * max(runout_distance(ref), f.runout_distances().max()))
    fig.suptitle(f"A = {TEST[k]:g}, {f.n_members} members ({mode})")
    fig.tight_layout()
    fig.savefig(os.path.join(output_dir, "band_profiles.png"), dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for r in results:
        ax.plot(f.t[1:], r["coverage_per_step"][1:], label=f"{r['n_members']} members")
    ax.axhline(LEVEL, color="grey", ls=":", label=f"nominal {LEVEL:.0%}")
    ax.set_ylim(0, 1)
    ax.set_xlabel("t (scaled)")
    ax.set_ylabel("fraction of solver heights in band")
    ax.set_title(f"Coverage of the {LEVEL:.0%} band, A = 0.75, 1, 1.25 pooled ({mode})")
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(os.path.join(output_dir, "coverage.png"), dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse grids, for development")
    parser.add_argument("--output-dir", default=None)
    parser.add_argument("--memory", default=None, help="cache of the solver's runs")
    parser.add_argument("--n-jobs", type=int, default=1)
    add_quiet(parser)
    args = parser.parse_args()
    mode = "quick" if args.quick else "full"
    output_dir = args.output_dir or (
        os.path.join("build", "calibration-quick")
        if args.quick
        else os.path.join("docs", "figures", "calibration")
    )
    os.makedirs(output_dir, exist_ok=True)
    s = SIZES[mode]
    pipe = rbf_pipeline(dx=s["dx"], dt=s["dt"], n_centers=s["n_centers"])
    member = CollapseForecaster(pipe, solver_dx=s["solver_dx"], memory=args.memory)
    ensemble = CollapseEnsemble(
        member,
        n_members=max(COUNTS),
        random_state=0,
        n_jobs=args.n_jobs,
        verbose=terminal_verbose(args.quiet),  # a bar of the members on a terminal
    )
    start = time.perf_counter()
    ensemble.fit(TRAIN)
    fit_seconds = time.perf_counter() - start
    start = time.perf_counter()
    forecasts, references = ensemble.forecast_with_reference(TEST)
    predict_seconds = time.perf_counter() - start
    results = [evaluate(forecasts, references, k) for k in COUNTS]
    out = {
        "command": "python benchmarks/studies/calibration.py" + (" --quick" if args.quick else ""),
        "mode": mode,
        "sizes": s,
        "train": TRAIN,
        "test": TEST,
        "level": LEVEL,
        "wet_threshold": WET,
        "random_state": 0,
        "fit_seconds": fit_seconds,
        "forecast_seconds": predict_seconds,
        "t": forecasts[0].t.tolist(),
        "results": results,
    }
    with open(os.path.join(output_dir, "calibration.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    figures(forecasts, references, results, output_dir, mode)
    print(f"fit {fit_seconds:.0f} s, forecasts {predict_seconds:.0f} s ({mode})")
    print(table(results))
    for r in results:
        for c in r["columns"]:
            print(
                f"  {r['n_members']:2d} members, A = {c['aspect_ratio']}: coverage "
                f"{c['coverage']:.3f}, runout band [{c['runout_band'][0]:.3f}, "
                f"{c['runout_band'][1]:.3f}] vs solver {c['solver_runout']:.3f}, RMSE/h0 "
                f"{c['rmse_mean']:.4f} (by hand {c['rmse_mean_by_hand']:.4f}), median member "
                f"{c['rmse_members_median']:.4f}, {c['members_ran']} ran"
            )


if __name__ == "__main__":
    main()
