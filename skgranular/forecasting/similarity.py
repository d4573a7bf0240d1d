"""Columns of any width: the similarity of the depth-averaged equations.

The scaled equations of the model (paper eqs. 4-5, Kerswell 2005),

    h_t + (h u)_x = 0,    u_t + u u_x + h_x = -sgn(u),

hold no parameter, and are unchanged by ``x -> x / f``, ``h -> h / f``, ``t -> t /
sqrt(f)``, ``u -> u / sqrt(f)`` for any ``f > 0``: a column of scaled width ``L`` and
height one collapses as a column of width ``L / f`` and height ``1 / f`` does, seen in
other units.  A map learned on a fixed grid resolves a narrow column (a tall one: ``L =
tan(delta) / (K A)``) in a few cells; ``CollapseForecaster(min_column_cells=n)`` learns
and forecasts every column narrower than ``n`` of the framework's cells in the units
where it is ``n`` cells wide (``f = L / (n dx)``), and returns each forecast in the
column's own units.  The grid then follows the column: a tall column is resolved as
finely, relative to its width, as a column of ``n`` cells.

For particles of a fixed size the similarity is an assumption (the grains do not
scale); :func:`~skgranular.fit_recipe` measures whether it helps, on the training columns.

Examples
--------
>>> from skgranular import simulate_collapse
>>> from skgranular.forecasting.similarity import to_similar_units
>>> traj = simulate_collapse(column_width=0.1, dx=0.01, output_interval=0.05)
>>> wide = to_similar_units(traj, 0.25)   # the same collapse, four times as wide
>>> round(wide.column_width, 6), round(float(wide.h[0].max()), 6)
(0.4, 4.0)
>>> back = to_similar_units(wide, 4.0)
>>> bool(abs(back.t - traj.t).max() < 1e-12 and abs(back.h - traj.h).max() < 1e-12)
True
"""

from __future__ import annotations

import math

from skgranular._validation import check_positive
from skgranular.core._resample import change_units
from skgranular.core.physical import SETTINGS_KEY as PHYSICAL_KEY
from skgranular.core.trajectory import CollapseTrajectory

__all__ = ["FACTOR_KEY", "similarity_factor", "to_similar_units"]

#: The ``settings`` key recording the factor ``f`` a trajectory's units were changed by.
FACTOR_KEY = "similarity_factor"


def similarity_factor(column_width: float, min_width: float | None) -> float:
    """The factor ``f`` that makes a column of ``column_width`` at least ``min_width``
    wide (``min(1, column_width / min_width)``; 1 for ``min_width=None``).

    Parameters
    ----------
    column_width : float
        The column's scaled width ``L``.
    min_width : float or None
        The least width wanted; None: any.

    Returns
    -------
    float
        In (0, 1].

    Examples
    --------
    >>> from skgranular.forecasting.similarity import similarity_factor
    >>> similarity_factor(0.1, 0.25), similarity_factor(0.5, 0.25), similarity_factor(0.1, None)
    (0.4, 1.0, 1.0)
    """
    if min_width is None:
        return 1.0
    return min(1.0, float(column_width) / float(min_width))


def to_similar_units(traj: CollapseTrajectory, factor: float) -> CollapseTrajectory:
    """The same trajectory in the units where lengths are divided by ``factor`` (times
    and velocities by its square root).

    The trajectory's physical column, if it records one, stays true only of its own
    units, so a trajectory in other units records none, and records the product of the
    factors it went through under ``settings["similarity_factor"]`` instead (none when
    the factors multiply to one).

    Parameters
    ----------
    traj : CollapseTrajectory
        The trajectory to convert.
    factor : float
        Positive.

    Returns
    -------
    CollapseTrajectory
        ``traj`` itself when ``factor`` is 1.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.forecasting.similarity import to_similar_units
    >>> traj = simulate_collapse(column_width=0.2, dx=0.02, t_end=0.5)
    >>> wide = to_similar_units(traj, 0.5)
    >>> round(wide.column_width, 12), round(wide.dx, 12), wide.settings["similarity_factor"]
    (0.4, 0.04, 0.5)
    """
    factor = check_positive("factor", factor)
    if factor == 1.0:
        return traj
    settings = {k: v for k, v in traj.settings.items() if k != PHYSICAL_KEY}
    total = float(settings.get(FACTOR_KEY, 1.0)) * factor
    if abs(total - 1.0) <= 1e-12:
        settings.pop(FACTOR_KEY, None)
    else:
        settings[FACTOR_KEY] = total
    shrink = 1.0 / factor
    return change_units(
        traj, length=shrink, height=shrink, time=1.0 / math.sqrt(factor), settings=settings
    )
