"""Benchmark: MultiquadricRBFRegressor against scipy's RBFInterpolator, side by side.

Targets (the README's "Speed and memory" claims, whose table comes from this script):
the fit is faster than scipy's ``RBFInterpolator`` of the same interpolant, with the
same peak memory (within 1 MiB), and predicting 500 rows is faster.  Baseline, in the
same run: scipy's fit and prediction, and the bare LAPACK Cholesky and LU factorisations
of a matrix of that size (the machine's limit for the square system).  The targets are
claims at the default 1e4 centres; a smaller ``--n`` is a smoke test, where fixed costs
dominate and the fit and memory targets need not hold.

1e4 centres, 6 features, 2 outputs (issue 3's setting).  Each fit runs in a fresh
process so that its peak resident memory can be read (``ru_maxrss``) above that
process's baseline after the data are made.

    python benchmarks/bench_rbf.py [--n 10000] [--repeats 3] [--phases]

Issue 22 adds two targets: the fit within 1.2x of the bare Cholesky of the same size,
and its peak memory within 1.2x of scipy's; ``--phases`` times each phase of the fit
(in fresh processes, one phase at a time) to show where the rest goes.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _common import in_fresh_process, peak_rss_mib, report_target


def _data(n: int):
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(n, 6))
    y = np.column_stack([np.sin(X.sum(axis=1)), X[:, 0] * X[:, 1]])
    X_new = rng.uniform(size=(500, 6))
    return X, y, X_new


def _job(kind: str, n: int, epsilon: float, queue) -> None:
    X, y, X_new = _data(n)
    if kind == "skgranular":
        import warnings

        from skgranular import MultiquadricRBFRegressor

        # compile (or load the cache of) the kernels on a tiny problem first
        MultiquadricRBFRegressor(epsilon=epsilon, n_centers=50).fit(X[:50], y[:50]).predict(X_new)
        base = peak_rss_mib()
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = MultiquadricRBFRegressor(epsilon=epsilon, n_centers=n).fit(X, y)
        fit_time = time.perf_counter() - start
        peak = peak_rss_mib() - base
        predict = model.predict
    elif kind == "scipy":
        from scipy.interpolate import RBFInterpolator

        RBFInterpolator(X[:50], y[:50], kernel="multiquadric", epsilon=np.sqrt(epsilon), degree=-1)
        base = peak_rss_mib()
        start = time.perf_counter()
        model = RBFInterpolator(
            X, y, kernel="multiquadric", epsilon=float(np.sqrt(epsilon)), degree=-1
        )
        fit_time = time.perf_counter() - start
        peak = peak_rss_mib() - base
        predict = model
    else:
        from scipy import linalg

        mat = np.asfortranarray(
            np.sqrt(1.0 + epsilon * ((X[:, None, :1] - X[None, :, :1]) ** 2).sum(-1))
        )
        # a well-conditioned SPD stand-in of the same size, kept in Fortran order: `mat +
        # n * np.eye(n)` would be C-ordered again, and dpotrf(..., overwrite_a=1) would
        # then time a copy into Fortran order as well as the factorisation
        mat[np.diag_indices(n)] += n
        assert mat.flags.f_contiguous
        base = peak_rss_mib()
        start = time.perf_counter()
        if kind == "lapack-cholesky":
            linalg.lapack.dpotrf(mat, lower=1, overwrite_a=1, clean=0)
        else:
            linalg.lapack.dgetrf(mat, overwrite_a=1)
        fit_time = time.perf_counter() - start
        peak = peak_rss_mib() - base
        queue.put((fit_time, peak, float("nan")))
        return
    predict(X_new)
    times = []
    for _ in range(20):
        start = time.perf_counter()
        predict(X_new)
        times.append(time.perf_counter() - start)
    queue.put((fit_time, peak, statistics.median(times)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--epsilon", type=float, default=1.0)
    parser.add_argument("--phases", action="store_true", help="also time the fit's phases")
    args = parser.parse_args()
    rows = {}
    for kind in ["skgranular", "scipy", "lapack-cholesky", "lapack-lu"]:
        results = [in_fresh_process(_job, kind, args.n, args.epsilon) for _ in range(args.repeats)]
        rows[kind] = tuple(statistics.median(r[i] for r in results) for i in range(3))
    print(
        f"n = {args.n} centres, 6 features, 2 outputs, epsilon = {args.epsilon}; "
        f"medians of {args.repeats} runs"
    )
    print(f"{'':18s} {'fit [s]':>9s} {'peak [MiB]':>11s} {'predict 500 [ms]':>17s}")
    for kind, (fit, peak, pred) in rows.items():
        print(f"{kind:18s} {fit:9.2f} {peak:11.0f} {pred * 1e3:17.2f}")
    sk, sp = rows["skgranular"], rows["scipy"]
    print(
        f"fit speed-up {sp[0] / sk[0]:.2f}x, memory ratio {sk[1] / sp[1]:.2f}, "
        f"predict speed-up {sp[2] / sk[2]:.1f}x; the fit beyond the Cholesky "
        f"{sk[0] - rows['lapack-cholesky'][0]:.2f} s"
    )
    report_target(f"fit of {args.n} centres faster than scipy's", sk[0] < sp[0])
    same_memory = round(sk[1]) <= round(sp[1]) + 1  # in whole MiB, as printed
    report_target("peak memory of the fit within 1 MiB of scipy's, or less", same_memory)
    report_target("predict 500 rows faster than scipy's", sk[2] < sp[2])
    chol = rows["lapack-cholesky"][0]
    report_target("fit within 1.2x of the bare LAPACK Cholesky", sk[0] <= 1.2 * chol)
    report_target("peak memory of the fit within 1.2x of scipy's", sk[1] <= 1.2 * sp[1])
    if args.phases:
        phases = [in_fresh_process(_phases, args.n, args.epsilon) for _ in range(args.repeats)]
        print("the fit's phases (medians, s):")
        for name in phases[0]:
            print(f"  {name:28s} {statistics.median(p[name] for p in phases):7.3f}")


def _phases(n: int, epsilon: float, queue) -> None:
    """Wall time of each phase of a square fit of ``n`` centres, timed one by one."""
    import math
    import warnings

    import numba
    from scipy import linalg
    from sklearn.utils.validation import validate_data

    from skgranular import MultiquadricRBFRegressor
    from skgranular.learning import _rbf

    X, y, _ = _data(n)
    MultiquadricRBFRegressor(epsilon=epsilon, n_centers=50).fit(X[:50], y[:50])
    out = {}

    def timed(name, func, *a):
        start = time.perf_counter()
        result = func(*a)
        out[name] = time.perf_counter() - start
        return result

    model = MultiquadricRBFRegressor(epsilon=epsilon, n_centers=n)
    timed("validate_data", lambda: validate_data(model, X, y, multi_output=True))
    timed("distinct_rows", _rbf.distinct_rows, X)
    span = np.ptp(X, axis=0)
    shift = 2.0 * math.sqrt(1.0 + epsilon * float(np.dot(span, span)))
    mat = np.empty((n, n), order="F")
    sums = timed(
        "fill_shifted_lower",
        _rbf.fill_shifted_lower,
        X, epsilon, shift, 1e-8, mat, 4 * numba.get_num_threads(),
    )  # fmt: skip
    chol, _ = timed("dpotrf", _rbf.cholesky_in_place, mat)
    rhs = np.column_stack((y, np.ones(n)))
    timed("dpotrs (3 right-hand sides)", lambda: linalg.lapack.dpotrs(chol, rhs, lower=1))
    timed("dpocon", lambda: linalg.lapack.dpocon(chol, float(sums.max()), uplo="L"))
    w = np.zeros((n, 2))
    timed("residual on 1000 rows", _rbf.evaluate, X[:1000], X, w, epsilon)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        timed("whole fit", model.fit, X, y)
    queue.put(out)


if __name__ == "__main__":
    main()
