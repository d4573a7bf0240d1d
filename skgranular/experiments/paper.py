"""The paper's three experiments: validation (Fig. 3), generalisation (Fig. 4) and the
sensitivity to dx and dt (Figs. 5-6), each a function returning its numbers."""

from __future__ import annotations

import os
import time
from typing import TYPE_CHECKING

from skgranular._progress import Progress
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.experiments.figures import figure_profiles, figure_sensitivity
from skgranular.experiments.settings import ExperimentSettings
from skgranular.experiments.setup import (
    SENSITIVITY_TRAIN,
    TEST,
    TRAIN,
    _forecaster,
    _quiet,
    experiment_pipeline,
)
from skgranular.forecasting.forecaster import CollapseForecaster
from skgranular.metrics import (
    final_profile_error,
    mass_drift,
    rollout_rmse,
    runout_error,
)
from skgranular.solver.simulate import simulate_collapse

if TYPE_CHECKING:
    from joblib import Memory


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


def validation(forecasters: dict, output_dir: str | os.PathLike | None = None) -> dict:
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

    Examples
    --------
    >>> from skgranular import CollapseForecaster
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, epsilon=30, n_centers=300)
    >>> forecaster = CollapseForecaster(pipe, solver_dx=0.04).fit([0.5, 1.5])
    >>> from skgranular.experiments import validation
    >>> results = validation({"conservative": forecaster})
    >>> [(r["aspect_ratio"], r["rollout_status"]) for r in results["conservative"]]
    [(0.5, 'ok'), (1.5, 'ok')]
    """
    path = _figure_path(output_dir, "fig3_validation.png")
    return _forecast_experiment(
        forecasters, TRAIN, [0.25, 0.5, 1.0, 2.0], "Fig. 3: validation", path
    )


def generalisation(forecasters: dict, output_dir: str | os.PathLike | None = None) -> dict:
    """Fig. 4: trained on A = 0.5 and 1.5, forecast A = 0.75, 1.0 and 1.25.

    Parameters
    ----------
    forecasters : dict of str to CollapseForecaster
        Fitted forecasters by framework name.
    output_dir : str, optional
        Folder for the figure ``fig4_generalisation.png`` (final profiles).

    Returns
    -------
    dict
        A summary per framework and configuration, as :func:`validation`'s, plus the
        mean rollout time of a configuration under ``"<framework>_rollout_seconds"``.

    Examples
    --------
    >>> from skgranular import CollapseForecaster
    >>> from skgranular.forecasting.forecaster import rbf_pipeline
    >>> pipe = rbf_pipeline("conservative", dx=0.04, dt=0.02, epsilon=30, n_centers=300)
    >>> forecaster = CollapseForecaster(pipe, solver_dx=0.04).fit([0.5, 1.5])
    >>> from skgranular.experiments import generalisation
    >>> results = generalisation({"conservative": forecaster})
    >>> [r["aspect_ratio"] for r in results["conservative"]]
    [0.75, 1.0, 1.25]
    >>> "conservative_rollout_seconds" in results
    True
    """
    path = _figure_path(output_dir, "fig4_generalisation.png")
    title = "Fig. 4: generalisation (final profiles)"
    return _forecast_experiment(forecasters, TEST, [None], title, path, timed=True)


def sensitivity(
    settings: ExperimentSettings,
    params: dict,
    memory: str | os.PathLike | Memory | None = None,
    output_dir: str | os.PathLike | None = None,
    framework: str = "eulerian",
    radius: int | str = 1,
    framework_params: dict | None = None,
    *,
    verbose: int = 0,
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
    verbose : int, default=0
        Above 0, each point of the sweeps is counted on standard error, with the time
        left (:mod:`skgranular._progress`).

    Returns
    -------
    dict
        ``l0``, ``t_end`` and a summary per point of each sweep.
    """
    args = (settings, params, memory, output_dir, framework, radius, framework_params)
    with Progress(sweep_size(settings), "sensitivity", verbose=verbose, unit="fit") as progress:
        return _sensitivity(*args, progress)


def sweep_size(settings: ExperimentSettings) -> int:
    """Points of :func:`sensitivity`'s sweeps, each a fit and a rollout."""
    return len(settings.sensitivity_dx) + len(settings.sensitivity_dt)


def _sensitivity(
    settings, params, memory, output_dir, framework, radius, framework_params, progress
) -> dict:
    """:func:`sensitivity`, each point counted on ``progress``."""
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
        progress.update(what=f"sensitivity, dx/l0 = {ratio:.3g}")
    for ratio in settings.sensitivity_dt:
        summary, pred, truth = run(dx_fixed, ratio * t_end)
        out["dt"].append({"dt_over_t_end": ratio, **summary})
        profiles["dt"].append((ratio, pred, truth))
        progress.update(what=f"sensitivity, dt/t_end = {ratio:.3g}")
    if output_dir is not None:
        figure_sensitivity(out, profiles, output_dir)
    return out
