"""Benchmark: ``evaluate`` on wide rows, before and after the tiled kernel.

The stencil frameworks' rows have 10, 12 and 14 features (radius 2 or 3) and 2
outputs.  Before, ``evaluate`` sent rows of more than 8 features to the generic
:func:`skgranular._rbf.kernel_apply`; now rows of 9 to 16 go to
:func:`skgranular._rbf.kernel_apply_wide`.  For each feature count, 1e4 centres and
250 random rows (a typical rollout call), the two paths run in turns, ``--repeats``
times each, and the medians are quoted; "before" calls the kernels the way the old
``evaluate`` did (``kernel_apply_narrow`` up to 8 features, so 6 and 8 are a
control: the same path on both sides).  ``max rel diff`` is the largest difference
between the two, relative to the largest entry.  Then one end-to-end number:
``MultiquadricRBFRegressor(n_centers=3000, random_state=0)`` fitted to random data
with 14 features, ``predict`` of 250 rows, with the regressor's ``evaluate``
swapped for the old one.

    python benchmarks/bench_wide_predict.py --numba-threads 1 [--repeats 200]

Measured on an AMD EPYC (Zen 1, AVX2, 2 cores shared with another long job, so the
medians are what to read), ``--numba-threads 1 --repeats 200``::

    features  before (ms)  now (ms)  before/now  max rel diff  path now
           6         5.72      5.65        1.01       0.0e+00  narrow
           8         5.78      5.82        0.99       0.0e+00  narrow
          10        12.47      5.79        2.15       2.1e-15  wide
          12        13.87      6.49        2.14       2.1e-15  wide
          14        15.55      7.96        1.95       1.5e-15  wide
          16        16.71      8.80        1.90       4.1e-15  wide

    end to end, 14 features, 3000 centres, predict 250 rows:
    before 4.95 ms, now 2.72 ms, before/now 1.82
    without the input checks (_predict_checked, as in a rollout): before 4.65 ms,
    now 2.44 ms, before/now 1.91
    max diff 7.7e-13 of the largest prediction, 5.6e-17 of sum_k |w_k phi_k|

The fitted weights cancel (condition number 4e6), so the end-to-end difference is
rounding in the order of summation: 5.6e-17 of the sum of the terms' magnitudes.
Alternatives measured on the same machine, 1e4 centres and 250 rows: one pass over
all the features (exact count, no padding) was 15-30 % slower than the two passes
on 10 to 16 features, as the distance of more than about 8 features spills
registers; a kernel unrolled over 16 zero-padded features, like the narrow one over
8, took 9.5-10 ms whatever the count; three passes were 7 % faster at 16 features
and slower at 10 and 12.  Tiling a single pass changed little (the kernels are
bound by arithmetic, not memory); the tiles are what let the two passes share a
buffer that stays in the L1 cache.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from functools import partial
from unittest import mock

import numba
import numpy as np
from scipy.spatial.distance import cdist
from sklearn.utils import gen_batches

from skgranular import MultiquadricRBFRegressor, regressor
from skgranular._rbf import (
    WIDE_FEATURES,
    chunk_rows,
    evaluate,
    kernel_apply,
    kernel_apply_narrow,
)


def evaluate_before(points, centres, weights, epsilon, working_memory=None):
    """``evaluate`` as it was before the tiled kernel: the generic kernel above 8
    features."""
    n, d = points.shape
    n_out = weights.shape[1]
    out = np.empty((n, n_out))
    row_bytes = 8 * (centres.shape[0] + max(d, 8) + n_out)
    chunk = chunk_rows(row_bytes, n, working_memory)
    if d <= 8 and n_out <= 2:
        centres8 = np.zeros((8, centres.shape[0]))
        centres8[:d] = centres.T
        w = np.zeros((centres.shape[0], 2))
        w[:, :n_out] = weights
        w0, w1 = np.ascontiguousarray(w[:, 0]), np.ascontiguousarray(w[:, 1])
        out2 = np.empty((n, 2))
        for sl in gen_batches(n, max(chunk, 1)):
            points8 = np.zeros((sl.stop - sl.start, 8))
            points8[:, :d] = points[sl]
            kernel_apply_narrow(points8, centres8, w0, w1, epsilon, out2[sl])
        out[:] = out2[:, :n_out]
        return out
    centres_t = np.ascontiguousarray(centres.T)
    weights_t = np.ascontiguousarray(weights.T)
    for sl in gen_batches(n, max(chunk, 1)):
        kernel_apply(np.ascontiguousarray(points[sl]), centres_t, weights_t, epsilon, out[sl])
    return out


def in_turns(calls, repeats):
    """Median seconds of each call, the calls timed in turns after one warm-up each
    (numba compiles or loads its cache there)."""
    for call in calls:
        call()
    times = [[] for _ in calls]
    for _ in range(repeats):
        for call, ts in zip(calls, times, strict=True):
            start = time.perf_counter()
            call()
            ts.append(time.perf_counter() - start)
    return [statistics.median(ts) for ts in times]


def kernel_table(n_centres, n_rows, repeats, epsilon=3.0):
    rng = np.random.default_rng(0)
    print(
        f"{'features':>8}  {'before (ms)':>11}  {'now (ms)':>8}  {'before/now':>10}  "
        f"{'max rel diff':>12}  path now"
    )
    for d in (6, 8, 10, 12, 14, 16):
        centres = rng.uniform(-1, 1, size=(n_centres, d))
        weights = rng.normal(size=(n_centres, 2))
        points = rng.uniform(-1, 1, size=(n_rows, d))
        before, now = in_turns(
            [
                partial(evaluate_before, points, centres, weights, epsilon),
                partial(evaluate, points, centres, weights, epsilon),
            ],
            repeats,
        )
        a = evaluate_before(points, centres, weights, epsilon)
        b = evaluate(points, centres, weights, epsilon)
        diff = np.abs(a - b).max() / np.abs(a).max()
        path = "narrow" if d <= 8 else "wide" if d <= WIDE_FEATURES else "generic"
        print(
            f"{d:>8}  {1e3 * before:>11.2f}  {1e3 * now:>8.2f}  {before / now:>10.2f}  "
            f"{diff:>12.1e}  {path}",
            flush=True,
        )


def end_to_end(n_rows, repeats, n_features=14, n_centres=3000):
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, size=(n_centres, n_features))
    y = np.column_stack([np.sin(X.sum(axis=1)), X[:, 0] * X[:, 1]])
    X_new = rng.uniform(-1, 1, size=(n_rows, n_features))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = MultiquadricRBFRegressor(n_centers=n_centres, random_state=0).fit(X, y)

    def predict_before():
        with mock.patch.object(regressor, "evaluate", evaluate_before):
            return model.predict(X_new)

    def checked_before():
        with mock.patch.object(regressor, "evaluate", evaluate_before):
            return model._predict_checked(X_new)

    before, now, checked_b, checked_n = in_turns(
        [
            predict_before,
            partial(model.predict, X_new),
            checked_before,
            partial(model._predict_checked, X_new),
        ],
        repeats,
    )
    a, b = predict_before(), model.predict(X_new)
    # the weights of an interpolant cancel: rounding is relative to sum_k |w_k phi_k|
    phi = np.sqrt(1.0 + model.epsilon * cdist(X_new, model.centers_, "sqeuclidean"))
    scale = phi @ np.abs(model.dual_coef_)
    print(
        f"\nend to end, {n_features} features, {n_centres} centres, predict {n_rows} rows:\n"
        f"before {1e3 * before:.2f} ms, now {1e3 * now:.2f} ms, before/now {before / now:.2f}\n"
        f"without the input checks (_predict_checked, as in a rollout): before "
        f"{1e3 * checked_b:.2f} ms, now {1e3 * checked_n:.2f} ms, before/now "
        f"{checked_b / checked_n:.2f}\n"
        f"max diff {np.abs(a - b).max() / np.abs(a).max():.1e} of the largest prediction, "
        f"{(np.abs(a - b) / scale).max():.1e} of sum_k |w_k phi_k|"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--numba-threads", type=int, default=None)
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--rows", type=int, default=250)
    parser.add_argument("--centres", type=int, default=10_000)
    args = parser.parse_args()
    if args.numba_threads is not None:
        numba.set_num_threads(args.numba_threads)
    print(f"numba threads: {numba.get_num_threads()}, repeats: {args.repeats}\n")
    kernel_table(args.centres, args.rows, args.repeats)
    end_to_end(args.rows, args.repeats)


if __name__ == "__main__":
    main()
