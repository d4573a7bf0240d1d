"""Benchmark: the paper's setup fits within 2 GB.

Collects the Eulerian and Lagrangian rows of A = 0.5 and 1.5 (dx = 0.01, dt = 0.005)
and fits a pipeline with 1e4 centres, each in a fresh process, reporting the rows,
the fit time and the process's peak resident memory (``ru_maxrss``).

    python benchmarks/bench_paper_fit.py
"""

from __future__ import annotations

import multiprocessing as mp
import resource
import time


def _job(framework: str, queue) -> None:
    import warnings

    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from skgranular import (
        EulerianStencilTransformer,
        LagrangianStencilTransformer,
        MultiquadricRBFRegressor,
        simulate_collapse,
    )

    cls = {"eulerian": EulerianStencilTransformer, "lagrangian": LagrangianStencilTransformer}
    trajs = [simulate_collapse(a, dx=0.005) for a in (0.5, 1.5)]
    stencil = cls[framework](dx=0.01, dt=0.005)
    X, y, _ = stencil.collect(trajs)
    pipe = make_pipeline(
        cls[framework](dx=0.01, dt=0.005),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=10_000, alpha=1e-4, random_state=0),
    )
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pipe.fit(X, y)
    elapsed = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    queue.put((X.shape[0], elapsed, peak))


def main() -> None:
    ctx = mp.get_context("spawn")
    for framework in ["eulerian", "lagrangian"]:
        queue = ctx.Queue()
        proc = ctx.Process(target=_job, args=(framework, queue))
        proc.start()
        rows, elapsed, peak = queue.get()
        proc.join()
        print(
            f"{framework:10s} {rows:7d} rows, 1e4 centres: fit {elapsed:5.1f} s, "
            f"process peak {peak:6.0f} MiB ({'within' if peak < 2048 else 'OVER'} 2 GB)"
        )


if __name__ == "__main__":
    main()
