"""How does :func:`skgranular.fit_recipe` behave on a material no file of the package holds?

Makes synthetic data the way a newcomer has them: columns of one height (h0 = 0.1 m)
and several widths in metres (``PhysicalColumn``), run by the bundled solver at other
friction angles than the package's (and, for one material, with the rate-dependent
``inertial_friction`` the plain solver lacks), sampled on 2.5 mm bins every 5 ms, with
Gaussian noise of 0.005 h0 on the heights where there is material (``--dry-bed``: on the
dry bed too), clipped at 0, each profile then scaled back to the column's mass.  The
first material goes through the package's CSV writer in metres and back through
:func:`~skgranular.load_profiles`.  The recipe is fitted on A = 0.5, 1, 2, 4 (a small
search by default, ``--full`` the default one); each training column, each held-out
column inside the range (A = 0.75, 1.5, 3) and two columns of another material (the
package's angles, a strong rate-dependent friction) are then forecast.  Per column the
study prints: the share of the rollout's stencil states that are novel
(:mod:`skgranular.forecasting.extrapolation`, the forecast's ``settings["novel_share"]``)
against the model's ``extrapolation_share``, and whether the forecaster's default share
(0.1) would have warned; the one-step error on the data's steps against
``material_tolerance``; the ``ExtrapolationWarning`` s raised (novelty, width, material);
RMSE/h0 (eq. 18, ``data_rmse``) against the noise-free truth, beside the bundled solver
at the friction angles the recipe fitted to the training columns, and the novelty share
of that solver run (a physically consistent trajectory) against the same model.

Run by hand: ``python benchmarks/studies/new_material.py`` (about 3 minutes on the
2-core machine with one other job; ``--full`` about 8 minutes; ``--materials steep``
for one material; ``--output FILE.json`` writes the table).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
import warnings

import numpy as np

from skgranular import (
    CollapseTrajectory,
    PhysicalColumn,
    TwoGridForecaster,
    fit_recipe,
    load_profiles,
    simulate_collapse,
)
from skgranular.exceptions import ExtrapolationWarning
from skgranular.forecasting.calibration import with_friction_angles
from skgranular.forecasting.extrapolation import forecast_novelty
from skgranular.forecasting.rollout import framework_of
from skgranular.io import save_profiles
from skgranular.metrics import data_rmse

H0 = 0.1  # m
BIN = 0.0025  # m
FRAME = 0.005  # s
NOISE = 0.005  # of h0
TRAIN = (0.5, 1.0, 2.0, 4.0)
HELD = (0.75, 1.5, 3.0)
#: name: (internal, basal friction angle in degrees, inertial friction, through a CSV)
MATERIALS = {
    "steep": (35.0, 18.0, 0.0, True),
    "low": (20.0, 12.0, 0.0, False),
    "rate": (30.0, 20.0, 1.0, False),
}
#: The material unlike every one of them, for the warnings.
OTHER = (27.4, 22.0, 2.0)
SMALL_SEARCH = {
    "smoothing": (0, 2),
    "flux_baseline": ("none", "rusanov", "solver"),
    "epsilon": (3.0, 10.0, 30.0),
}


def truth_of(aspect, phi, delta, inertial, t_end=None) -> CollapseTrajectory:
    column = PhysicalColumn(H0, H0 / aspect, phi, delta)
    return simulate_collapse(
        column=column,
        dx=BIN / column.length_scale,
        output_interval=FRAME / column.time_scale,
        inertial_friction=inertial,
        t_end=t_end,
    )


def noisy(truth: CollapseTrajectory, rng, dry_bed=False) -> CollapseTrajectory:
    """The truth with Gaussian noise on its heights where it is wet (everywhere, the dry
    bed included, with ``dry_bed``), clipped at 0, each profile scaled to its mass."""
    noise = NOISE * rng.standard_normal(truth.h.shape)
    wet = np.ones(truth.h.shape, bool) if dry_bed else truth.h > 0
    h = np.clip(truth.h + np.where(wet, noise, 0.0), 0.0, None)
    h *= truth.mass()[:, None] / (h.sum(axis=1, keepdims=True) * truth.dx)
    u = np.where(h > 0, truth.u, 0.0)
    return CollapseTrajectory(
        t=truth.t,
        x=truth.x,
        h=h,
        u=u,
        column_width=truth.column_width,
        aspect_ratio=truth.aspect_ratio,
        settings={k: v for k, v in truth.settings.items() if k in ("physical_column", "dx")},
    )


def through_csv(traj: CollapseTrajectory, folder: str, name: str) -> CollapseTrajectory:
    path = os.path.join(folder, f"{name}.csv")
    save_profiles(traj, path, units="physical", overwrite=True)
    column = traj.to_physical().column
    return load_profiles(
        path,
        h0=column.height,
        internal_friction_angle=column.internal_friction_angle,
        basal_friction_angle=column.basal_friction_angle,
        g=column.g,
    )


def part_for(model, traj):
    """The forecaster whose one-step error and novelty judge ``traj``: of an average, its
    first member (the members share the tolerance and the share); of two grids, the part
    that forecasts it."""
    model = (getattr(model, "members_", None) or [model])[0]
    if isinstance(model, TwoGridForecaster):
        [which] = model.models_for([traj])
        return model.wide_ if which == "wide" else model.narrow_
    return model


def forecast_and_novelty(model, traj):
    """The forecast, the novel share of its states, and the warnings predict raises."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        [forecast] = model.predict([traj], on_failure="flag")
    part = part_for(model, traj)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one_step = part._material_error(traj, part.pipeline_)
    messages = [str(w.message) for w in caught if issubclass(w.category, ExtrapolationWarning)]
    return forecast, forecast.settings["novel_share"], part, one_step, messages


def novelty_of(part, trajectory):
    """The share of a trajectory's stencil states (in the model's units, on its grid and
    steps) that are novel to the model: for a run of the solver, how far a physically
    consistent trajectory goes from the training states."""
    pipe = part.pipeline_
    own, _ = part._in_similar_units(part._in_model_angles(trajectory), pipe)
    return forecast_novelty(part.training_range_, pipe, framework_of(pipe), own)


def kinds(messages):
    out = []
    for m in messages:
        if "left the training data" in m:
            out.append("novel")
        elif "extrapolates" in m:
            out.append("width")
        elif "unlike the material" in m or "cannot be checked" in m:
            out.append("material")
    return ",".join(out) or "-"


def solver_at(truth, angles, inertial=0.0):
    """The bundled solver at fitted angles (Coulomb alone), in the truth's units."""
    column = truth.to_physical().column
    fitted = PhysicalColumn(column.height, column.width, *angles, column.g)
    run = simulate_collapse(
        column=fitted,
        dx=BIN / fitted.length_scale,
        output_interval=FRAME / fitted.time_scale,
        inertial_friction=inertial,
    )
    return with_friction_angles(run, column.internal_friction_angle, column.basal_friction_angle)


def study(name, spec, args, folder):
    phi, delta, inertial, csv = spec
    rng = np.random.default_rng(0)
    truths = {a: truth_of(a, phi, delta, inertial) for a in (*TRAIN, *HELD)}
    data = {a: noisy(t, rng, args.dry_bed) for a, t in truths.items()}
    if csv:
        data = {a: through_csv(d, folder, f"{name}_A{a:g}") for a, d in data.items()}
    train = [data[a] for a in TRAIN]
    t0 = time.perf_counter()
    kwargs = {} if args.full else {"search_space": SMALL_SEARCH, "n_rounds": 1}
    model = fit_recipe(train, n_centers=args.n_centers, n_jobs=1, **kwargs)
    seconds = time.perf_counter() - t0
    recipe = model.recipe_
    calibration = recipe["calibration"]
    angles = (calibration["internal_friction_angle"], calibration["basal_friction_angle"])
    print(
        f"\n{name}: phi={phi:g} delta={delta:g} c={inertial:g}{' (via CSV)' if csv else ''}; "
        f"fitted in {seconds:.0f} s, {type(model).__name__}, choice "
        f"{ {k: v for k, v in recipe['choice'].items()} }, calibrated angles "
        f"({angles[0]:.1f}, {angles[1]:.1f}); validation RMSE/h0 "
        f"{recipe['validation_rmse']:.4f}"
    )
    print(
        f"{'column':>12} {'novel':>6} {'share':>6} {'at 0.1':>6} {'1-step':>6} {'tol':>6} "
        f"{'warned':>14} {'learned':>8} {'solver':>8} {'novel':>6}"
    )
    rows = []
    others = {a: noisy(truth_of(a, *OTHER, t_end=4.0), rng, args.dry_bed) for a in (1.0, 2.0)}
    for role, a, traj in (
        *(("train", a, data[a]) for a in TRAIN),
        *(("held", a, data[a]) for a in HELD),
        *(("other", a, t) for a, t in others.items()),
    ):
        forecast, share, part, one_step, messages = forecast_and_novelty(model, traj)
        truth = truths.get(a) if role != "other" else None
        learned = solver = solver_novel = math.nan
        if truth is not None:
            run = solver_at(truth, angles)
            learned, solver = data_rmse(forecast, truth), data_rmse(run, truth)
            solver_novel = novelty_of(part, run)
        print(
            f"{role + ' A=' + format(a, 'g'):>12} {share:6.3f} {part.extrapolation_share:6.3f} "
            f"{'warns' if share > 0.1 else '-':>6} {one_step:6.3f} {part.material_tolerance:6.3f} "
            f"{kinds(messages):>14} {learned:8.4f} {solver:8.4f} {solver_novel:6.3f}"
        )
        rows.append(
            {
                "material": name, "role": role, "aspect_ratio": a, "novel_share": share,
                "extrapolation_share": part.extrapolation_share, "one_step_error": one_step,
                "material_tolerance": part.material_tolerance, "warnings": messages,
                "rmse_learned": learned, "rmse_solver": solver, "solver_novel_share": solver_novel,
                "status": str(forecast.rollout_status.cause),
            }
        )  # fmt: skip
    return rows, recipe


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", nargs="+", default=list(MATERIALS), choices=MATERIALS)
    parser.add_argument("--full", action="store_true", help="the recipe's default search")
    parser.add_argument("--n-centers", type=int, help="800, or 2000 with --full")
    parser.add_argument("--dry-bed", action="store_true", help="noise on the dry bed too")
    parser.add_argument("--output", help="write the table as JSON here")
    args = parser.parse_args()
    if args.n_centers is None:
        args.n_centers = 2000 if args.full else 800
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in args.materials:
            found, _ = study(name, MATERIALS[name], args, folder)
            rows += found
    if args.output:
        with open(args.output, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
