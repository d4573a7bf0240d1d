"""Markdown tables of a reproduction's results."""

from __future__ import annotations

__all__ = ["format_value", "results_table"]


def format_value(value, spec: str = ".4f") -> str:
    """``value`` formatted, or ``"failed"`` for a rollout that gave no number."""
    return "failed" if value is None else format(value, spec)


def _hyperparameter_lines(results: dict) -> list[str]:
    lines = [
        "| framework | epsilon | alpha | validation RMSE/h0 | training rows | fit [s] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, p in results["hyperparameters"].items():
        lines.append(
            f"| {name} | {p['epsilon']:g} | {p['alpha']:g} | "
            f"{format_value(p['validation_rmse'])} | {p['n_training_rows']} | "
            f"{p['fit_seconds']:.1f} |"
        )
    return lines


def _forecast_lines(results: dict, key: str) -> list[str]:
    lines = [
        "| framework | A | RMSE/h0 (eq. 18) | final-profile RMS | runout error | mass drift |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in results["hyperparameters"]:
        for r in results[key][name]:
            status = "" if r["rollout_status"] == "ok" else f" ({r['rollout_status']})"
            lines.append(
                f"| {name} | {r['aspect_ratio']:g} | {format_value(r['rmse'])} | "
                f"{format_value(r['final_profile_error'])} | "
                f"{format_value(r['runout_error'], '.3f')} | {r['mass_drift']:.3f} |" + status
            )
    return lines


def _sensitivity_lines(sens: dict) -> list[str]:
    lines = [
        f"l0 = {sens['l0']:.4f}, t_end = {sens['t_end']:.4g}",
        "",
        "| dx/l0 | dt/t_end | RMSE/h0 |",
        "| --- | --- | --- |",
    ]
    fdx, fdt = 1 / sens["fixed_dx"], 1 / sens["fixed_dt"]
    for r in sens["dx"]:
        lines.append(f"| 1/{1 / r['dx_over_l0']:.0f} | 1/{fdt:.0f} | {format_value(r['rmse'])} |")
    for r in sens["dt"]:
        lines.append(
            f"| 1/{fdx:.0f} | 1/{1 / r['dt_over_t_end']:.0f} | {format_value(r['rmse'])} |"
        )
    return lines


def results_table(results: dict) -> str:
    """Markdown tables of a :func:`~skgranular.experiments.reproduce` result.

    Parameters
    ----------
    results : dict
        As returned by :func:`~skgranular.experiments.reproduce`.

    Returns
    -------
    str

    Examples
    --------
    >>> from skgranular.experiments import ExperimentSettings, reproduce, results_table
    >>> text = results_table(reproduce(settings=ExperimentSettings.tiny(), log=None))
    >>> text.splitlines()[0]
    '# Reproduction of Yang & Hambleton (custom mode)'
    """
    s = results["settings"]
    lines = [
        f"# Reproduction of Yang & Hambleton ({results['mode']} mode)",
        "",
        f"dx = {s['dx']}, dt = {s['dt']}, {s['n_centers']} centres, solver dx = {s['solver_dx']}; "
        f"{results['seconds']:.0f} s in all.",
        "",
        "## Hyperparameters (GridSearchCV, validated on A = 0.625 and 1.125)",
        "",
        *_hyperparameter_lines(results),
    ]
    for name, params in results.get("beyond_paper", {}).items():
        given = ", ".join(f"{k}={v!r}" for k, v in params.items() if k != "framework")
        why = (
            "CollapseForecaster()'s configuration, its epsilon and alpha searched like the "
            'others\' (docs/what_we_tried.rst, "Fewer, better centres")'
            if params.get("center_selection", "random") != "random"
            else "the best configuration of the ablation at the paper's sizes "
            '(docs/reproduction.rst, "Rollout levers")'
        )
        lines += [
            "",
            f"Beyond the paper: *{name}* is the {params['framework']} framework with {given}, "
            f"{why}.",
        ]
    for key, title in [
        ("validation", "Validation (Fig. 3)"),
        ("generalisation", "Generalisation (Fig. 4)"),
    ]:
        lines += ["", f"## {title}", "", *_forecast_lines(results, key)]
    lines += ["", "## Sensitivity, A = 2, Eulerian (Figs. 5-6)", ""]
    lines += _sensitivity_lines(results["sensitivity"])
    return "\n".join(lines) + "\n"
