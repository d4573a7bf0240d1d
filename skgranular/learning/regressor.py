"""Multiquadric radial-basis-function regression (paper eqs. 12-17).

The one-step map is approximated by ``f(a) = sum_k w_k sqrt(1 + epsilon ||a - a_k||^2)``
over centres ``a_k``, a random subset of the training rows or points chosen to cover
them (k-means, farthest-point sampling).  The maths lives in the
private module ``skgranular.learning._rbf`` (compiled kernels, the factorisations);
:class:`MultiquadricRBFRegressor` is a thin interface over it.
"""

from __future__ import annotations

import os

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.metrics import pairwise_distances_argmin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

from skgranular._validation import check_choice, check_real
from skgranular.exceptions import IllConditionedWarning, PoorFitWarning, warn
from skgranular.learning._rbf import (
    PreparedKernel,
    distinct_groups,
    evaluate,
    farthest_points,
    merge_duplicate_targets,
    solve_least_squares,
    solve_square,
)

__all__ = ["IllConditionedWarning", "MultiquadricRBFRegressor", "PoorFitWarning"]

#: The values of ``MultiquadricRBFRegressor(center_selection=...)``.
CENTER_SELECTIONS = ("random", "kmeans", "farthest")


def _relative_norm(a: np.ndarray, b: np.ndarray) -> float:
    """``||a|| / ||b||`` without overflow in the norms: targets of 1e200 squared are
    infinite, which gave NaN (or 0 from 1e154) and a numpy RuntimeWarning."""
    scale_a, scale_b = float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0))
    if scale_a == 0.0:
        return 0.0
    scale_b = max(scale_b, np.finfo(float).tiny)
    ratio = np.linalg.norm(a / scale_a) / max(np.linalg.norm(b / scale_b), 1.0)
    with np.errstate(over="ignore"):
        return float(scale_a / scale_b * ratio)


class MultiquadricRBFRegressor(RegressorMixin, BaseEstimator):
    """Multiquadric radial-basis-function network (Yang & Hambleton, eqs. 12-17).

    ``f(a) = sum_k w_k sqrt(1 + epsilon ||a - a_k||^2)``: a positive kernel, with
    ``epsilon`` multiplying the *squared* distance as in the paper.  The centres
    ``a_k`` are ``n_centers`` distinct training rows drawn at random (rows equal up
    to 1e-9 of each feature's range count as one, with the mean of their targets), or
    chosen to cover the rows (``center_selection``); the weights solve the square
    system on the centres (the paper's choice) or, with ``n_fit_rows``, a least-squares
    fit on more rows than centres.  All outputs share one factorisation.

    Parameters
    ----------
    epsilon : float, default=1.0
        Shape parameter; the kernel is ``sqrt(1 + epsilon r^2)``.  The same
        interpolant as scipy's ``RBFInterpolator(kernel="multiquadric",
        epsilon=sqrt(epsilon), degree=-1)``, whose kernel is ``-sqrt(1 + (e r)^2)``.
    n_centers : int, default=1000
        Number of centres chosen from the distinct training rows; all of them
        when there are fewer.
    n_fit_rows : int or None, default=None
        ``None`` solves the square system on the centres.  An integer fits the
        weights by least squares on that many distinct rows (the centres and
        others drawn at random; all rows if fewer), at least ``n_centers``.
    center_selection : {"random", "kmeans", "farthest"}, default="random"
        How the centres are chosen among the distinct training rows.

        - ``"random"``: drawn at random (the paper's).
        - ``"kmeans"``: the cluster centres of :class:`~sklearn.cluster.MiniBatchKMeans`
          with ``n_centers`` clusters.  A least-squares fit (``n_fit_rows`` set) uses
          the cluster centres themselves, which are not training rows, and fits on
          ``n_fit_rows`` distinct rows drawn at random; the square system interpolates
          at its centres, so there each cluster centre is replaced by its nearest
          distinct row (two that share one count once: ``n_centers_`` may be smaller).
        - ``"farthest"``: greedy farthest-point (max-min distance) sampling from a
          random row: each next centre is the row farthest from those chosen.  The
          centres are rows, so both systems use them as they are; a least-squares fit
          adds rows drawn at random up to ``n_fit_rows``.

        With ``n_centers`` at least the number of distinct rows, every row is a centre
        whatever the selection.  The features should be on comparable scales (a
        :class:`~sklearn.preprocessing.StandardScaler` first), as the distances decide.
    alpha : float, default=1e-8
        Ridge term.  Square system: ``(A - alpha I) w = y``, the same as scipy's
        ``smoothing`` (it adds ``alpha`` to the diagonal of scipy's kernel matrix
        ``-A``).  Least squares: ``(A^T A + alpha I) w = A^T y``.  ``alpha=0`` is
        the paper's exact interpolation; the small default bounds the condition
        number near ``||A|| / alpha`` when collected rows hold near-duplicate
        states (resting material, say) and leaves well-posed fits unchanged to
        about ``alpha``.
    fit_tolerance : float, default=0.1
        Warn with a :class:`PoorFitWarning` when the network's relative error on its
        own fitting rows, ``training_error_``, exceeds this: a ridge ``alpha`` too
        large for the kernel's scale (a tiny ``epsilon`` makes every kernel entry
        nearly one) smooths the data away.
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
        Draws the centres (the k-means initialisation and batches, the first
        farthest point) and the extra fitting rows.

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
    training_error_ : float
        Relative error ``||f(a_k) - y_k|| / ||y_k||`` of the fitted network on up to
        1000 of its fitting rows (the ridge included).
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
        center_selection: str = "random",
        alpha: float = 1e-8,
        fit_tolerance: float = 0.1,
        cond_warning: float = 1e15,
        working_memory: float | None = None,
        n_threads: int | None = None,
        random_state: int | np.random.RandomState | None = None,
    ) -> None:
        self.epsilon = epsilon
        self.n_centers = n_centers
        self.n_fit_rows = n_fit_rows
        self.center_selection = center_selection
        self.alpha = alpha
        self.fit_tolerance = fit_tolerance
        self.cond_warning = cond_warning
        self.working_memory = working_memory
        self.n_threads = n_threads
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def _check_params(self) -> None:
        check_real(self.epsilon, "epsilon")
        check_real(self.n_centers, "n_centers", min_val=1, include_min=True, integral=True)
        if self.n_fit_rows is not None:
            check_real(self.n_fit_rows, "n_fit_rows", min_val=1, include_min=True, integral=True)
            # fewer would fit on the centres alone (random, farthest) or leave the weights
            # underdetermined (k-means): not the least squares asked for
            if self.n_fit_rows < self.n_centers:
                raise ValueError(
                    f"n_fit_rows={self.n_fit_rows!r} is below n_centers={self.n_centers!r}: a "
                    "least-squares fit needs at least as many rows as centres; raise "
                    "n_fit_rows, or give None for the square system."
                )
        check_choice("center_selection", self.center_selection, CENTER_SELECTIONS)
        check_real(self.alpha, "alpha", include_min=True)
        check_real(self.fit_tolerance, "fit_tolerance")
        check_real(self.cond_warning, "cond_warning", min_val=1, include_min=True)
        if self.n_threads is not None:
            check_real(self.n_threads, "n_threads", min_val=1, include_min=True, integral=True)
        if self.working_memory is not None:
            check_real(self.working_memory, "working_memory")

    def _select(self, rows, n_c, order, square, rng):
        """Centres among the distinct ``rows``: ``(positions, None)`` for centres that are
        rows, ``(None, points)`` for k-means centres of a least-squares fit."""
        if self.center_selection == "random" or n_c == rows.shape[0]:
            return order[:n_c], None
        if self.center_selection == "farthest":
            return farthest_points(rows, n_c, order[0]), None
        from sklearn.cluster import MiniBatchKMeans  # on first use: it imports much of sklearn

        batch = min(rows.shape[0], 4096)
        kmeans = MiniBatchKMeans(
            n_clusters=n_c,
            n_init=1,
            batch_size=batch,
            init_size=min(rows.shape[0], max(3 * n_c, 3 * batch)),
            random_state=rng.randint(np.iinfo(np.int32).max),
        ).fit(rows)
        if not square:
            return None, kmeans.cluster_centers_
        # the square system interpolates rows: each centre snaps to its nearest row
        nearest = pairwise_distances_argmin(kmeans.cluster_centers_, rows)
        return np.unique(nearest), None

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
        first, group = distinct_groups(X)
        Y = merge_duplicate_targets(Y, first, group)
        n_c = min(self.n_centers, first.size)
        order = rng.permutation(first.size)
        square = self.n_fit_rows is None
        # positions in ``first`` of the centres, None for k-means centres of least squares
        picked, centres = self._select(X[first], n_c, order, square, rng)
        if picked is not None:
            centre_idx = first[np.sort(picked)]
            centres = X[centre_idx]
            n_c = centre_idx.size
        self.centers_ = centres
        self.n_centers_ = int(n_c)
        eps = float(self.epsilon)
        # LAPACK's blocked factorisation rounds differently with a different number of
        # threads; a fixed count makes the weights the same bits whatever joblib or Dask
        # limited this process to
        blas_threads = self.n_threads if self.n_threads is not None else (os.cpu_count() or 1)
        with np.errstate(all="ignore"), threadpool_limits(limits=blas_threads, user_api="blas"):
            if square:
                weights, method, cond = solve_square(centres, Y[centre_idx], eps, float(self.alpha))
                fit_X, fit_Y = centres, Y[centre_idx]
            else:
                if picked is None:  # k-means centres: the fitting rows are drawn at random
                    fit_idx = first[np.sort(order[: min(self.n_fit_rows, first.size)])]
                else:  # the centres, then other rows drawn at random
                    rest = order[~np.isin(order, picked)]
                    n_rows = min(max(self.n_fit_rows, n_c), first.size)
                    fit_idx = np.concatenate((centre_idx, first[np.sort(rest[: n_rows - n_c])]))
                fit_X, fit_Y = X[fit_idx], Y[fit_idx]
                weights, method, cond = solve_least_squares(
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
        residual = evaluate(fit_X[check], centres, weights, eps, self.working_memory)
        residual -= fit_Y[check]
        self.training_error_ = _relative_norm(residual, fit_Y[check])
        exact = method != "normal-equations"
        if exact:
            residual -= float(self.alpha) * weights[check]  # the system is (A - alpha I) w = y
        self.fit_residual_ = _relative_norm(residual, fit_Y[check])
        if self.condition_number_ > self.cond_warning or (exact and self.fit_residual_ > 1e-6):
            warn(
                f"the multiquadric RBF system is ill-conditioned: estimated condition number "
                f"{self.condition_number_:.3g} (epsilon={self.epsilon!r}, {n_c} centres), "
                f"relative residual of the fit {self.fit_residual_:.3g}. The weights may be "
                "inaccurate: increase epsilon, standardise the features, remove near-duplicate "
                "rows or set alpha > 0.",
                IllConditionedWarning,
            )
        if self.training_error_ > self.fit_tolerance:
            warn(
                f"the RBF network misses its own fitting rows by {self.training_error_:.3g} "
                f"(relative), beyond fit_tolerance={self.fit_tolerance!r} (epsilon="
                f"{self.epsilon!r}, alpha={self.alpha!r}): the ridge smooths the data away; "
                "lower alpha or raise epsilon.",
                PoorFitWarning,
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

        Raises
        ------
        ValueError
            For rows so far from the centres (around 1e154 and beyond) that their
            squared distances overflow and the prediction is not finite.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self._predict_checked(X)
        if not np.isfinite(out).all():
            # finite rows so far from the centres that their squared distances overflow
            bad = np.flatnonzero(~np.isfinite(out.reshape(X.shape[0], -1)).all(axis=1))
            raise ValueError(
                f"X has {bad.size} row(s) whose prediction is not finite (first: row "
                f"{bad[0]}, largest |value| {float(np.abs(X[bad[0]]).max()):.3g}): their "
                "squared distances to the centres overflow; such rows lie far outside "
                "the training data."
            )
        return out

    def _predict_checked(self, X: np.ndarray) -> np.ndarray:
        """``predict`` without the input checks, for callers that made ``X`` themselves."""
        out = evaluate(X, self.centers_, self.dual_coef_, float(self.epsilon), self.working_memory)
        return out.ravel() if self._y_1d else out

    def _prepared(self):
        """:meth:`_predict_checked` with the centres laid out once, for a caller that
        predicts many times from the same fitted model (the rollout, once per step);
        the same numbers."""
        kernel = PreparedKernel(self.centers_, self.dual_coef_, float(self.epsilon))
        working_memory, flat = self.working_memory, self._y_1d

        def predict(X: np.ndarray) -> np.ndarray:
            out = kernel(X, working_memory)
            return out.ravel() if flat else out

        return predict
