"""
Simulate a granular column collapse
===================================

The bundled solver integrates the dimensionless depth-averaged equations (paper
eqs. 4-5) until the deposit is at rest.  Here a column of aspect ratio 1 collapses;
its front is compared with the exact Coulomb result ``x_f = L + 2t - t^2/2``, which
stops at t = 2 with a runout of 2 beyond the gate.  On this grid (dx = 0.005) the
front of heights above 1e-3 trails it and comes to rest at t = 1.95, about 1.75 beyond
the gate; it closes in as dx shrinks.
"""

# %%
import matplotlib.pyplot as plt
import numpy as np

from skgranular import front_position_exact, simulate_collapse
from skgranular.plotting import plot_profiles

traj = simulate_collapse(aspect_ratio=1.0, dx=0.005)
print(traj)
print(f"at rest at t = {traj.t_rest:.3f}; mass drift {np.ptp(traj.mass()) / traj.mass()[0]:.1e}")

# %%
# Profiles at a few times, and the front against the exact solution.
fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(10, 3.5))
plot_profiles(traj, times=[0.0, 0.25, 0.5, 1.0, traj.t[-1]], ax=ax_a)
ax_b.plot(traj.t, traj.front_position(1e-3), label="solver, h > 1e-3")
t = np.linspace(0, traj.t[-1], 200)
ax_b.plot(t, front_position_exact(t, traj.column_width), "k--", label="L + 2t - t^2/2")
ax_b.set_xlabel("t")
ax_b.set_ylabel("front position")
ax_b.legend()
fig.tight_layout()
