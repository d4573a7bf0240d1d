"""Benchmark: memory at scale (issue 6's targets).

Collects the Eulerian rows of 10 collapses (A = 0.2 ... 1.1, dx = 0.01, dt = 0.005),
fits 1e4 centres on them in a fresh process and reports the rows and the process's peak
resident memory (target: under 3 GB).  Then predicts 2e5 rows under working-memory
budgets of 8 and 64 MiB and reports the peak of numpy's allocations during prediction
(tracemalloc), which the budget bounds.

    python benchmarks/bench_scale.py
"""

from __future__ import annotations

import multiprocessing as mp
import resource
import time


def _job(queue) -> None:
    import tracemalloc
    import warnings

    import numpy as np
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from skgranular import EulerianStencilTransformer, MultiquadricRBFRegressor, simulate_collapse

    start = time.perf_counter()
    trajs = [simulate_collapse(a, dx=0.005) for a in np.linspace(0.2, 1.1, 10)]
    X, y, _ = EulerianStencilTransformer(dx=0.01, dt=0.005).collect(trajs)
    collected = time.perf_counter() - start
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.01, dt=0.005),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=10_000, alpha=1e-4, random_state=0),
    )
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipe.fit(X, y)
    fitted = time.perf_counter() - start
    peak_fit = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    rows = np.tile(X, (max(1, 200_000 // len(X) + 1), 1))[:200_000]
    reg = pipe[-1]
    features = pipe[:-1].transform(rows)
    budgets = {}
    for budget in (8, 64):
        reg.set_params(working_memory=budget)
        tracemalloc.start()
        reg.predict(features)
        budgets[budget] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    queue.put((len(X), collected, fitted, peak_fit, budgets))


def main() -> None:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_job, args=(queue,))
    proc.start()
    n_rows, collected, fitted, peak, budgets = queue.get()
    proc.join()
    print(f"10 trajectories -> {n_rows} rows (simulated and collected in {collected:.1f} s)")
    print(
        f"fit, 1e4 centres: {fitted:.1f} s, process peak {peak:.0f} MiB "
        f"({'within' if peak < 3072 else 'OVER'} 3 GB)"
    )
    for budget, used in budgets.items():
        print(f"predict 2e5 rows with working_memory={budget} MiB: peak allocations {used:.1f} MiB")


if __name__ == "__main__":
    main()
