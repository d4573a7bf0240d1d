"""Benchmark: memory at scale.

Targets (issue 6; the README's "Speed and memory" line of 10 collapses comes from this
script): collecting the rows of 10 collapses and fitting 1e4 centres on them peaks under
3 GB (3072 MiB) of process memory, and predicting 2e5 rows allocates at most the
smaller working-memory budget (8 MiB) under both budgets: the fused kernel never holds a
rows-by-centres block (2e5 x 1e4 doubles would be 15 GiB).  Baselines, in the same run:
the process's peak before the fit, with the rows collected, and the budgets themselves.

Collects the Eulerian rows of 10 collapses (A = 0.2 ... 1.1, dx = 0.01, dt = 0.005),
fits 1e4 centres on them in a fresh process and reports the rows and the process's peak
resident memory (target: under 3 GB).  Then predicts 2e5 rows under working-memory
budgets of 8 and 64 MiB and reports the peak of numpy's allocations during prediction
(tracemalloc), which the budget bounds.

    python benchmarks/bench_scale.py
"""

from __future__ import annotations

import argparse
import time

from _common import in_fresh_process, peak_rss_mib, report_target, timed_fit

LIMIT_MIB = 3072
BUDGETS = (8, 64)


def _job(queue) -> None:
    import tracemalloc

    import numpy as np

    from skgranular import EulerianStencilTransformer, simulate_collapse
    from skgranular.forecasting.forecaster import rbf_pipeline

    start = time.perf_counter()
    trajs = [simulate_collapse(a, dx=0.005) for a in np.linspace(0.2, 1.1, 10)]
    X, y, _ = EulerianStencilTransformer(dx=0.01, dt=0.005).collect(trajs)
    collected = time.perf_counter() - start
    pipe = rbf_pipeline("eulerian", 0.01, 0.005, 10.0, 10_000, 1e-4)
    before = peak_rss_mib()
    fitted = timed_fit(pipe, X, y)
    peak_fit = peak_rss_mib()
    rows = np.tile(X, (max(1, 200_000 // len(X) + 1), 1))[:200_000]
    reg = pipe[-1]
    features = pipe[:-1].transform(rows)
    budgets = {}
    for budget in BUDGETS:
        reg.set_params(working_memory=budget)
        tracemalloc.start()
        reg.predict(features)
        budgets[budget] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    queue.put((len(X), collected, fitted, before, peak_fit, budgets))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    n_rows, collected, fitted, before, peak, budgets = in_fresh_process(_job)
    print(f"10 trajectories -> {n_rows} rows (simulated and collected in {collected:.1f} s)")
    print(
        f"fit, 1e4 centres: {fitted:.1f} s, process peak {peak:.0f} MiB "
        f"({before:.0f} MiB before the fit)"
    )
    for budget, used in budgets.items():
        print(f"predict 2e5 rows with working_memory={budget} MiB: peak allocations {used:.1f} MiB")
    report_target(f"process peak under 3 GB ({LIMIT_MIB} MiB)", peak < LIMIT_MIB)
    smallest = min(BUDGETS)
    report_target(
        f"predict allocations within {smallest} MiB under every budget",
        max(budgets.values()) <= smallest,
    )


if __name__ == "__main__":
    main()
