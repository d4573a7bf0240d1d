"""skgranular: data-driven modelling of granular column collapse, the scikit-learn way."""

from .dem import load_dem_collapses, particles_to_profiles
from .denoise import smooth_profiles
from .ensemble import CollapseEnsemble
from .ensemble_forecast import EnsembleForecast
from .forecaster import CollapseForecaster
from .frameworks import (
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    FrameworkState,
    LagrangianStencilTransformer,
)
from .io import load_profiles
from .physical import PhysicalColumn, PhysicalTrajectory
from .regressor import IllConditionedWarning, MultiquadricRBFRegressor, PoorFitWarning
from .rollout import RolloutError, RolloutWarning
from .scaling import (
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
    earth_pressure_coefficient,
)
from .solver import DomainTooShortError, front_position_exact, simulate_collapse, simulate_flow
from .trajectory import CollapseTrajectory, material_point_positions, sample_profiles

__version__ = "0.1.0"

__all__ = [
    "CollapseEnsemble",
    "CollapseForecaster",
    "CollapseTrajectory",
    "ConservativeStencilTransformer",
    "DomainTooShortError",
    "EnsembleForecast",
    "EulerianStencilTransformer",
    "FrameworkState",
    "IllConditionedWarning",
    "LagrangianStencilTransformer",
    "MultiquadricRBFRegressor",
    "PhysicalColumn",
    "PhysicalTrajectory",
    "PoorFitWarning",
    "RolloutError",
    "RolloutWarning",
    "aspect_ratio_from_width",
    "column_width_from_aspect_ratio",
    "earth_pressure_coefficient",
    "front_position_exact",
    "load_dem_collapses",
    "load_profiles",
    "material_point_positions",
    "particles_to_profiles",
    "sample_profiles",
    "simulate_collapse",
    "simulate_flow",
    "smooth_profiles",
]
