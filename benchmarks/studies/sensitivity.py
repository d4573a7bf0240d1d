"""The paper's sensitivity sweeps (Figs. 5-6) for any framework and stencil radius.

A = 2, learned from A = 1.5 and 2.5: RMSE/h0 (eq. 18) against dx/l0 from 1/10 to 1/80
at dt/t_end = 1/400, and against dt/t_end from 1/100 to 1/600 at dx/l0 = 1/50, with
1e4 centres.  The issue's target: below 0.01 everywhere at dx/l0 <= 1/50 and
dt/t_end <= 1/250, no failed rollout, the error falling as dx and dt shrink.

    python benchmarks/studies/sensitivity.py --framework conservative --radius auto \\
        --epsilon 10 --alpha 1e-4 --output sensitivity.json [--figures DIR]

By default one epsilon and alpha serve every point of the sweeps
(:func:`skgranular.experiments.sensitivity`).  With ``--tune`` they are chosen per
point, by a validation that never sees the test column A = 2: at every point the
candidates are fitted on A = 1.5 and 2.5, rolled out for the validation columns
(``--validate``, default A = 1.75 and 2.25) and scored by the mean RMSE/h0 of eq. 18
against the solver (a failed rollout ranks last); the pair with the lowest validation
error is the one whose A = 2 error is reported.  ``--search grid`` tries all of
epsilon in {3, 10, 30, 100} x alpha in {1e-6, 1e-4, 1e-2}; ``--search coordinate``
(the default, half the fits) tries every epsilon at alpha = 1e-4, then every alpha at
the best epsilon.  Every candidate's test error is recorded too (``"test_rmse"`` in the
JSON), so the gap between the chosen pair and the best pair in hindsight is visible;
it plays no part in the choice.

    python benchmarks/studies/sensitivity.py --framework eulerian --radius auto --tune \\
        --memory cache --output sensitivity_tuned.json

The tuned run writes the JSON after every point and, given the same ``--output``,
skips the points already in it.  ``--epsilons``, ``--alphas`` (comma-separated) narrow
the grid and ``--dry-depth`` sets the framework's, so one lever at one point with a
fixed pair is, e.g.::

    python benchmarks/studies/sensitivity.py --radius 4 --tune --search grid --epsilons 3 \
        --alphas 1e-4 --points "dt 1/250" --output lever.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings
from fractions import Fraction

import numpy as np
from _common import ALPHAS, EPSILONS, add_quiet, progress

from skgranular import CollapseForecaster, simulate_collapse
from skgranular._progress import terminal_verbose
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.experiments import SENSITIVITY_TRAIN, ExperimentSettings, sensitivity
from skgranular.forecasting.forecaster import rbf_pipeline
from skgranular.metrics import final_profile_error, mass_drift, rollout_rmse, runout_error

#: the column forecast (as in :func:`skgranular.experiments.sensitivity`)
TEST = 2.0
TRAIN = SENSITIVITY_TRAIN
#: alpha of the first pass of the coordinate search (the paper-setup choice)
FIRST_ALPHA = 1e-4


def sweep_points(settings: ExperimentSettings) -> list[tuple[str, float, float]]:
    """The points of both sweeps as ``(label, dx/l0, dt/t_end)``.

    Parameters
    ----------
    settings : ExperimentSettings
        The sweeps and the fixed ratios.

    Returns
    -------
    list of tuple
        ``("dx 1/50", 0.02, 0.0025)`` and so on, the dx sweep first.
    """
    points = [(f"dx {_fraction(r)}", r, settings.fixed_dt) for r in settings.sensitivity_dx]
    points += [(f"dt {_fraction(r)}", settings.fixed_dx, r) for r in settings.sensitivity_dt]
    return points


def _fraction(ratio: float) -> str:
    f = Fraction(ratio).limit_denominator(10_000)
    return f"{f.numerator}/{f.denominator}"


#: Further framework parameters of every fit (``--flux-baseline``).
FRAMEWORK_PARAMS: dict = {}


def _fit(framework, radius, dx, dt, epsilon, alpha, n_centers, memory, dry_depth=None):
    pipe = rbf_pipeline(framework, dx, dt, epsilon, n_centers, alpha)
    pipe[0].set_params(radius=radius, **FRAMEWORK_PARAMS)
    if dry_depth is not None:
        pipe[0].set_params(dry_depth=dry_depth)
    solver_dx = min(0.005, dx / 2)
    forecaster = CollapseForecaster(pipe, solver_dx=solver_dx, memory=memory, on_failure="flag")
    return forecaster.fit(list(TRAIN))


def _scores(forecaster, columns):
    """RMSE/h0 per column (None for a failed rollout), with the forecasts."""
    preds, refs = forecaster.forecast_with_reference(list(columns))
    out = []
    for pred, ref in zip(preds, refs, strict=True):
        ok = pred.settings["rollout_status"] == "ok"
        out.append(rollout_rmse(ref, pred) if ok else None)
    return out, preds, refs


def _candidate(forecaster, validate):
    """Validation and test errors of one fitted candidate."""
    val, _, _ = _scores(forecaster, validate)
    (test,), (pred,), (ref,) = _scores(forecaster, [TEST])
    failed = sum(v is None for v in val)
    row = {
        "validation_rmse": None if failed else float(np.mean(val)),
        "validation_per_column": val,
        "validation_failed": failed,
        "test_rmse": test,
        "test_status": pred.settings["rollout_status"],
    }
    return row, pred, ref


def _rank(row) -> float:
    return np.inf if row["validation_rmse"] is None else row["validation_rmse"]


def tune_point(
    framework,
    radius,
    dx,
    dt,
    n_centers,
    memory,
    validate,
    search,
    save=None,
    epsilons=EPSILONS,
    alphas=ALPHAS,
    dry_depth=None,
) -> dict:
    """Choose epsilon and alpha at one sweep point by validation, and test the choice.

    Parameters
    ----------
    framework : str
        A registered framework.
    radius : int or "auto"
        The framework's stencil radius.
    dx, dt : float
        The framework's spacing and time step (scaled units).
    n_centers : int
        RBF centres.
    memory : str or None
        Cache folder of the solver's runs.
    validate : sequence of float
        Aspect ratios of the validation columns.
    search : {"grid", "coordinate"}
        Every pair of the grid, or every epsilon at ``FIRST_ALPHA`` and then every
        alpha at the best epsilon.
    save : str, optional
        Folder for the A = 2 forecast of every candidate and the solver's reference
        (``.npz``), for diagnostics.
    epsilons, alphas : sequence of float, default=EPSILONS, ALPHAS
        The grid.
    dry_depth : float, optional
        The framework's ``dry_depth``; its default if None.

    Returns
    -------
    dict
        The chosen pair, its A = 2 summary, the radius, the Courant number and every
        candidate's validation and test errors.
    """
    tried: dict[tuple, dict] = {}

    def evaluate(epsilon, alpha):
        if (epsilon, alpha) in tried:
            return tried[(epsilon, alpha)]
        start = time.perf_counter()
        forecaster = _fit(framework, radius, dx, dt, epsilon, alpha, n_centers, memory, dry_depth)
        row, pred, ref = _candidate(forecaster, validate)
        stencil = forecaster.pipeline_[0]
        row.update(epsilon=epsilon, alpha=alpha, seconds=time.perf_counter() - start)
        row["radius"] = stencil.stencil_radius()
        row["courant_number"] = stencil.courant_number_
        if row["test_rmse"] is not None:
            row["final_profile_error"] = final_profile_error(ref, pred)
            row["runout_error"] = runout_error(ref, pred)
        row["mass_drift"] = mass_drift(pred)
        if save is not None:
            os.makedirs(save, exist_ok=True)
            pred.save(os.path.join(save, f"eps{epsilon:g}_alpha{alpha:g}.npz"), overwrite=True)
            ref_path = os.path.join(save, "reference.npz")
            if not os.path.exists(ref_path):
                ref.save(ref_path)
        tried[(epsilon, alpha)] = row
        return row

    if search == "grid":
        for epsilon in epsilons:
            for alpha in alphas:
                evaluate(epsilon, alpha)
    else:
        first_alpha = FIRST_ALPHA if FIRST_ALPHA in alphas else alphas[0]
        first = [evaluate(epsilon, first_alpha) for epsilon in epsilons]
        best_epsilon = min(first, key=_rank)["epsilon"]
        for alpha in alphas:
            evaluate(best_epsilon, alpha)
    candidates = list(tried.values())
    chosen = min(candidates, key=_rank)
    return {
        "epsilon": chosen["epsilon"],
        "alpha": chosen["alpha"],
        "validation_rmse": chosen["validation_rmse"],
        "rmse": chosen["test_rmse"],
        "rollout_status": chosen["test_status"],
        "final_profile_error": chosen.get("final_profile_error"),
        "runout_error": chosen.get("runout_error"),
        "mass_drift": chosen["mass_drift"],
        "radius": chosen["radius"],
        "courant_number": chosen["courant_number"],
        "candidates": candidates,
    }


def tuned_sensitivity(args, radius) -> dict:
    """Both sweeps with epsilon and alpha tuned per point (``--tune``); see the module
    docstring.  Resumes from ``args.output`` when it holds points of the same setup."""
    settings = ExperimentSettings.paper()
    l0 = column_width_from_aspect_ratio(TEST)
    solve = _solver(args.memory)
    t_end = solve(TEST, dx=settings.solver_dx).t_rest
    validate = [float(a) for a in args.validate.split(",")]
    epsilons = [float(e) for e in args.epsilons.split(",")]
    alphas = [float(a) for a in args.alphas.split(",")]
    setup = {
        "framework": args.framework,
        "radius_setting": args.radius,
        "epsilons": epsilons,
        "alphas": alphas,
        "dry_depth": args.dry_depth,
        "n_centers": args.n_centers,
        "search": args.search,
        "validate": validate,
        "train": list(TRAIN),
        "test": TEST,
        "l0": l0,
        "t_end": t_end,
    }
    out = {**setup, "points": []}
    if os.path.exists(args.output):
        with open(args.output) as fh:
            old = json.load(fh)
        if all(old.get(k) == v for k, v in setup.items() if k not in ("l0", "t_end")):
            out["points"] = old.get("points", [])
    done = {p["point"] for p in out["points"]}
    only = None if args.points is None else set(args.points.split(";"))
    seen: dict[tuple, dict] = {(p["dx_over_l0"], p["dt_over_t_end"]): p for p in out["points"]}
    todo = [
        (label, rx, rt)
        for label, rx, rt in sweep_points(settings)
        if label not in done and (only is None or label in only)
    ]
    bar = progress(args, len(todo), "tuned sensitivity", unit="point")
    for label, rx, rt in todo:
        start = time.perf_counter()
        if (rx, rt) in seen:  # dx 1/50 at dt 1/400 is the same point as dt 1/400 at dx 1/50
            result = {k: v for k, v in seen[(rx, rt)].items() if k not in ("point",)}
        else:
            save = (
                None
                if args.save_forecasts is None
                else os.path.join(args.save_forecasts, label.replace(" ", "_").replace("/", "-"))
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the grid visits unstable settings on purpose
                result = tune_point(
                    args.framework, radius, rx * l0, rt * t_end, args.n_centers,
                    args.memory, validate, args.search, save, epsilons, alphas, args.dry_depth,
                )  # fmt: skip
            result.update(dx_over_l0=rx, dt_over_t_end=rt)
            result["coarse_solver_rmse"] = coarse_solver_rmse(rx * l0, rt * t_end, args.memory)
        point = {"point": label, **result}
        seen[(rx, rt)] = point
        out["points"].append(point)
        rmse = "failed" if point["rmse"] is None else f"{point['rmse']:.4f}"
        bar.update(what=label)
        bar.write(
            f"{label}: epsilon {point['epsilon']:g}, alpha {point['alpha']:g}, radius "
            f"{point['radius']}, validation {point['validation_rmse']}, RMSE/h0 {rmse} "
            f"({point['rollout_status']}; {time.perf_counter() - start:.0f} s); the bundled "
            f"solver alone on the same grid {point['coarse_solver_rmse']:.4f}"
        )
        with open(args.output, "w") as fh:
            json.dump(out, fh, indent=2, default=float)
    bar.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--framework", default="eulerian")
    parser.add_argument("--radius", default="1")
    parser.add_argument("--epsilon", type=float, default=10.0)
    parser.add_argument("--alpha", type=float, default=1e-4)
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--output", default="sensitivity.json")
    parser.add_argument("--figures", default=None)
    parser.add_argument("--memory", default=None)
    parser.add_argument(
        "--tune", action="store_true", help="choose epsilon and alpha per point by validation"
    )
    parser.add_argument("--search", choices=("coordinate", "grid"), default="coordinate")
    parser.add_argument("--validate", default="1.75,2.25", help="validation aspect ratios")
    parser.add_argument("--epsilons", default=",".join(f"{e:g}" for e in EPSILONS))
    parser.add_argument("--alphas", default=",".join(f"{a:g}" for a in ALPHAS))
    parser.add_argument(
        "--dry-depth", type=float, default=None, help="with --tune: the framework's dry_depth"
    )
    parser.add_argument(
        "--points", default=None, help="with --tune: labels like 'dt 1/250;dx 1/50'"
    )
    parser.add_argument(
        "--save-forecasts", default=None, help="with --tune: folder for the A = 2 forecasts"
    )
    parser.add_argument(
        "--flux-baseline",
        default=None,
        help="the conservative framework's flux_baseline (default: the framework's); the "
        "whole-flux runs in docs/figures/levers predate the baseline: --flux-baseline none",
    )
    add_quiet(parser)
    args = parser.parse_args()
    radius = args.radius if args.radius == "auto" else int(args.radius)
    if args.flux_baseline is not None:
        FRAMEWORK_PARAMS["flux_baseline"] = args.flux_baseline
    if args.tune:
        tuned_sensitivity(args, radius)
        return
    settings = ExperimentSettings(dx=0.01, dt=0.005, n_centers=args.n_centers, solver_dx=0.005)
    params = {"epsilon": args.epsilon, "alpha": args.alpha}
    out = sensitivity(
        settings,
        params,
        args.memory,
        args.figures,
        args.framework,
        radius,
        FRAMEWORK_PARAMS,
        verbose=terminal_verbose(args.quiet),
    )
    for key, ratio in (("dx", "dx_over_l0"), ("dt", "dt_over_t_end")):
        for r in out[key]:
            dx, dt = _point_steps(out, key, r[ratio])
            r["coarse_solver_rmse"] = coarse_solver_rmse(dx, dt, args.memory)
    with open(args.output, "w") as fh:
        json.dump(out, fh, indent=2, default=float)
    for key, ratio in (("dx", "dx_over_l0"), ("dt", "dt_over_t_end")):
        for r in out[key]:
            rmse = "failed" if r["rmse"] is None else f"{r['rmse']:.4f}"
            print(
                f"{key} 1/{1 / r[ratio]:.0f}: RMSE/h0 {rmse}, radius {r['radius']}, "
                f"C = {r['courant_number']:.2f}, {r['rollout_status']}; the bundled solver "
                f"alone on the same grid {r['coarse_solver_rmse']:.4f}"
            )


def _solver(memory):
    """``simulate_collapse``, cached in ``memory`` when it is given."""
    if memory is None:
        return simulate_collapse
    from joblib import Memory

    return Memory(memory, verbose=0).cache(simulate_collapse)


def _point_steps(out: dict, key: str, ratio: float) -> tuple[float, float]:
    """``dx`` and ``dt`` of a sweep point."""
    if key == "dx":
        return ratio * out["l0"], out["fixed_dt"] * out["t_end"]
    return out["fixed_dx"] * out["l0"], ratio * out["t_end"]


def coarse_solver_rmse(dx: float, dt: float, memory=None) -> float:
    """RMSE/h0 (eq. 18) of the bundled solver run on the learned model's own grid
    (``dx``, outputs every ``dt``) against the sweep's reference (the solver at
    ``min(0.005, dx / 2)``), at A = 2: what a learned stepper on that grid has to beat.

    Parameters
    ----------
    dx, dt : float
        The point's grid spacing and time increment, in the scaled units.
    memory : str, optional
        Folder of a joblib cache of the solver's runs.

    Returns
    -------
    float
    """
    solve = _solver(memory)
    reference = solve(TEST, dx=min(0.005, dx / 2), output_interval=dt)
    coarse = solve(TEST, dx=dx, output_interval=dt, t_end=float(reference.t[-1]))
    return rollout_rmse(reference, coarse)


if __name__ == "__main__":
    main()
