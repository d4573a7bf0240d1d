"""
Learning a DEM collapse
=======================

Six 2D columns of discs were collapsed in LAMMPS and reduced to depth-averaged profiles
in 5 mm bins every 5 ms (``benchmarks/dem/README.md``); they ship with the package
(:func:`skgranular.load_dem_collapses`).  Such profiles are noisy: one disc more or
less in a bin is 0.016 h0.  Here a one-step map is learned from the columns A = 0.5 and
1.5, denoised first (:func:`skgranular.smooth_profiles`), and rolled out for the
held-out column A = 1, next to the DEM and to the bundled solver with friction angles
fitted to the same two training columns (``benchmarks/dem/calibrate_solver.py``).  The
configuration is the default of ``benchmarks/dem/learn_dem.py``, whose ablation is in
:doc:`/dem`.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    CollapseTrajectory,
    ConservativeStencilTransformer,
    MultiquadricRBFRegressor,
    PhysicalColumn,
    load_dem_collapses,
    simulate_collapse,
    smooth_profiles,
)
from skgranular.core.quantities import runout_distance, stopping_time
from skgranular.metrics import rollout_rmse

# scaled with the package's friction angles (27.4 and 22 deg); each run ended at rest
columns = {c.settings["dem"]["aspect_ratio_nominal"]: c for c in load_dem_collapses()}
print(columns[1.0].settings["dem"])

# %%
# The data, and the data denoised: two passes of the binomial kernel [1, 2, 1] / 4 in
# space and two in time (a standard deviation of one bin and of one output interval).
# The mass of every profile is kept exactly; the wall is a mirror.
train = [smooth_profiles(columns[a], space=2, time=2) for a in (0.5, 1.5)]
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
for ax, raw, smooth in zip(axes, (columns[0.5], columns[1.5]), train, strict=True):
    raw_m, smooth_m = raw.to_physical(), smooth.to_physical()
    for k, time in enumerate((0.0, 0.1, 0.2, 0.5)):
        n = int(np.argmin(np.abs(raw_m.t - time)))
        ax.step(raw_m.x, raw_m.h[n], where="mid", color=f"C{k}", lw=0.8, alpha=0.6)
        ax.plot(smooth_m.x, smooth_m.h[n], color=f"C{k}", label=f"t = {raw_m.t[n]:.2f} s")
    ax.set_title(f"DEM, A = {raw.settings['dem']['aspect_ratio_nominal']} (thin: raw)")
    ax.set_xlabel("x [m]")
    ax.set_xlim(0, 0.4)
axes[0].set_ylabel("h [m]")
axes[0].legend()
fig.tight_layout()

# %%
# The fit.  The conservative framework learns face fluxes, so its rollouts keep mass
# exactly and heights non-negative, on cells of two bins and steps of two outputs, with
# a stencil of radius 2 (the Courant number of the data is 1.03 there).  A dry depth of
# 0.02 h0, above a single disc in a bin, keeps lone discs from being learned as flow,
# and the forecasts are held once the training columns came to rest: the first time
# from which their denoised profiles move slower than 0.02 wherever h > 0.05.  The
# model learns the whole flux (``flux_baseline="none"``): correcting a Rusanov flux
# instead forecasts the held-out columns' RMSE and thick front better but the training
# columns' runout worse (2.1 % against 9.4 %), and the training columns chose.
for traj in train:
    traj.t_rest = stopping_time(traj, 0.02, 0.05)
dx = 2 * max(c.dx for c in columns.values()) * (1 + 1e-9)
dt = 2 * max(float(np.max(np.diff(c.t))) for c in columns.values()) * (1 + 1e-9)
pipe = make_pipeline(
    ConservativeStencilTransformer(dx=dx, dt=dt, radius=2, dry_depth=0.02, flux_baseline="none"),
    StandardScaler(),
    MultiquadricRBFRegressor(epsilon=10, n_centers=2000, alpha=1e-3, random_state=0),
)
t_end = max(float(c.t[-1]) for c in columns.values())
forecaster = CollapseForecaster(pipe, t_end=t_end, extrapolation_share=None).fit(train)
print(f"{forecaster.n_training_rows_} rows, held from t = {forecaster.rest_time_:.2f}")

# %%
# The forecast of the held-out column A = 1, from its first DEM profile (smoothed in
# space as the training data were), and the solver with the friction angles fitted to
# A = 0.5 and 1.5 (40.03 and 9.99 deg, ``benchmarks/dem/results/baseline.json``).
dem = columns[1.0]
[forecast] = forecaster.predict([smooth_profiles(dem, space=2)])
phi, delta = 40.02626819698006, 9.987249395296205
[dem_cal] = load_dem_collapses([1.0], internal_friction_angle=phi, basal_friction_angle=delta)
solver = simulate_collapse(
    column_width=dem_cal.column_width,
    dx=min(0.005, 0.5 * dem_cal.dx),
    output_interval=0.01,
    internal_friction_angle=phi,
    basal_friction_angle=delta,
)
record = dem.settings["dem"]
solver_m = solver.to_physical(PhysicalColumn(record["h0"], record["l0"], phi, delta))


def on_bins(coarse, fine):
    """The coarse forecast's cell averages integrated over the DEM's 5 mm bins."""
    faces = coarse.dx * np.arange(coarse.x.size + 1)
    bins = fine.dx * np.arange(fine.x.size + 1)
    cum = np.hstack((np.zeros((coarse.n_times, 1)), np.cumsum(coarse.h, axis=1) * coarse.dx))
    h = np.diff([np.interp(bins, faces, c) for c in cum], axis=1) / fine.dx
    return CollapseTrajectory(t=coarse.t, x=fine.x, h=np.maximum(h, 0), u=0 * h,
                              column_width=coarse.column_width, t_rest=coarse.t[-1])  # fmt: skip


metres = dem.settings["scaling"]["length_m"]
print(f"learned: RMSE/h0 {rollout_rmse(on_bins(forecast, dem), dem):.4f} (eq. 18, DEM bins), "
      f"runout {runout_distance(forecast) * metres:.3f} m, mass drift "
      f"{np.ptp(forecast.mass()) / forecast.mass()[0]:.1e}")  # fmt: skip
print(f"calibrated solver: RMSE/h0 {rollout_rmse(solver, dem_cal):.4f}, "
      f"runout {solver_m.runout_distance():.3f} m")  # fmt: skip
print(f"DEM runout {runout_distance(dem) * metres:.3f} m")

# %%
# Side by side, in metres and seconds.
dem_m, forecast_m = dem.to_physical(), forecast.to_physical()
times = (0.05, 0.15, 0.25, 0.5)
fig, axes = plt.subplots(1, len(times), figsize=(12, 3.0), sharey=True)
for ax, time in zip(axes, times, strict=True):
    for traj, label, style in (
        (dem_m, "DEM", dict(color="k", lw=0.9, drawstyle="steps-mid")),
        (forecast_m, "learned", dict(color="C0", lw=1.8)),
        (solver_m, "calibrated solver", dict(color="C3", lw=1.2, ls="--")),
    ):
        n = int(np.argmin(np.abs(traj.t - time)))
        ax.plot(traj.x, traj.h[n], label=label, **style)
    ax.set_title(f"A = 1, t = {time:.2f} s")
    ax.set_xlabel("x [m]")
    ax.set_xlim(0, 0.32)
axes[0].set_ylabel("h [m]")
axes[0].legend()
fig.tight_layout()
plt.show()
