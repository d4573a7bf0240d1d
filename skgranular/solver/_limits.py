"""Limits of the bundled solver (private): sizes, steps and memory, checked before a run.

A mistyped ``dx``, ``cfl`` or number of material points must be refused with an
estimate in the message, not exhaust the machine; :mod:`skgranular.solver` calls these
checks before it starts.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from skgranular._validation import check_choice, check_not_bool, check_positive
from skgranular.core.defaults import COLLAPSE_TIME
from skgranular.solver._finite_volume import ENGINES

#: Fewest cells across the initial column that still resolve it.
MIN_CELLS_PER_COLUMN = 8


def check_resolved(column_width, dx, *, name="dx", value=None, what=None, where="") -> None:
    """Refuse a ``dx`` with fewer than ``MIN_CELLS_PER_COLUMN`` cells across the column,
    naming the parameter the caller set (``name=value``, ``dx`` itself by default)."""
    if column_width / dx >= MIN_CELLS_PER_COLUMN:
        return
    value = dx if value is None else value
    what = f"a column of width {column_width:g}" if what is None else what
    raise ValueError(
        f"{name}={value!r} is too coarse to resolve {what}{where}: it needs at least "
        f"{MIN_CELLS_PER_COLUMN} cells across the column, so {name} <= "
        f"{column_width / MIN_CELLS_PER_COLUMN:g}."
    )


#: Limits that keep a mistyped size from exhausting memory.
MAX_CELLS = 20_000_000
MAX_STORED_BYTES = 4 * 2**30
#: Most time steps one run may take, and the steps the compiled loop takes between
#: returns to Python.
MAX_STEPS = 10_000_000
STEP_CHUNK = 20_000
#: Most cell updates (cells x time steps) one run may take: about ten minutes at the
#: rate of :data:`CELL_STEPS_PER_SECOND`.
MAX_CELL_STEPS = 10_000_000_000
#: Cell updates a second of the compiled solver, measured on a 2-core machine
#: (``simulate_collapse(1.0, dx=0.002)``: 1461 cells x 2660 steps in 0.2-0.4 s); the
#: order of magnitude behind the estimate in :func:`check_work`'s message.
CELL_STEPS_PER_SECOND = 1.5e7


#: Measured peak bytes per cell and per material point at every output (tracemalloc):
#: the stored profiles, their stacking into arrays, the velocities, and the material
#: points' search through the cumulative mass.
BYTES_PER_CELL_OUTPUT = 38
BYTES_PER_POINT_OUTPUT = 80


def peak_memory(n_cells: float, t_end, output_interval: float, n_material_points: int) -> float:
    """Estimated peak memory of a run in bytes (``tests/test_properties.py`` measures
    it); a run to rest is taken to end by t = 2.5."""
    horizon = t_end if t_end is not None else 1.25 * COLLAPSE_TIME
    ratio = horizon / output_interval  # inf for an interval that underflows it
    n_outputs = math.ceil(ratio) + 1 if math.isfinite(ratio) else math.inf
    per_output = BYTES_PER_CELL_OUTPUT * n_cells + BYTES_PER_POINT_OUTPUT * n_material_points
    return float(per_output * n_outputs)


def check_work(dx, cfl, horizon, h0, u0) -> None:
    """Refuse a run whose time steps would exceed :data:`MAX_STEPS`, or whose cell
    updates would exceed :data:`MAX_CELL_STEPS`, before it starts.

    The fastest signal of a dam break moves at ``|u| + 2 sqrt(h)``; every step covers
    ``cfl dx`` over that speed."""
    speed = float(np.max(np.abs(u0))) + 2.0 * math.sqrt(float(np.max(h0)))
    step = cfl * dx  # 0 when a subnormal cfl or dx underflows it
    estimate = horizon * speed / step if step > 0 else math.inf
    if not estimate <= MAX_STEPS:
        count = (
            f"about {estimate:.3g}"
            if math.isfinite(estimate)
            else "infinitely many (cfl * dx underflows to 0)"
        )
        raise ValueError(
            f"cfl={cfl!r} and dx={dx!r} need {count} time steps to t={horizon:g}, "
            f"more than {MAX_STEPS:g}; raise cfl (at most 0.5) or dx."
        )
    work = estimate * np.size(h0)
    if not work <= MAX_CELL_STEPS:
        minutes = work / CELL_STEPS_PER_SECOND / 60.0
        raise ValueError(
            f"dx={dx!r} and cfl={cfl!r} need about {work:.3g} cell updates "
            f"({np.size(h0)} cells x {estimate:.3g} time steps to t={horizon:g}; about "
            f"{minutes:.3g} minutes here), more than {MAX_CELL_STEPS:g}; raise dx or cfl, "
            "or shorten the run."
        )


def check_common(dx, output_interval, max_time, t_end, friction, cfl, n_material_points, engine):
    dx = check_positive("dx", dx)
    check_choice("friction", friction, (True, False))
    output_interval = check_positive("output_interval", output_interval)
    max_time = check_positive("max_time", max_time)
    if t_end is not None:
        t_end = check_positive("t_end", t_end)
    elif not friction:
        raise ValueError("t_end=None (run to rest) needs friction=True; give t_end.")
    cfl = check_positive("cfl", cfl)
    if cfl > 0.5:
        raise ValueError(f"cfl must be in (0, 0.5] for a positive scheme, got {cfl!r}.")
    # every output ends a time step: more outputs than steps allowed is refused here, and
    # an interval so small that the count overflows is named, not an OverflowError
    horizon = t_end if t_end is not None else 1.25 * COLLAPSE_TIME
    n_outputs = horizon / output_interval
    if not n_outputs <= MAX_STEPS:
        count = (
            f"{n_outputs:.3g} outputs" if math.isfinite(n_outputs) else "infinitely many outputs"
        )
        raise ValueError(
            f"output_interval={output_interval!r} asks for {count} to t={horizon:g}, "
            f"more than the {MAX_STEPS:g} time steps a run may take; raise output_interval."
        )
    if (
        isinstance(n_material_points, bool)
        or not isinstance(n_material_points, (int, np.integer))
        or n_material_points < 2
    ):
        raise ValueError(f"n_material_points must be an integer >= 2, got {n_material_points!r}.")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {sorted(ENGINES)}, got {engine!r}.")
    return dx, output_interval, max_time, t_end, cfl, int(n_material_points)


def check_inertial_friction(inertial_friction, friction) -> float:
    """The rate-dependent friction coefficient: a finite real >= 0, as a float, and
    positive only with the Coulomb friction it adds to."""
    name = "inertial_friction"
    check_not_bool(name, inertial_friction)
    if not isinstance(inertial_friction, numbers.Real):
        raise TypeError(
            f"{name} must be a real number, got {type(inertial_friction).__name__} "
            f"{inertial_friction!r}."
        )
    value = float(inertial_friction)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {inertial_friction!r}.")
    if value > 0.0 and not friction:
        raise ValueError(
            f"{name}={inertial_friction!r} adds to the basal friction, which friction=False "
            "turns off: give friction=True or inertial_friction=0."
        )
    return value
