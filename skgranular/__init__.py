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

import importlib

from skgranular import _lazy, _legacy
from skgranular._version import __version__  # noqa: F401 (skgranular.__version__)

__all__ = [
    "AveragedForecaster",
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
    "TwoGridForecaster",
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

# Every public name is imported from its module when first read (PEP 562), so that
# ``import skgranular`` and the command line's ``--help`` import no scikit-learn, scipy or
# matplotlib; the old module paths are registered when one of them is first imported.
_NAMES = {
    "skgranular.core": [
        "CollapseTrajectory",
        "PhysicalColumn",
        "PhysicalTrajectory",
        "aspect_ratio_from_width",
        "column_width_from_aspect_ratio",
        "earth_pressure_coefficient",
        "material_point_positions",
        "sample_profiles",
    ],
    "skgranular.exceptions": [
        "DomainTooShortError",
        "IllConditionedWarning",
        "PoorFitWarning",
        "RolloutError",
        "RolloutWarning",
    ],
    "skgranular.forecasting": ["CollapseEnsemble", "CollapseForecaster", "EnsembleForecast"],
    "skgranular.forecasting.averaging": ["AveragedForecaster"],
    "skgranular.forecasting.persistence": ["load_model", "save_model"],
    "skgranular.forecasting.recipe": ["fit_recipe"],
    "skgranular.forecasting.regimes": ["TwoGridForecaster"],
    "skgranular.io": [
        "load_dem_collapses",
        "load_profiles",
        "particles_to_profiles",
        "smooth_profiles",
    ],
    "skgranular.learning": [
        "ConservativeStencilTransformer",
        "EulerianStencilTransformer",
        "LagrangianStencilTransformer",
        "MultiquadricRBFRegressor",
    ],
    "skgranular.learning.frameworks": ["FrameworkState"],
    "skgranular.solver": ["front_position_exact", "simulate_collapse", "simulate_flow"],
}
#: The package's modules, read as attributes (``skgranular.forecasting``).
_SUBMODULES = [
    "cli",
    "core",
    "datasets",
    "exceptions",
    "experiments",
    "forecasting",
    "io",
    "learning",
    "metrics",
    "plotting",
    "solver",
]
_getattr, __dir__ = _lazy.attach(__name__, _NAMES, _SUBMODULES)
_legacy.register()  # the old module paths (skgranular.forecaster, ...) import on demand


def __getattr__(name: str):
    if f"{__name__}.{name}" in _legacy.MOVED:  # skgranular.forecaster: an old path
        return importlib.import_module(f"{__name__}.{name}")
    return _getattr(name)
