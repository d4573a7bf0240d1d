"""A search whose candidates all fail says so, and picks the least-failed one."""

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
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


@pytest.mark.parametrize(
    ("given", "error", "match"),
    [
        (None, TypeError, r"^cv_results must be a search's cv_results_ .*got None \(NoneType\)\.$"),
        ([], TypeError, r"got \[\] \(list\)"),
        ("mean_test_score", TypeError, r"got 'mean_test_score' \(str\)"),
        (GridSearchCV(forecaster(), {}), TypeError, "pass the search's cv_results_, not the"),
        ({}, ValueError, r"^cv_results must hold a search's results, got an empty dict \{\}\.$"),
        ({"params": [{}]}, ValueError, r"holds no mean_test_<metric> column \(it holds 'params'\)"),
        ({"mean_test_score": np.array([])}, ValueError, "no per-fold scores split<k>_test_score"),
        ({"mean_test_score": np.array([-1.0]), "split0_test_score": np.array([])}, ValueError,
         r"cv_results\['split0_test_score'\] must hold one number per candidate, got an array"),
        ({"mean_test_score": "ab", "split0_test_score": "ab"}, ValueError,
         r"cv_results\['split0_test_score'\] must hold one number per candidate, got 'ab'"),
        ({"mean_test_score": np.zeros(2), "split0_test_score": np.zeros((1, 2))}, ValueError,
         "shape 1x2"),
    ],
)  # fmt: skip
def test_refit_working_names_an_input_that_is_no_search_result(given, error, match):
    with pytest.raises(error, match=match) as e:
        refit_working(given)
    assert "\n" not in str(e.value)


def results_of(n_candidates, n_folds, rng):
    scores = -rng.uniform(0.001, 0.1, (n_folds, n_candidates))
    results = {f"split{k}_test_score": scores[k] for k in range(n_folds)}
    results["mean_test_score"] = scores.mean(axis=0)
    results["params"] = [{"c": c} for c in range(n_candidates)]
    return results


@given(
    n_candidates=st.integers(1, 6),
    n_folds=st.integers(1, 4),
    seed=st.integers(0, 2**16),
    data=st.data(),
)
def test_refit_working_refuses_columns_that_disagree_and_names_the_column(
    n_candidates, n_folds, seed, data
):
    results = results_of(n_candidates, n_folds, np.random.default_rng(seed))
    assert refit_working(results) == int(np.argmax(results["mean_test_score"]))
    key = data.draw(st.sampled_from(sorted(results)))
    longer = data.draw(st.booleans())
    column = list(results[key])
    results[key] = column + column[:1] if longer or n_candidates == 1 else column[:-1]
    if key == "params" or n_folds > 1 or key.startswith("mean"):
        with pytest.raises(ValueError, match="the columns of one search's results disagree") as e:
            refit_working(results)
        assert repr(key) in str(e.value)
    else:  # the only fold's column sets the count, and the mean disagrees with it
        with pytest.raises(ValueError, match=r"'mean_test_score'\] holds"):
            refit_working(results)
