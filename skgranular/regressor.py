"""Multiquadric radial-basis-function regression (paper eqs. 12-17).

The one-step map is approximated by ``f(a) = sum_k w_k sqrt(1 + epsilon ||a - a_k||^2)``
over centres ``a_k``, a random subset of the training rows.  The maths lives in the
private functions below; :class:`MultiquadricRBFRegressor` is a thin interface.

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
import numbers
import os
import warnings

import numba
import numpy as np
from numba import njit, prange
from scipy import linalg
from sklearn import get_config
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils import check_random_state, check_scalar, gen_batches
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

__all__ = ["IllConditionedWarning", "MultiquadricRBFRegressor"]


class IllConditionedWarning(UserWarning):
    """The RBF system is so ill-conditioned that its weights may be inaccurate.

    Examples
    --------
    >>> import numpy as np, warnings
    >>> from skgranular import IllConditionedWarning, MultiquadricRBFRegressor
    >>> X = np.random.default_rng(0).uniform(size=(100, 3))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = MultiquadricRBFRegressor(epsilon=1e-6, alpha=0.0).fit(X, X.sum(axis=1))
    >>> any(issubclass(w.category, IllConditionedWarning) for w in caught)
    True
    """


# ---------------------------------------------------------------------------
# compiled kernels: no Python-level work per pair of points
# ---------------------------------------------------------------------------
@njit(parallel=True, fastmath=True, cache=True)
def _kernel_apply(points, centres_t, weights_t, epsilon, out):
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
def _kernel_apply_narrow(points8, centres8, w0, w1, epsilon, out):
    """The same sum for at most 8 features and 2 outputs, in one pass over the centres:
    the features are padded with zeros to exactly 8 so that the distance unrolls into
    registers, and the loop over contiguous centres vectorises.  About twice as fast
    as :func:`_kernel_apply` on the frameworks' 6 and 8 features."""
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
def _fill_shifted_lower(centres, epsilon, shift, ridge, mat, n_chunks):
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
def _fill_full(rows, centres, epsilon, mat):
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


# ---------------------------------------------------------------------------
# pure numerical functions
# ---------------------------------------------------------------------------
def _chunk_rows(row_bytes: int, n_rows: int, working_memory: float | None = None) -> int:
    """Rows per chunk so that one chunk takes at most ``working_memory`` MiB
    (scikit-learn's ``working_memory`` setting by default); at least one."""
    if working_memory is None:
        working_memory = get_config()["working_memory"]
    return int(max(1, min(n_rows, working_memory * 2**20 // row_bytes)))


def _evaluate(points, centres, weights, epsilon, working_memory=None):
    """Evaluate the RBF expansion at ``points`` in chunks under ``working_memory`` MiB."""
    n, d = points.shape
    n_out = weights.shape[1]
    out = np.empty((n, n_out))
    # the fused kernels hold no (rows x centres) matrix; the chunk bounds the
    # temporaries of the caller (the points' copy) and keeps the pool busy
    row_bytes = 8 * (centres.shape[0] + max(d, 8) + n_out)
    chunk = _chunk_rows(row_bytes, n, working_memory)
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
            _kernel_apply_narrow(points8, centres8, w0, w1, epsilon, out2[sl])
        out[:] = out2[:, :n_out]
        return out
    centres_t = np.ascontiguousarray(centres.T)
    weights_t = np.ascontiguousarray(weights.T)
    for sl in gen_batches(n, max(chunk, 1)):
        _kernel_apply(np.ascontiguousarray(points[sl]), centres_t, weights_t, epsilon, out[sl])
    return out


def _distinct_rows(X: np.ndarray, resolution: float = 1e-9) -> np.ndarray:
    """Indices of the first of each group of rows equal up to ``resolution`` of every
    column's range.  Duplicates, and rows that differ by round-off only (offsets of
    positions, say), would make the interpolation system singular."""
    span = np.ptp(X, axis=0)
    span[span == 0] = 1.0
    keys = np.round((X - X.min(axis=0)) / (span * resolution))
    _, first = np.unique(keys, axis=0, return_index=True)
    return np.sort(first)


def _solve_square(centres, targets, epsilon, ridge):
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
        row_sums = _fill_shifted_lower(
            centres, epsilon, shift, ridge, mat, 4 * numba.get_num_threads()
        )
        m_norm1 = float(row_sums.max())
        factor, info = linalg.lapack.dpotrf(mat, lower=1, overwrite_a=1, clean=0)
        del mat
        if info == 0:
            chol = factor
            break
        del factor
        shift *= 4.0
    if chol is None:
        return _solve_square_lu(centres, targets, epsilon, ridge)
    # one pass over the factor for the targets and for M^{-1} 1 together
    rhs = np.column_stack((targets, ones))
    sol, info = linalg.lapack.dpotrs(chol, rhs, lower=1)
    m_inv_y, m_inv_one = sol[:, :-1], sol[:, -1:]
    denom = 1.0 - shift * float(m_inv_one.sum())
    # A - ridge I = shift 1 1^T - M: Sherman-Morrison
    weights = -(m_inv_y + m_inv_one @ (shift * m_inv_y.sum(axis=0, keepdims=True)) / denom)
    # LAPACK's estimate for M; the rank-one shift moves one eigenvalue only, so it
    # tracks the condition number of A - ridge I (checked in the tests)
    rcond, _ = linalg.lapack.dpocon(chol, m_norm1, uplo="L")
    cond = 1.0 / rcond if rcond > 0 else math.inf
    return weights, "cholesky", cond


def _solve_square_lu(centres, targets, epsilon, ridge):
    """Fallback of :func:`_solve_square`: LU of ``A - ridge I`` itself."""
    m = centres.shape[0]
    mat = np.empty((m, m), order="F")
    _fill_full(centres, centres, epsilon, mat)
    mat[np.diag_indices(m)] -= ridge
    norm1 = float(np.abs(mat).sum(axis=0).max())
    lu, piv, info = linalg.lapack.dgetrf(mat, overwrite_a=1)
    if info > 0:
        raise np.linalg.LinAlgError("the RBF system is singular; increase alpha or epsilon")
    rcond, _ = linalg.lapack.dgecon(lu, norm1, norm="1")
    weights, _ = linalg.lapack.dgetrs(lu, piv, targets)
    return weights, "lu", (1.0 / rcond if rcond > 0 else math.inf)


def _solve_least_squares(rows, targets, centres, epsilon, ridge):
    """Weights minimising ``||targets - A w||^2 + ridge ||w||^2`` for a rectangular A
    (rows x centres), through the normal equations and a Cholesky factorisation.
    Returns ``(weights, method, cond)`` as :func:`_solve_square`."""
    m = centres.shape[0]
    gram = np.zeros((m, m), order="F")
    rhs = np.zeros((m, targets.shape[1]))
    chunk = _chunk_rows(8 * m, rows.shape[0])
    for sl in gen_batches(rows.shape[0], max(chunk, 1)):
        block = np.empty((sl.stop - sl.start, m))
        _fill_full(np.ascontiguousarray(rows[sl]), centres, epsilon, block)
        gram += block.T @ block
        rhs += block.T @ targets[sl]
    gram[np.diag_indices(m)] += ridge
    norm1 = float(np.abs(gram).sum(axis=0).max())
    chol, info = linalg.lapack.dpotrf(gram, lower=1, overwrite_a=1, clean=0)
    if info != 0:
        raise np.linalg.LinAlgError(
            "the normal equations of the least-squares RBF fit are singular; "
            "set alpha > 0 or use fewer centres"
        )
    weights, _ = linalg.lapack.dpotrs(chol, rhs, lower=1)
    rcond, _ = linalg.lapack.dpocon(chol, norm1, uplo="L")
    return weights, "normal-equations", (1.0 / rcond if rcond > 0 else math.inf)


class MultiquadricRBFRegressor(RegressorMixin, BaseEstimator):
    """Multiquadric radial-basis-function network (Yang & Hambleton, eqs. 12-17).

    ``f(a) = sum_k w_k sqrt(1 + epsilon ||a - a_k||^2)``: a positive kernel, with
    ``epsilon`` multiplying the *squared* distance as in the paper.  The centres
    ``a_k`` are ``n_centers`` distinct training rows drawn at random (rows equal up
    to 1e-9 of each feature's range count as one); the weights
    solve the square system on the centres (the paper's choice) or, with
    ``n_fit_rows``, a least-squares fit on more rows than centres.  All outputs
    share one factorisation.

    Parameters
    ----------
    epsilon : float, default=1.0
        Shape parameter; the kernel is ``sqrt(1 + epsilon r^2)``.  The same
        interpolant as scipy's ``RBFInterpolator(kernel="multiquadric",
        epsilon=sqrt(epsilon), degree=-1)``, whose kernel is ``-sqrt(1 + (e r)^2)``.
    n_centers : int, default=1000
        Number of centres drawn from the distinct training rows; all of them
        when there are fewer.
    n_fit_rows : int or None, default=None
        ``None`` solves the square system on the centres.  An integer fits the
        weights by least squares on that many distinct rows (the centres and
        others drawn at random; all rows if fewer).
    alpha : float, default=1e-8
        Ridge term.  Square system: ``(A - alpha I) w = y``, the same as scipy's
        ``smoothing`` (it adds ``alpha`` to the diagonal of scipy's kernel matrix
        ``-A``).  Least squares: ``(A^T A + alpha I) w = A^T y``.  ``alpha=0`` is
        the paper's exact interpolation; the small default bounds the condition
        number near ``||A|| / alpha`` when collected rows hold near-duplicate
        states (resting material, say) and leaves well-posed fits unchanged to
        about ``alpha``.
    cond_warning : float, default=1e15
        Warn with an :class:`IllConditionedWarning` when the estimated 1-norm
        condition number of the system exceeds this.
    working_memory : float or None, default=None
        Memory budget in MiB for one chunk of prediction; ``None`` uses
        ``sklearn.get_config()["working_memory"]``.
    n_threads : int or None, default=None
        BLAS threads of the factorisation.  ``None`` uses every core whatever the
        surrounding limits, so that the same data and ``random_state`` give the same
        bits under any ``n_jobs`` or joblib backend; an integer trades that for less
        oversubscription when many fits run side by side.
    random_state : int, RandomState instance or None, default=None
        Draws the centres (and the extra fitting rows).

    Attributes
    ----------
    centers_ : ndarray of shape (`n_centers_`, `n_features_in_`)
        The centres ``a_k``.
    dual_coef_ : ndarray of shape (`n_centers_`, n_outputs)
        The weights ``w_k``, one column per output.
    n_centers_ : int
        Number of centres used.
    condition_number_ : float
        Estimated 1-norm condition number of the solved system (LAPACK's
        ``pocon`` on the factorised matrix).
    solver_ : str
        ``"cholesky"``, ``"lu"``, ``"direct"`` or ``"normal-equations"``.
    fit_residual_ : float
        Relative residual ``||A w - y|| / ||y||`` of the solved system, on up to
        1000 of the fitting rows.
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of shape (`n_features_in_`,)
        Names of the features seen during fit, when they were all strings.

    See Also
    --------
    scipy.interpolate.RBFInterpolator : the interpolant with every row as a centre.
    sklearn.kernel_ridge.KernelRidge : kernel ridge regression.

    References
    ----------
    Q. Yang and J. P. Hambleton, Data-driven Modelling of Granular Column Collapse.
    C. A. Micchelli, Interpolation of scattered data: distance matrices and
    conditionally positive definite functions, Constr. Approx. 2 (1986) 11-22.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import MultiquadricRBFRegressor
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, size=(200, 2))
    >>> y = np.sin(X[:, 0]) * X[:, 1]
    >>> model = MultiquadricRBFRegressor(epsilon=4.0, n_centers=200, alpha=0.0).fit(X, y)
    >>> bool(np.allclose(model.predict(X), y, atol=1e-8))
    True
    >>> X_new = rng.uniform(-0.8, 0.8, size=(5, 2))
    >>> bool(np.abs(model.predict(X_new) - np.sin(X_new[:, 0]) * X_new[:, 1]).max() < 1e-2)
    True
    """

    def __init__(
        self,
        epsilon: float = 1.0,
        n_centers: int = 1000,
        *,
        n_fit_rows: int | None = None,
        alpha: float = 1e-8,
        cond_warning: float = 1e15,
        working_memory: float | None = None,
        n_threads: int | None = None,
        random_state=None,
    ) -> None:
        self.epsilon = epsilon
        self.n_centers = n_centers
        self.n_fit_rows = n_fit_rows
        self.alpha = alpha
        self.cond_warning = cond_warning
        self.working_memory = working_memory
        self.n_threads = n_threads
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def _check_params(self) -> None:
        check_scalar(self.epsilon, "epsilon", numbers.Real, min_val=0, include_boundaries="neither")
        if not math.isfinite(self.epsilon):
            raise ValueError(f"epsilon must be finite, got {self.epsilon!r}.")
        check_scalar(self.n_centers, "n_centers", numbers.Integral, min_val=1)
        if self.n_fit_rows is not None:
            check_scalar(self.n_fit_rows, "n_fit_rows", numbers.Integral, min_val=1)
        check_scalar(self.alpha, "alpha", numbers.Real, min_val=0)
        check_scalar(self.cond_warning, "cond_warning", numbers.Real, min_val=1)
        if self.n_threads is not None:
            check_scalar(self.n_threads, "n_threads", numbers.Integral, min_val=1)
        if self.working_memory is not None:
            check_scalar(
                self.working_memory,
                "working_memory",
                numbers.Real,
                min_val=0,
                include_boundaries="neither",
            )

    def fit(self, X, y) -> MultiquadricRBFRegressor:
        """Draw the centres and solve for the weights.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training rows.
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
            Targets.

        Returns
        -------
        self : MultiquadricRBFRegressor
            The fitted regressor.
        """
        self._check_params()
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        self._y_1d = y.ndim == 1
        Y = y.reshape(len(y), -1).astype(np.float64)
        rng = check_random_state(self.random_state)
        first = _distinct_rows(X)
        n_c = min(self.n_centers, first.size)
        order = rng.permutation(first.size)
        centre_idx = first[np.sort(order[:n_c])]
        centres = X[centre_idx]
        self.centers_ = centres
        self.n_centers_ = int(n_c)
        eps = float(self.epsilon)
        # LAPACK's blocked factorisation rounds differently with a different number of
        # threads; a fixed count makes the weights the same bits whatever joblib or Dask
        # limited this process to
        blas_threads = self.n_threads if self.n_threads is not None else (os.cpu_count() or 1)
        with np.errstate(all="ignore"), threadpool_limits(limits=blas_threads, user_api="blas"):
            if self.n_fit_rows is None:
                weights, method, cond = _solve_square(
                    centres, Y[centre_idx], eps, float(self.alpha)
                )
                fit_X, fit_Y = centres, Y[centre_idx]
            else:
                n_rows = min(max(self.n_fit_rows, n_c), first.size)
                extra = first[np.sort(order[n_c:n_rows])]
                fit_idx = np.concatenate((centre_idx, extra))
                fit_X, fit_Y = X[fit_idx], Y[fit_idx]
                weights, method, cond = _solve_least_squares(
                    fit_X, fit_Y, centres, eps, float(self.alpha)
                )
        if not np.all(np.isfinite(weights)):
            raise np.linalg.LinAlgError(
                f"the RBF system gave non-finite weights (epsilon={self.epsilon!r}, "
                f"n_centers={n_c}); increase epsilon or alpha"
            )
        self.dual_coef_ = weights
        self.solver_ = method
        self.condition_number_ = float(cond)
        # the residual on up to 1000 of the fitting rows tells whether the solve held
        check = np.sort(rng.permutation(fit_X.shape[0])[:1000])
        residual = _evaluate(fit_X[check], centres, weights, eps, self.working_memory)
        residual -= fit_Y[check]
        exact = method != "normal-equations"
        if exact:
            residual -= float(self.alpha) * weights[check]  # the system is (A - alpha I) w = y
        self.fit_residual_ = float(
            np.linalg.norm(residual) / max(np.linalg.norm(fit_Y[check]), np.finfo(float).tiny)
        )
        if self.condition_number_ > self.cond_warning or (exact and self.fit_residual_ > 1e-6):
            warnings.warn(
                f"the multiquadric RBF system is ill-conditioned: estimated condition number "
                f"{self.condition_number_:.3g} (epsilon={self.epsilon!r}, {n_c} centres), "
                f"relative residual of the fit {self.fit_residual_:.3g}. The weights may be "
                "inaccurate: increase epsilon, standardise the features, remove near-duplicate "
                "rows or set alpha > 0.",
                IllConditionedWarning,
                stacklevel=2,
            )
        return self

    def predict(self, X) -> np.ndarray:
        """Evaluate the network, in chunks under the memory budget.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Rows to predict.

        Returns
        -------
        ndarray of shape (n_samples,) or (n_samples, n_outputs)
            Predictions, 1-D when the training targets were.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        return self._predict_checked(X)

    def _predict_checked(self, X: np.ndarray) -> np.ndarray:
        """``predict`` without the input checks, for callers that made ``X`` themselves
        (the rollout, once per step)."""
        out = _evaluate(X, self.centers_, self.dual_coef_, float(self.epsilon), self.working_memory)
        return out.ravel() if self._y_1d else out
