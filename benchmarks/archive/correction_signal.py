"""How much of the solver-flux correction a regressor can learn, at sweep points of A = 2.

With ``flux_baseline="solver_flux"`` the conservative framework learns the difference
between the exact face fluxes of the sweep's reference (the solver at half the spacing,
remapped) and the bundled solver's own fluxes on the coarse grid.  This script asks
whether that correction is learnable, in two ways:

* **one step**: collect the site rows of A = 1.5 and 2.5 (training) and A = 2 (held
  out) at a point, fit a regressor to the flux correction and report
  ``R^2 = 1 - mean((y - f)^2) / mean(y^2)`` on the held-out rows, against a model that
  predicts no correction (positive: the fit beats zero), and on up to 20 000 training
  rows (in-sample).  The multiquadric RBF of the paper (``--n-centers`` centres, the
  square system on them) over a grid of epsilon and alpha, and scikit-learn's
  ``KNeighborsRegressor`` on every row;
* **rollout**: RMSE/h0 (eq. 18) and runout error of the A = 2 forecast with the
  correction of ``KNeighborsRegressor`` against the correction of zero (the coarse
  solver itself), and with the correction learned from rows whose velocities are the
  solver's own (:class:`TrackedVelocities`); with ``--pure``, also the purely learned
  steppers of ``PURE`` with the neighbours as their regressor.

    python benchmarks/archive/correction_signal.py --memory CACHE \\
        --pure --output docs/figures/levers/correction_signal.json

The points (``--points``, labels as in ``benchmarks/studies/sensitivity.py``) default to the
sweeps' shared point dx/l0 = 1/50, dt/t_end = 1/400, the long steps dt/t_end = 1/100
and dt/t_end = 1/250, where every candidate of the tuned Eulerian sweep failed.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from fractions import Fraction

import numpy as np
from joblib import Memory
from sklearn.dummy import DummyRegressor
from sklearn.neighbors import KNeighborsRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    ConservativeStencilTransformer,
    MultiquadricRBFRegressor,
    simulate_collapse,
)
from skgranular.core._resample import remap_profiles, resample_times
from skgranular.core.scaling import column_width_from_aspect_ratio
from skgranular.experiments import SENSITIVITY_TRAIN, ExperimentSettings
from skgranular.learning.frameworks import FRAMEWORKS, solver_step
from skgranular.learning.frameworks.conservative import VELOCITY_DEPTH, face_fluxes
from skgranular.learning.frameworks.eulerian import eulerian_rows
from skgranular.metrics import rollout_rmse, runout_error

TRAIN = SENSITIVITY_TRAIN
TEST = 2.0
EPSILONS = (3.0, 100.0, 1000.0)
ALPHAS = (1e-4, 1e-2, 1.0)


def r_squared(y: np.ndarray, pred: np.ndarray) -> float:
    """``1 - mean((y - pred)^2) / mean(y^2)``: the share of the correction's power a
    fit removes, against predicting zero (1 exact, 0 no better than zero).

    >>> r_squared(np.array([1.0, -1.0]), np.array([0.5, -0.5]))
    0.75
    """
    return float(1.0 - np.mean((y - pred) ** 2) / np.mean(y**2))


def _label_ratio(label: str) -> tuple[str, float]:
    kind, frac = label.split()
    return kind, float(Fraction(frac))


def point_steps(label: str, settings: ExperimentSettings, l0: float, t_end: float):
    """``dx`` and ``dt`` of a sweep point such as ``"dt 1/250"``."""
    kind, ratio = _label_ratio(label)
    if kind == "dx":
        return ratio * l0, settings.fixed_dt * t_end
    return settings.fixed_dx * l0, ratio * t_end


def one_step(stencil, solve, dx, dt, n_centers, k) -> dict:
    """Held-out and in-sample R^2 of the flux correction for every regressor."""
    ref_dx = min(0.005, dx / 2)
    trajs = [solve(aspect_ratio=a, dx=ref_dx, output_interval=dt) for a in (*TRAIN, TEST)]
    X, y, _ = stencil.collect(trajs[:-1])
    Xt, yt, _ = stencil.collect(trajs[-1])
    y, yt = y[:, 0], yt[:, 0]
    scaler = StandardScaler().fit(X)
    Xs, Xts = scaler.transform(X), scaler.transform(Xt)
    inside = np.random.default_rng(0).permutation(len(Xs))[:20_000]
    out = {
        "n_rows": len(Xs),
        "n_test_rows": len(Xts),
        "correction_rms": float(np.sqrt(np.mean(y**2))),
        "correction_abs_quantiles": {
            q: float(np.quantile(np.abs(y), float(q))) for q in ("0.5", "0.99", "1.0")
        },
        "fits": [],
    }
    models = [
        (
            f"rbf epsilon {e:g} alpha {a:g}",
            MultiquadricRBFRegressor(epsilon=e, alpha=a, n_centers=n_centers, random_state=0),
        )
        for e in EPSILONS
        for a in ALPHAS
    ]
    models.append((f"knn {k}", KNeighborsRegressor(k, weights="distance")))
    for name, model in models:
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ill-conditioned corners of the grid, on purpose
            model.fit(Xs, y)
            held_out = r_squared(yt, model.predict(Xts))
            # distance-weighted neighbours return every training row itself: no in-sample
            in_sample = None if name.startswith("knn") else r_squared(
                y[inside], model.predict(Xs[inside])
            )  # fmt: skip
        out["fits"].append(
            {
                "model": name,
                "held_out_r2": held_out,
                "in_sample_r2": in_sample,
                "seconds": time.perf_counter() - start,
            }
        )
        print(f"  {name}: held-out R^2 {held_out:.3f}, in-sample {in_sample}", flush=True)
    return out


class TrackedVelocities(ConservativeStencilTransformer):
    """Solver-flux rows whose velocities are the solver's own along the data's heights.

    In a solver-flux rollout the velocities are the coarse solver's, not the data's, so
    a correction learned from the data's velocities is applied at velocities it never
    saw.  Here the rows carry the velocities a rollout would have if its heights were
    the data's: ``U^{n+1}`` is the solver's step from ``(H^n, U^n)``, starting at the
    data's ``U^0``; the targets are the data's face fluxes less the solver's from those
    states.  A training lever of the kind "rows from the states the rollout visits".
    """

    def _collect_one(self, traj):
        _, n_points = self._grid(traj)
        _, h, u = resample_times(traj, self.dt)
        H, U = remap_profiles(traj.x, h, u, self.dx, n_points)
        tracked = np.empty_like(U)
        tracked[0] = U[0]
        for n in range(H.shape[0] - 1):
            _, u_next = solver_step(H[n][None], tracked[n][None], float(self.dx), float(self.dt))
            tracked[n + 1] = np.where(H[n + 1] > VELOCITY_DEPTH, u_next[0], 0.0)
        rows = eulerian_rows(H[:-1], tracked[:-1], self.stencil_radius())
        flux_base, _ = self._baselines(H[:-1], tracked[:-1], rows)
        flux = face_fluxes(H[:-1], H[1:]).ravel() - flux_base
        return rows, np.stack((flux, np.zeros_like(flux)), axis=1)


def forecast_test(pipe, dx, memory) -> tuple[dict, CollapseForecaster]:
    """Fit a pipeline's forecaster on ``TRAIN`` and score its ``TEST`` forecast: the
    rollout's status, RMSE/h0 (eq. 18) and runout error (None for a failed rollout)."""
    fc = CollapseForecaster(pipe, solver_dx=min(0.005, dx / 2), memory=memory, on_failure="flag")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the rollout's own warnings; its status is kept
        fc.fit(list(TRAIN))
        (pred,), (ref,) = fc.forecast_with_reference([TEST])
    status = pred.settings["rollout_status"]
    ok = status == "ok"
    scores = {
        "status": status,
        "rmse": rollout_rmse(ref, pred) if ok else None,
        "runout_error": runout_error(ref, pred) if ok else None,
    }
    return scores, fc


def rollouts(dx, dt, memory, k) -> dict:
    """A = 2 forecasts with no correction, the neighbours', and the tracked-velocity ones."""
    out = {}
    rbf = MultiquadricRBFRegressor(epsilon=100.0, alpha=1e-2, n_centers=10_000, random_state=0)
    for name, framework, model in (
        (
            "zero",
            ConservativeStencilTransformer,
            DummyRegressor(strategy="constant", constant=[0.0, 0.0]),
        ),
        (f"knn {k}", ConservativeStencilTransformer, KNeighborsRegressor(k, weights="distance")),
        (
            f"tracked velocities, knn {k}",
            TrackedVelocities,
            KNeighborsRegressor(k, weights="distance"),
        ),
        ("tracked velocities, rbf epsilon 100 alpha 0.01", TrackedVelocities, rbf),
    ):
        pipe = make_pipeline(
            framework(dx=dx, dt=dt, radius=1, flux_baseline="solver_flux"),
            StandardScaler(),
            model,
        )
        out[name], _ = forecast_test(pipe, dx, memory)
        print(f"  rollout, {name} correction: {out[name]}", flush=True)
    return out


#: Purely learned steppers tried with the neighbours (``--pure``): framework, radius,
#: framework parameters.
PURE = (
    ("eulerian", "auto", {}),
    ("conservative", 3, {"flux_baseline": "rusanov"}),
    ("conservative", "auto", {"flux_baseline": "rusanov_substepped"}),
)


def pure_rollouts(dx, dt, memory, k) -> list[dict]:
    """A = 2 forecasts of purely learned steppers whose regressor is the neighbours."""
    out = []
    for framework, radius, params in PURE:
        pipe = make_pipeline(
            FRAMEWORKS[framework](dx=dx, dt=dt, radius=radius, **params),
            StandardScaler(),
            KNeighborsRegressor(k, weights="distance"),
        )
        scores, fc = forecast_test(pipe, dx, memory)
        row = {
            "framework": framework,
            "radius": fc.pipeline_[0].stencil_radius(),
            **params,
            **scores,
        }
        out.append(row)
        print(f"  purely learned, neighbours: {row}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", default="dx 1/50;dt 1/100;dt 1/250")
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--neighbours", type=int, default=5)
    parser.add_argument("--memory", default=None)
    parser.add_argument("--rollouts-only", action="store_true", help="skip the one-step fits")
    parser.add_argument(
        "--pure", action="store_true", help="also roll out purely learned steppers (PURE)"
    )
    parser.add_argument("--output", default="correction_signal.json")
    args = parser.parse_args()
    settings = ExperimentSettings.paper()
    solve = simulate_collapse if args.memory is None else Memory(args.memory, verbose=0).cache(
        simulate_collapse
    )  # fmt: skip
    l0 = column_width_from_aspect_ratio(TEST)
    t_end = solve(aspect_ratio=TEST, dx=settings.solver_dx).t_rest
    result = {"train": list(TRAIN), "test": TEST, "n_centers": args.n_centers, "points": []}
    for label in args.points.split(";"):
        dx, dt = point_steps(label, settings, l0, t_end)
        print(f"{label}: dx {dx:.5g}, dt {dt:.5g}", flush=True)
        stencil = ConservativeStencilTransformer(
            dx=dx, dt=dt, radius=1, flux_baseline="solver_flux"
        )
        point = {"point": label, "dx": dx, "dt": dt}
        if not args.rollouts_only:
            point.update(one_step(stencil, solve, dx, dt, args.n_centers, args.neighbours))
        point["rollout"] = rollouts(dx, dt, args.memory, args.neighbours)
        if args.pure:
            point["purely_learned"] = pure_rollouts(dx, dt, args.memory, args.neighbours)
        result["points"].append(point)
        with open(args.output, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
