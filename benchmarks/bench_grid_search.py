"""Benchmark: the gallery's grid search with chosen centres beside random ones (issue 22).

Target: ``examples/plot_grid_search.py`` runs in at most half the time of its earlier
form.  Both searches are timed in turns in this run (``--repeats`` rounds, medians):

- ``random 1500``: the earlier example, 1500 random centres, epsilon in {10, 100} and
  alpha in {1e-4, 1e-2};
- ``farthest 300``: the example now, 300 centres chosen by farthest-point sampling,
  epsilon in {1, 10} and alpha in {1e-6, 1e-4}.

Each is ``GridSearchCV`` over those and dx in {0.02, 0.04} (8 candidates) with 5 folds of
the columns A = 0.5 .. 1.5 and ``n_jobs=2``; printed with the best candidate's mean
RMSE/h0 over the held-out folds and the candidates whose rollouts all ran.

    python benchmarks/bench_grid_search.py [--repeats 2]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np
from _common import report_target
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import CollapseForecaster, ConservativeStencilTransformer, MultiquadricRBFRegressor
from skgranular.forecasting.search import refit_working
from skgranular.metrics import search_scorer

SEARCHES = {
    "random 1500": (1500, "random", [10.0, 100.0], [1e-4, 1e-2]),
    "farthest 300": (300, "farthest", [1.0, 10.0], [1e-6, 1e-4]),
}
COLUMNS = [0.5, 0.75, 1.0, 1.25, 1.5]


def search(name: str):
    """The fitted search of ``name`` and its seconds."""
    n_centers, selection, epsilons, alphas = SEARCHES[name]
    pipe = make_pipeline(
        ConservativeStencilTransformer(dx=0.02, dt=0.01, radius=2),
        StandardScaler(),
        MultiquadricRBFRegressor(n_centers=n_centers, center_selection=selection, random_state=0),
    )
    grid = {
        "pipeline__multiquadricrbfregressor__epsilon": epsilons,
        "pipeline__multiquadricrbfregressor__alpha": alphas,
        "pipeline__conservativestenciltransformer__dx": [0.02, 0.04],
        "pipeline__conservativestenciltransformer__dt": [0.01],
    }
    forecaster = CollapseForecaster(pipe, solver_dx=0.01)
    gs = GridSearchCV(
        forecaster, grid, cv=KFold(5), n_jobs=2, scoring=search_scorer, refit=refit_working
    )
    start = time.perf_counter()
    gs.fit(COLUMNS)
    return gs, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    times = {name: [] for name in SEARCHES}
    found = {}
    for _ in range(args.repeats):
        for name in SEARCHES:
            found[name], seconds = search(name)
            times[name].append(seconds)
    for name, gs in found.items():
        r = gs.cv_results_
        ok = int(np.sum(r["mean_test_failed_rollouts"] == 0))
        print(
            f"{name:14s} median {statistics.median(times[name]):6.1f} s  best RMSE/h0 "
            f"{-r['mean_test_rmse'][gs.best_index_]:.4f}  all rolled out: {ok} of "
            f"{len(r['params'])}  {gs.best_params_}"
        )
    ratio = statistics.median(times["farthest 300"]) / statistics.median(times["random 1500"])
    print(f"farthest 300 / random 1500: {ratio:.2f}")
    report_target("the gallery's search in at most half its earlier time", ratio <= 0.5)


if __name__ == "__main__":
    main()
