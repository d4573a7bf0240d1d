"""Benchmark: the paper's setup fits within 2 GB.

Target (the README's "Speed and memory" line of the paper's setup comes from this
script): the fit of 1e4 centres on the rows of A = 0.5 and 1.5, Eulerian and Lagrangian,
each peaks under 2 GB (2048 MiB) of process memory.  Baseline, in the same process: its
peak before the fit, with the rows collected; the difference is the fit's.

Collects the Eulerian and Lagrangian rows of A = 0.5 and 1.5 (dx = 0.01, dt = 0.005)
and fits a pipeline with 1e4 centres, each in a fresh process, reporting the rows,
the fit time and the process's peak resident memory (``ru_maxrss``).

    python benchmarks/bench_paper_fit.py
"""

from __future__ import annotations

import argparse

from _common import in_fresh_process, peak_rss_mib, report_target, timed_fit

LIMIT_MIB = 2048


def _job(framework: str, queue) -> None:
    from skgranular import simulate_collapse
    from skgranular.experiments import TRAIN
    from skgranular.forecasting.forecaster import rbf_pipeline
    from skgranular.learning.frameworks import FRAMEWORKS

    trajs = [simulate_collapse(a, dx=0.005) for a in TRAIN]
    X, y, _ = FRAMEWORKS[framework](dx=0.01, dt=0.005).collect(trajs)
    pipe = rbf_pipeline(framework, 0.01, 0.005, 10.0, 10_000, 1e-4)
    before = peak_rss_mib()
    elapsed = timed_fit(pipe, X, y)
    queue.put((X.shape[0], elapsed, before, peak_rss_mib()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    peaks = []
    for framework in ["eulerian", "lagrangian"]:
        rows, elapsed, before, peak = in_fresh_process(_job, framework)
        peaks.append(peak)
        print(
            f"{framework:10s} {rows:7d} rows, 1e4 centres: fit {elapsed:5.1f} s, "
            f"process peak {peak:6.0f} MiB ({before:.0f} MiB before the fit)"
        )
    report_target(f"each process peak under 2 GB ({LIMIT_MIB} MiB)", max(peaks) < LIMIT_MIB)


if __name__ == "__main__":
    main()
