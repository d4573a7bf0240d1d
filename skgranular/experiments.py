"""The paper's experiments (Yang & Hambleton, Figs. 3-6), reproducible in one call each.

Every experiment returns a dict of numbers (JSON-ready) and, given an output folder,
writes its figure there.  ``quick=True`` runs on coarse grids with few centres in
about a minute; ``quick=False`` uses the paper's sizes (dx = 0.01, dt = 0.005,
1e4 centres from about 2.5e5 rows).

Epsilon and the ridge term are chosen with scikit-learn's own
:class:`~sklearn.model_selection.GridSearchCV`: fitted on the training columns
(A = 0.5 and 1.5) and scored (minus the RMSE of eq. 18) on two validation columns,
A = 0.625 and 1.125, that are not among the columns of any figure.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import GridSearchCV, PredefinedSplit

from .forecaster import FRAMEWORKS, CollapseForecaster, RolloutWarning, rbf_pipeline
from .metrics import final_profile_error, mass_drift, rollout_rmse, runout_error
from .plotting import plot_rmse
from .regressor import IllConditionedWarning
from .scaling import column_width_from_aspect_ratio

__all__ = [
    "ExperimentSettings",
    "choose_hyperparameters",
    "generalisation",
    "reproduce",
    "sensitivity",
    "validation",
]

TRAIN = [0.5, 1.5]
VALIDATE = [0.625, 1.125]
TEST = [0.75, 1.0, 1.25]
SENSITIVITY_TRAIN = [1.5, 2.5]


@dataclass(frozen=True)
class ExperimentSettings:
    """Sizes of one run of the experiments.

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings
    >>> s = ExperimentSettings.paper()
    >>> s.dx, s.dt, s.n_centers
    (0.01, 0.005, 10000)

    Parameters
    ----------
    dx, dt : float
        The frameworks' spacing and time increment.
    n_centers : int
        RBF centres.
    solver_dx : float
        Cell size of the bundled solver.
    epsilons, alphas : tuple of float
        The grid searched for the shape parameter and the ridge term.
    sensitivity_dx, sensitivity_dt : tuple of float
        ``dx / l0`` and ``dt / t_end`` of Figs. 5 and 6.
    fixed_dx, fixed_dt : float
        ``dx / l0`` held while ``dt`` varies, and ``dt / t_end`` held while ``dx``
        varies (the paper: 1/50 and 1/400).
    """

    dx: float
    dt: float
    n_centers: int
    solver_dx: float
    epsilons: tuple = (3.0, 10.0, 30.0, 100.0)
    alphas: tuple = (1e-6, 1e-4, 1e-2)
    sensitivity_dx: tuple = (1 / 10, 1 / 20, 1 / 30, 1 / 50, 1 / 80)
    sensitivity_dt: tuple = (1 / 100, 1 / 150, 1 / 250, 1 / 400, 1 / 600)
    fixed_dx: float = 1 / 50
    fixed_dt: float = 1 / 400

    @classmethod
    def tiny(cls) -> ExperimentSettings:
        """Toy sizes for a smoke run in seconds (the doctests); not for conclusions."""
        return cls(
            dx=0.04,
            dt=0.02,
            n_centers=300,
            solver_dx=0.02,
            epsilons=(30.0,),
            alphas=(1e-2,),
            sensitivity_dx=(1 / 5,),
            sensitivity_dt=(1 / 50,),
            fixed_dx=1 / 5,
            fixed_dt=1 / 50,
        )

    @classmethod
    def paper(cls) -> ExperimentSettings:
        """The paper's sizes: dx = 0.01, dt = 0.005, 1e4 centres."""
        return cls(dx=0.01, dt=0.005, n_centers=10_000, solver_dx=0.005)

    @classmethod
    def quick(cls) -> ExperimentSettings:
        """Coarse grids and 1500 centres: the whole set in about a minute."""
        return cls(
            dx=0.02,
            dt=0.01,
            n_centers=1500,
            solver_dx=0.01,
            epsilons=(10.0, 30.0, 100.0),
            alphas=(1e-4, 1e-2),
            sensitivity_dx=(1 / 10, 1 / 15, 1 / 20),
            sensitivity_dt=(1 / 100, 1 / 200, 1 / 400),
            fixed_dx=1 / 15,
            fixed_dt=1 / 200,
        )


def _forecaster(pipe, settings: ExperimentSettings, memory, **kwargs) -> CollapseForecaster:
    return CollapseForecaster(
        pipe, solver_dx=settings.solver_dx, memory=memory, on_failure="flag", **kwargs
    )


@contextmanager
def _quiet():
    """The grid deliberately visits ill-conditioned and unstable settings; their
    warnings are expected there, and their outcome is in the results."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        warnings.simplefilter("ignore", RolloutWarning)
        # a flagged rollout scores -inf, which GridSearchCV remarks on
        warnings.filterwarnings("ignore", "One or more of the test scores are non-finite")
        warnings.filterwarnings("ignore", "invalid value encountered", RuntimeWarning)
        yield


def choose_hyperparameters(framework: str, settings: ExperimentSettings, memory=None) -> dict:
    """Grid search of epsilon and alpha for one framework (see the module docstring).

    Returns the best parameters, the best score and the whole table of mean scores.
    """
    pipe = rbf_pipeline(framework, settings.dx, settings.dt, n_centers=settings.n_centers)
    base = _forecaster(pipe, settings, memory)
    step = "pipeline__multiquadricrbfregressor__"
    grid = {step + "epsilon": list(settings.epsilons), step + "alpha": list(settings.alphas)}
    X = TRAIN + VALIDATE
    split = PredefinedSplit([-1] * len(TRAIN) + [0] * len(VALIDATE))
    search = GridSearchCV(base, grid, cv=split, refit=False, error_score="raise")
    with _quiet():
        search.fit(X)
    table = [
        {"epsilon": p[step + "epsilon"], "alpha": p[step + "alpha"], "rmse": -float(s)}
        for p, s in zip(search.cv_results_["params"], search.cv_results_["mean_test_score"],
                        strict=True)
    ]  # fmt: skip
    best = search.best_params_
    return {
        "epsilon": best[step + "epsilon"],
        "alpha": best[step + "alpha"],
        "validation_rmse": -float(search.best_score_),
        "grid": table,
    }


def _summary(truth, pred) -> dict:
    ok = pred.settings["rollout_status"] == "ok"
    return {
        "aspect_ratio": pred.aspect_ratio,
        "rollout_status": pred.settings["rollout_status"],
        "rmse": rollout_rmse(truth, pred) if ok else None,
        "final_profile_error": final_profile_error(truth, pred) if ok else None,
        "runout_error": runout_error(truth, pred) if ok else None,
        "mass_drift": mass_drift(pred),
    }


def _fitted(framework, settings, params, memory):
    pipe = rbf_pipeline(framework, settings.dx, settings.dt, params["epsilon"],
                        settings.n_centers, params["alpha"])  # fmt: skip
    forecaster = _forecaster(pipe, settings, memory)
    start = time.perf_counter()
    with _quiet():
        forecaster.fit(TRAIN)
    return forecaster, time.perf_counter() - start


def _forecasts(forecaster, configs):
    with _quiet():
        start = time.perf_counter()
        preds, truths = forecaster._forecast_and_reference(configs)
        return preds, truths, time.perf_counter() - start


def validation(forecasters: dict, out_dir=None) -> dict:
    """Fig. 3: roll out the training columns themselves (A = 0.5 and 1.5); profiles at
    steps 50, 100, 200 and 400 of dt = 0.005 (t = 0.25, 0.5, 1, 2)."""
    results, panels = {}, {}
    for name, forecaster in forecasters.items():
        preds, truths, elapsed = _forecasts(forecaster, TRAIN)
        results[name] = [_summary(t, p) for t, p in zip(truths, preds, strict=True)]
        panels[name] = (truths, preds)
    if out_dir is not None:
        _figure_profiles(panels, TRAIN, [0.25, 0.5, 1.0, 2.0], "Fig. 3: validation",
                         os.path.join(out_dir, "fig3_validation.png"))  # fmt: skip
    return results


def generalisation(forecasters: dict, out_dir=None) -> dict:
    """Fig. 4: trained on A = 0.5 and 1.5, forecast A = 0.75, 1.0 and 1.25."""
    results, panels = {}, {}
    for name, forecaster in forecasters.items():
        preds, truths, elapsed = _forecasts(forecaster, TEST)
        results[name] = [_summary(t, p) for t, p in zip(truths, preds, strict=True)]
        results[name + "_rollout_seconds"] = elapsed / len(TEST)
        panels[name] = (truths, preds)
    if out_dir is not None:
        _figure_profiles(panels, TEST, [None], "Fig. 4: generalisation (final profiles)",
                         os.path.join(out_dir, "fig4_generalisation.png"))  # fmt: skip
    return results


def sensitivity(settings: ExperimentSettings, params: dict, memory=None, out_dir=None) -> dict:
    """Figs. 5-6: A = 2, Eulerian; RMSE/h0 against dx/l0 at fixed dt/t_end (the paper:
    1/400) and against dt/t_end at fixed dx/l0 (the paper: 1/50).

    The paper does not say what its A = 2 models learned from.  Here they learn from
    the two columns either side, A = 1.5 and 2.5, and forecast A = 2 (learning from
    A = 2 alone gave unstable rollouts: one tall column shows too few states); the
    hyperparameters are those chosen for the Eulerian framework.  l0 is the scaled
    width of the column, t_end its time to rest."""
    aspect = 2.0
    l0 = column_width_from_aspect_ratio(aspect)
    from .solver import simulate_collapse

    t_end = simulate_collapse(aspect, dx=settings.solver_dx).t_rest
    out = {"l0": l0, "t_end": t_end, "fixed_dx": settings.fixed_dx,
           "fixed_dt": settings.fixed_dt, "dx": [], "dt": []}  # fmt: skip

    def run(dx, dt):
        solver_dx = min(settings.solver_dx, dx / 2)
        pipe = rbf_pipeline("eulerian", dx, dt, params["epsilon"], settings.n_centers,
                            params["alpha"])  # fmt: skip
        forecaster = CollapseForecaster(pipe, solver_dx=solver_dx, memory=memory,
                                        on_failure="flag")  # fmt: skip
        with _quiet():
            forecaster.fit(SENSITIVITY_TRAIN)
            preds, truths = forecaster._forecast_and_reference([aspect])
        return _summary(truths[0], preds[0]), preds[0], truths[0]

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
    if out_dir is not None:
        _figure_sensitivity(out, profiles, out_dir)
    return out


def reproduce(
    quick: bool = True,
    out_dir: str | None = None,
    memory=None,
    log=print,
    settings: ExperimentSettings | None = None,
) -> dict:
    """Run every experiment; write figures, ``results.json`` and ``results.md``.

    Parameters
    ----------
    quick : bool, default=True
        Coarse sizes (about a minute) or the paper's (several minutes).
    out_dir : str, optional
        Folder for the figures and tables; created if missing.
    memory : str or joblib.Memory, optional
        Cache of the simulations.
    log : callable, default=print
        Progress messages; ``None`` for silence.
    settings : ExperimentSettings, optional
        Sizes of your own, instead of those ``quick`` picks.

    Returns
    -------
    dict
        Everything measured; :func:`results_table` formats it.

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings, reproduce, results_table
    >>> results = reproduce(settings=ExperimentSettings.tiny(), log=None)
    >>> sorted(results["generalisation"])[:2]
    ['eulerian', 'eulerian_rollout_seconds']
    >>> results_table(results).splitlines()[0]
    '# Reproduction of Yang & Hambleton (custom mode)'
    """
    log = log or (lambda *a, **k: None)
    mode = "custom" if settings is not None else ("quick" if quick else "paper")
    if settings is None:
        settings = ExperimentSettings.quick() if quick else ExperimentSettings.paper()
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
    start = time.perf_counter()
    results: dict = {"mode": mode, "settings": settings.__dict__}
    chosen, forecasters = {}, {}
    for k, name in enumerate(FRAMEWORKS, 1):
        log(f"[{k}/5] grid search of epsilon and alpha, {name} framework "
            f"({time.perf_counter() - start:.0f} s)")  # fmt: skip
        chosen[name] = choose_hyperparameters(name, settings, memory)
        forecasters[name], fit_seconds = _fitted(name, settings, chosen[name], memory)
        chosen[name]["fit_seconds"] = fit_seconds
        chosen[name]["n_training_rows"] = forecasters[name].n_training_rows_
    results["hyperparameters"] = chosen
    log(f"[3/5] validation, Fig. 3 ({time.perf_counter() - start:.0f} s)")
    results["validation"] = validation(forecasters, out_dir)
    log(f"[4/5] generalisation, Fig. 4 ({time.perf_counter() - start:.0f} s)")
    results["generalisation"] = generalisation(forecasters, out_dir)
    log(f"[5/5] sensitivity to dx and dt, Figs. 5-6 ({time.perf_counter() - start:.0f} s)")
    results["sensitivity"] = sensitivity(settings, chosen["eulerian"], memory, out_dir)
    results["seconds"] = time.perf_counter() - start
    log(f"done in {results['seconds']:.0f} s")
    if out_dir is not None:
        with open(os.path.join(out_dir, "results.json"), "w") as fh:
            json.dump(results, fh, indent=2, default=float)
        with open(os.path.join(out_dir, "results.md"), "w") as fh:
            fh.write(results_table(results))
    return results


def _fmt(value, spec=".4f"):
    return "failed" if value is None else format(value, spec)


def results_table(results: dict) -> str:
    """Markdown tables of a :func:`reproduce` result."""
    lines = [f"# Reproduction of Yang & Hambleton ({results['mode']} mode)", ""]
    s = results["settings"]
    lines += [
        f"dx = {s['dx']}, dt = {s['dt']}, {s['n_centers']} centres, solver dx = {s['solver_dx']}; "
        f"{results['seconds']:.0f} s in all.",
        "",
        "## Hyperparameters (GridSearchCV, validated on A = 0.625 and 1.125)",
        "",
        "| framework | epsilon | alpha | validation RMSE/h0 | training rows | fit [s] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, p in results["hyperparameters"].items():
        lines.append(f"| {name} | {p['epsilon']:g} | {p['alpha']:g} | "
                     f"{_fmt(p['validation_rmse'])} | {p['n_training_rows']} | "
                     f"{p['fit_seconds']:.1f} |")  # fmt: skip
    for key, title in [("validation", "Validation (Fig. 3)"),
                       ("generalisation", "Generalisation (Fig. 4)")]:  # fmt: skip
        lines += ["", f"## {title}", "",
                  "| framework | A | RMSE/h0 (eq. 18) | final-profile RMS | runout error | "
                  "mass drift |", "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
        for name in FRAMEWORKS:
            for r in results[key][name]:
                lines.append(
                    f"| {name} | {r['aspect_ratio']:g} | {_fmt(r['rmse'])} | "
                    f"{_fmt(r['final_profile_error'])} | {_fmt(r['runout_error'], '.3f')} | "
                    f"{r['mass_drift']:.3f} |"
                    + ("" if r["rollout_status"] == "ok" else f" ({r['rollout_status']})")
                )
    sens = results["sensitivity"]
    lines += ["", "## Sensitivity, A = 2, Eulerian (Figs. 5-6)", "",
              f"l0 = {sens['l0']:.4f}, t_end = {sens['t_end']:.4g}", "",
              "| dx/l0 | dt/t_end | RMSE/h0 |", "| --- | --- | --- |"]  # fmt: skip
    fdx, fdt = 1 / sens["fixed_dx"], 1 / sens["fixed_dt"]
    for r in sens["dx"]:
        lines.append(f"| 1/{1 / r['dx_over_l0']:.0f} | 1/{fdt:.0f} | {_fmt(r['rmse'])} |")
    for r in sens["dt"]:
        lines.append(f"| 1/{fdx:.0f} | 1/{1 / r['dt_over_t_end']:.0f} | {_fmt(r['rmse'])} |")
    return "\n".join(lines) + "\n"


# -- figures --------------------------------------------------------------------------
def _figure_profiles(panels, configs, times, title, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(panels)
    fig, axes = plt.subplots(len(names), len(configs), figsize=(4.2 * len(configs), 3.2 * len(names)),
                             squeeze=False, sharey=True)  # fmt: skip
    for r, name in enumerate(names):
        truths, preds = panels[name]
        for c, (truth, pred) in enumerate(zip(truths, preds, strict=True)):
            ax = axes[r, c]
            for j, t in enumerate(times):
                colour = f"C{j}"
                tt = pred.t[-1] if t is None else t
                n_p = int(np.argmin(np.abs(pred.t - tt)))
                n_t = int(np.argmin(np.abs(truth.t - tt)))
                ax.plot(truth.x, truth.h[n_t], color=colour, lw=1.5,
                        label=f"solver, t = {truth.t[n_t]:.2f}")  # fmt: skip
                ax.plot(pred.x, pred.h[n_p], color=colour, ls="--", lw=1.5,
                        label=f"data-driven, t = {pred.t[n_p]:.2f}")  # fmt: skip
            rmse = rollout_rmse(truth, pred) if pred.settings["rollout_status"] == "ok" else None
            ax.set_title(f"{name}, A = {pred.aspect_ratio:g}, RMSE/h0 = {_fmt(rmse)}", fontsize=9)
            ax.set_xlabel("x")
            ax.set_xlim(0, truth.front_position()[-1] * 1.15)
        axes[r, 0].set_ylabel("h")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _figure_sensitivity(out, profiles, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for key, label, fname, fig_no in [
        ("dx", "dx / l0", "fig5_dx.png", 5),
        ("dt", "dt / t_end", "fig6_dt.png", 6),
    ]:
        fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(10, 3.6))
        truth = profiles[key][0][2]
        ax_a.plot(truth.x, truth.h[-1], "k", lw=2, label="solver")
        for ratio, pred, _ in profiles[key]:
            label_k = f"{label} = 1/{1 / ratio:.0f}"
            failed = pred.settings["rollout_status"] != "ok"
            if failed:  # the last good profile, at the time the guard stopped it
                label_k += f" (stopped at t = {pred.t[-1]:.2f})"
            ax_a.plot(pred.x, pred.h[-1], ls=":" if failed else "--", label=label_k)
        ax_a.set_xlabel("x")
        ax_a.set_ylabel("h (final)")
        ax_a.legend(fontsize=7)
        ratios = [r[key + ("_over_l0" if key == "dx" else "_over_t_end")] for r in out[key]]
        plot_rmse(ratios, [r["rmse"] for r in out[key]], label=label, ax=ax_b)
        failed_at = [x for x, r in zip(ratios, out[key], strict=True) if r["rmse"] is None]
        if failed_at:
            top = ax_b.get_ylim()[1]
            ax_b.plot(failed_at, [top] * len(failed_at), "rx", label="rollout failed")
            ax_b.legend(fontsize=7)
        fig.suptitle(f"Fig. {fig_no}: sensitivity to {key}, A = 2, Eulerian")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, fname), dpi=110)
        plt.close(fig)
