"""
Learning a material from DEM data
=================================

The DEM benchmark ships 2D collapses of discs for three materials at aspect ratios 0.5
to 8, with three runs (replicas) of each held-out column
(:func:`skgranular.io.dem_benchmark.load_dem_benchmark`).  Here the one-call recipe,
:func:`skgranular.fit_recipe`, learns the glass columns A = 0.5, 1, 2, 4 and 8, every
choice made by leave-one-column-out on them alone, and forecasts the held-out column
A = 1.5, which it never saw, against the replicas and against the bundled solver with
both friction angles fitted to the same training columns
(``benchmarks/dem/benchmark_baselines.py``).  The DEM profiles record their metres, so
the recipe also fits the solver's two friction angles to the training columns and lets
its folds choose, with the flux the model corrects, whether to learn a correction of the
calibrated solver's step.  The full search (the default ``search_space``) takes a few
minutes; this example searches three of its parameters.  Last, the recipe scores the
mean forecast of eight models that differ only in their centres against those models on
the same folds, and returns the average where it scores lower.
"""

# %%
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from skgranular import fit_recipe, simulate_collapse
from skgranular.io.dem_benchmark import load_dem_benchmark, load_dem_benchmark_split
from skgranular.metrics import data_rmse

train, held_out = load_dem_benchmark_split("glass")
print("training columns:", [c.aspect_ratio for c in train])
print("held out:", [(c.aspect_ratio, c.n_replicas) for c in held_out])

forecaster = fit_recipe(
    [column.mean for column in train],
    search_space={
        "flux_baseline": ("none", "solver"),
        "dt_bins": (2.0, 3.0),
        "epsilon": (10.0, 100.0),
    },
    n_rounds=1,
)
recipe = forecaster.recipe_
print(f"chose {recipe['choice']} in {recipe['seconds']:.0f} s")
print(f"validation: score {recipe['score']:.4f}, RMSE/h0 {recipe['validation_rmse']:.4f}")
print(
    f"fitted angles: {recipe['calibration']['internal_friction_angle']:.1f} and "
    f"{recipe['calibration']['basal_friction_angle']:.1f} deg"
)
# models of the chosen configuration that differ in their centres alone, on the same folds:
# the mean of their forecasts against their own scores decides whether the model averages
averaging = recipe["averaging"]
print(
    f"mean of {averaging['n_members']} members: fold score {averaging['score']:.4f} against "
    f"theirs {averaging['members_score']:.4f} ({'used' if averaging['used'] else 'not used'})"
)

# %%
# The forecast of A = 1.5 from its first profile, scored on the DEM's bins against the
# mean of the three replicas, the DEM's deposit held until the forecast ends
# (:func:`skgranular.metrics.data_rmse`), and each replica against that mean (the noise
# floor).
[column] = load_dem_benchmark("glass", [1.5])
[forecast] = forecaster.predict([column.mean])
learned = data_rmse(forecast, column.mean)
mass = forecast.mass()
print(f"learned: RMSE/h0 {learned:.4f}, mass drift {np.ptp(mass) / mass[0]:.1e}")
print(f"replicas against their mean: {np.round(column.replica_rmse, 4)}")

# the solver with the friction angles fitted to the training columns
root = Path.cwd()
while not (root / "benchmarks").is_dir() and root != root.parent:
    root = root.parent
baselines = json.loads((root / "benchmarks/dem/results/benchmark_baselines.json").read_text())
angles = baselines["materials"]["glass"]["calibrated_angles_deg"]
phi, delta = angles["internal"], angles["basal"]
[scaled] = load_dem_benchmark(
    "glass", [1.5], internal_friction_angle=phi, basal_friction_angle=delta
)
solver = simulate_collapse(
    column_width=scaled.mean.column_width,
    dx=0.005,
    output_interval=0.01,
    internal_friction_angle=phi,
    basal_friction_angle=delta,
)
solver.settings.update(physical_column=scaled.mean.settings["physical_column"])
calibrated = data_rmse(solver, scaled.mean)
print(f"calibrated solver ({phi:.1f} and {delta:.1f} deg): RMSE/h0 {calibrated:.4f}")

# %%
# Side by side in metres and seconds: the replicas (thin), the learned forecast and the
# calibrated solver.
replicas = [r.to_physical() for r in column.replicas]
learned_m, solver_m = forecast.to_physical(), solver.to_physical()
times = (0.05, 0.15, 0.3, 0.6)
fig, axes = plt.subplots(1, len(times), figsize=(12, 3.0), sharey=True)
for ax, time in zip(axes, times, strict=True):
    for k, replica in enumerate(replicas):
        n = int(np.argmin(np.abs(replica.t - time)))
        ax.step(replica.x, replica.h[n], where="mid", color="k", lw=0.6, alpha=0.6,
                label="DEM replicas" if k == 0 else None)  # fmt: skip
    for traj, label, style in (
        (learned_m, "learned (recipe)", dict(color="C0", lw=1.8)),
        (solver_m, "calibrated solver", dict(color="C3", lw=1.2, ls="--")),
    ):
        n = int(np.argmin(np.abs(traj.t - time)))
        ax.plot(traj.x, traj.h[n], label=label, **style)
    ax.set_title(f"A = 1.5, t = {time:.2f} s")
    ax.set_xlabel("x [m]")
    ax.set_xlim(0, 0.25)
    ax.set_xticks([0, 0.05, 0.1, 0.15, 0.2])  # no 0.25 to run into the next panel's 0
axes[0].set_ylabel("h [m]")
axes[0].legend(fontsize=8)
fig.tight_layout()
plt.show()
