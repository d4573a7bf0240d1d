"""The data types every layer speaks: a collapse in the scaled units of eq. 3 and in metres.

Bottom of the package but for :mod:`skgranular.exceptions`: nothing here imports a solver,
a framework or a forecaster.  The modules read in the order they import each other:

- ``defaults.py``: shared facts (collapse time, runout, default domain, front threshold);
- ``scaling.py``: eq. 3, written once (:class:`~skgranular.core.scaling.Scales`);
- ``base.py``: the protocol readers of a trajectory check, and the typed rollout status;
- ``quantities.py``: runout, front, stopping time, wall height, deposit mass;
- ``physical.py``: :class:`~skgranular.PhysicalColumn`, :class:`~skgranular.PhysicalTrajectory`;
- ``_npz.py`` and ``trajectory.py``: :class:`~skgranular.CollapseTrajectory` and its file;
- ``_resample.py``: resampling numerics on trajectories, shared by the layers above.
"""

from skgranular.core.base import RolloutStatus, ScaledTrajectory
from skgranular.core.physical import PhysicalColumn, PhysicalTrajectory
from skgranular.core.scaling import (
    Scales,
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
    earth_pressure_coefficient,
)
from skgranular.core.trajectory import CollapseTrajectory, material_point_positions, sample_profiles

__all__ = [
    "CollapseTrajectory",
    "PhysicalColumn",
    "PhysicalTrajectory",
    "RolloutStatus",
    "Scales",
    "ScaledTrajectory",
    "aspect_ratio_from_width",
    "column_width_from_aspect_ratio",
    "earth_pressure_coefficient",
    "material_point_positions",
    "sample_profiles",
]
