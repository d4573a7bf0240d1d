"""skgranular: data-driven modelling of granular column collapse, the scikit-learn way.

The package is cut in layers, each importing only from those below it (the import
contract in ``pyproject.toml`` is checked by the test suite):

==========================  ==============================================================
``cli/``                    the command line
``experiments/``            the paper's Figs. 3-6
``plotting.py``             figures
``forecasting/``            configurations, guards, rollout, forecaster, ensembles,
                            extrapolation, search, model files
``learning/``               data-collection frameworks, the RBF regressor
``solver/``, ``io/``,       the bundled solver and its fluxes; files, DEM data,
``metrics.py``              denoising; errors and scorers
``core/``                   the data types: scaling, trajectories, physical columns,
                            quantities
``exceptions.py``,          every warning and error; the version; argument checks;
``_version.py``, ...        atomic writes
==========================  ==============================================================
"""

from skgranular import _legacy
from skgranular._version import __version__  # noqa: F401 (skgranular.__version__)
from skgranular.core import (
    CollapseTrajectory,
    PhysicalColumn,
    PhysicalTrajectory,
    aspect_ratio_from_width,
    column_width_from_aspect_ratio,
    earth_pressure_coefficient,
    material_point_positions,
    sample_profiles,
)
from skgranular.exceptions import (
    DomainTooShortError,
    IllConditionedWarning,
    PoorFitWarning,
    RolloutError,
    RolloutWarning,
)
from skgranular.forecasting import CollapseEnsemble, CollapseForecaster, EnsembleForecast
from skgranular.forecasting.persistence import load_model, save_model
from skgranular.forecasting.recipe import fit_recipe
from skgranular.io import load_dem_collapses, load_profiles, particles_to_profiles, smooth_profiles
from skgranular.learning import (
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    LagrangianStencilTransformer,
    MultiquadricRBFRegressor,
)
from skgranular.learning.frameworks import FrameworkState
from skgranular.solver import front_position_exact, simulate_collapse, simulate_flow

_legacy.install()  # the old module paths, once everything is imported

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
    "fit_recipe",
    "front_position_exact",
    "load_dem_collapses",
    "load_model",
    "load_profiles",
    "material_point_positions",
    "particles_to_profiles",
    "sample_profiles",
    "save_model",
    "simulate_collapse",
    "simulate_flow",
    "smooth_profiles",
]
