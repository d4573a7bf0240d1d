"""
From a lab column to a runout estimate with error bars
======================================================

A sand column 0.2 m high and 0.1 m wide, internal friction 32 degrees, basal friction
24 degrees: how far does it run, how high does it stay at the wall, when does it stop,
and how sure is the model?  The learned map lives in the scaled variables of eq. 3,
where the material enters only through the column's scaled width, so a model trained
on any columns whose widths bracket this one serves it.  An ensemble of forecasters,
each with its own random RBF centres, gives a band around the forecast; a calibrated
ensemble (``interval="conformal"``) gives an interval measured on training columns its
members did not see; the bundled solver, run on the same column, is the check.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseEnsemble,
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    PhysicalColumn,
    simulate_collapse,
)
from skgranular.forecasting.forecaster import rbf_pipeline

sand = PhysicalColumn(height=0.2, width=0.1, internal_friction_angle=32, basal_friction_angle=24)
print(sand, f"scaled width L = {sand.column_width:.3f}")

# %%
# Train on two columns of any material whose scaled widths bracket the sand column's
# (here aspect ratios 1.25 and 2.25 of the default glass beads, L = 0.40 and 0.22), at
# a coarse resolution so that the example runs in seconds.  Eight members differ only
# in their centres.  (Trained on a wider span, A = 1 and 2.5, this coarse model falls
# further short of the solver's runout: keep the training columns close to the ones
# you ask about.)
pipe = make_pipeline(
    EulerianStencilTransformer(dx=0.02, dt=0.01),
    StandardScaler(),
    MultiquadricRBFRegressor(epsilon=10, n_centers=2000, alpha=1e-4, random_state=0),
)
member = CollapseForecaster(pipe, solver_dx=0.01)
ensemble = CollapseEnsemble(member, n_members=8, random_state=0).fit([1.25, 2.25])
[forecast] = ensemble.predict([sand])
print(f"{forecast.n_members} members ran; failed: {forecast.failed or 'none'}")

# %%
# Every member's forecast knows its column, so it converts to metres and seconds.
# The runout's spread over the members is the error bar; the solver's value sits next
# to it.  A learned rollout never comes exactly to rest, so the stop time is read at a
# speed tolerance of 1e-2 (scaled; about 1.4 cm/s here) for the forecasts and the solver
# alike.
members = [m.to_physical() for m in forecast.members]
runouts = np.array([m.runout_distance() for m in members])
stops = np.array([m.stopping_time(tolerance=1e-2) or np.nan for m in members])
solver = simulate_collapse(column=sand, dx=0.005).to_physical()
lo, hi = np.quantile(runouts, [0.05, 0.95])
print(f"runout: {np.median(runouts):.3f} m (90 % band {lo:.3f}-{hi:.3f} m); "
      f"solver {solver.runout_distance():.3f} m")  # fmt: skip
at_rest = stops[np.isfinite(stops)]
stop_text = f"{np.median(at_rest):.3f} s" if at_rest.size else "not at rest"
print(f"stop time: {stop_text} ({at_rest.size} of {stops.size} members at rest); "
      f"solver {solver.stopping_time(tolerance=1e-2):.3f} s")  # fmt: skip
print(f"height at the wall: {np.median([m.final_wall_height() for m in members]):.3f} m; "
      f"solver {solver.final_wall_height():.3f} m")  # fmt: skip

# %%
# The forecast's band of heights at three times, in metres, against the solver.
column = sand
lower, upper = forecast.band(0.9)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [2.2, 1]})
ax = axes[0]
x = forecast.x * column.length_scale
for colour, t_s in zip(("C0", "C1", "C2"), (0.15, 0.3, 0.6), strict=True):
    n = int(np.argmin(np.abs(forecast.t * column.time_scale - t_s)))
    label = f"t = {forecast.t[n] * column.time_scale:.2f} s"
    ax.fill_between(x, lower[n] * column.height, upper[n] * column.height, color=colour,
                    alpha=0.3, lw=0, label=f"90 % band, {label}")  # fmt: skip
    ax.plot(x, forecast.mean[n] * column.height, color=colour)
    m = int(np.argmin(np.abs(solver.t - forecast.t[n] * column.time_scale)))
    ax.plot(solver.x, solver.h[m], color=colour, ls="--", lw=1)
ax.plot([], [], "k-", label="ensemble mean")
ax.plot([], [], "k--", lw=1, label="solver")
ax.set_xlim(0, 1.2 * max(hi, solver.runout_distance()))
ax.set_xlabel("x (m)")
ax.set_ylabel("h (m)")
ax.legend(fontsize="small")
ax = axes[1]
ax.hist(runouts, bins=8, color="0.7", edgecolor="k")
ax.axvspan(lo, hi, color="C0", alpha=0.2, label="90 % band")
ax.axvline(solver.runout_distance(), color="k", ls="--", label="solver")
ax.set_xlabel("runout (m)")
ax.set_ylabel("members")
ax.legend(fontsize="small")
fig.tight_layout()

# %%
# Read the numbers with the warnings above.  The band of the runout falls short of the
# solver's runout: the members share a bias (the learned fronts stop early, as in the
# paper's setup), and they differ only in their centres, so their spread shows how much
# the fit varies, not that shared error.  The forecaster also warned that a large share
# of the stencil states its rollout visited lie far from every training state: this
# coarse model is guessing.  Read that band as where the forecast is less certain, not
# as a confidence interval.
#
# Calibrated intervals
# --------------------
# ``interval="conformal"`` measures the error instead: each member leaves a third of the
# training columns out, forecasts them, and the errors on those columns it never saw
# set the interval (:doc:`/uncertainty`).  With n training columns an interval can hold
# at most n / (n + 1) of them, so a 90 % interval needs at least nine; twelve columns
# spanning A = 0.75 to 3, of the default glass beads, bracket the sand column (A = 2).
# Each member's error on a column it skipped is added to that member's own forecast of
# the new column (a bias the member carries cancels), a column's corrected forecast is
# the median over the members that skipped it, and the point estimate is the median of
# these corrected forecasts.
calibrated_member = CollapseForecaster(
    rbf_pipeline("conservative", 0.04, 0.02, 10, 500, 1e-4), solver_dx=0.02
)
calibrated = CollapseEnsemble(
    calibrated_member, n_members=36, random_state=0, interval="conformal"
).fit(list(np.linspace(0.75, 3.0, 12)))
[cal] = calibrated.predict([sand])
metres = sand.length_scale
lo_c, hi_c = (v * metres for v in cal.quantity_band("runout_distance", 0.9))
estimate = cal.quantity_estimate("runout_distance") * metres
# the calibrated runout is the front interpolated within a cell; the solver's, read alike,
# on the training data's cell (solver_dx = 0.02) and on the finer one above
trained_on = simulate_collapse(column=sand, dx=0.02).to_physical()
print(f"runout: {estimate:.3f} m, calibrated 90 % interval {lo_c:.3f}-{hi_c:.3f} m; "
      f"solver {trained_on.runout_distance(interpolate=True):.3f} m at the training "
      f"data's cell, {solver.runout_distance(interpolate=True):.3f} m at dx = 0.005")  # fmt: skip
print(f"{cal.n_members} members, {len(cal.failed)} failed")

# %%
# The calibrated interval holds the error the members share, which their spread above
# does not; on unseen columns of the solver its 90 % intervals of the runout held every
# column, 0.035 wide in scaled units, and its 90 % bands of the heights held 94 % of
# them (:doc:`/uncertainty`).  It holds the error against the data the members learned
# from, here the solver on cells of 0.02, and not that data's own error: on cells four
# times finer the solver runs 3 % further, to the edge of this interval (0.6054 m against
# its 0.6048 m).  Calibrate on data as close as you can have to the truth you want
# bounded.  Outside the training columns' range, or when most members fail, the interval
# is refused rather than narrowed.
