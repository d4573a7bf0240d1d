"""What every trajectory is, for the modules that read one: a protocol and a status.

The quantities (:mod:`skgranular.core.quantities`) and the physical view
(:class:`~skgranular.PhysicalTrajectory`) sit below :class:`~skgranular.CollapseTrajectory`
in the package (the trajectory converts itself into physical units, so it imports them);
they check their argument against :class:`ScaledTrajectory`, the attributes they read,
which a :class:`~skgranular.CollapseTrajectory` has and a physical view or an array has not.

:class:`RolloutStatus` is how a forecast's rollout ended, typed: a trajectory records it
in its ``settings`` (so it survives a file round trip) and returns it as
:attr:`CollapseTrajectory.rollout_status <skgranular.CollapseTrajectory.rollout_status>`.

Examples
--------
>>> from skgranular import simulate_collapse
>>> from skgranular.core.base import RolloutStatus, ScaledTrajectory
>>> traj = simulate_collapse(column_width=0.5, dx=0.05)
>>> isinstance(traj, ScaledTrajectory), isinstance(traj.h, ScaledTrajectory)
(True, False)
>>> traj.rollout_status
RolloutStatus(cause='ok', failed_step=None)
>>> RolloutStatus("negative height", failed_step=12).to_settings()
{'rollout_status': 'negative height', 'rollout_failed_step': 12}
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["FAILED_STEP_KEY", "STATUS_KEY", "RolloutStatus", "ScaledTrajectory"]

#: Keys of a trajectory's ``settings`` under which its rollout status is recorded.
STATUS_KEY = "rollout_status"
FAILED_STEP_KEY = "rollout_failed_step"
#: The status of a rollout that ran to its end (and of every solved trajectory).
OK = "ok"


@runtime_checkable
class ScaledTrajectory(Protocol):
    """The attributes of a trajectory in the scaled units of eq. 3 that its readers use.

    A :class:`typing.Protocol`, checked at run time by ``isinstance``: a
    :class:`~skgranular.CollapseTrajectory` is one, and so is any object with these
    attributes.  It is not instantiated.

    Attributes
    ----------
    t, x : ndarray
        Output times and sample positions.
    h, u : ndarray of shape (n_times, n_points)
        Heights and velocities.
    column_width : float
        The scaled width ``L`` of the initial column.
    settings : dict
        What made the trajectory.
    dx : float
        The sample spacing.

    Examples
    --------
    >>> from skgranular import simulate_collapse
    >>> from skgranular.core.base import ScaledTrajectory
    >>> isinstance(simulate_collapse(column_width=0.5, dx=0.05), ScaledTrajectory)
    True
    >>> isinstance(object(), ScaledTrajectory)
    False
    """

    t: np.ndarray
    x: np.ndarray
    h: np.ndarray
    u: np.ndarray
    column_width: float
    settings: dict

    @property
    def dx(self) -> float: ...

    def front_position(self, threshold: float = ...) -> np.ndarray: ...


@dataclass(frozen=True)
class RolloutStatus:
    """How the rollout that made a trajectory ended.

    Parameters
    ----------
    cause : str, default="ok"
        ``"ok"`` for a rollout that ran to its end (and for every solved or measured
        trajectory), else the cause of the failure, as the guard that stopped it said.
    failed_step : int or None, default=None
        The step at which it failed.

    Examples
    --------
    >>> from skgranular.core.base import RolloutStatus
    >>> status = RolloutStatus("non-finite values", failed_step=12)
    >>> status.ok, RolloutStatus.from_settings(status.to_settings()) == status
    (False, True)
    >>> status.note()
    'its rollout failed at step 12 (non-finite values)'
    """

    cause: str = OK
    failed_step: int | None = None

    @property
    def ok(self) -> bool:
        """Whether the rollout ran to its end."""
        return self.cause == OK

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> RolloutStatus:
        """The status a trajectory's ``settings`` record; ``"ok"`` when they record none.

        Parameters
        ----------
        settings : mapping
            A trajectory's ``settings``.

        Returns
        -------
        RolloutStatus
        """
        step = settings.get(FAILED_STEP_KEY)
        return cls(str(settings.get(STATUS_KEY, OK)), None if step is None else int(step))

    def to_settings(self) -> dict[str, Any]:
        """The entries that record this status in a trajectory's ``settings``.

        Returns
        -------
        dict
            ``{STATUS_KEY: cause, FAILED_STEP_KEY: failed_step}``.
        """
        return {STATUS_KEY: self.cause, FAILED_STEP_KEY: self.failed_step}

    def note(self) -> str | None:
        """What a forecast that failed part-way says of itself, or None when it did not.

        Returns
        -------
        str or None
        """
        if self.ok:
            return None
        return f"its rollout failed at step {self.failed_step} ({self.cause})"
