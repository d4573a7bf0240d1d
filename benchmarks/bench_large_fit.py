"""Check: the RBF fit survives square systems beyond 2 GiB (run by hand, not in the suite).

Target (not in the README's "Speed and memory"; ``skgranular/_rbf.py`` names this
script): the fit of 20,000 centres completes instead of crashing.  Baseline: the size of
the square system against the 2 GiB above which the multithreaded Cholesky crashed (a
smaller ``--n-centers`` runs, but does not reach that path).

The OpenBLAS bundled with numpy's and scipy's wheels crashed the whole process in a
multithreaded Cholesky of any matrix over 2 GiB (``MultiquadricRBFRegressor(n_centers=
20_000)`` was a segmentation fault).  The fit now factorises such matrices on one BLAS
thread.  This script fits 20,000 centres (a 3.2 GB matrix) in a subprocess, so a crash
is reported instead of taking the caller with it, and prints the time.

    python benchmarks/bench_large_fit.py [--n-centers 20000]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import textwrap

from _common import report_target

CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from skgranular import MultiquadricRBFRegressor
    n = int(sys.argv[1])
    X = np.random.default_rng(0).uniform(size=(n, 6))
    y = np.column_stack((X.sum(axis=1), np.sin(3 * X[:, 0])))
    start = time.perf_counter()
    model = MultiquadricRBFRegressor(epsilon=10.0, n_centers=n, alpha=1e-4, random_state=0)
    model.fit(X, y)
    print(f"fit of {n} centres: {time.perf_counter() - start:.1f} s, "
          f"solver {model.solver_}, training error {model.training_error_:.2e}")
    """
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-centers", type=int, default=20_000)
    args = parser.parse_args()
    gib = 8 * args.n_centers**2 / 2**30
    path = (
        "at least 2 GiB: factorised on one BLAS thread"
        if gib >= 2
        else "under 2 GiB: the one-thread path is not reached"
    )
    print(f"square system of {args.n_centers} centres: {gib:.2f} GiB, {path}")
    done = subprocess.run([sys.executable, "-c", CHILD, str(args.n_centers)], check=False)
    report_target(f"the fit of {args.n_centers} centres completes", done.returncode == 0)
    if done.returncode != 0:
        sys.exit(f"the fit crashed or failed: exit status {done.returncode}")


if __name__ == "__main__":
    main()
