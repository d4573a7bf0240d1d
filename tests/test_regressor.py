"""MultiquadricRBFRegressor against independent references."""

import pickle
import warnings

import numpy as np
import pytest
from scipy.interpolate import RBFInterpolator
from sklearn.base import clone
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    EulerianStencilTransformer,
    IllConditionedWarning,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    PoorFitWarning,
)


def kernel_matrix(a, b, eps):
    return np.sqrt(1.0 + eps * ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))


@pytest.fixture
def data(rng):
    X = rng.uniform(-1, 1, size=(300, 4))
    y = np.column_stack([np.sin(2 * X[:, 0]) + X[:, 1] ** 2, np.cos(X.sum(axis=1))])
    return X, y, rng.uniform(-1, 1, size=(50, 4))


@pytest.mark.parametrize("epsilon", [0.5, 3.0, 20.0])
@pytest.mark.parametrize("alpha", [0.0, 1e-3])
def test_agrees_with_scipy_rbfinterpolator(data, epsilon, alpha):
    """All rows as centres: scipy's multiquadric -sqrt(1 + (e r)^2) with e = sqrt(epsilon),
    no polynomial, smoothing = alpha, is the same interpolant (REFERENCE sec. 5)."""
    X, y, X_new = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        model = MultiquadricRBFRegressor(epsilon=epsilon, n_centers=len(X), alpha=alpha).fit(X, y)
    ref = RBFInterpolator(
        X, y, kernel="multiquadric", epsilon=np.sqrt(epsilon), degree=-1, smoothing=alpha
    )
    scale = np.abs(ref(X_new)).max()
    np.testing.assert_allclose(model.predict(X_new), ref(X_new), atol=1e-7 * scale)
    assert model.n_centers_ == len(X)
    assert model.solver_ == "cholesky"


def test_centres_are_distinct_training_rows_drawn_by_random_state(data):
    X, y, _ = data
    Xd = np.vstack([X, X[:40]])  # duplicated rows
    yd = np.vstack([y, y[:40]])
    model = MultiquadricRBFRegressor(epsilon=4.0, n_centers=100, random_state=0).fit(Xd, yd)
    centres = model.centers_
    assert centres.shape == (100, 4)
    assert np.unique(centres, axis=0).shape[0] == 100
    rows = {tuple(r) for r in Xd}
    assert all(tuple(c) in rows for c in centres)
    again = MultiquadricRBFRegressor(epsilon=4.0, n_centers=100, random_state=0).fit(Xd, yd)
    np.testing.assert_array_equal(again.centers_, centres)
    other = MultiquadricRBFRegressor(epsilon=4.0, n_centers=100, random_state=1).fit(Xd, yd)
    assert not np.array_equal(other.centers_, centres)
    # more centres than distinct rows: every distinct row, and the system is not singular
    every = MultiquadricRBFRegressor(epsilon=4.0, n_centers=10_000).fit(Xd, yd)
    assert every.n_centers_ == len(X)
    np.testing.assert_allclose(every.predict(Xd), yd, atol=1e-8)


def test_default_ridge_tames_near_duplicates_and_leaves_the_fit(data, rng):
    """alpha = 1e-8 bounds the conditioning that near-duplicate states cause."""
    X, y, X_new = data
    near = np.vstack([X, X + 1e-7])
    with warnings.catch_warnings():
        warnings.simplefilter("error", IllConditionedWarning)
        ridge = MultiquadricRBFRegressor(epsilon=3.0, n_centers=600).fit(near, np.vstack([y, y]))
    exact = MultiquadricRBFRegressor(epsilon=3.0, n_centers=300, alpha=0.0).fit(X, y)
    np.testing.assert_allclose(ridge.predict(X_new), exact.predict(X_new), atol=1e-4)


def test_weights_interpolate_the_centres_by_hand(data):
    """Eq. 17 with K = M: A w = h at the centres, A_jk = sqrt(1 + eps |a_j - a_k|^2)."""
    X, y, X_new = data
    model = MultiquadricRBFRegressor(epsilon=5.0, n_centers=80, alpha=0.0, random_state=3)
    model.fit(X, y)
    A = kernel_matrix(model.centers_, model.centers_, 5.0)
    w = np.linalg.solve(A, A @ model.dual_coef_)
    np.testing.assert_allclose(model.dual_coef_, w, rtol=1e-6, atol=1e-8)
    idx = [np.flatnonzero((X == c).all(axis=1))[0] for c in model.centers_]
    np.testing.assert_allclose(A @ model.dual_coef_, y[idx], atol=1e-9)
    np.testing.assert_allclose(
        model.predict(X_new), kernel_matrix(X_new, model.centers_, 5.0) @ model.dual_coef_
    )


def test_least_squares_on_more_rows_matches_lstsq(data):
    X, y, X_new = data
    model = MultiquadricRBFRegressor(epsilon=8.0, n_centers=40, n_fit_rows=300, random_state=0).fit(
        X, y
    )
    A = kernel_matrix(X, model.centers_, 8.0)
    w_ref = np.linalg.lstsq(A, y, rcond=None)[0]
    np.testing.assert_allclose(
        model.predict(X_new),
        kernel_matrix(X_new, model.centers_, 8.0) @ w_ref,
        rtol=1e-6,
        atol=1e-8,
    )
    assert model.solver_ == "normal-equations"


def test_multi_output_equals_separate_fits(data):
    X, y, X_new = data
    both = MultiquadricRBFRegressor(epsilon=3.0, n_centers=120, random_state=0).fit(X, y)
    for k in range(2):
        single = MultiquadricRBFRegressor(epsilon=3.0, n_centers=120, random_state=0)
        pred = single.fit(X, y[:, k]).predict(X_new)
        assert pred.shape == (50,)
        np.testing.assert_allclose(both.predict(X_new)[:, k], pred, rtol=1e-10, atol=1e-12)


def test_chunked_prediction_equals_one_chunk(data):
    """A tiny memory budget forces one row per chunk; the answer must not change."""
    X, y, X_new = data
    model = MultiquadricRBFRegressor(epsilon=3.0, n_centers=200, random_state=0).fit(X, y)
    tiny = clone(model).set_params(working_memory=1e-6).fit(X, y)
    np.testing.assert_array_equal(tiny.predict(X_new), model.predict(X_new))


def test_ill_conditioning_warns_with_the_condition_number(rng):
    """Flat kernels (small epsilon) make A ill-conditioned (REFERENCE sec. 5)."""
    X = rng.uniform(size=(200, 6))
    y = np.sin(X.sum(axis=1))
    with pytest.warns(IllConditionedWarning, match=r"condition number \d\.\d+e\+\d+"):
        model = MultiquadricRBFRegressor(epsilon=1e-4, n_centers=200, alpha=0.0).fit(X, y)
    exact = np.linalg.cond(kernel_matrix(X, X, 1e-4), 1)
    assert model.condition_number_ > 1e15
    assert exact / 100 < model.condition_number_ < exact * 100 or exact > 1e17
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        good = MultiquadricRBFRegressor(epsilon=10.0, n_centers=200, alpha=0.0).fit(X, y)
    exact = np.linalg.cond(kernel_matrix(X, X, 10.0), 1)
    assert exact / 10 < good.condition_number_ < exact * 10


def test_near_duplicate_rows_warn_and_round_off_copies_merge(rng):
    X = rng.uniform(size=(50, 3))
    y = X.sum(axis=1)
    with pytest.warns(IllConditionedWarning):
        MultiquadricRBFRegressor(epsilon=1.0, n_centers=100, alpha=0.0).fit(
            np.vstack([X, X + 1e-7]), np.concatenate([y, y])
        )
    # copies that differ by round-off only are one centre
    model = MultiquadricRBFRegressor(epsilon=1.0, n_centers=100).fit(
        np.vstack([X, X * (1 + 1e-15)]), np.concatenate([y, y])
    )
    assert model.n_centers_ == 50


@pytest.mark.parametrize("n_fit_rows", [None, 4])
def test_duplicate_rows_fit_the_mean_of_their_targets_in_any_order(n_fit_rows):
    """Replicas of one state with other targets are one centre whose target is their
    mean, not whichever replica came first: the order of the rows changed the model."""
    X = np.array([[0.0], [0.0], [1.0], [2.0]])
    y = np.array([0.0, 2.0, 1.0, 0.5])
    fits = []
    for order in ([0, 1, 2, 3], [1, 0, 2, 3], [3, 2, 1, 0]):
        model = MultiquadricRBFRegressor(
            epsilon=1.0, n_centers=3, n_fit_rows=n_fit_rows, alpha=0.0
        ).fit(X[order], y[order])
        fits.append(model.predict([[0.0], [1.0], [2.0]]))
    for fit in fits:
        np.testing.assert_allclose(fit, [1.0, 1.0, 0.5], atol=1e-9)
    # duplicates with equal targets keep them bit for bit
    same = MultiquadricRBFRegressor(epsilon=1.0, n_centers=3, alpha=0.0).fit(
        X, np.array([0.1, 0.1, 1.0, 0.5])
    )
    assert same.predict([[0.0]])[0] == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"epsilon": 0.0}, "epsilon == 0.0, must be > 0"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"n_centers": 0}, "n_centers == 0, must be >= 1"),
        ({"n_centers": 2.5}, "n_centers must be an instance of int"),
        ({"alpha": -1.0}, "alpha == -1.0, must be >= 0"),
        ({"center_selection": "greedy"}, "center_selection must be 'random' or 'kmeans'"),
    ],
)
def test_bad_parameters_are_named(data, params, match):
    X, y, _ = data
    with pytest.raises((ValueError, TypeError), match=match):
        MultiquadricRBFRegressor(**params).fit(X, y)


@pytest.mark.parametrize("stencil", [EulerianStencilTransformer, LagrangianStencilTransformer])
def test_pipeline_fits_clones_pickles_and_predicts_a_step(stencil, small_collapses):
    st = stencil(dx=0.02, dt=0.02)
    X, y, groups = st.collect(small_collapses)
    pipe = make_pipeline(
        stencil(dx=0.02, dt=0.02),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=100.0, n_centers=800, random_state=0),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        pipe.fit(X, y)
        twin = clone(pipe).fit(X, y)
    back = pickle.loads(pickle.dumps(pipe))
    np.testing.assert_array_equal(back.predict(X[:100]), pipe.predict(X[:100]))
    np.testing.assert_array_equal(twin.predict(X[:100]), pipe.predict(X[:100]))
    # the learned one-step map is far better than the trivial "nothing changes" map
    err = np.sqrt(np.mean((pipe.predict(X) - y) ** 2, axis=0))
    still = X[:, [1, 4]] if stencil is EulerianStencilTransformer else X[:, [4, 7]]
    base = np.sqrt(np.mean((still - y) ** 2, axis=0))
    assert np.all(err < 0.5 * base), (err, base)
    state = st.initial_state(0.5)
    nxt = st.step(state, pipe)
    assert nxt.t == pytest.approx(0.02)
    assert np.all(nxt.h >= 0)


def test_narrow_and_generic_kernels_agree(rng):
    """The one-pass kernel for <= 8 features and <= 2 outputs and the generic one."""
    from skgranular._rbf import evaluate as _evaluate

    centres = rng.normal(size=(300, 6))
    weights = rng.normal(size=(300, 3))
    points = rng.normal(size=(40, 6))
    generic = _evaluate(points, centres, weights, 2.0)  # 3 outputs: the generic kernel
    narrow = np.column_stack(
        [_evaluate(points, centres, weights[:, k : k + 2], 2.0)[:, 0] for k in range(3)]
    )
    np.testing.assert_allclose(narrow, generic, rtol=1e-12, atol=1e-12)
    ref = kernel_matrix(points, centres, 2.0) @ weights[:, :2]
    np.testing.assert_allclose(_evaluate(points, centres, weights[:, :2], 2.0), ref, rtol=1e-12)


@pytest.mark.parametrize("n_features", range(9, 17))
@pytest.mark.parametrize("n_outputs", [1, 2])
def test_wide_kernel_equals_numpy(rng, n_features, n_outputs):
    """The tiled kernel for 9 to 16 features (the stencils' 10, 12 and 14) and <= 2
    outputs against numpy, in one chunk, in chunks of 3 rows and on a single row;
    1003 centres fill no whole number of tiles, so the zero-weight padding counts."""
    from scipy.spatial.distance import cdist
    from skgranular._rbf import evaluate as _evaluate

    eps = 2.0
    centres = rng.normal(size=(1003, n_features))
    weights = rng.normal(size=(1003, n_outputs))
    points = rng.normal(size=(40, n_features))
    ref = np.sqrt(1.0 + eps * cdist(points, centres, "sqeuclidean")) @ weights
    # relative to each entry, and to the scale of the sum for an entry that cancels
    tol = {"rtol": 1e-12, "atol": 1e-12 * np.abs(ref).max()}
    np.testing.assert_allclose(_evaluate(points, centres, weights, eps), ref, **tol)
    row_mib = 8 * (1003 + 16 + n_outputs) / 2**20
    chunked = _evaluate(points, centres, weights, eps, working_memory=3.5 * row_mib)
    np.testing.assert_allclose(chunked, ref, **tol)
    np.testing.assert_allclose(_evaluate(points[:1], centres, weights, eps), ref[:1], **tol)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"alpha": float("inf")}, "alpha must be finite"),
        ({"cond_warning": float("nan")}, "cond_warning"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"fit_tolerance": 0.0}, "fit_tolerance == 0.0, must be > 0"),
    ],
)
def test_non_finite_or_out_of_range_parameters_are_refused(params, match, rng):
    X = rng.uniform(size=(20, 2))
    with pytest.raises(ValueError, match=match):
        MultiquadricRBFRegressor(**params).fit(X, X[:, 0])


def test_a_fit_that_misses_its_own_rows_warns(rng):
    """epsilon = 1e-12 makes every kernel entry one: with a ridge the network can only
    return a smoothed constant, and says so."""
    from skgranular import PoorFitWarning

    X = rng.uniform(size=(200, 3))
    y = np.sin(4 * X[:, 0])
    with pytest.warns(PoorFitWarning, match="misses its own fitting rows"):
        model = MultiquadricRBFRegressor(epsilon=1e-12, alpha=1e-4, random_state=0).fit(X, y)
    assert model.training_error_ > 0.1
    good = MultiquadricRBFRegressor(epsilon=4.0, alpha=1e-8, random_state=0).fit(X, y)
    assert good.training_error_ < 1e-6


@pytest.mark.parametrize("t_end", [float("inf"), float("nan"), -1.0])
def test_forecaster_refuses_a_non_finite_end_time_at_fit(t_end):
    from skgranular import CollapseForecaster

    with pytest.raises(ValueError, match="t_end"):
        CollapseForecaster(t_end=t_end).fit([1.0])


@pytest.mark.parametrize("scale", [1e154, 1e200, 1e300])
def test_fit_diagnostics_of_huge_targets_neither_overflow_nor_warn(scale):
    """The relative errors squared targets of 1e154 and more: training_error_ came out 0
    (1e154) or NaN (1e200), silencing PoorFitWarning, with numpy RuntimeWarnings."""
    X = np.random.default_rng(0).uniform(size=(50, 3))
    y = X.sum(axis=1)
    plain = MultiquadricRBFRegressor().fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = MultiquadricRBFRegressor().fit(X, y * scale)
    assert model.training_error_ == pytest.approx(plain.training_error_, rel=1e-6)
    assert 0 < model.fit_residual_ < 1e-10


def test_predict_refuses_rows_whose_prediction_overflows():
    """Finite rows far enough away overflow the squared distances: an error naming X and
    the row, not NaN predictions."""
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(50, 2))
    model = MultiquadricRBFRegressor(epsilon=1.0, n_centers=50).fit(X, X.sum(axis=1))
    far = np.array([[0.5, 0.5], [1e200, 0.0]])
    with pytest.raises(ValueError, match=r"X has 1 row\(s\) .*row 1, largest \|value\| 1e\+200"):
        model.predict(far)
    assert np.isfinite(model.predict(far[:1])).all()


def _clustered(rng, n=600):
    """Rows crowded near the origin with a sparse tail: random centres go to the crowd."""
    X = np.vstack([rng.normal(0, 0.05, size=(n - n // 10, 3)), rng.uniform(-2, 2, (n // 10, 3))])
    return X, np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], np.exp(-(X[:, 2] ** 2))])


@pytest.mark.parametrize("selection", ["kmeans", "farthest"])
@pytest.mark.parametrize("n_fit_rows", [None, 600])
def test_chosen_centres_fit_the_training_rows_at_least_as_well_as_random(
    rng, selection, n_fit_rows
):
    """Issue 22: at equal count, chosen centres reproduce the training rows (all of them,
    not only the fitting rows) at least as well as random ones."""
    X, y = _clustered(rng)

    def error(sel):
        model = MultiquadricRBFRegressor(
            epsilon=4.0, n_centers=30, n_fit_rows=n_fit_rows, alpha=1e-8,
            center_selection=sel, random_state=0,
        ).fit(X, y)  # fmt: skip
        return np.linalg.norm(model.predict(X) - y) / np.linalg.norm(y), model

    random_error, _ = error("random")
    chosen_error, model = error(selection)
    assert chosen_error <= random_error
    assert model.n_centers_ <= 30
    if n_fit_rows is None or selection == "farthest":  # the centres are training rows
        rows = {tuple(r) for r in X}
        assert all(tuple(c) in rows for c in model.centers_)
        assert model.solver_ == ("cholesky" if n_fit_rows is None else "normal-equations")


@pytest.mark.parametrize("selection", ["kmeans", "farthest"])
def test_chosen_centres_follow_random_state(rng, selection):
    X, y = _clustered(rng, 400)

    def fit(seed):
        return MultiquadricRBFRegressor(
            epsilon=4.0, n_centers=30, n_fit_rows=300, center_selection=selection,
            random_state=seed,
        ).fit(X, y)  # fmt: skip

    a, b, c = fit(0), fit(0), fit(1)
    np.testing.assert_array_equal(a.centers_, b.centers_)
    np.testing.assert_array_equal(a.dual_coef_, b.dual_coef_)
    assert not np.array_equal(a.centers_, c.centers_)


def test_farthest_points_cover_the_rows_greedily(rng):
    from skgranular.learning._rbf import farthest_points

    X = rng.uniform(size=(200, 2))
    chosen = farthest_points(X, 10, 5)
    assert chosen[0] == 5 and np.unique(chosen).size == 10
    for k in range(1, 10):  # each the farthest from those before it
        d = np.min(((X[:, None] - X[chosen[:k]][None]) ** 2).sum(-1), axis=1)
        assert d[chosen[k]] == pytest.approx(d.max())


@pytest.mark.parametrize(
    "params",
    [
        {"center_selection": "kmeans"},
        {"center_selection": "kmeans", "n_fit_rows": 80},
        {"center_selection": "farthest", "n_fit_rows": 80},
    ],
)
def test_chosen_centres_pass_the_sklearn_checks(params):
    """tests/test_common.py checks the default; these select among the rows (n_centers
    below the checks' row counts)."""
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PoorFitWarning)
        check_estimator(MultiquadricRBFRegressor(n_centers=40, **params))
