"""Configurations: what the forecaster learns from and forecasts.

A configuration is a :class:`~skgranular.CollapseTrajectory` (solved or measured),
an aspect ratio, or a :class:`~skgranular.PhysicalColumn` (a column in metres with its
friction angles); the bundled solver turns the last two into trajectories.  This module
validates lists of them and solves the aspect ratios (cached, in parallel).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np
from joblib import Memory, Parallel, delayed

from skgranular.core.physical import PhysicalColumn
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.solver.simulate import simulate_collapse

__all__ = ["check_configurations", "configuration_label", "solve_configurations"]


def check_configurations(X) -> list:
    """Validate configurations: trajectories, physical columns or aspect ratios.

    Parameters
    ----------
    X : CollapseTrajectory, PhysicalColumn, list of them or of aspect ratios, or 1-D array

    Returns
    -------
    list
        Trajectories, physical columns and floats.

    Examples
    --------
    >>> from skgranular.forecasting.configurations import check_configurations
    >>> check_configurations([0.5, 1])
    [0.5, 1.0]
    """
    if isinstance(X, (CollapseTrajectory, PhysicalColumn)):
        return [X]
    if isinstance(X, np.ndarray):
        if X.ndim != 1:
            raise ValueError(
                "CollapseForecaster requires y to be passed, but the target y is None: a "
                f"{X.ndim}-D array X holds site rows, which need targets y. Give "
                "configurations as a list of trajectories or a 1-D array of aspect ratios."
            )
        X = X.tolist()
    if isinstance(X, (str, bytes)) or not isinstance(X, Sequence):
        raise TypeError(
            "X must be a list of CollapseTrajectory, PhysicalColumn or aspect ratios, got "
            f"{type(X).__name__}."
        )
    if len(X) == 0:
        raise ValueError("X must hold at least one configuration, got none.")
    configs = []
    for k, item in enumerate(X):
        if isinstance(item, (CollapseTrajectory, PhysicalColumn)):
            configs.append(item)
        elif isinstance(item, numbers.Real) and not isinstance(item, bool):
            if not (math.isfinite(item) and item > 0):
                raise ValueError(f"X[{k}] must be a positive finite aspect ratio, got {item!r}.")
            configs.append(float(item))
        else:
            raise TypeError(
                f"X[{k}] must be a CollapseTrajectory, a PhysicalColumn or an aspect ratio, got "
                f"{type(item).__name__}."
            )
    return configs


def configuration_label(config) -> str:
    """``"A=1.5"`` for an aspect ratio, a physical column or a trajectory that knows its
    own, else ``"L=..."``.

    Examples
    --------
    >>> from skgranular.forecasting.configurations import configuration_label
    >>> configuration_label(1.5)
    'A=1.5'
    """
    if isinstance(config, CollapseTrajectory):
        if config.aspect_ratio is not None:
            return f"A={config.aspect_ratio:g}"
        return f"L={config.column_width:g}"
    if isinstance(config, PhysicalColumn):
        return f"A={config.aspect_ratio:g} ({config.height:g} m high)"
    return f"A={config:g}"


def _simulator(memory):
    if memory is None:
        return simulate_collapse
    memory = memory if isinstance(memory, Memory) else Memory(memory, verbose=0)
    return memory.cache(simulate_collapse)


def _solver_argument(config) -> dict:
    if isinstance(config, PhysicalColumn):
        return {"column": config}
    return {"aspect_ratio": config}


def solve_configurations(
    configs: list, *, dx: float, output_interval: float, memory=None, n_jobs=None
) -> list[CollapseTrajectory]:
    """Trajectories of configurations: given trajectories as they are, aspect ratios and
    physical columns simulated by the bundled solver at ``dx`` with outputs every
    ``output_interval``.

    Parameters
    ----------
    configs : list
        As returned by :func:`check_configurations`.
    dx, output_interval : float
        Cell size and output interval of the solver.
    memory : str, path or joblib.Memory, optional
        Cache of the simulations.  It holds pickles: use a folder only you write to.
    n_jobs : int, optional
        Simulations in parallel through joblib.

    Returns
    -------
    list of CollapseTrajectory

    Examples
    --------
    >>> from skgranular.forecasting.configurations import solve_configurations
    >>> [traj] = solve_configurations([1.0], dx=0.02, output_interval=0.1)
    >>> traj.aspect_ratio, round(traj.dx, 12)
    (1.0, 0.02)
    """
    simulate = _simulator(memory)
    jobs = [c for c in configs if not isinstance(c, CollapseTrajectory)]
    solved = Parallel(n_jobs=n_jobs)(
        delayed(simulate)(**_solver_argument(c), dx=dx, output_interval=output_interval)
        for c in jobs
    )
    it = iter(solved)
    return [c if isinstance(c, CollapseTrajectory) else next(it) for c in configs]
