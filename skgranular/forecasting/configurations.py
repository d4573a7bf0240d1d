"""Configurations: what the forecaster learns from and forecasts.

A configuration is a :class:`~skgranular.CollapseTrajectory` (solved or measured),
an aspect ratio, or a :class:`~skgranular.PhysicalColumn` (a column in metres with its
friction angles); the bundled solver turns the last two into trajectories.  This module
validates lists of them and solves the aspect ratios (cached, in parallel).

A cached run is checked before it is used: a cache entry that cannot be read, or that
holds a run of other settings than the call's (another aspect ratio, column, cell size,
output interval, end time, friction or solver option, another grid or initial column), is
recomputed and replaced, with a one-line :class:`UserWarning` naming the entry.  The check
compares what the run records with what was asked; it is no defence against a cache
written by someone else (its pickles run code when read: use a folder only you write to).
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
from collections.abc import Sequence

import numpy as np
from joblib import Memory, Parallel, delayed

from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.physical import PhysicalColumn
from skgranular.core.scaling import (
    DEFAULT_BASAL_FRICTION_ANGLE,
    DEFAULT_INTERNAL_FRICTION_ANGLE,
    column_width_from_aspect_ratio,
)
from skgranular.core.trajectory import CollapseTrajectory
from skgranular.exceptions import warn
from skgranular.solver.simulate import simulate_collapse

__all__ = [
    "cached_run_mismatch",
    "check_configurations",
    "check_memory",
    "configuration_label",
    "solve_configurations",
]

#: The solver's options a cached run records in its settings, checked against the call's
#: (the options a call leaves out, at the solver's defaults).
CACHE_KEYED_SETTINGS = (
    "dx",
    "output_interval",
    "t_end",
    "friction",
    "inertial_friction",
    "cfl",
    "max_time",
    "n_material_points",
    "engine",
    "internal_friction_angle",
    "basal_friction_angle",
)


def check_configurations(X: object) -> list:
    """Validate configurations: trajectories, physical columns or aspect ratios.

    Parameters
    ----------
    X : CollapseTrajectory, PhysicalColumn, list of them or of aspect ratios, or 1-D array
        The configurations: trajectories, physical columns and aspect ratios
        (positive, finite numbers) may be mixed in a list.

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
        if X.ndim == 0:
            # one aspect ratio as a 0-d array: not site rows, which need targets y
            raise TypeError(
                "X must be a list of CollapseTrajectory, PhysicalColumn or aspect ratios, got "
                f"a 0-d array ({X!r}); give a list of one, [{X.item()!r}]."
            )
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


def configuration_label(config: CollapseTrajectory | PhysicalColumn | float) -> str:
    """``"A=1.5"`` for an aspect ratio, a physical column or a trajectory that knows its
    own, else ``"L=..."``.

    Parameters
    ----------
    config : CollapseTrajectory, PhysicalColumn or float
        A configuration, as :func:`check_configurations` returns them.

    Returns
    -------
    str
        A label for messages.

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


def check_memory(
    memory: str | os.PathLike | Memory | None, name: str = "memory"
) -> str | os.PathLike | Memory | None:
    """``memory`` checked: None, a folder path (a non-empty string or path-like) or a
    :class:`joblib.Memory`.

    Parameters
    ----------
    memory : str, path-like, joblib.Memory or None
        The cache to check.
    name : str, default="memory"
        The argument's name, for the messages.

    Returns
    -------
    str, path-like, joblib.Memory or None
        ``memory`` itself.

    Raises
    ------
    TypeError
        If ``memory`` is of another type (a one-line message naming it).
    ValueError
        If it is a path that names no folder (an empty string).

    Examples
    --------
    >>> from skgranular.forecasting.configurations import check_memory
    >>> check_memory(None) is None
    True
    >>> check_memory(123)
    Traceback (most recent call last):
    ...
    TypeError: memory must be None, a folder path or a joblib.Memory, got 123 (int).
    """
    if memory is None or isinstance(memory, Memory):
        return memory
    if isinstance(memory, (str, os.PathLike)) and not isinstance(memory, bool):
        folder = os.fspath(memory)
        if isinstance(folder, str) and folder:
            return memory
        raise ValueError(f"{name} must name a folder, got {memory!r}.")
    raise TypeError(
        f"{name} must be None, a folder path or a joblib.Memory, got {memory!r} "
        f"({type(memory).__name__})."
    )


def _simulator(memory):
    """The solver, cached in ``memory`` (a joblib ``MemorizedFunc``), or None uncached."""
    memory = check_memory(memory)
    if memory is None:
        return None
    memory = memory if isinstance(memory, Memory) else Memory(memory, verbose=0)
    return memory.cache(simulate_collapse)


def _expected_run(request: dict) -> dict:
    """What a run of ``simulate_collapse(**request)`` records: its settings, aspect ratio,
    column width and physical column."""
    bound = inspect.signature(simulate_collapse).bind(**request)
    bound.apply_defaults()
    args = dict(bound.arguments)
    column = args["column"]
    if column is not None:
        args["internal_friction_angle"] = column.internal_friction_angle
        args["basal_friction_angle"] = column.basal_friction_angle
    if args["internal_friction_angle"] is None:
        args["internal_friction_angle"] = DEFAULT_INTERNAL_FRICTION_ANGLE
    if args["basal_friction_angle"] is None:
        args["basal_friction_angle"] = DEFAULT_BASAL_FRICTION_ANGLE
    expected = {key: args[key] for key in CACHE_KEYED_SETTINGS}
    if column is not None:
        expected["aspect_ratio"], expected["column_width"] = (
            column.aspect_ratio,
            column.column_width,
        )
        expected[PHYSICAL_KEY] = column.to_dict()
    else:
        a = float(args["aspect_ratio"])
        expected["aspect_ratio"] = a
        expected["column_width"] = column_width_from_aspect_ratio(
            a, expected["internal_friction_angle"], expected["basal_friction_angle"]
        )
        expected[PHYSICAL_KEY] = None
    return expected


def _same(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a is b or (isinstance(a, bool) and a == b and isinstance(b, bool))
    if isinstance(a, numbers.Real) and isinstance(b, numbers.Real):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    return a == b


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else repr(value)


def cached_run_mismatch(run: object, request: dict) -> str | None:
    """Why ``run`` (read from a cache) is not the run of ``simulate_collapse(**request)``,
    or None when it records the same settings, column and grid.

    A cheap check of what the run records, not of its numbers: the settings the call keys
    on, the aspect ratio, column width and physical column, the grid (its cell size and
    extent) and the initial column (its mass, the column width).

    Parameters
    ----------
    run : object
        What the cache returned; anything but a :class:`~skgranular.CollapseTrajectory`
        is a mismatch.
    request : dict
        The keywords of the :func:`~skgranular.simulate_collapse` call.

    Returns
    -------
    str or None
        The first mismatch found, or None.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.configurations import cached_run_mismatch
    >>> run = simulate_collapse(1.0, dx=0.05, output_interval=0.1)
    >>> cached_run_mismatch(run, {"aspect_ratio": 1.0, "dx": 0.05, "output_interval": 0.1})
    >>> cached_run_mismatch(run, {"aspect_ratio": 2.0, "dx": 0.05, "output_interval": 0.1})
    'it records aspect_ratio=1, not 2'
    """
    if not isinstance(run, CollapseTrajectory):
        return f"it holds a {type(run).__name__}, not a CollapseTrajectory"
    expected = _expected_run(request)
    settings = run.settings if isinstance(run.settings, dict) else {}
    recorded = {key: settings.get(key, "missing") for key in CACHE_KEYED_SETTINGS}
    recorded["aspect_ratio"], recorded["column_width"] = run.aspect_ratio, run.column_width
    recorded[PHYSICAL_KEY] = settings.get(PHYSICAL_KEY)
    for key, want in expected.items():
        got = recorded[key]
        if not _same(got, want):
            return f"it records {key}={_shown(got)}, not {_shown(want)}"
    dx = float(expected["dx"])
    x, h = np.asarray(run.x, dtype=float), np.asarray(run.h, dtype=float)
    if x.ndim != 1 or x.size < 2 or h.ndim != 2 or h.shape[1] != x.size or h.shape[0] < 1:
        return "its grid or profiles are malformed"
    if not (math.isclose(x[1] - x[0], dx, rel_tol=1e-9) and math.isclose(x[0], 0.5 * dx)):
        return f"its grid has cells of {x[1] - x[0]:g} from {x[0] - 0.5 * (x[1] - x[0]):g}"
    if settings.get("n_cells") != x.size:
        return f"its grid has {x.size} cells, its settings say {settings.get('n_cells')!r}"
    mass = float(h[0].sum()) * dx
    if not math.isclose(mass, float(expected["column_width"]), rel_tol=1e-9):
        return (
            f"its initial column holds {mass:g}, not the column width {expected['column_width']:g}"
        )
    return None


def _solve(cached, request: dict):
    """``simulate_collapse(**request)``, through the cache ``cached`` when given: the run
    and the messages of the warnings it deserves (a worker process cannot warn the caller,
    so they travel back with the run)."""
    if cached is None:
        return simulate_collapse(**request), []
    messages = []
    if cached.check_call_in_cache(**request):
        entry = cached.call_and_shelve(**request)  # a reference: nothing read yet
        where = os.path.join(entry.store_backend.location, entry.func_id, entry.args_id)
        try:
            run = entry.get()
        except Exception as exc:  # a damaged or foreign pickle: whatever it raises
            cause = exc.__cause__ or exc  # joblib re-raises a ValueError as a KeyError
            problem = " ".join(f"{type(cause).__name__}: {cause}".split())[:200]
            messages.append(
                f"the cached run {where!r} cannot be read ({problem}); it was recomputed "
                "and the entry replaced."
            )
        else:
            mismatch = cached_run_mismatch(run, request)
            if mismatch is None:
                return run, messages
            messages.append(
                f"the cached run {where!r} is not the run asked for ({mismatch}); it was "
                "recomputed and the entry replaced."
            )
    run, _ = cached.call(**request)  # runs the solver and writes the entry
    return run, messages


def _solver_argument(config) -> dict:
    if isinstance(config, PhysicalColumn):
        return {"column": config}
    return {"aspect_ratio": config}


def solve_configurations(
    configs: list,
    *,
    dx: float,
    output_interval: float,
    memory: str | os.PathLike | Memory | None = None,
    n_jobs: int | None = None,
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
        Cache of the simulations.  It holds pickles: use a folder only you write to.  A
        cached run is checked against the call before it is used (see the module's
        docstring); an unreadable or mismatched entry is recomputed, with a
        :class:`UserWarning` naming it.
    n_jobs : int, optional
        Simulations in parallel through joblib.

    Returns
    -------
    list of CollapseTrajectory
        One per configuration, in their order.

    Examples
    --------
    >>> from skgranular.forecasting.configurations import solve_configurations
    >>> [traj] = solve_configurations([1.0], dx=0.02, output_interval=0.1)
    >>> traj.aspect_ratio, round(traj.dx, 12)
    (1.0, 0.02)
    """
    cached = _simulator(memory)
    jobs = [c for c in configs if not isinstance(c, CollapseTrajectory)]
    solved = Parallel(n_jobs=n_jobs)(
        delayed(_solve)(
            cached, {**_solver_argument(c), "dx": dx, "output_interval": output_interval}
        )
        for c in jobs
    )
    for _, messages in solved:
        for message in messages:
            warn(message, UserWarning)
    it = iter(run for run, _ in solved)
    return [c if isinstance(c, CollapseTrajectory) else next(it) for c in configs]
