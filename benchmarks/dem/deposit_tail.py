"""Where the learned runouts at 99 % of the mass go wrong: the deposit's thin tail.

The recipe's runouts at 95 % of the mass sit near the DEM's, those at 99 % fall short on
most held-out columns and run long on glass A = 6 (``benchmark_recipe.py``).  This
study refits the recipe's chosen configuration of one material (its main grid, one
model, ``random_state=0``: the first member of an average) on the benchmark's training
columns and, for each held-out column, prints the runouts at 95 % and 99 % of the mass,
the length of the tail between them, and the share of the mass lying in a film thinner
than ``FILM`` h0 beyond the 95 % front, for the DEM's replica mean and for the forecast.
With the ``"solver"`` baseline a dry stencil still carries the solver's flux; the
forecast is then rolled out again with no flux at dry stencils (the model unchanged),
to measure what the solver's film adds.  With ``--folds`` it also scores that variant as
the recipe scores its candidates, by leave-one-column-out on the training columns
(eq. 18 times one plus the relative runout error), at several dry depths, beside the
framework as it is.

    python benchmarks/dem/deposit_tail.py                    # glass, seconds
    python benchmarks/dem/deposit_tail.py --material sand --folds   # seconds
"""

from __future__ import annotations

import argparse
import sys
import warnings
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from band_coverage import recipe_choice  # noqa: E402
from benchmark_recipe import runout  # noqa: E402

from skgranular.core.quantities import mass_fronts  # noqa: E402
from skgranular.forecasting import recipe  # noqa: E402
from skgranular.forecasting.recipe import RecipeChoice, _forecaster, _spacing  # noqa: E402
from skgranular.io.dem_benchmark import load_dem_benchmark_split  # noqa: E402
from skgranular.learning.frameworks import conservative  # noqa: E402
from skgranular.learning.frameworks.state import FrameworkState, StepResult  # noqa: E402

#: A film: heights below this (scaled by h0).
FILM = 0.01
#: The dry depths of the fold scores (``--folds``).
DRY_DEPTHS = (0.002, 0.005, 0.02, 0.05)


def film_share(traj) -> float:
    """Share of the final mass in heights below ``FILM`` beyond the 95 % front."""
    h = traj.h[-1]
    beyond = (traj.x > mass_fronts(traj, 0.95)[-1]) & (h < FILM)
    return float(h[beyond].sum() / h.sum())


class NoDryFlux(conservative.ConservativeStencilTransformer):
    """The conservative framework with no flux at dry stencils, whatever the baseline."""

    def advance(self, state, predictor, cache=None):
        rows = conservative.eulerian_rows(state.h[None, :], state.u[None, :], self.stencil_radius())
        pred, wet = self.site_predictions(predictor, rows, cache)
        flux_base, u_base = self._baselines(state.h[None, :], state.u[None, :], rows)
        flux = conservative.limit_fluxes(state.h, np.where(wet, pred[:, 0] + flux_base, 0.0))
        h_new = np.maximum(state.h - (flux - np.concatenate(([0.0], flux[:-1]))), 0.0)
        u_new = np.where(h_new > conservative.VELOCITY_DEPTH, pred[:, 1] + u_base, 0.0)
        return StepResult(FrameworkState(state.t + self.dt, state.x, h_new, u_new), h_new, wet)


def fold_scores(choice: RecipeChoice, trajs: list) -> None:
    """The recipe's validation score of ``choice`` at every dry depth of
    :data:`DRY_DEPTHS`, with the solver's flux at dry stencils and without it."""
    spacing = _spacing(trajs, choice.friction_angles)
    # the recipe's interior folds: every column but the narrowest and the widest (a
    # column with its replicas, as the recipe groups them)
    group = recipe._width_groups(trajs)
    left_out = [k for k in range(len(trajs)) if 0 < group[k] < max(group)]
    print("\n| dry stencils | dry depth | fold score | folds' eq. 18 | folds' runout error |")
    print("|---" * 5 + "|")
    for name, cls in (
        ("solver's flux", conservative.ConservativeStencilTransformer),
        ("no flux", NoDryFlux),
    ):
        recipe.FRAMEWORKS["conservative"] = cls
        try:
            for depth in DRY_DEPTHS:
                candidate = replace(choice, dry_depth=depth)
                folds = [recipe._fold(candidate, trajs, k, spacing, 2000, 0) for k in left_out]
                print(
                    f"| {name} | {depth:g} | {recipe._score(folds, 'rmse_runout'):.4f} | "
                    + ", ".join(f"{f[0]:.3f}" for f in folds)
                    + " | "
                    + ", ".join(f"{f[1]:.3f}" for f in folds)
                    + " |"
                )
        finally:
            recipe.FRAMEWORKS["conservative"] = conservative.ConservativeStencilTransformer


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", default="glass")
    parser.add_argument(
        "--folds", action="store_true", help="score the variants on the training folds too"
    )
    args = parser.parse_args(argv)
    choice = recipe_choice(args.material)
    train, held = load_dem_benchmark_split(args.material)
    trajs = [c.mean for c in train]
    model = _forecaster(choice, trajs, _spacing(trajs, choice.friction_angles), 2000, 0)
    print(f"{args.material}: {choice}")
    print(
        "| A | DEM 95 % | DEM 99 % | DEM tail | DEM film | learned 95 % | learned 99 % "
        "| learned tail | learned film | no dry flux: 99 % | rolled out |"
    )
    print("|---" * 11 + "|")
    for column in held:
        mean = column.mean
        [guess] = model.predict([mean], on_failure="flag")
        framework = model.pipeline_[0]
        framework.__class__ = NoDryFlux  # the fitted framework, its dry stencils still
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                [dry] = model.predict([mean], on_failure="flag")
        finally:
            framework.__class__ = conservative.ConservativeStencilTransformer
        failed = [str(w.message).split(":")[0] for w in caught if "failed" in str(w.message)]
        row = [
            runout(mean, 0.95),
            runout(mean, 0.99),
            runout(mean, 0.99) - runout(mean, 0.95),
            film_share(mean),
            runout(guess, 0.95),
            runout(guess, 0.99),
            runout(guess, 0.99) - runout(guess, 0.95),
            film_share(guess),
            runout(dry, 0.99),
        ]
        print(
            f"| {column.aspect_ratio:g} | "
            + " | ".join(f"{v:.3f}" for v in row)
            + f" | {'no' if failed else 'yes'} |"
        )
    if args.folds:
        fold_scores(choice, trajs)


if __name__ == "__main__":
    main()
