"""The bundled solver fitted to measured columns: friction angles, and data in their units.

The friction angles enter the model only through the scaling of eq. 3 (the earth-pressure
coefficient K and tan(delta) set the units of length and time), so fitting them to
measured columns is fitting the solver.  :func:`calibrate_friction_angles` does it on
trajectories that record their physical column (DEM data, CSVs in metres read with
``h0``): each trial pair of angles rescales the data (:func:`with_friction_angles`), the
solver runs each column, and the error is :func:`~skgranular.metrics.data_rmse` (eq. 18 on
the data's bins, the data's deposit held until the run ends), its mean over the columns
minimised by a coarse grid and then Nelder-Mead.  Data rescaled with the fitted angles
make :func:`~skgranular.fit_recipe` able to choose a learned correction of the calibrated
solver's step (``flux_baseline="solver"``): a hybrid (:doc:`/dem`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from skgranular._validation import check_positive
from skgranular.core._resample import as_trajectory_list, change_units
from skgranular.core.physical import PhysicalColumn, physical_column_of
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.io.dem import record_scaling
from skgranular.metrics import data_rmse
from skgranular.solver import simulate_collapse

__all__ = [
    "WINDOW",
    "Calibration",
    "calibrate_friction_angles",
    "minimise_over_angles",
    "with_friction_angles",
]

#: The fits' runs last this many times the column's data.
WINDOW = 3.0


def with_friction_angles(
    trajectory: CollapseTrajectory, internal_friction_angle: float, basal_friction_angle: float
) -> CollapseTrajectory:
    """The trajectory in the scaled units of other friction angles.

    Heights are unchanged (their unit is h0); lengths, times and velocities take the
    scales of eq. 3 at the new angles, and the trajectory records its physical column at
    them, so ``to_physical()`` gives the same profiles in metres.

    Parameters
    ----------
    trajectory : CollapseTrajectory
        It must record its physical column (``settings["physical_column"]``).
    internal_friction_angle, basal_friction_angle : float
        The new angles, in degrees.

    Returns
    -------
    CollapseTrajectory
        The same column in the new units, recording its physical column at the new
        angles.

    Raises
    ------
    ValueError
        For a trajectory that records no physical column, or angles eq. 3 refuses.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import PhysicalColumn, simulate_collapse
    >>> from skgranular.forecasting.calibration import with_friction_angles
    >>> run = simulate_collapse(column=PhysicalColumn(0.1, 0.1), dx=0.02, t_end=0.5)
    >>> other = with_friction_angles(run, 40.0, 10.0)
    >>> bool(np.allclose(other.to_physical().x, run.to_physical().x))
    True
    """
    old = physical_column_of(trajectory)
    if old is None:
        raise ValueError(
            "trajectory records no physical column (settings['physical_column']): load it "
            "with h0 (load_profiles(path, h0=...)) or simulate a PhysicalColumn, so that its "
            "units can change with the friction angles."
        )
    new = PhysicalColumn(
        old.height, old.width, internal_friction_angle, basal_friction_angle, old.g
    )
    out = change_units(
        trajectory,
        length=old.length_scale / new.length_scale,
        height=1.0,
        time=old.time_scale / new.time_scale,
        settings=dict(trajectory.settings),
    )
    record_scaling(out, old.height, old.width, internal_friction_angle, basal_friction_angle, old.g)
    return out


@dataclass(frozen=True)
class Calibration:
    """Friction angles fitted to columns, and how well the solver then matches them.

    Made by :func:`calibrate_friction_angles`; the parameters are its attributes.

    Parameters
    ----------
    internal_friction_angle, basal_friction_angle : float
        Degrees.
    rmse : float
        The mean over the columns of :func:`~skgranular.metrics.data_rmse` at the angles.
    n_evaluations : int
        Objective evaluations (solver runs of every column).
    seconds : float
        Wall time of the fit.

    Examples
    --------
    >>> from skgranular.forecasting.calibration import Calibration
    >>> fit = Calibration(35.0, 15.0, rmse=0.01, n_evaluations=80, seconds=2.5)
    >>> fit.internal_friction_angle, fit.basal_friction_angle
    (35.0, 15.0)
    """

    internal_friction_angle: float
    basal_friction_angle: float
    rmse: float
    n_evaluations: int
    seconds: float


def _error(angles, trajs, dx: float, output_interval: float) -> float:
    phi, delta = (float(a) for a in angles)
    if not (0.5 < delta < phi - 0.1 and phi < 80.0):
        return 10.0
    errors = []
    for traj in trajs:
        data = with_friction_angles(traj, phi, delta)
        end = WINDOW * float(data.t[-1])
        run = simulate_collapse(
            column_width=data.column_width,
            dx=min(dx, 0.5 * data.dx),
            output_interval=output_interval,
            t_end=output_interval * math.ceil(end / output_interval),
        )
        errors.append(data_rmse(run, data))
    return float(np.mean(errors))


def calibrate_friction_angles(
    trajectories: CollapseTrajectory | Sequence[CollapseTrajectory],
    *,
    dx: float = 0.005,
    output_interval: float = 0.01,
) -> Calibration:
    """Fit the solver's two friction angles to measured columns.

    Parameters
    ----------
    trajectories : sequence of CollapseTrajectory
        Columns that record their physical column (any scaling).
    dx : float, default=0.005
        The solver's cell, in the scaled units of the trial angles (at most half a data
        bin).
    output_interval : float, default=0.01
        The solver's output interval; each run lasts three times its column's data.

    Returns
    -------
    Calibration
        The angles with the least mean :func:`~skgranular.metrics.data_rmse`, that
        error, the number of evaluations and the wall time.

    Raises
    ------
    ValueError
        If a trajectory records no physical column.

    Examples
    --------
    >>> from skgranular import PhysicalColumn, simulate_collapse
    >>> from skgranular.forecasting.calibration import (calibrate_friction_angles,
    ...                                                 with_friction_angles)
    >>> truth = [simulate_collapse(column=PhysicalColumn(0.1, w, 35.0, 15.0), dx=0.01,
    ...                            output_interval=0.02) for w in (0.1, 0.2)]
    >>> data = [with_friction_angles(t, 27.4, 22.0) for t in truth]   # the wrong angles
    >>> fit = calibrate_friction_angles(data, dx=0.01)
    >>> round(fit.internal_friction_angle), round(fit.basal_friction_angle)
    (35, 15)
    """
    # checked before the first trial: inside the fit a string failed a comparison, a
    # zero interval divided by zero, True counted as dx = 1 and an infinite dx passed
    dx = check_positive("dx", dx)
    output_interval = check_positive("output_interval", output_interval)
    trajs = as_trajectory_list(trajectories)
    for k, traj in enumerate(trajs):
        if physical_column_of(traj) is None:
            raise ValueError(
                f"trajectories[{k}] records no physical column: calibrating angles needs "
                "columns in metres (load_profiles(path, h0=...), the DEM loaders)."
            )
    t0 = time.perf_counter()
    phi, delta, rmse, count = minimise_over_angles(
        lambda angles: _error(angles, trajs, dx, output_interval)
    )
    return Calibration(phi, delta, rmse, count, time.perf_counter() - t0)


def minimise_over_angles(error: Callable[[np.ndarray], float]) -> tuple[float, float, float, int]:
    """Minimise ``error((phi, delta))`` over the friction angles: a coarse grid (phi
    from 20 to 60 deg, delta from 5 deg to below phi, both in steps of 5 deg), then
    Nelder-Mead from its best point.

    Parameters
    ----------
    error : callable
        Takes an array ``(phi, delta)`` in degrees and returns a float; it should return
        a large value for pairs it refuses (delta >= phi, say).

    Returns
    -------
    phi, delta, value : float
        The best angles found, in degrees, and ``error`` there.
    n_evaluations : int
        Calls of ``error``.

    Examples
    --------
    >>> from skgranular.forecasting.calibration import minimise_over_angles
    >>> phi, delta, value, n = minimise_over_angles(lambda a: (a[0] - 33) ** 2 + (a[1] - 7) ** 2)
    >>> round(phi, 1), round(delta, 1), n > 30
    (33.0, 7.0, True)
    """
    count = 0
    best = (math.inf, (45.0, 10.0))
    for phi in np.arange(20.0, 62.5, 5.0):
        for delta in np.arange(5.0, phi, 5.0):
            f = float(error(np.array([phi, delta])))
            count += 1
            if f < best[0]:
                best = (f, (float(phi), float(delta)))
    res = minimize(
        error,
        x0=np.array(best[1]),
        method="Nelder-Mead",
        options={"xatol": 0.05, "fatol": 1e-5, "maxiter": 200},
    )
    return float(res.x[0]), float(res.x[1]), float(res.fun), count + int(res.nfev)
