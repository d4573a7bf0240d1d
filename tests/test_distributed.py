"""Scale out and determinism: the same random_state gives bit-identical models and
forecasts whatever n_jobs and joblib backend, a Dask cluster included."""

import warnings

import joblib
import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    EulerianStencilTransformer,
    IllConditionedWarning,
    MultiquadricRBFRegressor,
    RolloutWarning,
)

pytestmark = pytest.mark.filterwarnings(
    "ignore::skgranular.IllConditionedWarning", "ignore::skgranular.RolloutWarning"
)


def forecaster(memory, n_jobs=None):
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=30.0, n_centers=600, alpha=1e-4, random_state=7),
    )
    return CollapseForecaster(pipe, solver_dx=0.02, memory=memory, n_jobs=n_jobs, on_failure="flag")


GRID = {
    "pipeline__multiquadricrbfregressor__epsilon": [10.0, 30.0],
    "pipeline__eulerianstenciltransformer__dt": [0.02, 0.04],
}
CONFIGS = [0.5, 0.8, 1.1, 1.4]


def search(memory, **kwargs):
    gs = GridSearchCV(forecaster(memory), GRID, cv=KFold(2), error_score="raise", **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        warnings.simplefilter("ignore", RolloutWarning)
        warnings.filterwarnings("ignore", "One or more of the test scores are non-finite")
        gs.fit(CONFIGS)
    return gs


def test_same_random_state_same_bits_whatever_n_jobs(tmp_path):
    a = forecaster(tmp_path, n_jobs=1).fit([0.5, 1.5])
    b = forecaster(tmp_path, n_jobs=2).fit([0.5, 1.5])
    ra, rb = a.pipeline_[-1], b.pipeline_[-1]
    np.testing.assert_array_equal(ra.centers_, rb.centers_)
    np.testing.assert_array_equal(ra.dual_coef_, rb.dual_coef_)
    fa, fb = a.predict([0.7, 1.2]), b.predict([0.7, 1.2])
    for x, y in zip(fa, fb, strict=True):
        np.testing.assert_array_equal(x.h, y.h)
        np.testing.assert_array_equal(x.u, y.u)


def test_grid_search_on_a_dask_cluster_matches_one_process(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    reference = search(tmp_path, n_jobs=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster), joblib.parallel_config(backend="dask"):
            on_dask = search(tmp_path, n_jobs=-1)
    for key in ["mean_test_score", "split0_test_score", "split1_test_score"]:
        np.testing.assert_array_equal(on_dask.cv_results_[key], reference.cv_results_[key])
    assert on_dask.best_params_ == reference.best_params_
    # the scores are real RMSEs, not all failures
    assert np.isfinite(reference.cv_results_["mean_test_score"]).any()
