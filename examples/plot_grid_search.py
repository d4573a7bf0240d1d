"""
Tune a forecaster with GridSearchCV
===================================

:class:`~skgranular.CollapseForecaster` is a scikit-learn estimator whose samples are
whole collapses (aspect ratios or trajectories), so ``GridSearchCV`` tunes the
regressor's epsilon and ridge and the framework's ``dx`` and ``dt`` as it is, with
folds that hold out whole trajectories, in parallel with ``n_jobs``.  Its score is
minus the RMSE of heights over the whole process (paper eq. 18); a candidate whose
rollout fails is charged a finite penalty, so it ranks last and the table stays
numbers.
"""

# %%
import numpy as np
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    ConservativeStencilTransformer,
    MultiquadricRBFRegressor,
)
from skgranular.forecasting.search import refit_working
from skgranular.metrics import search_scorer

# the conservative framework keeps mass exactly, so far more candidates roll out
# than with the paper's Eulerian stencils (see the ablation in the docs); 300 centres
# chosen by farthest-point sampling fit and roll out faster than 1500 random ones and
# forecast better (measured in the same run on the development machine: the search in
# 18 s against 40 s, the best candidate's RMSE/h0 0.0067 against 0.018)
pipe = make_pipeline(
    ConservativeStencilTransformer(dx=0.02, dt=0.01, radius=2),
    StandardScaler(),
    MultiquadricRBFRegressor(n_centers=300, center_selection="farthest", random_state=0),
)
forecaster = CollapseForecaster(pipe, solver_dx=0.01)
grid = {
    "pipeline__multiquadricrbfregressor__epsilon": [1.0, 10.0],
    "pipeline__multiquadricrbfregressor__alpha": [1e-6, 1e-4],
    "pipeline__conservativestenciltransformer__dx": [0.02, 0.04],
    "pipeline__conservativestenciltransformer__dt": [0.01],
}
aspect_ratios = [0.5, 0.75, 1.0, 1.25, 1.5]
# search_scorer adds a column that counts failed rollouts, which the workers of
# n_jobs=2 could not report as warnings; a failed rollout ranks its candidate last, and
# refit_working refits the best candidate that never failed (or warns, if none did)
search = GridSearchCV(
    forecaster, grid, cv=KFold(5), n_jobs=2, scoring=search_scorer, refit=refit_working
)
search.fit(aspect_ratios)

# %%
# Each fold trains on four columns and scores the fifth.
results = search.cv_results_
print("best parameters:", search.best_params_)
print(f"best mean RMSE/h0: {-results['mean_test_rmse'][search.best_index_]:.4f}")
n_ok = int(np.sum(results["mean_test_failed_rollouts"] == 0))
print(f"candidates whose rollouts all ran: {n_ok} of {len(results['params'])}")
for k in np.argsort(results["rank_test_rmse"]):
    short = {name.split("__")[-1]: value for name, value in results["params"][k].items()}
    failed = results["mean_test_failed_rollouts"][k] * 5
    print(f"{-results['mean_test_rmse'][k]:8.4f}  failed rollouts: {failed:.0f}  {short}")
