"""A search whose candidates all fail says so, and picks the least-failed one."""

import warnings

import numpy as np
import pytest
from skgranular.forecaster import rbf_pipeline
from skgranular.search import FailedSearchWarning, failed_folds, refit_working
from sklearn.model_selection import GridSearchCV

from skgranular import CollapseForecaster
from skgranular.metrics import search_scorer

# train on the outer columns, score on each inner one: two folds of interpolation
FOLDS = [([0, 3], [1]), ([0, 3], [2])]


def forecaster():
    return CollapseForecaster(rbf_pipeline("eulerian", 0.04, 0.01, 100, 800, 1e-4), solver_dx=0.01)


def search(grid, **kwargs):
    gs = GridSearchCV(forecaster(), grid, cv=FOLDS, refit=refit_working, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gs.fit([0.5, 0.8, 1.2, 1.5])
    return gs, [w for w in caught if issubclass(w.category, FailedSearchWarning)]


def test_a_working_candidate_is_chosen_without_a_word():
    # a mass tolerance of 1e-12 fails every non-conservative rollout at its first step
    gs, said = search({"mass_tolerance": [1e-12, 0.2]})
    assert gs.best_index_ == 1 and said == []
    assert failed_folds(gs.cv_results_).tolist() == [2, 0]
    assert gs.best_estimator_.mass_tolerance == 0.2


def test_every_candidate_failing_is_said_and_the_least_failed_wins():
    gs, said = search({"mass_tolerance": [1e-12, 1e-13]})
    assert len(said) == 1 and "every one of the 2 candidates" in str(said[0].message)
    assert np.all(failed_folds(gs.cv_results_) == 2)
    assert gs.best_index_ == 0  # a tie in failures: the better mean score (here equal), first


def test_the_failed_rollouts_column_of_search_scorer_is_read():
    gs, said = search({"mass_tolerance": [1e-12, 0.2]}, scoring=search_scorer)
    assert failed_folds(gs.cv_results_).tolist() == [2, 0] and gs.best_index_ == 1
    assert said == []


def test_a_results_table_without_scores_is_refused():
    with pytest.raises(ValueError, match="one score to rank by"):
        refit_working({"mean_test_a": np.zeros(2), "mean_test_b": np.zeros(2)})


def test_fewest_failed_folds_beats_a_better_mean_and_the_boundary_counts():
    # candidate 0 fails in two folds of four columns (charged 1000 / 4 each), candidate 1
    # in one fold of one column: 0 has the better mean, 1 the fewer failed folds
    results = {
        "mean_test_score": np.array([-500.02 / 3, -1000.02 / 3]),
        "split0_test_score": np.array([-250.0, -1000.0]),
        "split1_test_score": np.array([-250.01, -0.01]),
        "split2_test_score": np.array([-0.01, -0.01]),
    }
    with pytest.warns(FailedSearchWarning, match="fewest folds \\(1\\)"):
        assert refit_working(results) == 1
    # a fold score of exactly FAILED_FOLD_SCORE, or NaN, is a failed fold
    from skgranular.search import FAILED_FOLD_SCORE

    edge = {"mean_test_score": np.array([-1.0, -1.0]),
            "split0_test_score": np.array([FAILED_FOLD_SCORE, np.nan]),
            "split1_test_score": np.array([FAILED_FOLD_SCORE + 1e-9, -0.1])}  # fmt: skip
    assert failed_folds(edge).tolist() == [1, 1]
