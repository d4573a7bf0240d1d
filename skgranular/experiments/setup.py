"""What the experiments share: the configurations run, the split of the columns, the
pipelines, and the choice of epsilon and alpha on the validation columns."""

from __future__ import annotations

import os
import warnings
from contextlib import contextmanager
from typing import TYPE_CHECKING

import numpy as np
from sklearn.model_selection import GridSearchCV, PredefinedSplit
from sklearn.pipeline import Pipeline

from skgranular._progress import Progress
from skgranular.exceptions import IllConditionedWarning, RolloutWarning
from skgranular.experiments.settings import ExperimentSettings
from skgranular.forecasting.forecaster import CollapseForecaster, rbf_pipeline
from skgranular.metrics import (
    search_scorer,
)

if TYPE_CHECKING:
    from joblib import Memory

#: The frameworks of the paper, run first by :func:`reproduce`.
PAPER_FRAMEWORKS = ("eulerian", "lagrangian")

#: Configurations beyond the paper, by name: ``(registered framework, its parameters)``
#: or ``(framework, its parameters, the regressor's)``.  ``"conservative r3"`` is the best
#: of the ablation in docs/reproduction.rst: the conservative framework correcting a
#: Rusanov flux with a stencil of radius 3, with the run's random centres.  ``"default"``
#: is ``CollapseForecaster()``'s configuration: the same framework with 1000 centres
#: chosen by farthest-point sampling (the run's grid, epsilon and alpha searched alike).
BEYOND_PAPER = {
    "conservative r3": ("conservative", {"radius": 3, "flux_baseline": "rusanov"}),
    "default": (
        "conservative",
        {"radius": 3, "flux_baseline": "rusanov"},
        {"n_centers": 1000, "center_selection": "farthest"},
    ),
}


def beyond_paper(name: str) -> tuple[str, dict, dict]:
    """``(framework, framework parameters, regressor parameters)`` of a registered
    framework (no parameters) or of a :data:`BEYOND_PAPER` configuration."""
    framework, params, *regressor = BEYOND_PAPER.get(name, (name, {}))
    return framework, dict(params), dict(regressor[0]) if regressor else {}


#: What :func:`reproduce` runs unless told otherwise: the paper's frameworks, then the
#: best configuration beside them.
REPRODUCED = (*PAPER_FRAMEWORKS, *BEYOND_PAPER)


def experiment_pipeline(
    name: str,
    dx: float,
    dt: float,
    epsilon: float | None = None,
    n_centers: int | None = None,
    alpha: float | None = None,
) -> Pipeline:
    """The pipeline of a registered framework or of a :data:`BEYOND_PAPER` configuration:
    :func:`~skgranular.forecasting.forecaster.rbf_pipeline` with the configuration's framework
    parameters, and its defaults where epsilon, n_centers or alpha are None.

    Parameters
    ----------
    name : str
        A registered framework or a :data:`BEYOND_PAPER` configuration.
    dx, dt : float
        The framework's spacing and time step.
    epsilon : float, optional
        The regressor's shape parameter; :func:`rbf_pipeline`'s default if None.
    n_centers : int, optional
        The regressor's number of centres; :func:`rbf_pipeline`'s default if None.
    alpha : float, optional
        The regressor's ridge term; :func:`rbf_pipeline`'s default if None.

    Returns
    -------
    Pipeline
        Unfitted.  A configuration that fixes regressor parameters of its own (the
        ``"default"`` one: 1000 centres chosen by farthest-point sampling) keeps them,
        whatever is given.

    Raises
    ------
    ValueError
        For an unknown ``name``.

    Examples
    --------
    >>> from skgranular.experiments import experiment_pipeline
    >>> experiment_pipeline("conservative r3", 0.02, 0.01)[0].radius
    3
    >>> experiment_pipeline("default", 0.02, 0.01, n_centers=1500)[-1].n_centers
    1000
    """
    framework, params, regressor = beyond_paper(name)
    given = {"epsilon": epsilon, "n_centers": n_centers, "alpha": alpha}
    given = {k: v for k, v in given.items() if v is not None}
    pipe = rbf_pipeline(framework, dx, dt, framework_params=params, **given)
    pipe[-1].set_params(**regressor)  # the configuration's own centres, whatever the run's
    return pipe


#: The split of the columns by aspect ratio, shared by the experiments and the benchmarks:
#: learn from TRAIN, choose epsilon and alpha on VALIDATE, forecast TEST; the sensitivity
#: study (A = 2) learns from SENSITIVITY_TRAIN.
TRAIN = [0.5, 1.5]
VALIDATE = [0.625, 1.125]
TEST = [0.75, 1.0, 1.25]
SENSITIVITY_TRAIN = [1.5, 2.5]


def _forecaster(pipe, settings: ExperimentSettings, memory, **kwargs) -> CollapseForecaster:
    # the experiments measure every forecast's error against the solver and report it,
    # so the warning that a forecast left its training data would only repeat that
    return CollapseForecaster(
        pipe,
        solver_dx=settings.solver_dx,
        memory=memory,
        on_failure="flag",
        extrapolation_share=None,
        **kwargs,
    )


@contextmanager
def _quiet():
    """The grid deliberately visits ill-conditioned and unstable settings; their
    warnings are expected there, and their outcome is in the results."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        warnings.simplefilter("ignore", RolloutWarning)
        yield


def choose_hyperparameters(
    framework: str,
    settings: ExperimentSettings,
    memory: str | os.PathLike | Memory | None = None,
    *,
    verbose: int = 0,
) -> dict:
    """Grid search of epsilon and alpha for one framework (see the module docstring).

    Parameters
    ----------
    framework : str
        A name in :data:`skgranular.learning.frameworks.FRAMEWORKS` or :data:`BEYOND_PAPER`.
    settings : ExperimentSettings
        Sizes and the grid.
    memory : str or joblib.Memory, optional
        Cache of the simulations.
    verbose : int, default=0
        Above 0, each candidate scored is counted on standard error, with the time left
        (:mod:`skgranular._progress`: a bar on a terminal, a line elsewhere).

    Returns
    -------
    dict
        The best parameters, the best score and the whole table of mean scores.

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings, choose_hyperparameters
    >>> best = choose_hyperparameters("eulerian", ExperimentSettings.tiny())
    >>> best["epsilon"], best["alpha"]
    (30.0, 0.01)
    """
    desc = f"grid search, {framework}"
    with Progress(grid_size(settings), desc, verbose=verbose, unit="fit") as progress:
        return _choose_hyperparameters(framework, settings, memory, progress)


def grid_size(settings: ExperimentSettings) -> int:
    """Candidates of :func:`choose_hyperparameters`' grid, each a fit and a scoring."""
    return len(settings.epsilons) * len(settings.alphas)


def _choose_hyperparameters(framework, settings, memory, progress: Progress) -> dict:
    """:func:`choose_hyperparameters`, each candidate counted on ``progress`` as it is
    scored (the search runs in this process: one split, no n_jobs)."""
    pipe = experiment_pipeline(framework, settings.dx, settings.dt, n_centers=settings.n_centers)
    base = _forecaster(pipe, settings, memory)
    step = "pipeline__multiquadricrbfregressor__"
    grid = {step + "epsilon": list(settings.epsilons), step + "alpha": list(settings.alphas)}
    X = TRAIN + VALIDATE
    split = PredefinedSplit([-1] * len(TRAIN) + [0] * len(VALIDATE))

    def scored(estimator, X, y=None):
        scores = search_scorer(estimator, X, y)
        regressor = estimator.get_params()
        progress.update(
            what=f"grid search, {framework}: epsilon {regressor[step + 'epsilon']:g}, "
            f"alpha {regressor[step + 'alpha']:g}"
        )
        return scores

    search = GridSearchCV(base, grid, cv=split, scoring=scored, refit=False, error_score="raise")
    with _quiet():
        search.fit(X)
    res = search.cv_results_
    table = []
    for p, s, failed in zip(
        res["params"], res["mean_test_rmse"], res["mean_test_failed_rollouts"], strict=True
    ):
        row = {"epsilon": p[step + "epsilon"], "alpha": p[step + "alpha"]}
        table.append({**row, "rmse": None if failed else -float(s), "failed_rollouts": failed})
    best = int(np.argmax(res["mean_test_rmse"]))
    return {
        "epsilon": table[best]["epsilon"],
        "alpha": table[best]["alpha"],
        "validation_rmse": table[best]["rmse"],
        "grid": table,
    }
