"""Check: the RBF fit survives square systems beyond 2 GiB (run by hand, not in the suite).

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
    done = subprocess.run([sys.executable, "-c", CHILD, str(args.n_centers)], check=False)
    if done.returncode != 0:
        sys.exit(f"the fit crashed or failed: exit status {done.returncode}")


if __name__ == "__main__":
    main()
