"""Screen of the conservative framework's design choices on the validation columns.

Which stencil feeds a face, which flux the model corrects, and what the velocity
target is: every variant is the conservative framework (exact face-flux targets,
limited fluxes, mass to round-off) with one of

* stencil: ``cell``, cells ``i - r .. i + r`` (the library's), or ``wide``, cells
  ``i - r .. i + r + 1``, centred on the face ``i + 1/2``;
* baseline: the flux the model corrects: ``none``, ``upwind`` (donor cell by the
  face velocity), ``central`` (mean of ``h u``), ``rusanov`` and ``hll`` (the
  library's :func:`~skgranular.solver.fluxes.rusanov_flux` and
  :func:`~skgranular.solver.fluxes.hll_flux`), ``muscl`` (Rusanov on
  minmod-reconstructed face states; radius >= 2);
* velocity: ``abs`` (``U^{n+1}`` at the cell) or ``inc`` (``U^{n+1} - U^n``);
* features: ``plain`` or ``sqrt`` (square roots of the heights before scaling).

Setup: the generalisation experiment (learn A = 0.5 and 1.5 at dx = 0.01, dt = 0.005,
1e4 centres, StandardScaler) scored on the *validation* columns A = 0.625 and 1.125
by the RMSE of eq. 18 and the runout error (final fronts at h = 1e-2, % of the
solver's runout, signed per column).  The screen chose what went into
``benchmarks/studies/ablation.py``; it never reads the test columns unless told
(``--split test``).

    python benchmarks/archive/flux_screen.py cell-rusanov-abs wide-none-abs --radius 2 \\
        --epsilons 10,30 --alpha 1e-2 --memory CACHE --output screen.jsonl

Names are ``stencil-baseline-velocity``; ``--list`` prints them.  One JSON line per
(variant, epsilon) is appended to ``--output``; the docs render the validation records
of the committed file (docs/what_we_tried.rst).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

import numpy as np
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler

from skgranular import CollapseForecaster, ConservativeStencilTransformer, MultiquadricRBFRegressor
from skgranular.core._resample import remap_profiles, resample_times
from skgranular.experiments import TEST, TRAIN, VALIDATE
from skgranular.learning.frameworks.conservative import (
    VELOCITY_DEPTH,
    face_fluxes,
    hll_flux,
    limit_fluxes,
    rusanov_flux,
)
from skgranular.learning.frameworks.eulerian import padded_stencil
from skgranular.learning.frameworks.state import FrameworkState, StepResult
from skgranular.metrics import failed_rollouts, final_profile_error, mass_drift, rollout_rmse


def offsets_of(stencil: str, r: int) -> list[int]:
    return list(range(-r, r + 1)) if stencil == "cell" else list(range(-r, r + 2))


def rows_of(H, U, stencil, r):
    """Site rows ``[H at the offsets, U at the offsets]``, ghosts as the library's."""
    offs = offsets_of(stencil, r)
    pad = max(abs(o) for o in offs)
    Hp, Up = padded_stencil(H, U, pad)
    n, m = H.shape
    cols = [a[:, pad + o : pad + o + m] for a in (Hp, Up) for o in offs]
    return np.stack(cols, axis=-1).reshape(n * m, 2 * len(offs))


def minmod(a, b):
    return np.where(a * b > 0, np.where(np.abs(a) < np.abs(b), a, b), 0.0)


class ScreenedConservative(ConservativeStencilTransformer):
    """The conservative framework with the screen's choices as class attributes."""

    stencil = "cell"
    baseline = "none"
    velocity = "abs"

    def _site_columns_of(self, radius):
        return tuple(f"{v}[{o:+d}]" for v in "HU" for o in offsets_of(self.stencil, radius))

    def height_columns(self):
        return list(range(len(offsets_of(self.stencil, self.stencil_radius()))))

    def centre_columns(self):
        offs = offsets_of(self.stencil, self.stencil_radius())
        return [offs.index(0), len(offs) + offs.index(0)]

    def baseline_fluxes(self, rows):
        offs = offsets_of(self.stencil, self.stencil_radius())
        w = len(offs)

        def H(o):
            return rows[:, offs.index(o)]

        def U(o):
            return rows[:, w + offs.index(o)]

        ratio = float(self.dt) / float(self.dx)
        hl, hr, ul, ur = H(0), H(1), U(0), U(1)
        if self.baseline == "none":
            return np.zeros(rows.shape[0])
        if self.baseline == "central":
            return ratio * 0.5 * (hl * ul + hr * ur)
        if self.baseline == "upwind":
            return ratio * np.where(0.5 * (ul + ur) > 0, hl * ul, hr * ur)
        if self.baseline == "rusanov":
            return rusanov_flux(hl, ul, hr, ur, ratio)
        if self.baseline == "hll":
            return hll_flux(hl, ul, hr, ur, ratio)
        if self.baseline == "muscl":
            hl = H(0) + 0.5 * minmod(H(0) - H(-1), H(1) - H(0))
            hr = H(1) - 0.5 * minmod(H(1) - H(0), H(2) - H(1))
            ul = U(0) + 0.5 * minmod(U(0) - U(-1), U(1) - U(0))
            ur = U(1) - 0.5 * minmod(U(1) - U(0), U(2) - U(1))
            return rusanov_flux(hl, ul, hr, ur, ratio)
        raise ValueError(self.baseline)

    def _collect_one(self, traj):
        _, n_points = self._grid(traj)
        _, h, u = resample_times(traj, self.dt)
        H, U = remap_profiles(traj.x, h, u, self.dx, n_points)
        rows = rows_of(H[:-1], U[:-1], self.stencil, self.stencil_radius())
        flux = face_fluxes(H[:-1], H[1:]).ravel() - self.baseline_fluxes(rows)
        u_next = U[1:].ravel() - (U[:-1].ravel() if self.velocity == "inc" else 0.0)
        return rows, np.stack((flux, u_next), axis=1)

    def advance(self, state, predictor, cache=None):
        rows = rows_of(state.h[None, :], state.u[None, :], self.stencil, self.stencil_radius())
        pred, wet = self.site_predictions(predictor, rows, cache)
        flux = limit_fluxes(state.h, np.where(wet, pred[:, 0] + self.baseline_fluxes(rows), 0.0))
        h_new = state.h - (flux - np.concatenate(([0.0], flux[:-1])))
        np.maximum(h_new, 0.0, out=h_new)
        u_new = pred[:, 1] + (state.u if self.velocity == "inc" else 0.0)
        u_new = np.where(h_new > VELOCITY_DEPTH, u_new, 0.0)
        new = FrameworkState(state.t + self.dt, state.x, h_new, u_new)
        return StepResult(new, h_new, wet)


VARIANTS = {
    f"{s}-{b}-{v}": type(
        f"Screened_{s}_{b}_{v}",
        (ScreenedConservative,),
        {"stencil": s, "baseline": b, "velocity": v},
    )
    for s in ("cell", "wide")
    for b in ("none", "upwind", "central", "rusanov", "hll", "muscl")
    for v in ("abs", "inc")
}


def sqrt_heights(X, n_heights):
    X = X.copy()
    X[:, :n_heights] = np.sqrt(np.maximum(X[:, :n_heights], 0.0))
    return X


def forecaster(cls, radius, epsilon, alpha, n_centers, features, memory):
    steps = [cls(dx=0.01, dt=0.005, radius=radius)]
    if features == "sqrt":
        n_heights = len(offsets_of(cls.stencil, radius))
        steps.append(FunctionTransformer(sqrt_heights, kw_args={"n_heights": n_heights}))
    regressor = MultiquadricRBFRegressor(
        epsilon=epsilon, n_centers=n_centers, alpha=alpha, random_state=0
    )
    pipe = make_pipeline(*steps, StandardScaler(), regressor)
    return CollapseForecaster(
        pipe, solver_dx=0.005, memory=memory, on_failure="flag", extrapolation_share=None
    )


def score(f, columns) -> dict:
    start = time.perf_counter()
    preds, refs = f.forecast_with_reference(columns)
    out = {"failed": failed_rollouts(preds), "seconds": (time.perf_counter() - start) / len(refs)}
    out["per_column"] = []
    for a, ref, pred in zip(columns, refs, preds, strict=True):
        front = ref.front_position(1e-2)[-1]
        runout = 100 * (pred.front_position(1e-2)[-1] - front) / (front - ref.column_width)
        out["per_column"].append(
            {
                "aspect_ratio": a,
                "status": pred.settings["rollout_status"],
                "rmse": rollout_rmse(ref, pred),
                "final_rms": final_profile_error(ref, pred),
                "runout_pct": float(runout),
                "mass_drift": mass_drift(pred),
            }
        )
    out["rmse"] = float(np.mean([c["rmse"] for c in out["per_column"]]))
    out["runout_abs_pct"] = float(np.mean([abs(c["runout_pct"]) for c in out["per_column"]]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*")
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--radius", type=int, default=1)
    parser.add_argument("--n-centers", type=int, default=10_000)
    parser.add_argument("--epsilons", default="10,30")
    parser.add_argument("--alpha", type=float, default=1e-4)
    parser.add_argument("--features", choices=("plain", "sqrt"), default="plain")
    parser.add_argument("--split", choices=("validate", "test"), default="validate")
    parser.add_argument("--memory", default=None, help="cache of the solver's runs")
    parser.add_argument("--output", default="flux_screen.jsonl")
    args = parser.parse_args()
    if args.list:
        print("\n".join(VARIANTS))
        return
    unknown = [n for n in args.names if n not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; --list shows them")
    columns = VALIDATE if args.split == "validate" else TEST
    for name in args.names:
        for epsilon in (float(e) for e in args.epsilons.split(",")):
            start = time.perf_counter()
            f = forecaster(
                VARIANTS[name],
                args.radius,
                epsilon,
                args.alpha,
                args.n_centers,
                args.features,
                args.memory,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the screen visits unstable settings on purpose
                f.fit(TRAIN)
                fit_seconds = time.perf_counter() - start
                result = score(f, columns)
            record = {
                "name": name,
                "radius": args.radius,
                "features": args.features,
                "n_centers": args.n_centers,
                "epsilon": epsilon,
                "alpha": args.alpha,
                "split": args.split,
                "fit_seconds": fit_seconds,
                **result,
            }
            per = " ".join(
                f"{c['rmse']:.4f}/{c['runout_pct']:+.1f}%/{c['status'].split(':')[0]}"
                for c in result["per_column"]
            )
            print(
                f"{name} r={args.radius} {args.features} eps={epsilon:g} alpha={args.alpha:g}: "
                f"RMSE/h0 {result['rmse']:.4f}, |runout| {result['runout_abs_pct']:.1f} %, "
                f"failed {result['failed']} [{per}]",
                flush=True,
            )
            with open(args.output, "a") as fh:
                fh.write(json.dumps(record) + "\n")


if __name__ == "__main__":
    main()
