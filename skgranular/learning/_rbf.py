"""Numerics of the multiquadric RBF regressor (private).

Compiled kernels (no Python-level work per pair of points) and the pure
numerical functions that fill and solve the systems; the interface is
:class:`skgranular.MultiquadricRBFRegressor`.

Solving the square system
-------------------------
The multiquadric matrix ``A`` is symmetric but indefinite: it has one positive and
``m - 1`` negative eigenvalues, because ``-A`` is conditionally positive definite of
order one (Micchelli 1986).  Adding ``c 1 1^T`` with ``c`` large enough makes
``M = c 1 1^T - A`` positive definite, so ``M`` has a Cholesky factorisation, which
costs half the flops of the LU factorisation of ``A`` and runs at matrix-multiply
speed.  ``A^{-1}`` then follows from ``M^{-1}`` by the Sherman-Morrison formula.  If
the Cholesky factorisation fails (rounding at extreme ill-conditioning), the solver
falls back to LU on ``A``.
"""

from __future__ import annotations

import math
import os
import types

import numba
import numpy as np
from numba import njit, prange
from scipy import linalg
from sklearn import get_config
from threadpoolctl import threadpool_limits

__all__ = [
    "chunk_rows",
    "distinct_groups",
    "distinct_rows",
    "evaluate",
    "PreparedKernel",
    "farthest_points",
    "merge_duplicate_targets",
    "solve_least_squares",
    "solve_square",
]


# ---------------------------------------------------------------------------
# compiled kernels: no Python-level work per pair of points
# ---------------------------------------------------------------------------
@njit(parallel=True, fastmath=True, cache=True)
def kernel_apply(points, centres_t, weights_t, epsilon, out):
    """out[i, :] = sum_k sqrt(1 + eps ||points[i] - centres[k]||^2) weights[k, :].

    ``centres_t`` (n_features, n_centres) and ``weights_t`` (n_outputs, n_centres)
    are transposed so that every inner loop runs over contiguous centres and
    vectorises; each point's kernel row lives in a buffer of one row only."""
    n, d = points.shape
    m = centres_t.shape[1]
    n_out = weights_t.shape[0]
    for i in prange(n):
        r2 = np.zeros(m)
        for j in range(d):
            p = points[i, j]
            for k in range(m):
                diff = p - centres_t[j, k]
                r2[k] += diff * diff
        for k in range(m):
            r2[k] = math.sqrt(1.0 + epsilon * r2[k])
        for o in range(n_out):
            acc = 0.0
            for k in range(m):
                acc += r2[k] * weights_t[o, k]
            out[i, o] = acc


@njit(parallel=True, fastmath=True, cache=True)
def kernel_apply_narrow(points8, centres8, w0, w1, epsilon, out):
    """The same sum for at most 8 features and 2 outputs, in one pass over the centres:
    the features are padded with zeros to exactly 8 so that the distance unrolls into
    registers, and the loop over contiguous centres vectorises.  About twice as fast
    as :func:`kernel_apply` on the frameworks' 6 and 8 features."""
    n = points8.shape[0]
    m = centres8.shape[1]
    for i in prange(n):
        p0, p1, p2, p3 = points8[i, 0], points8[i, 1], points8[i, 2], points8[i, 3]
        p4, p5, p6, p7 = points8[i, 4], points8[i, 5], points8[i, 6], points8[i, 7]
        a0 = 0.0
        a1 = 0.0
        for k in range(m):
            d0 = p0 - centres8[0, k]
            d1 = p1 - centres8[1, k]
            d2 = p2 - centres8[2, k]
            d3 = p3 - centres8[3, k]
            d4 = p4 - centres8[4, k]
            d5 = p5 - centres8[5, k]
            d6 = p6 - centres8[6, k]
            d7 = p7 - centres8[7, k]
            r2 = d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 + d6 * d6 + d7 * d7
            phi = math.sqrt(1.0 + epsilon * r2)
            a0 += phi * w0[k]
            a1 += phi * w1[k]
        out[i, 0] = a0
        out[i, 1] = a1


@njit(parallel=True, fastmath=True, cache=True)
def kernel_apply_wide(points, centres3, weights3, epsilon, out, first, second, block):
    """The same sum for 9 to 16 features and 2 outputs, over tiles of the centres.

    ``centres3`` (n_tiles, n_features, tile) and ``weights3`` (n_tiles, 2, tile) hold
    the centres in tiles of contiguous centres (the last one padded with zero
    weights, which add exact zeros); ``first`` and ``second`` are tuples whose
    lengths, constants at compile time, split the features into two passes over a
    tile: the first leaves each centre's partial distance in a buffer of one tile,
    the second adds the rest and sums the kernel.  So each pass unrolls its few
    features into registers and vectorises over the centres, with no padded
    features, and a block of ``block`` rows reuses every tile from the cache.  About
    twice as fast as :func:`kernel_apply` on the stencils' 10 to 14 features."""
    n = points.shape[0]
    n_tiles = centres3.shape[0]
    tile = centres3.shape[2]
    h1 = len(first)
    h2 = len(second)
    n_blocks = (n + block - 1) // block
    for b in prange(n_blocks):
        lo = b * block
        hi = min(lo + block, n)
        r2 = np.empty(tile)
        for i in range(lo, hi):
            out[i, 0] = 0.0
            out[i, 1] = 0.0
        for t in range(n_tiles):
            c = centres3[t]
            w = weights3[t]
            for i in range(lo, hi):
                p = points[i]
                # indices from zero plus constants: numba's negative-index fix-up
                # folds away and the loops over the tile vectorise
                for k in range(tile):
                    s = 0.0
                    for j in range(h1):
                        diff = p[j] - c[j, k]
                        s += diff * diff
                    r2[k] = s
                a0 = 0.0
                a1 = 0.0
                for k in range(tile):
                    s = r2[k]
                    for j in range(h2):
                        diff = p[h1 + j] - c[h1 + j, k]
                        s += diff * diff
                    phi = math.sqrt(1.0 + epsilon * s)
                    a0 += phi * w[0, k]
                    a1 += phi * w[1, k]
                out[i, 0] += a0
                out[i, 1] += a1


#: Serial twins of the three kernels (``prange`` runs as ``range``) for calls too small
#: to share on a busy machine: a rollout evaluates a few hundred rows at every step, and
#: a parallel region per step waits at its barrier for a thread the OS may not be
#: running.  Measured on the 2-core development machine with its other core busy: a
#: rollout of 1000 centres took 0.12 s on one thread and 3.1 s on two.
def _serial_twin(kernel, name: str):
    """``kernel``'s Python function compiled without ``parallel``, under a name of its own:
    numba's on-disk cache keys a function by its name and line, not by ``parallel``, so a
    twin of the same name would load the other's machine code from the cache."""
    f = kernel.py_func
    twin = types.FunctionType(f.__code__, f.__globals__, name, f.__defaults__, f.__closure__)
    twin.__qualname__ = name
    twin.__doc__ = f.__doc__
    return njit(fastmath=True, cache=True)(twin)


kernel_apply_serial = _serial_twin(kernel_apply, "kernel_apply_serial")
kernel_apply_narrow_serial = _serial_twin(kernel_apply_narrow, "kernel_apply_narrow_serial")
kernel_apply_wide_serial = _serial_twin(kernel_apply_wide, "kernel_apply_wide_serial")

#: Kernel terms (rows x centres) below which a call shares its work only when the other
#: cores look idle: about 5 ms of work, where sharing gains less than one stalled
#: barrier costs.  Quiet, two threads sum a rollout's step in 97 us against 157 us on
#: one; the two give the same numbers to the bit (``tests/test_fast_rollout.py``).
PARALLEL_MIN_TERMS = 4_000_000


def other_cores_idle() -> bool:
    """Whether the machine's other cores look idle: the 1-minute load average below the
    number of cores less a half (the caller's own work counts one).  False where the
    system keeps no load average."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return False
    return load < (os.cpu_count() or 1) - 0.5


@njit(parallel=True, fastmath=True, cache=True)
def fill_shifted_lower(centres, epsilon, shift, ridge, mat, n_chunks):
    """Lower triangle of ``M = shift 1 1^T - A + ridge I`` into the Fortran-ordered
    ``mat``; returns the row sums of the full symmetric M (its 1-norm, as every
    entry is positive), accumulated per chunk of interleaved columns so that the
    threads never write the same sum."""
    m, d = centres.shape
    partial = np.zeros((n_chunks, m))
    for c in prange(n_chunks):
        for j in range(c, m, n_chunks):
            acc = 0.0
            for i in range(j + 1, m):
                r2 = 0.0
                for k in range(d):
                    diff = centres[i, k] - centres[j, k]
                    r2 += diff * diff
                v = shift - math.sqrt(1.0 + epsilon * r2)
                mat[i, j] = v
                acc += v
                partial[c, i] += v
            diag = shift - 1.0 + ridge
            mat[j, j] = diag
            partial[c, j] += acc + diag
    return partial.sum(axis=0)


@njit(parallel=True, fastmath=True, cache=True)
def fill_full(rows, centres, epsilon, mat):
    """``mat[i, k] = sqrt(1 + eps ||rows[i] - centres[k]||^2)`` (any memory order)."""
    n, d = rows.shape
    m = centres.shape[0]
    for i in prange(n):
        for k in range(m):
            r2 = 0.0
            for j in range(d):
                diff = rows[i, j] - centres[k, j]
                r2 += diff * diff
            mat[i, k] = math.sqrt(1.0 + epsilon * r2)


@njit(parallel=True, fastmath=True, cache=True)
def _farthest_points(points, first, m):
    """Greedy max-min selection: ``first``, then each time the point farthest from those
    chosen; ties go to the lowest index."""
    n, d = points.shape
    chosen = np.empty(m, dtype=np.int64)
    nearest = np.full(n, np.inf)
    chosen[0] = first
    for c in range(1, m + 1):
        last = chosen[c - 1]
        for i in prange(n):
            r2 = 0.0
            for j in range(d):
                diff = points[i, j] - points[last, j]
                r2 += diff * diff
            if r2 < nearest[i]:
                nearest[i] = r2
        if c == m:
            break
        best = 0
        for i in range(1, n):
            if nearest[i] > nearest[best]:
                best = i
        chosen[c] = best
    return chosen


# ---------------------------------------------------------------------------
# pure numerical functions
# ---------------------------------------------------------------------------
def chunk_rows(row_bytes: int, n_rows: int, working_memory: float | None = None) -> int:
    """Rows per chunk so that one chunk takes at most ``working_memory`` MiB
    (scikit-learn's ``working_memory`` setting by default); at least one."""
    if working_memory is None:
        working_memory = get_config()["working_memory"]
    return int(max(1, min(n_rows, working_memory * 2**20 // row_bytes)))


#: :func:`evaluate` sums rows of up to 8 features with :func:`kernel_apply_narrow` and
#: of up to this many with :func:`kernel_apply_wide` (both for at most 2 outputs); wider
#: rows or more outputs take :func:`kernel_apply`.
WIDE_FEATURES = 16

#: Bytes of one tile of centres in :func:`kernel_apply_wide`, small enough to stay in a
#: core's L2 cache while a block of rows passes over it (tiles of 56 to 224 KiB ran
#: alike in the benchmark that chose them, since retired: benchmarks/archive/README.md).
WIDE_TILE_BYTES = 2**17

#: Rows per block in :func:`kernel_apply_wide`, the unit of work of a thread.
WIDE_BLOCK_ROWS = 16


def tile_centres(centres, weights, tile_bytes=WIDE_TILE_BYTES):
    """Centres and up to 2 columns of weights in tiles for :func:`kernel_apply_wide`.

    Returns ``(centres3, weights3)`` of shapes (n_tiles, n_features, tile) and
    (n_tiles, 2, tile): each tile a multiple of 8 contiguous centres, of about
    ``tile_bytes`` at most, the tiles as even as the rounding allows; the last one
    is padded with centres at the origin of weight zero, and missing outputs with
    zero weights."""
    m, d = centres.shape
    n_out = weights.shape[1]
    n_tiles = max(1, -(-8 * m * d // tile_bytes))
    tile = 8 * -(-m // (8 * n_tiles))
    n_tiles = -(-m // tile)
    centres3 = np.zeros((n_tiles, d, tile))
    weights3 = np.zeros((n_tiles, 2, tile))
    full = m // tile
    stop = full * tile
    centres3[:full] = centres[:stop].reshape(full, tile, d).transpose(0, 2, 1)
    weights3[:full, :n_out] = weights[:stop].reshape(full, tile, n_out).transpose(0, 2, 1)
    if stop < m:
        centres3[full, :, : m - stop] = centres[stop:].T
        weights3[full, :n_out, : m - stop] = weights[stop:].T
    return centres3, weights3


def _batches(n: int, size: int):
    """Slices of ``size`` consecutive rows covering ``range(n)`` (scikit-learn's
    ``gen_batches`` without its per-call parameter validation, which cost the rollout
    a sixth of its time)."""
    size = max(int(size), 1)
    return [slice(lo, min(lo + size, n)) for lo in range(0, n, size)]


class PreparedKernel:
    """The RBF expansion of fixed centres and weights, laid out once for its kernel.

    :func:`evaluate` lays the centres out on every call; a rollout evaluates the same
    expansion at every step, so it prepares it once (:meth:`MultiquadricRBFRegressor.
    _prepared <skgranular.MultiquadricRBFRegressor>`).  At most 2 outputs take the
    kernels made for them, :func:`kernel_apply_narrow` for up to 8 features and
    :func:`kernel_apply_wide` for up to :data:`WIDE_FEATURES`; the rest
    :func:`kernel_apply`.  All sum the same terms, in orders that differ by rounding
    only; a prepared kernel gives exactly what :func:`evaluate` gives.
    """

    def __init__(self, centres: np.ndarray, weights: np.ndarray, epsilon: float) -> None:
        m, d = centres.shape
        self.n_features, self.n_outputs = d, weights.shape[1]
        self.n_centres, self.epsilon = m, float(epsilon)
        # read once per prepared kernel (a rollout): small calls share their work only
        # on an idle machine
        self.share_small_calls = other_cores_idle()
        if d <= 8 and self.n_outputs <= 2:
            self.kind = "narrow"
            self.centres8 = np.zeros((8, m))
            self.centres8[:d] = centres.T
            w = np.zeros((m, 2))
            w[:, : self.n_outputs] = weights
            self.w0, self.w1 = np.ascontiguousarray(w[:, 0]), np.ascontiguousarray(w[:, 1])
        elif d <= WIDE_FEATURES and self.n_outputs <= 2:
            self.kind = "wide"
            self.centres3, self.weights3 = tile_centres(centres, weights)
            # two passes of about half the features each: one pass of all of them spills
            # registers (15-30 % slower on 10 to 16 features), three were faster at 16
            # features only (by 7 %); numba compiles and caches a kernel for each split
            h1 = (d + 1) // 2
            self.first, self.second = (0,) * h1, (0,) * (d - h1)
        else:
            self.kind = "general"
            self.centres_t = np.ascontiguousarray(centres.T)
            self.weights_t = np.ascontiguousarray(weights.T)

    def __call__(self, points: np.ndarray, working_memory: float | None = None) -> np.ndarray:
        """The expansion at ``points`` (n, n_features), in chunks under
        ``working_memory`` MiB; on one thread below :data:`PARALLEL_MIN_TERMS` terms
        unless the other cores looked idle when the kernel was prepared."""
        n, d = points.shape
        n_out, eps = self.n_outputs, self.epsilon
        serial = n * self.n_centres < PARALLEL_MIN_TERMS and not self.share_small_calls
        # the fused kernels hold no (rows x centres) matrix; the chunk bounds the
        # temporaries of the caller (the points' copy) and keeps the pool busy
        row_bytes = 8 * (self.n_centres + max(d, 8) + n_out)
        batches = _batches(n, chunk_rows(row_bytes, n, working_memory))
        if self.kind == "general":
            kernel = kernel_apply_serial if serial else kernel_apply
            out = np.empty((n, n_out))
            for sl in batches:
                points_sl = np.ascontiguousarray(points[sl])
                kernel(points_sl, self.centres_t, self.weights_t, eps, out[sl])
            return out
        out2 = np.empty((n, 2))
        for sl in batches:
            if self.kind == "narrow":
                kernel = kernel_apply_narrow_serial if serial else kernel_apply_narrow
                points8 = np.zeros((sl.stop - sl.start, 8))
                points8[:, :d] = points[sl]
                kernel(points8, self.centres8, self.w0, self.w1, eps, out2[sl])
            else:
                kernel = kernel_apply_wide_serial if serial else kernel_apply_wide
                kernel(
                    np.ascontiguousarray(points[sl]),
                    self.centres3,
                    self.weights3,
                    eps,
                    out2[sl],
                    self.first,
                    self.second,
                    WIDE_BLOCK_ROWS,
                )
        return out2 if n_out == 2 else out2[:, :n_out].copy()


def evaluate(points, centres, weights, epsilon, working_memory=None):
    """Evaluate the RBF expansion at ``points`` in chunks under ``working_memory`` MiB:
    a :class:`PreparedKernel` of ``centres`` and ``weights`` made and called once."""
    return PreparedKernel(centres, weights, epsilon)(points, working_memory)


def farthest_points(points: np.ndarray, m: int, first: int) -> np.ndarray:
    """Indices of ``m`` points chosen greedily by farthest-point (max-min distance)
    sampling from ``points[first]``: each next one the farthest from those already
    chosen, so that they cover the rows evenly, outliers included.  ``m`` at most the
    number of distinct points."""
    return _farthest_points(np.ascontiguousarray(points, dtype=np.float64), int(first), int(m))


def distinct_rows(X: np.ndarray, resolution: float = 1e-9) -> np.ndarray:
    """Indices of the first of each group of rows equal up to ``resolution`` of every
    column's range.  Duplicates, and rows that differ by round-off only (offsets of
    positions, say), would make the interpolation system singular."""
    return distinct_groups(X, resolution)[0]


def distinct_groups(X: np.ndarray, resolution: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """:func:`distinct_rows`, and for every row of ``X`` the position in them of the
    first row of its group."""
    span = np.ptp(X, axis=0)
    span[span == 0] = 1.0
    keys = np.round((X - X.min(axis=0)) / (span * resolution))
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[np.ravel(inverse)]


def merge_duplicate_targets(Y: np.ndarray, first: np.ndarray, group: np.ndarray) -> np.ndarray:
    """``Y`` with the target of the first row of each group of duplicates
    (:func:`distinct_groups`) replaced by the mean of the group's targets, where they
    differ: the fit sees each distinct row once, and its target should not be whichever
    duplicate came first (replicas of one state, given in another order, gave another
    model).  Groups whose targets are all equal keep them bit for bit."""
    differs = np.any(Y != Y[first][group], axis=1)
    if not differs.any():
        return Y
    counts = np.bincount(group, minlength=first.size)
    merged = np.bincount(group, weights=differs, minlength=first.size) > 0
    means = (
        np.column_stack(
            [np.bincount(group, weights=Y[:, k], minlength=first.size) for k in range(Y.shape[1])]
        )
        / counts[:, None]
    )
    Y = Y.copy()
    Y[first[merged]] = means[merged]
    return Y


#: Matrices of at least this many bytes are factorised on one BLAS thread.  The
#: OpenBLAS of numpy's and scipy's wheels (0.3.31, SkylakeX kernels) crashes the
#: process in a multithreaded Cholesky of any matrix over 2 GiB (n = 15,000 works,
#: 17,000 does not); one thread is safe at any size (n = 20,000 in about 40 s;
#: ``benchmarks/bench_large_fit.py`` checks it in a subprocess).
SINGLE_THREAD_BYTES = 2**31


def cholesky_in_place(mat: np.ndarray):
    """LAPACK ``dpotrf`` of the lower triangle of ``mat``; on one BLAS thread for
    matrices of :data:`SINGLE_THREAD_BYTES` or more (see there why)."""
    if mat.nbytes < SINGLE_THREAD_BYTES:
        return linalg.lapack.dpotrf(mat, lower=1, overwrite_a=1, clean=0)
    with threadpool_limits(limits=1, user_api="blas"):
        return linalg.lapack.dpotrf(mat, lower=1, overwrite_a=1, clean=0)


def solve_square(centres, targets, epsilon, ridge):
    """Weights of the square interpolation system ``(A - ridge I) w = targets``.

    Returns ``(weights, method, cond)`` with ``cond`` the estimated 1-norm
    condition number of the system."""
    m = centres.shape[0]
    if m == 1:
        a11 = 1.0 - ridge
        if a11 == 0.0:
            raise np.linalg.LinAlgError("the 1 x 1 RBF system is singular (alpha = 1)")
        return targets / a11, "direct", 1.0
    # c 1 1^T - A is positive definite once c outweighs A along 1; A <= a_max entrywise
    span = np.ptp(centres, axis=0)
    a_max = math.sqrt(1.0 + epsilon * float(np.dot(span, span)))
    shift = 2.0 * a_max
    ones = np.ones(m)
    chol = None
    for _ in range(4):
        mat = np.empty((m, m), order="F")
        row_sums = fill_shifted_lower(
            centres, epsilon, shift, ridge, mat, 4 * numba.get_num_threads()
        )
        m_norm1 = float(row_sums.max())
        factor, info = cholesky_in_place(mat)
        del mat
        if info == 0:
            chol = factor
            break
        del factor
        shift *= 4.0
    if chol is None:
        return solve_square_lu(centres, targets, epsilon, ridge)
    # one pass over the factor for the targets and for M^{-1} 1 together
    rhs = np.column_stack((targets, ones))
    sol, info = linalg.lapack.dpotrs(chol, rhs, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"LAPACK dpotrs failed (info={info})")
    m_inv_y, m_inv_one = sol[:, :-1], sol[:, -1:]
    denom = 1.0 - shift * float(m_inv_one.sum())
    # A - ridge I = shift 1 1^T - M: Sherman-Morrison
    weights = -(m_inv_y + m_inv_one @ (shift * m_inv_y.sum(axis=0, keepdims=True)) / denom)
    # LAPACK's estimate for M; the rank-one shift moves one eigenvalue only, so it
    # tracks the condition number of A - ridge I (checked in the tests)
    rcond, _ = linalg.lapack.dpocon(chol, m_norm1, uplo="L")
    cond = 1.0 / rcond if rcond > 0 else math.inf
    return weights, "cholesky", cond


def solve_square_lu(centres, targets, epsilon, ridge):
    """Fallback of :func:`solve_square`: LU of ``A - ridge I`` itself."""
    m = centres.shape[0]
    mat = np.empty((m, m), order="F")
    fill_full(centres, centres, epsilon, mat)
    mat[np.diag_indices(m)] -= ridge
    norm1 = float(np.abs(mat).sum(axis=0).max())
    lu, piv, info = linalg.lapack.dgetrf(mat, overwrite_a=1)
    if info > 0:
        raise np.linalg.LinAlgError("the RBF system is singular; increase alpha or epsilon")
    rcond, _ = linalg.lapack.dgecon(lu, norm1, norm="1")
    weights, info = linalg.lapack.dgetrs(lu, piv, targets)
    if info != 0:
        raise np.linalg.LinAlgError(f"LAPACK dgetrs failed (info={info})")
    return weights, "lu", (1.0 / rcond if rcond > 0 else math.inf)


def solve_least_squares(rows, targets, centres, epsilon, ridge):
    """Weights minimising ``||targets - A w||^2 + ridge ||w||^2`` for a rectangular A
    (rows x centres), through the normal equations and a Cholesky factorisation.
    Returns ``(weights, method, cond)`` as :func:`solve_square`."""
    m = centres.shape[0]
    gram = np.zeros((m, m), order="F")
    rhs = np.zeros((m, targets.shape[1]))
    chunk = chunk_rows(8 * m, rows.shape[0])
    for sl in _batches(rows.shape[0], chunk):
        block = np.empty((sl.stop - sl.start, m))
        fill_full(np.ascontiguousarray(rows[sl]), centres, epsilon, block)
        gram += block.T @ block
        rhs += block.T @ targets[sl]
    gram[np.diag_indices(m)] += ridge
    norm1 = float(np.abs(gram).sum(axis=0).max())
    chol, info = cholesky_in_place(gram)
    if info != 0:
        raise np.linalg.LinAlgError(
            "the normal equations of the least-squares RBF fit are singular; "
            "set alpha > 0 or use fewer centres"
        )
    weights, info = linalg.lapack.dpotrs(chol, rhs, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"LAPACK dpotrs failed (info={info})")
    rcond, _ = linalg.lapack.dpocon(chol, norm1, uplo="L")
    return weights, "normal-equations", (1.0 / rcond if rcond > 0 else math.inf)
