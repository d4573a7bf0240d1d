"""Fewer, better centres: accuracy against the number of centres and how they are chosen.

The most accurate configuration of the generalisation experiment (issue 22) is the
conservative framework at dx = 0.01, dt = 0.005, radius 3, correcting the Rusanov flux,
with 1e4 random centres in the paper's square system.  A rollout evaluates every wet
site against every centre at each step, so its work is proportional to the number of
centres m.  This study asks how few centres keep RMSE/h0 <= 0.004, for

* random centres and the paper's square system (``n_fit_rows=None``);
* random centres with the weights by least squares on ``N_FIT_ROWS`` distinct rows;
* chosen centres with least squares: k-means (``center_selection="kmeans"``, the
  cluster centres themselves) and greedy farthest-point sampling
  (``center_selection="farthest"``, training rows);
* chosen centres in the square system: k-means snapped to the nearest distinct row,
  and farthest-point rows.

All learn from the solver's A = 0.5 and 1.5.  Epsilon and alpha are chosen per
configuration by the mean RMSE/h0 (eq. 18) on the validation columns A = 0.625 and
1.125 only, by a coordinate search: every epsilon of ``SEARCH_EPSILONS`` at the first
alpha of the system's list, then the other alphas at the best epsilon (6 fits), while
the largest alpha is the best 100 times that (at most twice more), and when the smallest
epsilon is the best, a third of it (spread centres favour wide kernels; alpha
means ``(A - alpha I) w = y`` in the square system and ``(A^T A + alpha I) w = A^T y``
in least squares, so each has its own list).  Then the unseen A = 0.75, 1.0, 1.25 are
forecast and scored against the solver at dx = 0.005: RMSE/h0 per column and their
mean, the runout error, the rollout status, the fit seconds, the rollout seconds per
column (median of ``--repeats`` after a warm-up; provisional on a shared machine) and
the kernel work of each rollout, measured: the rows the model evaluated over all steps
times the number of centres.  The fit seconds are those of the final fit (the training
columns' rows collected, standardised, the centres chosen, the weights solved; the
solver's runs from the cache); the search reuses the chosen centres across its fits.

    python benchmarks/studies/centres.py --memory CACHE [--configs "a;b"] [--repeats 3]
        [--output docs/figures/levers/centres.json] [--force] [--retime-fits] [--table]

Configurations already in the output file are kept, not rerun (``--force`` reruns those
named in ``--configs``), so partial runs accumulate.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings

import numpy as np
from _common import EPSILONS, add_quiet, markdown_table, progress

from skgranular import CollapseForecaster
from skgranular.experiments import TEST, TRAIN, VALIDATE
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.learning.regressor import MultiquadricRBFRegressor
from skgranular.metrics import rollout_rmse, runout_error

SOLVER_DX = 0.005
TARGET = 0.004
FRAMEWORK = ("conservative", 0.01, 0.005)
FRAMEWORK_PARAMS = {"flux_baseline": "rusanov", "radius": 3}
#: distinct rows of the least-squares fits (of about 98,000)
N_FIT_ROWS = 30_000
#: the paper's grid; a third of the smallest too when the smallest is the best
SEARCH_EPSILONS = tuple(float(e) for e in EPSILONS)
#: the first is the alpha of the epsilon search
SQUARE_ALPHAS = (1e-2, 1e-4, 1e-6)
LSQ_ALPHAS = (1.0, 1e-2, 1e2)


def _config(m, selection="random", n_fit_rows=None):
    return {"n_centers": m, "center_selection": selection, "n_fit_rows": n_fit_rows}


CONFIGS = {
    **{f"random square {m}": _config(m) for m in (1000, 2000, 3000, 5000, 10_000)},
    **{f"random lsq {m}": _config(m, n_fit_rows=N_FIT_ROWS) for m in (1000, 2000, 3000)},
    **{f"kmeans lsq {m}": _config(m, "kmeans", N_FIT_ROWS) for m in (1000, 2000, 3000)},
    **{f"farthest lsq {m}": _config(m, "farthest", N_FIT_ROWS) for m in (1000, 2000, 3000)},
    "farthest lsq 1500": _config(1500, "farthest", N_FIT_ROWS),
    "farthest lsq 1000 all rows": _config(1000, "farthest", 100_000),
    **{f"kmeans square {m}": _config(m, "kmeans") for m in (1000, 3000)},
    **{
        f"farthest square {m}": _config(m, "farthest")
        for m in (500, 600, 750, 1000, 1500, 2000, 3000)
    },
}


# The chosen centres do not depend on epsilon or alpha: the search reuses them.
_SELECTED: dict = {}
_select = MultiquadricRBFRegressor._select


def _cached_select(self, rows, n_c, order, square, rng):
    key = (self.center_selection, n_c, square, rows.shape, hash(rows.tobytes()),
           hash(order.tobytes()), repr(self.random_state))  # fmt: skip
    if key not in _SELECTED:
        _SELECTED[key] = (_select(self, rows, n_c, order, square, rng), rng.get_state())
    result, state = _SELECTED[key]
    rng.set_state(state)
    return result


MultiquadricRBFRegressor._select = _cached_select


def _forecaster(config, epsilon, alpha, memory) -> CollapseForecaster:
    pipe = rbf_pipeline(
        *FRAMEWORK, epsilon, config["n_centers"], alpha, framework_params=FRAMEWORK_PARAMS
    )
    pipe[-1].set_params(
        center_selection=config["center_selection"], n_fit_rows=config["n_fit_rows"]
    )
    return CollapseForecaster(
        pipe, solver_dx=SOLVER_DX, memory=memory, on_failure="flag", extrapolation_share=None
    )


def _timed_fit(config, epsilon, alpha, memory):
    """The forecaster fitted on the training columns and the seconds of the fit, the
    selection of the centres included (not taken from the search's cache)."""
    _SELECTED.clear()
    start = time.perf_counter()
    forecaster = _forecaster(config, epsilon, alpha, memory).fit(TRAIN)
    return forecaster, time.perf_counter() - start


def _scores(forecaster, columns):
    """RMSE/h0 and runout error per column (None where the rollout failed), statuses."""
    preds, refs = forecaster.forecast_with_reference(columns)
    ok = [p.settings["rollout_status"] == "ok" for p in preds]
    rmse = [rollout_rmse(r, p) if g else None for r, p, g in zip(refs, preds, ok, strict=True)]
    runout = [runout_error(r, p) if g else None for r, p, g in zip(refs, preds, ok, strict=True)]
    return rmse, runout, [p.settings["rollout_status"] for p in preds]


def _mean(values):
    return None if any(v is None for v in values) else float(np.mean(values))


def _counted_rows(forecaster, column) -> int:
    """Rows the regressor evaluates in one rollout of ``column`` (all steps)."""
    reg = forecaster.pipeline_[-1]
    count = [0]

    def counting_prepared(prepare=reg._prepared):
        predict = prepare()

        def counted(X):
            count[0] += X.shape[0]
            return predict(X)

        return counted

    reg._prepared = counting_prepared  # the rollout prepares the instance's attribute
    try:
        forecaster.predict([column])
    finally:
        del reg._prepared
    return count[0]


def run_config(name: str, memory, repeats: int) -> dict:
    """Choose epsilon and alpha by validation, forecast the test columns, score and time.

    Parameters
    ----------
    name : str
        A key of ``CONFIGS``.
    memory : str or None
        Cache folder of the solver's runs.
    repeats : int
        Timed rollouts per column.

    Returns
    -------
    dict
        The configuration, every candidate's validation error, the chosen pair, the
        test scores and the costs.
    """
    config = CONFIGS[name]
    alphas = SQUARE_ALPHAS if config["n_fit_rows"] is None else LSQ_ALPHAS
    tried: dict[tuple, dict] = {}

    def validate(epsilon, alpha):
        if (epsilon, alpha) not in tried:
            start = time.perf_counter()
            forecaster = _forecaster(config, epsilon, alpha, memory).fit(TRAIN)
            rmse, _, status = _scores(forecaster, VALIDATE)
            tried[(epsilon, alpha)] = {
                "epsilon": epsilon, "alpha": alpha, "rmse": _mean(rmse), "status": status,
                "seconds": time.perf_counter() - start,
            }  # fmt: skip
            print(f"  {name}: epsilon {epsilon:g}, alpha {alpha:g}: validation "
                  f"{tried[(epsilon, alpha)]['rmse']}", flush=True)  # fmt: skip
        return tried[(epsilon, alpha)]

    def rank(g):
        return np.inf if g["rmse"] is None else g["rmse"]

    first = min((validate(e, alphas[0]) for e in SEARCH_EPSILONS), key=rank)
    for alpha in alphas[1:]:
        validate(first["epsilon"], alpha)
    best = min(tried.values(), key=rank)
    # the best alpha the largest tried: go on up by 100 while it improves (2 steps at most)
    for _ in range(2):
        if best["alpha"] < max(a for _, a in tried):
            break
        step = validate(best["epsilon"], best["alpha"] * 100)
        if rank(step) >= rank(best):
            break
        best = step
    if best["epsilon"] == min(SEARCH_EPSILONS):  # wider kernels still, at the best alpha
        step = validate(best["epsilon"] / 3, best["alpha"])
        best = step if rank(step) < rank(best) else best
    forecaster, fit_seconds = _timed_fit(config, best["epsilon"], best["alpha"], memory)
    reg = forecaster.pipeline_[-1]
    rmse, runout, status = _scores(forecaster, TEST)
    seconds, rows = [], []
    for column in TEST:
        rows.append(_counted_rows(forecaster, column))  # also the warm-up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            forecaster.predict([column])
            times.append(time.perf_counter() - start)
        seconds.append(statistics.median(times))
    return {
        "name": name,
        **config,
        "n_centers_used": reg.n_centers_,
        "solver": reg.solver_,
        "n_training_rows": forecaster.n_training_rows_,
        "epsilon": best["epsilon"],
        "alpha": best["alpha"],
        "validation_rmse": best["rmse"],
        "search_epsilons": list(SEARCH_EPSILONS),
        "search": list(tried.values()),
        "test_rmse": rmse,
        "rmse": _mean(rmse),
        "runout_error": runout,
        "mean_runout_error": _mean(runout),
        "rollout_status": status,
        "fit_seconds": fit_seconds,
        "rollout_seconds": seconds,
        "mean_rollout_seconds": float(np.mean(seconds)),
        "rows_evaluated": rows,
        "kernel_work": [r * reg.n_centers_ for r in rows],
        "mean_kernel_work": float(np.mean(rows)) * reg.n_centers_,
    }


def table(results: dict) -> str:
    """The Markdown table of every configuration, in the order of ``CONFIGS``."""

    def f(v, fmt):
        return "failed" if v is None else format(v, fmt)

    order = {name: k for k, name in enumerate(CONFIGS)}
    rows = []
    for r in sorted(results["configurations"], key=lambda r: order.get(r["name"], 1e9)):
        searched = r.get("search_epsilons", [10.0, 30.0, 100.0])  # the first runs' set
        label = r["name"] + ("" if 3.0 in searched else " (eps 10-100 only)")
        rows.append([
            label, str(r["n_centers_used"]), str(r["n_fit_rows"] or "square"),
            f"{r['epsilon']:g}", f"{r['alpha']:g}", f(r["validation_rmse"], ".4f"),
            " / ".join(f(v, ".4f") for v in r["test_rmse"]), f(r["rmse"], ".4f"),
            " / ".join(f(v, "+.3f") for v in r["runout_error"]),
            ",".join(sorted(set(r["rollout_status"]))), f"{r['fit_seconds']:.1f}",
            f"{r['mean_rollout_seconds']:.2f}", f"{r['mean_kernel_work']:.3g}",
        ])  # fmt: skip
    head = ["configuration", "m", "fit rows", "eps", "alpha", "val RMSE/h0",
            "RMSE/h0 A=0.75/1/1.25", "mean", "runout err", "status", "fit s",
            "rollout s", "kernel work"]  # fmt: skip
    return markdown_table(head, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="docs/figures/levers/centres.json")
    parser.add_argument("--configs", default=";".join(CONFIGS), help="names separated by ';'")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--memory", default=None, help="cache of the solver's runs")
    parser.add_argument("--force", action="store_true", help="rerun configurations named")
    parser.add_argument("--table", action="store_true", help="print the table only")
    parser.add_argument(
        "--retime-fits", action="store_true",
        help="time again the final fit of the configurations named that are in the file",
    )  # fmt: skip
    add_quiet(parser)
    args = parser.parse_args()
    results = {"configurations": []}
    if os.path.exists(args.output):  # resume: keep the configurations already measured
        with open(args.output) as fh:
            results = json.load(fh)
    names = [n for n in args.configs.split(";") if n]
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        parser.error(f"unknown configurations {unknown}; known: {list(CONFIGS)}")
    if args.retime_fits:
        for r in results["configurations"]:
            if r["name"] in names:
                _, r["fit_seconds"] = _timed_fit(CONFIGS[r["name"]], r["epsilon"], r["alpha"],
                                                 args.memory)  # fmt: skip
                print(f"{r['name']}: fit {r['fit_seconds']:.1f} s", flush=True)
        with open(args.output, "w") as fh:
            json.dump(results, fh, indent=2)
        names = []
    measured = {r["name"] for r in results["configurations"]}
    todo = [n for n in ([] if args.table else names) if args.force or n not in measured]
    with progress(args, len(todo), "centres", unit="configuration") as bar:
        for name in todo:
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the search visits ill-posed settings on purpose
                r = run_config(name, args.memory, args.repeats)
            kept = [c for c in results["configurations"] if c["name"] != name]
            results["configurations"] = [*kept, r]
            rmse = "failed" if r["rmse"] is None else f"{r['rmse']:.4f}"
            bar.update(what=name)
            bar.write(
                f"{name}: epsilon {r['epsilon']:g}, alpha {r['alpha']:g}, RMSE/h0 {rmse}, "
                f"work {r['mean_kernel_work']:.3g}, rollout {r['mean_rollout_seconds']:.2f} s "
                f"({time.perf_counter() - start:.0f} s)"
            )
            with open(args.output, "w") as fh:
                json.dump(results, fh, indent=2)
    print(table(results))


if __name__ == "__main__":
    main()
