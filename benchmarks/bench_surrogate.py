"""Benchmark: the accurate configuration's rollout, made cheaper, beside the solver (issue 22).

Target: the accurate configuration (``ConservativeStencilTransformer(radius=3,
flux_baseline="rusanov")``, dx = 0.01, dt = 0.005) rolls out A = 1 ten times faster than
with its 1e4 random centres, at RMSE/h0 <= 0.004 on the generalisation setup (train
A = 0.5, 1.5; forecast 0.75, 1.0, 1.25 against the solver at dx = 0.005), within 7 times
of the bundled solver at dx = 0.005; a 20-member ensemble forecasts one column in at most
1 s.  Everything is timed in this one run, in turns (every model and the solver once per
round, ``--repeats`` rounds), and medians are quoted.

The rows (epsilon and alpha of each chosen on the validation columns A = 0.625 and 1.125
alone, by ``python benchmarks/studies/centres.py``; none saw the test columns):

- ``random 10000``: the issue's baseline, 1e4 random centres, epsilon 30, alpha 1e-2;
- ``farthest 1000``: 1000 centres chosen by farthest-point sampling, epsilon 1, alpha 1e-6
  (``CollapseForecaster()``'s default); ``farthest 2000`` (epsilon 10, alpha 1e-4) and
  ``farthest 600`` (epsilon 1, alpha 1e-6) beside it;
- ``paper eulerian``: the paper's framework as ``CollapseForecaster()`` had it, for scale.

For each: the fit, the rollout of A = 1, the kernel's share of it and its flop rate
(rows evaluated x centres x (3 d + 7) flops per kernel term, over the time spent in the
kernel, clocked in a rollout of the framework's own steps: the compiled steps call the
same kernels on the same rows from compiled code, out of a clock's reach; the share is of
a compiled rollout run right after it) against the machine's practical peak (a DGEMM's
rate on all cores; a rollout's kernel calls share their work only on an idle machine),
RMSE/h0 and the runout error (absolute, h0 units) on the test columns.  The solver at
dx = 0.01 and 0.02 is scored the same way against itself at dx = 0.005 (eq. 18 on its own
grid): the reference line of ``--figure``.

With ``--beside-plain`` the default and the baseline are also rolled out on the
framework's own steps (``skgranular.forecasting.rollout.COMPILED_STEPS = False``, the
rollout before the compiled steps), and the ensemble's members one by one, with the
compiled steps and without, all in the same turns.

    python benchmarks/bench_surrogate.py [--repeats 7] [--ensemble] [--threads N]
        [--beside-plain] [--output FILE.json] [--figure FILE.png] [--plot-only]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings

import numpy as np
from _common import report_target

from skgranular import CollapseEnsemble, CollapseForecaster, simulate_collapse
from skgranular.experiments import TEST, TRAIN
from skgranular.forecasting import ensemble as ensemble_module
from skgranular.forecasting import rollout
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.metrics import rollout_rmse, runout_error

ACCURATE = ("conservative", 0.01, 0.005)
ACCURATE_PARAMS = {"radius": 3, "flux_baseline": "rusanov"}
CONFIGS = {
    "random 10000": (ACCURATE, ACCURATE_PARAMS, 10_000, "random", 30.0, 1e-2),
    "farthest 2000": (ACCURATE, ACCURATE_PARAMS, 2000, "farthest", 10.0, 1e-4),
    "farthest 1000": (ACCURATE, ACCURATE_PARAMS, 1000, "farthest", 1.0, 1e-6),
    "farthest 600": (ACCURATE, ACCURATE_PARAMS, 600, "farthest", 1.0, 1e-6),
    "paper eulerian": (("eulerian", 0.01, 0.005), {}, 10_000, "random", 10.0, 1e-4),
}
BASELINE = "random 10000"
#: The rows timed on the framework's own steps with ``--beside-plain``.
PLAIN = "(framework's steps)"
FAST = "farthest 1000"
SOLVER_DX = (0.005, 0.01, 0.02)


def forecaster(name: str) -> CollapseForecaster:
    (framework, dx, dt), params, n_centers, selection, epsilon, alpha = CONFIGS[name]
    pipe = rbf_pipeline(framework, dx, dt, epsilon, n_centers, alpha, framework_params=params)
    pipe[-1].set_params(center_selection=selection)
    return CollapseForecaster(pipe, solver_dx=0.005, extrapolation_share=None)


class KernelClock:
    """Rows and seconds spent in the regressor's prepared kernel during rollouts."""

    def __init__(self, regressor) -> None:
        self.rows, self.seconds = 0, 0.0
        prepare = regressor._prepared

        def prepared():
            predict = prepare()

            def timed(X):
                start = time.perf_counter()
                out = predict(X)
                self.seconds += time.perf_counter() - start
                self.rows += X.shape[0]
                return out

            return timed

        regressor._prepared = prepared


def peak_flops(n: int = 2000, repeats: int = 5) -> tuple[float, str]:
    """The machine's practical peak: the best of ``repeats`` double matrix products
    (DGEMM, 2 n^3 flops) on all cores, and how it was read."""
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    rate = 2.0 * n**3 / best
    return rate, f"DGEMM on all cores, n = {n}: {rate / 1e9:.1f} GFLOP/s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--ensemble", action="store_true", help="also a 20-member ensemble")
    parser.add_argument("--output", default=None, help="write the results as JSON here")
    parser.add_argument("--figure", default=None, help="draw accuracy against time here")
    parser.add_argument(
        "--plot-only", action="store_true", help="draw --figure from --output, run nothing"
    )
    parser.add_argument(
        "--threads", type=int, default=None, help="numba threads of the kernels (default: all)"
    )
    parser.add_argument(
        "--beside-plain",
        action="store_true",
        help=f"also time {FAST!r} and {BASELINE!r} on the framework's own steps, and the "
        "ensemble's members one by one, in the same turns",
    )
    args = parser.parse_args()
    if args.plot_only:
        with open(args.output) as fh:
            figure(json.load(fh), args.figure)
        return
    if args.threads is not None:
        import numba

        numba.set_num_threads(args.threads)
    warnings.simplefilter("ignore")  # 1e4 random centres are ill-conditioned on purpose

    models, results = {}, {}
    for name in CONFIGS:
        start = time.perf_counter()
        models[name] = forecaster(name).fit(TRAIN)
        fit_seconds = time.perf_counter() - start
        preds, refs = models[name].forecast_with_reference(TEST)
        results[name] = {
            "fit_seconds": fit_seconds,
            "rmse": [rollout_rmse(r, p) for r, p in zip(refs, preds, strict=True)],
            "runout_error": [runout_error(r, p) for r, p in zip(refs, preds, strict=True)],
            "status": [p.settings["rollout_status"] for p in preds],
        }
    for model in models.values():
        model.predict([1.0])  # warm the compiled kernels
    for dx in SOLVER_DX:
        simulate_collapse(1.0, dx=dx)

    times = {name: [] for name in [*CONFIGS, *(f"solver {dx:g}" for dx in SOLVER_DX)]}
    plain = [FAST, BASELINE] if args.beside_plain else []
    times.update({f"{name} {PLAIN}": [] for name in plain})
    for _ in range(args.repeats):
        for name, model in models.items():
            start = time.perf_counter()
            model.predict([1.0])
            times[name].append(time.perf_counter() - start)
        for name in plain:
            rollout.COMPILED_STEPS = False
            start = time.perf_counter()
            models[name].predict([1.0])
            times[f"{name} {PLAIN}"].append(time.perf_counter() - start)
            rollout.COMPILED_STEPS = True
        for dx in SOLVER_DX:
            start = time.perf_counter()
            simulate_collapse(1.0, dx=dx)
            times[f"solver {dx:g}"].append(time.perf_counter() - start)
    medians = {name: statistics.median(t) for name, t in times.items()}

    peak, peak_how = peak_flops()
    for name, model in models.items():
        reg = model.pipeline_[-1]
        clock = KernelClock(reg)
        # the compiled steps call the kernels from compiled code, out of the clock's
        # reach: the clock times the same kernel calls (the same rows, the same kernels) in
        # a rollout of the framework's own steps, and the share is of a compiled rollout
        # run right after it (under the same load, so with the same choice of threads)
        rollout.COMPILED_STEPS = False
        model.predict([1.0])
        rollout.COMPILED_STEPS = True
        del reg._prepared
        start = time.perf_counter()
        model.predict([1.0])
        clocked = time.perf_counter() - start
        d = reg.centers_.shape[1]
        flops = clock.rows * reg.centers_.shape[0] * (3 * d + 7)
        results[name].update(
            rollout_seconds=medians[name],
            kernel_rows=clock.rows,
            kernel_seconds=clock.seconds,
            kernel_share=clock.seconds / clocked,
            kernel_gflops=flops / clock.seconds / 1e9,
            n_centers=int(reg.centers_.shape[0]),
        )
    refs = {a: simulate_collapse(a, dx=SOLVER_DX[0]) for a in TEST}
    for dx in SOLVER_DX:
        coarse = [simulate_collapse(a, dx=dx) for a in TEST]
        results[f"solver {dx:g}"] = {
            "rollout_seconds": medians[f"solver {dx:g}"],
            "rmse": [rollout_rmse(refs[a], c) for a, c in zip(TEST, coarse, strict=True)],
            "runout_error": [runout_error(refs[a], c) for a, c in zip(TEST, coarse, strict=True)],
        }
    solver = medians["solver 0.005"]

    print(f"rollouts of A = 1, medians of {args.repeats} rounds in turns; peak {peak_how}")
    print(
        f"{'':16s} {'fit s':>6s} {'rollout s':>9s} {'x solver':>8s} {'kernel':>7s} "
        f"{'GFLOP/s':>8s} {'RMSE/h0 0.75 / 1 / 1.25':>26s} {'runout error':>20s}"
    )
    for name in CONFIGS:
        r = results[name]
        print(
            f"{name:16s} {r['fit_seconds']:6.1f} {r['rollout_seconds']:9.3f} "
            f"{r['rollout_seconds'] / solver:8.1f} "
            f"{r['kernel_share']:7.0%} {r['kernel_gflops']:8.1f} "
            f"{' / '.join(f'{v:.4f}' for v in r['rmse']):>26s} "
            f"{' / '.join(f'{v:.3f}' for v in r['runout_error']):>20s}"
        )
    for dx in SOLVER_DX:
        print(f"{'solver ' + format(dx, 'g'):16s} {'':6s} {medians[f'solver {dx:g}']:9.3f}")
    fast, base = results[FAST], results[BASELINE]
    speedup = base["rollout_seconds"] / fast["rollout_seconds"]
    print(
        f"{FAST} against {BASELINE}: {speedup:.1f}x faster; kernel at "
        f"{fast['kernel_gflops'] / (peak / 1e9):.0%} of the peak"
    )
    report_target("rollout 10x faster than 1e4 random centres", speedup >= 10)
    within = fast["rollout_seconds"] <= 7 * solver
    report_target("rollout within 7x of the solver at dx = 0.005", within)
    report_target("RMSE/h0 <= 0.004 on every test column", max(fast["rmse"]) <= 0.004)
    if plain:
        fast_plain = medians[f"{FAST} {PLAIN}"]
        base_plain = medians[f"{BASELINE} {PLAIN}"]
        results["plain steps"] = {FAST: fast_plain, BASELINE: base_plain}
        print(
            f"{PLAIN}: {FAST} {fast_plain:.3f} s, {BASELINE} {base_plain:.3f} s; the compiled "
            f"steps {fast_plain / fast['rollout_seconds']:.2f}x and "
            f"{base_plain / base['rollout_seconds']:.2f}x faster; {FAST} compiled against "
            f"{BASELINE} {PLAIN}: {base_plain / fast['rollout_seconds']:.1f}x"
        )
    if args.ensemble:
        ensemble = CollapseEnsemble(forecaster(FAST), n_members=20, random_state=0).fit(TRAIN)
        ensemble.predict([1.0])
        # (compiled steps, members together): as shipped, then the earlier ways beside
        ways = {"together": (True, True)}
        if args.beside_plain:
            ways.update({"one by one": (True, False), f"one by one, {PLAIN}": (False, False)})
        seconds = {way: [] for way in ways}
        for _ in range(max(3, args.repeats // 2)):
            for way, (compiled, together) in ways.items():
                rollout.COMPILED_STEPS, ensemble_module.ROLL_OUT_TOGETHER = compiled, together
                start = time.perf_counter()
                ensemble.predict([1.0])
                seconds[way].append(time.perf_counter() - start)
        rollout.COMPILED_STEPS, ensemble_module.ROLL_OUT_TOGETHER = True, True
        median = {way: statistics.median(s) for way, s in seconds.items()}
        results["ensemble 20"] = {"predict_seconds": median["together"]}
        if args.beside_plain:
            results["ensemble 20"]["beside"] = median
        for way, value in median.items():
            print(f"20-member ensemble of {FAST}, members {way}: {value:.2f} s to forecast A = 1")
        report_target("20-member ensemble forecast <= 1 s", median["together"] <= 1.0)
    record = {"peak": peak_how, "repeats": args.repeats, "threads": args.threads}
    record["results"] = results
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(record, fh, indent=1)
    if args.figure:
        figure(record, args.figure)


def figure(record: dict, path: str) -> None:
    """Mean RMSE/h0 of the test columns against the rollout of A = 1: the learned
    configurations as points, the solver over dx as the reference line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = record["results"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    reference = f"solver {SOLVER_DX[0]:g}"  # the reference itself: no error to show
    coarse = [n for n in results if n.startswith("solver") and n != reference]
    solver = [
        (results[n]["rollout_seconds"], statistics.mean(results[n]["rmse"]), n) for n in coarse
    ]
    solver.sort()
    ax.axvline(results[reference]["rollout_seconds"], color="0.4", ls=":", lw=1)
    label = f" solver dx = {SOLVER_DX[0]:g}, the reference"
    where = ax.get_xaxis_transform()
    x_ref = results[reference]["rollout_seconds"]
    ax.text(x_ref, 0.03, label, rotation=90, fontsize=8, va="bottom", transform=where)
    ax.plot([p[0] for p in solver], [p[1] for p in solver], "k-", marker="s", label="solver")
    for t, e, name in solver:
        ax.annotate(name.replace("solver ", "dx = "), (t, e), textcoords="offset points",
                    xytext=(4, 4), fontsize=8)  # fmt: skip
    for name in CONFIGS:
        r = results[name]
        ax.plot(r["rollout_seconds"], statistics.mean(r["rmse"]), "o", label=name)
    ax.axhline(0.004, color="0.6", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rollout of A = 1 [s] (median, in turns)")
    ax.set_ylabel("RMSE/h0, mean of A = 0.75, 1, 1.25")
    ax.set_title("Accuracy against rollout time")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
