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

from skgranular import _lazy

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

# imported from their modules when first read (PEP 562): importing a light module such
# as ``skgranular.core.defaults`` runs this file, and should import no numerics
__getattr__, __dir__ = _lazy.attach(
    __name__,
    {
        "skgranular.core.base": ["RolloutStatus", "ScaledTrajectory"],
        "skgranular.core.physical": ["PhysicalColumn", "PhysicalTrajectory"],
        "skgranular.core.scaling": [
            "Scales",
            "aspect_ratio_from_width",
            "column_width_from_aspect_ratio",
            "earth_pressure_coefficient",
        ],
        "skgranular.core.trajectory": [
            "CollapseTrajectory",
            "material_point_positions",
            "sample_profiles",
        ],
    },
    ["base", "defaults", "physical", "quantities", "scaling", "trajectory"],
)
