"""Rollout guards: small checks of one step, each returning a cause or None.

After every step the rollout controller (:mod:`skgranular.forecasting.rollout`) calls the
guards in order and stops at the first that names a cause.  A guard is any
callable ``guard(step) -> str | None`` of a :class:`RolloutStep`; the limits it
compares against are the forecaster's parameters, in ``step.limits``.  Add your
own with ``CollapseForecaster(extra_guards=[...])``: they run after the built-in
ones, so they see only steps that passed those.

Examples
--------
>>> from skgranular.forecasting.guards import DEFAULT_GUARDS
>>> [g.__name__ for g in DEFAULT_GUARDS]  # doctest: +NORMALIZE_WHITESPACE
['non_finite', 'negative_height', 'height_growth', 'speed_growth', 'domain_end',
 'mass_drift']
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from skgranular.learning.frameworks.base import StencilFramework
from skgranular.learning.frameworks.state import FrameworkState, StepResult

__all__ = [
    "DEFAULT_GUARDS",
    "GuardLimits",
    "RolloutStep",
    "domain_end",
    "height_growth",
    "mass_drift",
    "negative_height",
    "non_finite",
    "speed_growth",
]


@dataclass(frozen=True)
class GuardLimits:
    """The thresholds of the built-in guards (the forecaster's parameters of these names).

    Parameters
    ----------
    mass_tolerance : float, default=0.2
        Largest relative change of mass on the grid (:func:`mass_drift`).
    negative_tolerance : float, default=0.05
        Predicted heights below ``-negative_tolerance`` fail (:func:`negative_height`).
    max_height : float, default=2.0
        Largest height, in multiples of the initial maximum (:func:`height_growth`).
    max_speed : float, default=5.0
        Largest speed, in scaled units (:func:`speed_growth`).

    Examples
    --------
    >>> from skgranular.forecasting.guards import GuardLimits
    >>> GuardLimits().mass_tolerance
    0.2
    """

    mass_tolerance: float = 0.2
    negative_tolerance: float = 0.05
    max_height: float = 2.0
    max_speed: float = 5.0


@dataclass
class RolloutStep:
    """One step of a rollout, as the guards see it.

    Parameters
    ----------
    n : int
        Step number (1 is the first step).
    result : StepResult
        What the framework's step returned: the new state, the predicted heights and
        the wet sites.
    framework : StencilFramework
        The framework that made the step.
    grid : ndarray
        The fixed points of the rollout's output.
    initial_mass : float
        Mass ``sum(h) dx`` of the initial state on the grid.
    initial_max_height : float
        Largest initial height on the grid.
    limits : GuardLimits
        The thresholds.
    initial_end_height : float, default=0.0
        Height of the initial state at the last fixed point (0 for a column on a dry
        bed; measured data may hold noise there).

    Attributes
    ----------
    state : FrameworkState
        The new state (``result.state``).
    profiles : tuple of ndarray
        Heights and velocities of the new state on ``grid``.

    Examples
    --------
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import DEFAULT_GUARDS, GuardLimits, RolloutStep
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)
    >>> result = stencil.advance(state, Still())
    >>> step = RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> [guard(step) for guard in DEFAULT_GUARDS]
    [None, None, None, None, None, None]
    """

    n: int
    result: StepResult
    framework: StencilFramework
    grid: np.ndarray
    initial_mass: float
    initial_max_height: float
    limits: GuardLimits
    initial_end_height: float = 0.0

    @property
    def state(self) -> FrameworkState:
        """The new state."""
        return self.result.state

    @cached_property
    def profiles(self) -> tuple[np.ndarray, np.ndarray]:
        """Heights and velocities of the new state on the grid."""
        return self.framework.to_grid(self.state, self.grid)


def non_finite(step: RolloutStep) -> str | None:
    """NaN or inf anywhere in the new state.

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, non_finite
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> non_finite(step_of(Still())) is None
    True
    >>> class Bad:
    ...     def predict(self, rows):
    ...         return np.full((rows.shape[0], 2), np.nan)
    >>> non_finite(step_of(Bad()))
    'non-finite heights or velocities (NaN or inf)'
    """
    s = step.state
    if not (np.all(np.isfinite(s.h)) and np.all(np.isfinite(s.u)) and np.all(np.isfinite(s.x))):
        return "non-finite heights or velocities (NaN or inf)"
    return None


def negative_height(step: RolloutStep) -> str | None:
    """A predicted height below ``-negative_tolerance`` (above it, negative heights are
    regression noise and the framework sets them to zero).

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, negative_height
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> negative_height(step_of(Still())) is None
    True
    >>> class Bad:
    ...     def predict(self, rows):
    ...         return np.column_stack((rows[:, 1] - 1.1, rows[:, 4]))
    >>> negative_height(step_of(Bad()))
    'a predicted height of -1.1, below zero by more than negative_tolerance=0.05'
    """
    wet = step.result.wet
    if not wet.any():
        return None
    lowest = float(step.result.predicted_heights[wet].min())
    tolerance = step.limits.negative_tolerance
    if lowest < -tolerance:
        return (
            f"a predicted height of {lowest:.3g}, below zero by more than "
            f"negative_tolerance={tolerance!r}"
        )
    return None


def height_growth(step: RolloutStep) -> str | None:
    """A height beyond ``max_height`` times the initial maximum.

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, height_growth
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> height_growth(step_of(Still())) is None
    True
    >>> class Bad:
    ...     def predict(self, rows):
    ...         return np.column_stack((3 * rows[:, 1], rows[:, 4]))
    >>> height_growth(step_of(Bad()))
    'runaway growth: height 3 exceeds 2 (max_height)'
    """
    cap = step.limits.max_height * max(step.initial_max_height, 1e-12)
    top = float(step.state.h.max())
    if top > cap:
        return f"runaway growth: height {top:.3g} exceeds {cap:.3g} (max_height)"
    return None


def speed_growth(step: RolloutStep) -> str | None:
    """A speed beyond ``max_speed`` (the model's fastest front moves at 2).

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, speed_growth
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> speed_growth(step_of(Still())) is None
    True
    >>> class Bad:
    ...     def predict(self, rows):
    ...         return np.column_stack((rows[:, 1], rows[:, 4] + 6.0))
    >>> speed_growth(step_of(Bad()))
    'runaway growth: speed 6 exceeds max_speed=5.0'
    """
    speed = float(np.abs(step.state.u).max())
    if speed > step.limits.max_speed:
        return f"runaway growth: speed {speed:.3g} exceeds max_speed={step.limits.max_speed!r}"
    return None


#: Heights up to this fraction of the initial maximum are round-off, not material (a
#: remap onto cells that are not whole multiples of the data's leaves about 1e-15).
ROUND_OFF_HEIGHT = 1e-12


def domain_end(step: RolloutStep) -> str | None:
    """Material at the last fixed point (more than :data:`ROUND_OFF_HEIGHT` of the initial
    maximum height, and more than the initial state held there: the noise of measured
    data on a dry bed did not *reach* the end), or a material point beyond it.

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, domain_end
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> domain_end(step_of(Still())) is None
    True
    """
    end_height = step.profiles[0][-1]
    start = getattr(step, "initial_end_height", 0.0)  # a step made by hand may lack it
    if step.state.x[-1] > step.grid[-1] or end_height > end_allowance(
        step.initial_max_height, start
    ):
        return "material reached the end of the domain"
    return None


def end_allowance(initial_max_height: float, initial_end_height: float) -> float:
    """The height at the last fixed point above which material has reached it: round-off
    of the initial maximum (:data:`ROUND_OFF_HEIGHT`), or what was there at the start."""
    return max(ROUND_OFF_HEIGHT * initial_max_height, initial_end_height)


def mass_drift(step: RolloutStep) -> str | None:
    """A relative change of mass on the grid beyond ``mass_tolerance``.

    Parameters
    ----------
    step : RolloutStep
        The step to check.

    Returns
    -------
    str or None
        The cause of the failure, or None when the step passes.

    Examples
    --------
    >>> import numpy as np
    >>> from skgranular import EulerianStencilTransformer
    >>> from skgranular.forecasting.guards import GuardLimits, RolloutStep, mass_drift
    >>> stencil = EulerianStencilTransformer(dx=0.125)
    >>> state = stencil.initial_state(0.5)   # h = 1 on the first four of 33 points
    >>> def step_of(model):
    ...     result = stencil.advance(state, model)
    ...     return RolloutStep(1, result, stencil, state.x, 0.5, 1.0, GuardLimits())
    >>> class Still:  # the centre values of each stencil
    ...     def predict(self, rows):
    ...         return rows[:, [1, 4]]
    >>> mass_drift(step_of(Still())) is None
    True
    >>> class Bad:
    ...     def predict(self, rows):
    ...         return np.column_stack((1.5 * rows[:, 1], rows[:, 4]))
    >>> mass_drift(step_of(Bad()))
    'mass drifted by 50%, beyond mass_tolerance=0.2'
    """
    mass = step.profiles[0].sum() * (step.grid[1] - step.grid[0])
    drift = abs(mass - step.initial_mass) / step.initial_mass
    if drift > step.limits.mass_tolerance:
        return (
            f"mass drifted by {100 * drift:.3g}%, "
            f"beyond mass_tolerance={step.limits.mass_tolerance!r}"
        )
    return None


#: The built-in guards, in the order they run.
DEFAULT_GUARDS = (non_finite, negative_height, height_growth, speed_growth, domain_end, mass_drift)
