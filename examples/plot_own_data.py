"""
Learn from your own measurements
================================

Profiles measured in a flume (or computed by another solver) load into the trajectory
type with :func:`skgranular.load_profiles`, on any grid and interval, in physical units
scaled by the paper's eq. 3, and the frameworks learn from them like from the bundled
solver.  Here a "measurement" is made by writing two solved collapses to CSV files in
metres and seconds, heights only (no velocities), every 4 mm and 4.5 ms.
"""

# %%
import math
import os
import tempfile

import matplotlib.pyplot as plt
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgranular import (
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    earth_pressure_coefficient,
    load_profiles,
    simulate_collapse,
)
from skgranular.plotting import plot_profiles

h0, g = 0.1, 9.81  # a 10 cm column
K = earth_pressure_coefficient()
tan_d = math.tan(math.radians(22.0))
folder = tempfile.mkdtemp()
paths = []
for aspect in (0.5, 1.5):
    traj = simulate_collapse(aspect, dx=0.005, output_interval=0.01)
    path = os.path.join(folder, f"flume_A{aspect}.csv")
    with open(path, "w") as fh:
        fh.write("t,x,h\n")  # seconds, metres, metres
        for n in range(0, traj.n_times, 2):
            t_hat = traj.t[n] * math.sqrt(h0 * K / g) / tan_d
            for i in range(0, traj.x.size, 4):
                x_hat = traj.x[i] * h0 * K / tan_d
                fh.write(f"{t_hat:.6f},{x_hat:.6f},{traj.h[n, i] * h0:.6f}\n")
    paths.append(path)
print(open(paths[0]).read()[:120])

# %%
# Load them: scaled by eq. 3 with the column height, velocities estimated from mass
# conservation, resampled onto a uniform grid.
measured = [load_profiles(p, h0=h0) for p in paths]
print(measured[0], measured[0].settings["velocity"])

# %%
# Learn from the measurements and forecast a column that was never measured.  Estimated
# velocities are noisier than a solver's, so the framework samples them coarsely
# (dx = 0.04, dt = 0.04) and the ridge is larger; on finer settings these rollouts
# drift out of their mass tolerance and come back flagged.
pipe = make_pipeline(
    EulerianStencilTransformer(dx=0.04, dt=0.04),
    StandardScaler(),
    MultiquadricRBFRegressor(epsilon=100.0, n_centers=1500, alpha=1e-2, random_state=0),
)
forecaster = CollapseForecaster(pipe, solver_dx=0.01, on_failure="flag").fit(measured)
[forecast] = forecaster.predict([1.0])
truth = simulate_collapse(1.0, dx=0.01, output_interval=0.04)
print(f"RMSE/h0 against the solver: {-forecaster.score([truth]):.4f}")
ax = plot_profiles(
    [truth, forecast], times=[0.0, 0.5, 1.0, forecast.t[-1]], labels=["solver", "learned from CSV"]
)
ax.figure.tight_layout()
plt.show()
