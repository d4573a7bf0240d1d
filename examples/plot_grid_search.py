"""
Tune a forecaster with GridSearchCV
===================================

:class:`~skgranular.CollapseForecaster` is a scikit-learn estimator whose samples are
whole collapses (aspect ratios or trajectories), so ``GridSearchCV`` tunes the
regressor's epsilon and ridge and the framework's ``dx`` and ``dt`` as it is, with
folds that hold out whole trajectories, in parallel with ``n_jobs``.  Its score is
minus the RMSE of heights over the whole process (paper eq. 18).
"""

# %%
import warnings

import numpy as np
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

pipe = make_pipeline(
    EulerianStencilTransformer(dx=0.02, dt=0.01),
    StandardScaler(),
    MultiquadricRBFRegressor(n_centers=1500, random_state=0),
)
# failed rollouts of bad settings score -inf instead of stopping the search
forecaster = CollapseForecaster(pipe, solver_dx=0.01, on_failure="flag")
grid = {
    "pipeline__multiquadricrbfregressor__epsilon": [10.0, 100.0],
    "pipeline__multiquadricrbfregressor__alpha": [1e-4, 1e-2],
    "pipeline__eulerianstenciltransformer__dx": [0.02, 0.04],
    "pipeline__eulerianstenciltransformer__dt": [0.01],
}
aspect_ratios = [0.5, 0.75, 1.0, 1.25, 1.5]
search = GridSearchCV(forecaster, grid, cv=KFold(5), n_jobs=2)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", IllConditionedWarning)
    warnings.simplefilter("ignore", RolloutWarning)
    warnings.filterwarnings("ignore", "One or more of the test scores are non-finite")
    search.fit(aspect_ratios)

# %%
# Each fold trains on four columns and scores the fifth.
print("best parameters:", search.best_params_)
print(f"best mean RMSE/h0: {-search.best_score_:.4f}")
order = np.argsort(search.cv_results_["rank_test_score"])
for k in order:
    params = search.cv_results_["params"][k]
    short = {name.split("__")[-1]: value for name, value in params.items()}
    print(f"{-search.cv_results_['mean_test_score'][k]:8.4f}  {short}")
