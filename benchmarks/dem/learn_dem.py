"""Learning the DEM collapses: an ablation of the levers for noisy data.

Every variant learns from the DEM columns A = 0.5 and 1.5 (``skgranular.load_dem_collapses``)
and forecasts the held-out columns A = 0.75, 1.0, 1.25 and 2.0, each rollout starting from
the held-out column's first DEM profile (remapped onto the framework's grid; smoothed in
space first when the variant smooths its training data) and running to the end of the
longest DEM run, the deposit held from the time the training runs came to rest.

Scores, as in ``calibrate_solver.py`` (``results/baseline.json``), on the DEM's 5 mm bins
and 5 ms outputs: RMSE/h0 of eq. 18 (``skgranular.metrics.rollout_rmse(forecast, dem)``:
the forecast remapped onto the DEM's grid and times, the raw DEM profiles, never the
smoothed ones, as the reference); the final runout (``skgranular.core.quantities.runout_distance``
at 1e-2 h0 and at 0.05 h0, above a single disc in a bin, 0.016 h0) as a percentage of the
DEM's; failed rollouts (guards); fit time (collect + fit) and rollout time (the four
held-out columns).  The training columns' own rollouts are scored too ("train RMSE"): the
only numbers (RMSE/h0 and runout error) a variant may be chosen by without looking at the
held-out columns.

The DEM runs stop once the deposit is at rest (``benchmarks/dem/README.md``), so the
training trajectories get ``t_rest`` = their last output time; the forecaster then holds a
rollout's deposit from that time on (``hold_after_rest``).

Scaling: the friction angles passed to ``load_dem_collapses`` set the scaled units
(``--angles default``: 27.4 / 22 deg, the package's; ``calibrated``: those of
``results/baseline.json``).  The frameworks' dx and dt are multiples of the coarsest
spacing and interval among the six columns (5 mm and 5 ms in metres and seconds, slightly
different in scaled units as h0 differs), so the scaling enters only through how the rows
are scaled, which the StandardScaler undoes up to the guards' limits (one variant checks).

Usage::

    python benchmarks/dem/learn_dem.py                 # every variant -> results/learning.json
    python benchmarks/dem/learn_dem.py --only default  # some variants (comma-separated)
    python benchmarks/dem/learn_dem.py --list          # the variants and their settings
    python benchmarks/dem/learn_dem.py --rst           # docs/dem.rst's tables from the results
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from sklearn.pipeline import make_pipeline  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402

from skgranular import (  # noqa: E402
    CollapseForecaster,
    CollapseTrajectory,
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
    experiments,
)
from skgranular.core.quantities import runout_distance, stopping_time  # noqa: E402
from skgranular.io.dem import load_dem_collapses  # noqa: E402
from skgranular.io.denoise import smooth_profiles  # noqa: E402
from skgranular.learning.frameworks.conservative import VELOCITY_DEPTH, limit_fluxes  # noqa: E402
from skgranular.learning.frameworks.eulerian import eulerian_rows  # noqa: E402
from skgranular.learning.frameworks.state import FrameworkState, StepResult  # noqa: E402
from skgranular.metrics import on_reference_grid, rollout_rmse  # noqa: E402

#: the DEM columns split as the solver's in skgranular.experiments, with A = 2 held out too
TRAIN = tuple(experiments.TRAIN)
TEST = (*experiments.TEST, 2.0)
THICK = 0.05
HERE = Path(__file__).resolve().parent
BASELINE = HERE / "results" / "baseline.json"
RESULTS = HERE / "results" / "learning.json"
FRAMEWORKS = {
    "eulerian": EulerianStencilTransformer,
    "lagrangian": LagrangianStencilTransformer,
    "conservative": ConservativeStencilTransformer,
}


@dataclass(frozen=True)
class Variant:
    """One configuration of the ablation (the defaults are the example's)."""

    framework: str = "conservative"
    dx: int = 2  # multiples of the data's bin
    dt: int = 2  # multiples of the data's output interval
    radius: int | str = 2
    dry_depth: float = 0.02  # the frameworks' default is 1e-3; one disc in a bin is 0.016
    space: int = 2  # smoothing passes along x (skgranular.io.denoise.smooth_profiles)
    time: int = 2  # smoothing passes along t
    epsilon: float = 10.0
    alpha: float = 1e-3
    n_centers: int = 2000
    n_fit_rows: int | None = None
    angles: str = "default"
    # the training runs' rest time: None, their last output (the DEM run stopped at rest);
    # a speed, the first time from which the denoised profiles move slower than it wherever
    # h > 0.05 (skgranular.core.quantities.stopping_time): the forecasts are held from there
    rest_tolerance: float | None = 0.02
    guards: dict = field(default_factory=dict)
    start: str = "as trained"  # the held-out initial profile: smoothed as the training data
    # lever against the front packet, at the rest hold: dry gaps (cells below this depth
    # between the deposit and material beyond it) are closed, mass-exact (reattach_packets)
    reattach_gap: float | None = None
    # lever in the rollout: no flux through a face whose donor cell is below this depth
    # (the training rows keep dry_depth; DonorCutConservative)
    donor_depth: float | None = None
    # the conservative framework's flux_baseline; "none" (the whole flux learned) is the
    # choice this table was first run with
    flux_baseline: str = "none"
    note: str = ""


DEFAULT = Variant()


class DonorCutConservative(ConservativeStencilTransformer):
    """The conservative framework whose rollout stops the flux out of nearly dry cells.

    Collection is the parent's (rows and targets at ``dry_depth``); in ``advance`` a
    face whose donor cell (upwind of the predicted flux) holds less than
    ``donor_depth`` carries no flux.  Fluxes stay one number per face, so mass is kept
    to round-off.
    """

    def __init__(
        self,
        dx: float = 0.01,
        dt: float = 0.005,
        *,
        radius: int | str = 1,
        dry_depth: float = 1e-3,
        targets: str = "absolute",
        flux_baseline: str = "none",
        donor_depth: float = 0.0,
    ) -> None:
        super().__init__(
            dx, dt, radius=radius, dry_depth=dry_depth, targets=targets, flux_baseline=flux_baseline
        )
        self.donor_depth = donor_depth

    def advance(self, state, predictor, cache=None):
        rows = eulerian_rows(state.h[None, :], state.u[None, :], self.stencil_radius())
        pred, wet = self.site_predictions(predictor, rows, cache)
        flux = np.where(wet, pred[:, 0] + self.baseline_fluxes(rows), 0.0)
        right = np.concatenate((state.h[1:], [0.0]))
        donor = np.where(flux > 0.0, state.h, right)
        flux = limit_fluxes(state.h, np.where(donor < self.donor_depth, 0.0, flux))
        h_new = state.h - (flux - np.concatenate(([0.0], flux[:-1])))
        np.maximum(h_new, 0.0, out=h_new)  # round-off only
        u_new = np.where(h_new > VELOCITY_DEPTH, pred[:, 1], 0.0)
        new = FrameworkState(state.t + self.dt, state.x, h_new, u_new)
        return StepResult(new, h_new, wet)


def reattach_packets(h: np.ndarray, gap: float) -> np.ndarray:
    """Close the dry gaps ahead of a deposit, keeping its mass exactly.

    Beyond the highest cell, every run of cells below ``gap`` that has material above
    it further on (a trough: the deposit ends, a packet follows) is removed: its mass
    goes to the cell before it and everything beyond moves back by the run's length.
    """
    h = np.array(h, dtype=float, copy=True)
    k = int(np.argmax(h)) + 1
    while k < h.size:
        if h[k] >= gap:
            k += 1
            continue
        end = k
        while end < h.size and h[end] < gap:
            end += 1
        if end == h.size:  # no material beyond: the deposit's own edge
            break
        width = end - k
        h[k - 1] += h[k:end].sum()
        h[k : h.size - width] = h[end:]
        h[h.size - width :] = 0.0
    return h


def reattached(forecast: CollapseTrajectory, gap: float) -> CollapseTrajectory:
    """The forecast with its held deposit's gaps closed (``reattach_packets``) from the
    first held time on: the same as closing them at the hold, as held states are
    unchanged."""
    held_from = forecast.settings.get("held_from")
    if held_from is None:
        return forecast
    h = forecast.h.copy()
    u = forecast.u.copy()
    late = forecast.t >= held_from - 1e-9
    h[late] = [reattach_packets(row, gap) for row in h[late]]
    u[late] = 0.0
    return CollapseTrajectory(
        t=forecast.t,
        x=forecast.x,
        h=h,
        u=u,
        column_width=forecast.column_width,
        aspect_ratio=forecast.aspect_ratio,
        settings=dict(forecast.settings, reattach_gap=gap),
        t_rest=forecast.t_rest,
    )


def variants() -> dict[str, Variant]:
    d = DEFAULT
    noisy = {"mass_tolerance": 0.5, "negative_tolerance": 0.2, "max_speed": 10.0}
    return {
        "default": replace(d, note="the example's configuration"),
        # denoising in space and time
        "no denoising": replace(d, space=0, time=0),
        "space only (2 passes)": replace(d, time=0),
        "time only (2 passes)": replace(d, space=0),
        "denoise 1 + 1 passes": replace(d, space=1, time=1),
        "denoise 4 + 4 passes": replace(d, space=4, time=4),
        # sampling
        "dx 1, dt 1 bins, radius auto": replace(d, dx=1, dt=1, radius="auto"),
        "dx 2, dt 1": replace(d, dt=1),
        "dx 3, dt 3": replace(d, dx=3, dt=3),
        # stencil
        "radius 1": replace(d, radius=1),
        "radius auto": replace(d, radius="auto"),
        "radius 3": replace(d, radius=3),
        # dry depth and rest
        "dry depth 1e-3 (framework default)": replace(d, dry_depth=1e-3),
        "dry depth 0.05": replace(d, dry_depth=0.05),
        "rest = last DEM output": replace(d, rest_tolerance=None),
        "rest tolerance 0.05": replace(d, rest_tolerance=0.05),
        # fitting
        "alpha 1e-4": replace(d, alpha=1e-4),
        "alpha 1e-2": replace(d, alpha=1e-2),
        "epsilon 3": replace(d, epsilon=3.0),
        "epsilon 30": replace(d, epsilon=30.0),
        "1000 centres": replace(d, n_centers=1000),
        "4000 centres": replace(d, n_centers=4000),
        "least squares, 1000 centres, 8000 rows": replace(d, n_centers=1000, n_fit_rows=8000),
        # frameworks and guards
        "eulerian": replace(d, framework="eulerian"),
        "eulerian, guards for noise": replace(d, framework="eulerian", guards=noisy),
        "eulerian, radius 1, dry depth 1e-3, no denoising": replace(
            d, framework="eulerian", radius=1, dry_depth=1e-3, space=0, time=0
        ),
        "lagrangian": replace(d, framework="lagrangian"),
        "lagrangian, guards for noise": replace(d, framework="lagrangian", guards=noisy),
        "conservative, radius 1, dry depth 1e-3, no denoising, rest = last": replace(
            d, radius=1, dry_depth=1e-3, space=0, time=0, rest_tolerance=None
        ),
        # starting state and scaling
        "raw initial profile": replace(d, start="raw"),
        "calibrated angles' scaling": replace(d, angles="calibrated"),
        # levers against the front packet (chosen by the training columns' rollouts)
        "reattach packets at rest (gap 0.01)": replace(d, reattach_gap=0.01),
        "reattach packets at rest (gap 0.02)": replace(d, reattach_gap=0.02),
        "no flux from donors below 0.03": replace(d, donor_depth=0.03),
        "no flux from donors below 0.05": replace(d, donor_depth=0.05),
        "epsilon 100": replace(d, epsilon=100.0),
        "epsilon 30 + alpha 1e-2": replace(d, epsilon=30.0, alpha=1e-2),
        "epsilon 100 + alpha 1e-2": replace(d, epsilon=100.0, alpha=1e-2),
        # the model corrects a first-order flux (ConservativeStencilTransformer.flux_baseline)
        "Rusanov flux baseline": replace(d, flux_baseline="rusanov"),
        "HLL flux baseline": replace(d, flux_baseline="hll"),
        "Rusanov flux baseline + radius 1": replace(d, flux_baseline="rusanov", radius=1),
        "Rusanov flux baseline + epsilon 30": replace(d, flux_baseline="rusanov", epsilon=30.0),
        "Rusanov flux baseline + epsilon 3": replace(d, flux_baseline="rusanov", epsilon=3.0),
        "Rusanov flux baseline + alpha 1e-2": replace(d, flux_baseline="rusanov", alpha=1e-2),
        "Rusanov flux baseline + radius 3": replace(d, flux_baseline="rusanov", radius=3),
        "sub-stepped Rusanov baseline": replace(d, flux_baseline="rusanov_substepped"),
        # the bundled solver's step as the baseline: the model learns what the DEM adds to it
        "solver baseline": replace(d, flux_baseline="solver"),
        "solver baseline + radius 1": replace(d, flux_baseline="solver", radius=1),
        "solver baseline + alpha 1e-2": replace(d, flux_baseline="solver", alpha=1e-2),
        "solver baseline + epsilon 3": replace(d, flux_baseline="solver", epsilon=3.0),
        "solver flux baseline": replace(d, flux_baseline="solver_flux"),
        "solver flux baseline + radius 1": replace(d, flux_baseline="solver_flux", radius=1),
        "solver baseline + calibrated angles' scaling": replace(
            d, flux_baseline="solver", angles="calibrated"
        ),
    }


def angles_of(name: str) -> tuple[float, float]:
    if name == "default":
        return 27.4, 22.0
    record = json.loads(BASELINE.read_text())["calibrated_angles_deg"]
    return float(record["internal"]), float(record["basal"])


def at_rest(traj: CollapseTrajectory) -> CollapseTrajectory:
    """The DEM run stopped once at rest: its last output time is its rest time."""
    traj.t_rest = float(traj.t[-1])
    return traj


def build(v: Variant, columns: list[CollapseTrajectory]) -> CollapseForecaster:
    dx = v.dx * max(c.dx for c in columns) * (1 + 1e-9)
    dt = v.dt * max(float(np.max(np.diff(c.t))) for c in columns) * (1 + 1e-9)
    if v.donor_depth is not None:
        if v.framework != "conservative":
            raise ValueError("donor_depth is a lever of the conservative framework")
        framework = DonorCutConservative(
            dx=dx,
            dt=dt,
            radius=v.radius,
            dry_depth=v.dry_depth,
            donor_depth=v.donor_depth,
            flux_baseline=v.flux_baseline,
        )
    else:
        extra = {"flux_baseline": v.flux_baseline} if v.framework == "conservative" else {}
        framework = FRAMEWORKS[v.framework](
            dx=dx, dt=dt, radius=v.radius, dry_depth=v.dry_depth, **extra
        )
    pipe = make_pipeline(
        framework,
        StandardScaler(),
        MultiquadricRBFRegressor(
            epsilon=v.epsilon,
            n_centers=v.n_centers,
            n_fit_rows=v.n_fit_rows,
            alpha=v.alpha,
            random_state=0,
            n_threads=1,
        ),
    )
    t_end = max(float(c.t[-1]) for c in columns)
    return CollapseForecaster(
        pipe, t_end=t_end, on_failure="flag", extrapolation_share=None, **v.guards
    )


def on_grid_of(forecast: CollapseTrajectory, dem: CollapseTrajectory) -> CollapseTrajectory:
    """The forecast's cell averages integrated exactly over the DEM's (finer) bins
    (:func:`skgranular.metrics.on_reference_grid`): ``rollout_rmse`` remaps its reference
    onto the forecast's grid, and the score is wanted on the DEM's bins, as the solver's
    baseline is."""
    return on_reference_grid(forecast, dem)


def score(forecast: CollapseTrajectory, dem: CollapseTrajectory) -> dict:
    metres = dem.settings["scaling"]["length_m"]
    ok = forecast.settings.get("rollout_status", "ok") == "ok"
    out = {
        "A": float(dem.settings["dem"]["aspect_ratio_nominal"]),
        "status": forecast.settings.get("rollout_status", "ok"),
        "failed_step": forecast.settings.get("rollout_failed_step"),
        "dem_runout_m": runout_distance(dem) * metres,
        "dem_runout_thick_m": runout_distance(dem, THICK) * metres,
        "mass_drift": float(np.max(np.abs(forecast.mass() / forecast.mass()[0] - 1))),
    }
    if ok:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out["rmse"] = rollout_rmse(on_grid_of(forecast, dem), dem)
            # the same on the model's grid (the DEM averaged onto its cells), for reference
            out["rmse_model_grid"] = rollout_rmse(dem, forecast)
        out["runout_m"] = runout_distance(forecast) * metres
        out["runout_thick_m"] = runout_distance(forecast, THICK) * metres
        out["runout_error_pct"] = 100 * abs(out["runout_m"] / out["dem_runout_m"] - 1)
        out["runout_thick_error_pct"] = 100 * abs(
            out["runout_thick_m"] / out["dem_runout_thick_m"] - 1
        )
    return out


def run_variant(name: str, v: Variant) -> dict:
    phi, delta = angles_of(v.angles)
    columns = [at_rest(c) for c in load_dem_collapses(
        internal_friction_angle=phi, basal_friction_angle=delta)]  # fmt: skip
    by_a = {float(c.settings["dem"]["aspect_ratio_nominal"]): c for c in columns}
    train = [smooth_profiles(by_a[a], space=v.space, time=v.time) for a in TRAIN]
    if v.rest_tolerance is not None:
        for traj in train:
            traj.t_rest = stopping_time(traj, v.rest_tolerance, THICK)
    forecaster = build(v, columns)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecaster.fit(train)
    t_fit = time.perf_counter() - t0
    fit_warnings = sorted({f"{w.category.__name__}: {str(w.message)[:120]}" for w in caught})

    def start_of(dem):
        if v.start == "raw" or v.space == 0:
            return dem
        return smooth_profiles(dem, space=v.space, time=0)

    rows = {}
    t_roll = 0.0
    for split, ratios in (("train", TRAIN), ("test", TEST)):
        configs = [start_of(by_a[a]) for a in ratios]
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            forecasts = forecaster.predict(configs)
        if v.reattach_gap is not None:
            forecasts = [reattached(f, v.reattach_gap) for f in forecasts]
        if split == "test":
            t_roll = time.perf_counter() - t0
        rows[split] = [score(f, by_a[a]) for f, a in zip(forecasts, ratios, strict=True)]
    test = rows["test"]
    failed = sum(r["status"] != "ok" for r in test)
    framework = forecaster.pipeline_[0]
    summary = {
        "failed": failed,
        "fit_s": t_fit,
        "rollout_s": t_roll,
        "n_rows": forecaster.n_training_rows_,
        "radius": framework.stencil_radius(),
        "courant_number": float(framework.courant_number_),
        "dx_scaled": float(framework.dx),
        "dt_scaled": float(framework.dt),
        "condition_number": float(forecaster.pipeline_[-1].condition_number_),
        "train_mean_rmse": _mean([r.get("rmse") for r in rows["train"]]),
        "train_mean_runout_error_pct": _mean([r.get("runout_error_pct") for r in rows["train"]]),
        "train_worst_runout_error_pct": max(
            (r.get("runout_error_pct", np.inf) for r in rows["train"]), default=None
        ),
    }
    if failed == 0:
        summary.update(
            mean_rmse=_mean([r["rmse"] for r in test]),
            worst_rmse=max(r["rmse"] for r in test),
            mean_runout_error_pct=_mean([r["runout_error_pct"] for r in test]),
            worst_runout_error_pct=max(r["runout_error_pct"] for r in test),
            mean_runout_thick_error_pct=_mean([r["runout_thick_error_pct"] for r in test]),
            worst_runout_thick_error_pct=max(r["runout_thick_error_pct"] for r in test),
        )
    else:
        ok = [r["rmse"] for r in test if "rmse" in r]
        summary["mean_rmse_of_completed"] = _mean(ok) if ok else None
    return {
        "name": name,
        "variant": asdict(v),
        "summary": summary,
        "rows": rows,
        "fit_warnings": fit_warnings,
    }


def _mean(values):
    if any(v is None for v in values):
        return None
    return float(np.mean(values))


def fmt(x, spec=".4f"):
    return "failed" if x is None else format(x, spec)


def table(results: list[dict]) -> str:
    lines = [
        "| variant | RMSE/h0 mean | worst | runout err. % mean (worst) | at 0.05 h0 % mean "
        "(worst) | failed | train RMSE/h0 | fit [s] | rollout [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        s = r["summary"]
        if s["failed"]:
            body = f"failed ({fmt(s.get('mean_rmse_of_completed'))} of completed) | | | |"
        else:
            body = (
                f"{s['mean_rmse']:.4f} | {s['worst_rmse']:.4f} | "
                f"{s['mean_runout_error_pct']:.1f} ({s['worst_runout_error_pct']:.1f}) | "
                f"{s['mean_runout_thick_error_pct']:.1f} ({s['worst_runout_thick_error_pct']:.1f})"
                " |"
            )
        lines.append(
            f"| {r['name']} | {body} {s['failed']} | {fmt(s['train_mean_rmse'])} | "
            f"{s['fit_s']:.1f} | {s['rollout_s']:.1f} |"
        )
    return "\n".join(lines)


def _reason(status: str) -> str:
    """A guard's message shortened to its cause, for the docs' table."""
    for cause in ("runaway growth", "mass drifted", "material reached the end of the domain"):
        if status.startswith(cause):
            return cause
    return status


def rst_table(results: list[dict]) -> str:
    """The ablation as the reStructuredText list-table of ``docs/dem.rst`` (``--rst``)."""
    head = (
        "variant",
        "RMSE/h0 mean",
        "worst",
        "runout error, mean (worst)",
        "at 0.05 h0, mean (worst)",
        "failed",
        "train RMSE/h0",
        "fit [s]",
        "rollout [s]",
    )
    lines = [
        ".. list-table:: Ablation (held-out columns; every row differs from the default in "
        "what its name says)",
        "   :header-rows: 1",
        "",
    ]
    rows = [head]
    for r in results:
        s = r["summary"]
        if s["failed"]:
            [first] = [t["status"] for t in r["rows"]["test"] if t["status"] != "ok"][:1]
            cells = [
                f"failed ({_reason(first)})",
                f"{fmt(s.get('mean_rmse_of_completed'))} of completed",
                "",
                "",
            ]
        else:
            cells = [
                f"{s['mean_rmse']:.4f}",
                f"{s['worst_rmse']:.4f}",
                f"{s['mean_runout_error_pct']:.1f} % ({s['worst_runout_error_pct']:.1f} %)",
                f"{s['mean_runout_thick_error_pct']:.1f} % "
                f"({s['worst_runout_thick_error_pct']:.1f} %)",
            ]
        rows.append(
            (r["name"], *cells, str(s["failed"]), fmt(s["train_mean_rmse"]))
            + (f"{s['fit_s']:.1f}", f"{s['rollout_s']:.1f}")
        )
    for row in rows:
        lines.append(f"   * - {row[0]}")
        lines.extend(f"     - {cell}".rstrip() for cell in row[1:])
    return "\n".join(lines)


def rst_baseline_table(results: list[dict]) -> str:
    """The default and the flux-baseline variants with their training scores, as the
    second list-table of ``docs/dem.rst`` (``--rst``)."""
    lines = [
        ".. list-table:: The flux baseline on the DEM columns (held out A = 0.75, 1.0, 1.25, 2.0)",
        "   :header-rows: 1",
        "",
        "   * - variant",
        "     - RMSE/h0 mean (worst)",
        "     - runout error, mean (worst)",
        "     - at 0.05 h0, mean (worst)",
        "     - train RMSE/h0",
        "     - train runout error, mean (worst)",
    ]
    for r in results:
        if r["name"] != "default" and r["variant"]["flux_baseline"] == "none":
            continue
        s = r["summary"]
        train = (
            "failed"
            if s["train_mean_runout_error_pct"] is None
            else f"{s['train_mean_runout_error_pct']:.1f} % "
            f"({s['train_worst_runout_error_pct']:.1f} %)"
        )
        lines += [
            f"   * - {r['name']}",
            f"     - {fmt(s['mean_rmse'])} ({fmt(s['worst_rmse'])})",
            f"     - {s['mean_runout_error_pct']:.1f} % ({s['worst_runout_error_pct']:.1f} %)",
            f"     - {s['mean_runout_thick_error_pct']:.1f} % "
            f"({s['worst_runout_thick_error_pct']:.1f} %)",
            f"     - {fmt(s['train_mean_rmse'])}",
            f"     - {train}",
        ]
    return "\n".join(lines)


def baseline_rows() -> dict:
    """The solver baselines of ``calibrate_solver.py``, as percentages of the DEM runout."""
    base = json.loads(BASELINE.read_text())
    out = {}
    for model in ("calibrated solver", "uncalibrated solver", "still column"):
        test = [r for r in base["rows"] if r["model"] == model and r["split"] == "test"]
        err = [100 * abs(r["runout"] / r["dem_runout"] - 1) for r in test]
        thick = [100 * abs(r["runout_thick"] / r["dem_runout_thick"] - 1) for r in test]
        out[model] = {
            "mean_rmse": float(np.mean([r["rmse"] for r in test])),
            "worst_rmse": float(max(r["rmse"] for r in test)),
            "mean_runout_error_pct": float(np.mean(err)),
            "worst_runout_error_pct": float(max(err)),
            "mean_runout_thick_error_pct": float(np.mean(thick)),
            "worst_runout_thick_error_pct": float(max(thick)),
            "per_column": {
                str(r["A"]): {"rmse": r["rmse"], "runout_error_pct": e, "thick_error_pct": t}
                for r, e, t in zip(test, err, thick, strict=True)
            },
        }
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", help="comma-separated variant names")
    parser.add_argument("--list", action="store_true", help="print the variants and exit")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument(
        "--rst", action="store_true", help="print the docs' table from --output and exit"
    )
    args = parser.parse_args(argv)
    table_of = variants()
    if args.rst:
        results = {r["name"]: r for r in json.loads(args.output.read_text())["variants"]}
        ordered = [results[n] for n in table_of if n in results]
        print(rst_table(ordered), rst_baseline_table(ordered), sep="\n\n\n")
        return
    if args.list:
        for name, v in table_of.items():
            print(f"{name}: {asdict(v)}")
        return
    names = list(table_of) if not args.only else [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in table_of]
    if unknown:
        parser.error(f"--only: unknown variants {unknown}; --list shows them")
    previous = {}
    if args.output.exists():
        previous = {r["name"]: r for r in json.loads(args.output.read_text())["variants"]}
    t0 = time.perf_counter()
    for name in names:
        result = run_variant(name, table_of[name])
        previous[name] = result
        print(table([result]).splitlines()[-1], flush=True)
    ordered = [previous[n] for n in table_of if n in previous]
    out = {
        "description": "data-driven models trained on DEM A = 0.5, 1.5, scored on the held-out "
        "DEM columns (eq. 18 on the DEM grid and times; runout errors in % of the DEM's)",
        "train_aspect_ratios": list(TRAIN),
        "test_aspect_ratios": list(TEST),
        "thick_threshold": THICK,
        "baselines": baseline_rows(),
        "variants": ordered,
        "seconds_this_run": time.perf_counter() - t0,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=1) + "\n")
    print()
    print(table(ordered))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
