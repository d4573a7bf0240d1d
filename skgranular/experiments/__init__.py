"""The paper's experiments (Yang & Hambleton, Figs. 3-6), reproducible in one call each.

Every experiment returns a dict of numbers (JSON-ready) and, given an output folder,
writes its figure there.  By default :func:`reproduce` runs on coarse grids with
few centres (quick mode; timed in docs/reproduction.rst); ``full=True`` uses the
paper's sizes (dx = 0.01, dt = 0.005, 1e4 centres from about 1.4e5 Eulerian rows).
The figures are drawn by :mod:`skgranular.experiments.figures` and the tables by
:mod:`skgranular.experiments.tables`.

Epsilon and the ridge term are chosen with scikit-learn's own
:class:`~sklearn.model_selection.GridSearchCV`: fitted on the training columns
(A = 0.5 and 1.5) and scored (minus the RMSE of eq. 18) on two validation columns,
A = 0.625 and 1.125, that are not among the columns of any figure.

Beside the paper's two frameworks, :func:`reproduce` runs the best configuration of
this project's ablation (:data:`BEYOND_PAPER`), through the same grid search and the
same figures; the sensitivity study stays the paper's, Eulerian.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from contextlib import contextmanager

import numpy as np
from sklearn.model_selection import GridSearchCV, PredefinedSplit
from sklearn.pipeline import Pipeline

from skgranular._atomic import staged_folder
from skgranular._validation import check_choice
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.exceptions import IllConditionedWarning, RolloutWarning
from skgranular.experiments.figures import figure_profiles, figure_sensitivity
from skgranular.experiments.settings import ExperimentSettings
from skgranular.experiments.tables import results_table
from skgranular.forecasting.forecaster import CollapseForecaster, rbf_pipeline
from skgranular.learning.frameworks import FRAMEWORKS
from skgranular.metrics import (
    final_profile_error,
    mass_drift,
    rollout_rmse,
    runout_error,
    search_scorer,
)
from skgranular.solver.simulate import simulate_collapse

__all__ = [
    "BEYOND_PAPER",
    "PAPER_FRAMEWORKS",
    "REPRODUCED",
    "ExperimentSettings",
    "choose_hyperparameters",
    "experiment_pipeline",
    "generalisation",
    "reproduce",
    "results_table",
    "sensitivity",
    "validation",
]

#: The frameworks of the paper, run first by :func:`reproduce`.
PAPER_FRAMEWORKS = ("eulerian", "lagrangian")

#: Configurations beyond the paper, by name: ``(registered framework, its parameters)``.
#: ``"conservative r3"`` is the best of the ablation in docs/reproduction.rst: the
#: conservative framework correcting a Rusanov flux with a stencil of radius 3.
BEYOND_PAPER = {"conservative r3": ("conservative", {"radius": 3, "flux_baseline": "rusanov"})}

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

    Examples
    --------
    >>> from skgranular.experiments import experiment_pipeline
    >>> experiment_pipeline("conservative r3", 0.02, 0.01)[0].radius
    3
    """
    framework, params = BEYOND_PAPER.get(name, (name, {}))
    given = {"epsilon": epsilon, "n_centers": n_centers, "alpha": alpha}
    given = {k: v for k, v in given.items() if v is not None}
    return rbf_pipeline(framework, dx, dt, framework_params=params, **given)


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


def choose_hyperparameters(framework: str, settings: ExperimentSettings, memory=None) -> dict:
    """Grid search of epsilon and alpha for one framework (see the module docstring).

    Parameters
    ----------
    framework : str
        A name in :data:`skgranular.learning.frameworks.FRAMEWORKS` or :data:`BEYOND_PAPER`.
    settings : ExperimentSettings
        Sizes and the grid.
    memory : str or joblib.Memory, optional
        Cache of the simulations.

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
    pipe = experiment_pipeline(framework, settings.dx, settings.dt, n_centers=settings.n_centers)
    base = _forecaster(pipe, settings, memory)
    step = "pipeline__multiquadricrbfregressor__"
    grid = {step + "epsilon": list(settings.epsilons), step + "alpha": list(settings.alphas)}
    X = TRAIN + VALIDATE
    split = PredefinedSplit([-1] * len(TRAIN) + [0] * len(VALIDATE))
    search = GridSearchCV(
        base, grid, cv=split, scoring=search_scorer, refit=False, error_score="raise"
    )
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


def _summary(truth, pred) -> dict:
    ok = pred.rollout_status.ok
    return {
        "aspect_ratio": pred.aspect_ratio,
        "rollout_status": pred.rollout_status.cause,
        "rmse": rollout_rmse(truth, pred) if ok else None,
        "final_profile_error": final_profile_error(truth, pred) if ok else None,
        "runout_error": runout_error(truth, pred) if ok else None,
        "mass_drift": mass_drift(pred),
    }


def _fitted(framework, settings, params, memory):
    pipe = experiment_pipeline(
        framework, settings.dx, settings.dt, params["epsilon"], settings.n_centers, params["alpha"]
    )
    forecaster = _forecaster(pipe, settings, memory)
    start = time.perf_counter()
    with _quiet():
        forecaster.fit(TRAIN)
    return forecaster, time.perf_counter() - start


def _forecasts(forecaster, configs):
    with _quiet():
        start = time.perf_counter()
        preds, truths = forecaster.forecast_with_reference(configs)
        return preds, truths, time.perf_counter() - start


def _forecast_experiment(forecasters, configs, times, title, path, timed=False) -> dict:
    results, panels = {}, {}
    for name, forecaster in forecasters.items():
        preds, truths, elapsed = _forecasts(forecaster, configs)
        results[name] = [_summary(t, p) for t, p in zip(truths, preds, strict=True)]
        if timed:
            results[name + "_rollout_seconds"] = elapsed / len(configs)
        panels[name] = (truths, preds)
    if path is not None:
        figure_profiles(panels, configs, times, title, path)
    return results


def _figure_path(output_dir, name):
    return None if output_dir is None else os.path.join(output_dir, name)


def validation(forecasters: dict, output_dir=None) -> dict:
    """Fig. 3: roll out the training columns themselves (A = 0.5 and 1.5); profiles at
    steps 50, 100, 200 and 400 of dt = 0.005 (t = 0.25, 0.5, 1, 2).

    Parameters
    ----------
    forecasters : dict of str to CollapseForecaster
        Fitted forecasters by framework name.
    output_dir : str, optional
        Folder for the figure ``fig3_validation.png``.

    Returns
    -------
    dict
        A summary per framework and configuration.
    """
    path = _figure_path(output_dir, "fig3_validation.png")
    return _forecast_experiment(
        forecasters, TRAIN, [0.25, 0.5, 1.0, 2.0], "Fig. 3: validation", path
    )


def generalisation(forecasters: dict, output_dir=None) -> dict:
    """Fig. 4: trained on A = 0.5 and 1.5, forecast A = 0.75, 1.0 and 1.25.

    Takes and returns what :func:`validation` does, plus the mean rollout time of a
    configuration under ``"<framework>_rollout_seconds"``; the figure is
    ``fig4_generalisation.png`` (final profiles).
    """
    path = _figure_path(output_dir, "fig4_generalisation.png")
    title = "Fig. 4: generalisation (final profiles)"
    return _forecast_experiment(forecasters, TEST, [None], title, path, timed=True)


def sensitivity(
    settings: ExperimentSettings,
    params: dict,
    memory=None,
    output_dir=None,
    framework: str = "eulerian",
    radius: int | str = 1,
    framework_params: dict | None = None,
) -> dict:
    """Figs. 5-6: A = 2, Eulerian; RMSE/h0 against dx/l0 at fixed dt/t_end (the paper:
    1/400) and against dt/t_end at fixed dx/l0 (the paper: 1/50).

    The paper does not say what its A = 2 models learned from.  Here they learn from
    the two columns either side, A = 1.5 and 2.5, and forecast A = 2 (learning from
    A = 2 alone gave unstable rollouts: one tall column shows too few states); the
    hyperparameters are those chosen for the Eulerian framework.  l0 is the scaled
    width of the column, t_end its time to rest.

    Parameters
    ----------
    settings : ExperimentSettings
        The sweeps and sizes.
    params : dict
        ``epsilon`` and ``alpha`` of the regressor.
    memory : str or joblib.Memory, optional
        Cache of the simulations.
    output_dir : str, optional
        Folder for the figures.
    framework : str, default="eulerian"
        The registered framework (the paper's study is Eulerian).
    radius : int or "auto", default=1
        The framework's stencil radius.
    framework_params : dict, optional
        Further parameters of the framework, e.g. ``{"flux_baseline": "none"}``.

    Returns
    -------
    dict
        ``l0``, ``t_end`` and a summary per point of each sweep.
    """
    aspect = 2.0
    l0 = column_width_from_aspect_ratio(aspect)
    t_end = simulate_collapse(aspect, dx=settings.solver_dx).t_rest
    out = {
        "framework": framework,
        "framework_params": dict(framework_params or {}),
        "l0": l0,
        "t_end": t_end,
        "fixed_dx": settings.fixed_dx,
        "fixed_dt": settings.fixed_dt,
        "dx": [],
        "dt": [],
    }

    def run(dx, dt):
        solver_dx = min(settings.solver_dx, dx / 2)
        pipe = experiment_pipeline(
            framework, dx, dt, params["epsilon"], settings.n_centers, params["alpha"]
        )
        pipe[0].set_params(radius=radius, **(framework_params or {}))
        forecaster = CollapseForecaster(
            pipe, solver_dx=solver_dx, memory=memory, on_failure="flag", extrapolation_share=None
        )
        with _quiet():
            forecaster.fit(SENSITIVITY_TRAIN)
            preds, truths = forecaster.forecast_with_reference([aspect])
        summary = _summary(truths[0], preds[0])
        stencil = forecaster.pipeline_[0]
        summary["radius"] = stencil.stencil_radius()
        summary["courant_number"] = stencil.courant_number_
        return summary, preds[0], truths[0]

    dt_fixed = t_end * settings.fixed_dt
    dx_fixed = l0 * settings.fixed_dx
    profiles = {"dx": [], "dt": []}
    for ratio in settings.sensitivity_dx:
        summary, pred, truth = run(ratio * l0, dt_fixed)
        out["dx"].append({"dx_over_l0": ratio, **summary})
        profiles["dx"].append((ratio, pred, truth))
    for ratio in settings.sensitivity_dt:
        summary, pred, truth = run(dx_fixed, ratio * t_end)
        out["dt"].append({"dt_over_t_end": ratio, **summary})
        profiles["dt"].append((ratio, pred, truth))
    if output_dir is not None:
        figure_sensitivity(out, profiles, output_dir)
    return out


def reproduce(
    full: bool = False,
    output_dir: str | None = None,
    memory=None,
    log=print,
    settings: ExperimentSettings | None = None,
    frameworks: tuple[str, ...] = REPRODUCED,
    overwrite: bool = False,
) -> dict:
    """Run every experiment; write figures, ``results.json`` and ``results.md``.

    The files are written together: into a hidden folder inside ``output_dir`` while
    the experiments run, and moved into ``output_dir`` (each by one rename, the
    results last) once they all are complete, so an interrupted run leaves
    ``output_dir`` as it was.

    Parameters
    ----------
    full : bool, default=False
        The paper's sizes (several minutes) instead of the quick mode's coarse ones.
        The command line's ``--full``.
    output_dir : str, optional
        Folder for the figures and tables; created if missing.  The command line's
        ``--output-dir``.
    memory : str or joblib.Memory, optional
        Cache of the simulations (pickles: use a folder only you write to).  The
        command line's ``--memory``.
    log : callable, default=print
        Progress messages; ``None`` for silence.
    settings : ExperimentSettings, optional
        Sizes of your own, instead of those ``full`` picks.
    frameworks : tuple of str, default=("eulerian", "lagrangian", "conservative r3")
        Registered frameworks or :data:`BEYOND_PAPER` configurations to run: by
        default the paper's two, then the best configuration of this project's
        ablation beside them.
    overwrite : bool, default=False
        Whether to replace the files of an earlier run.  Without it, an ``output_dir``
        that already holds any of the files this writes is an error, raised before
        anything runs.  The command line's ``--force``.

    Returns
    -------
    dict
        Everything measured; :func:`results_table` formats it.

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings, reproduce
    >>> results = reproduce(settings=ExperimentSettings.tiny(), log=None)
    >>> [name for name in results["generalisation"] if not name.endswith("_seconds")]
    ['eulerian', 'lagrangian', 'conservative r3']
    """
    for name in frameworks:
        check_choice("frameworks[...]", name, (*FRAMEWORKS, *BEYOND_PAPER))
    log = log or (lambda *a, **k: None)
    mode = "custom" if settings is not None else ("paper" if full else "quick")
    if settings is None:
        settings = ExperimentSettings.paper() if full else ExperimentSettings.quick()
    outputs = [
        "fig3_validation.png",
        "fig4_generalisation.png",
        "fig5_dx.png",
        "fig6_dt.png",
        "results.json",
        "results.md",
    ]
    hint = "pass overwrite=True (on the command line, --force)"
    staged = staged_folder(
        output_dir, outputs, overwrite, hint=hint, last=("results.json", "results.md")
    )
    with staged as staging:
        return _reproduce(mode, settings, frameworks, staging, memory, log)


def _reproduce(mode, settings, frameworks, output_dir, memory, log) -> dict:
    """The body of :func:`reproduce`, writing into the staging folder ``output_dir``."""
    start = time.perf_counter()
    n_stages = len(frameworks) + 3

    def stage(k, what):
        log(f"[{k}/{n_stages}] {what} ({time.perf_counter() - start:.0f} s)")

    results: dict = {"mode": mode, "settings": settings.__dict__}
    results["beyond_paper"] = {
        name: {"framework": BEYOND_PAPER[name][0], **BEYOND_PAPER[name][1]}
        for name in frameworks
        if name in BEYOND_PAPER
    }
    chosen, forecasters = {}, {}
    for k, name in enumerate(frameworks, 1):
        stage(k, f"grid search of epsilon and alpha, {name} framework")
        chosen[name] = choose_hyperparameters(name, settings, memory)
        forecasters[name], fit_seconds = _fitted(name, settings, chosen[name], memory)
        chosen[name]["fit_seconds"] = fit_seconds
        chosen[name]["n_training_rows"] = forecasters[name].n_training_rows_
    results["hyperparameters"] = chosen
    stage(n_stages - 2, "validation, Fig. 3")
    results["validation"] = validation(forecasters, output_dir)
    stage(n_stages - 1, "generalisation, Fig. 4")
    results["generalisation"] = generalisation(forecasters, output_dir)
    stage(n_stages, "sensitivity to dx and dt, Figs. 5-6")
    eulerian = chosen.get("eulerian") or choose_hyperparameters("eulerian", settings, memory)
    results["sensitivity"] = sensitivity(settings, eulerian, memory, output_dir)
    results["seconds"] = time.perf_counter() - start
    log(f"done in {results['seconds']:.0f} s")
    if output_dir is not None:
        with open(os.path.join(output_dir, "results.json"), "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=2, default=float)
        with open(os.path.join(output_dir, "results.md"), "w", encoding="utf-8") as fh:
            fh.write(results_table(results))
    return results
