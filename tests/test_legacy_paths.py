"""The public names of skgranular 0.1's flat layout still import, by their old paths,
and are the objects of the layered one (code and model files written against 0.1 work)."""

import importlib

import pytest

import skgranular
from skgranular._legacy import MOVED

#: Every module of skgranular 0.1 and its ``__all__`` (read off the last flat commit).
FLAT_LAYOUT = {
    "skgranular": [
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
    ],
    "skgranular._atomic": [
        "TEMP_MARKER",
        "atomic_path",
        "check_destination",
        "commit",
        "staged_folder",
    ],
    "skgranular._finite_volume": ["DRY_DEPTH", "ENGINES", "advance_compiled", "advance_numpy"],
    "skgranular._npz": [
        "ARRAY_NAMES",
        "MAX_ABS_VALUE",
        "MAX_ARRAY_VALUES",
        "MAX_FILE_VALUES",
        "MAX_GRID_VALUES",
        "TRAJECTORY_FORMAT",
        "check_material_shapes",
        "check_values",
        "read_meta",
        "read_npz_arrays",
    ],
    "skgranular._rbf": [
        "chunk_rows",
        "distinct_rows",
        "evaluate",
        "solve_least_squares",
        "solve_square",
    ],
    "skgranular._resample": [
        "SPACING_TOLERANCE",
        "as_trajectory_list",
        "check_not_finer",
        "clip_dry",
        "column_profile",
        "material_to_fixed",
        "profiles_at",
        "remap_profiles",
        "resample_times",
    ],
    "skgranular._validation": [
        "check_choice",
        "check_exactly_one",
        "check_not_bool",
        "check_params",
        "check_positive",
        "check_real",
    ],
    "skgranular.cli": ["main"],
    "skgranular.configurations": [
        "check_configurations",
        "configuration_label",
        "solve_configurations",
    ],
    "skgranular.defaults": [
        "COLLAPSE_TIME",
        "PIPELINE_DEFAULTS",
        "RUNOUT",
        "default_domain_length",
    ],
    "skgranular.dem": [
        "DEM_ASPECT_RATIOS",
        "dem_data_dir",
        "load_dem_collapses",
        "load_dem_metadata",
        "particles_to_profiles",
    ],
    "skgranular.denoise": ["smooth_profiles"],
    "skgranular.ensemble": ["CollapseEnsemble"],
    "skgranular.ensemble_forecast": ["QUANTITIES", "EnsembleForecast"],
    "skgranular.experiments": [
        "BEYOND_PAPER",
        "PAPER_FRAMEWORKS",
        "REPRODUCED",
        "ExperimentSettings",
        "choose_hyperparameters",
        "experiment_pipeline",
        "generalisation",
        "reproduce",
        "results_table",
        "sensitivity",
        "validation",
    ],
    "skgranular.experiments.figures": ["figure_profiles", "figure_sensitivity"],
    "skgranular.experiments.settings": ["ExperimentSettings"],
    "skgranular.experiments.tables": ["format_value", "results_table"],
    "skgranular.extrapolation": ["ExtrapolationWarning", "TrainingRange"],
    "skgranular.forecaster": ["CollapseForecaster", "rbf_pipeline"],
    "skgranular.frameworks": [
        "FRAMEWORKS",
        "ConservativeStencilTransformer",
        "EulerianStencilTransformer",
        "FrameworkState",
        "LagrangianStencilTransformer",
        "PredictionCache",
        "StencilFramework",
        "StepResult",
        "framework_docstring",
        "hll_flux",
        "register_framework",
        "rusanov_flux",
        "solver_step",
        "substepped_rusanov_flux",
        "unregister_framework",
    ],
    "skgranular.frameworks.base": ["StencilFramework", "framework_docstring", "points_on"],
    "skgranular.frameworks.conservative": [
        "FLUX_BASELINES",
        "ConservativeStencilTransformer",
        "face_fluxes",
        "hll_flux",
        "limit_fluxes",
        "rusanov_flux",
        "solver_step",
        "substepped_rusanov_flux",
    ],
    "skgranular.frameworks.docstrings": ["SHARED_DOCS", "framework_docstring"],
    "skgranular.frameworks.eulerian": ["EulerianStencilTransformer", "eulerian_rows"],
    "skgranular.frameworks.lagrangian": ["LagrangianStencilTransformer", "lagrangian_rows"],
    "skgranular.frameworks.state": [
        "FrameworkState",
        "PredictionCache",
        "StepResult",
        "predict_targets",
    ],
    "skgranular.guards": [
        "DEFAULT_GUARDS",
        "GuardLimits",
        "RolloutStep",
        "domain_end",
        "height_growth",
        "mass_drift",
        "negative_height",
        "non_finite",
        "speed_growth",
    ],
    "skgranular.io": ["load_profiles", "save_profiles", "scale_to_model"],
    "skgranular.metrics": [
        "FAILED_ROLLOUT_ERROR",
        "ShortReferenceWarning",
        "failed_rollouts",
        "final_profile_error",
        "final_profile_scorer",
        "mass_drift",
        "mass_drift_scorer",
        "reference_on",
        "rmse_scorer",
        "rollout_rmse",
        "runout_error",
        "runout_scorer",
        "score_forecasts",
        "search_scorer",
    ],
    "skgranular.physical": ["PhysicalColumn", "PhysicalTrajectory", "physical_column_of"],
    "skgranular.plotting": [
        "animate_collapse",
        "plot_band",
        "plot_profiles",
        "plot_rmse",
        "plot_runout_distribution",
        "plot_spacetime",
    ],
    "skgranular.quantities": [
        "FRONT_THRESHOLD",
        "REST_TOLERANCE",
        "deposit_mass",
        "final_wall_height",
        "front_positions",
        "normalised_runout",
        "runout_distance",
        "stopping_time",
    ],
    "skgranular.regressor": ["IllConditionedWarning", "MultiquadricRBFRegressor", "PoorFitWarning"],
    "skgranular.rollout": [
        "RolloutError",
        "RolloutWarning",
        "UncheckedPipeline",
        "framework_of",
        "roll_out",
        "unchecked_predictor",
    ],
    "skgranular.scaling": [
        "DEFAULT_BASAL_FRICTION_ANGLE",
        "DEFAULT_INTERNAL_FRICTION_ANGLE",
        "aspect_ratio_from_width",
        "column_width_from_aspect_ratio",
        "earth_pressure_coefficient",
    ],
    "skgranular.search": [
        "FAILED_FOLD_SCORE",
        "FailedSearchWarning",
        "failed_folds",
        "refit_working",
    ],
    "skgranular.solver": [
        "DomainTooShortError",
        "front_position_exact",
        "simulate_collapse",
        "simulate_flow",
    ],
    "skgranular.trajectory": ["CollapseTrajectory", "material_point_positions", "sample_profiles"],
}


@pytest.mark.parametrize(("module", "names"), sorted(FLAT_LAYOUT.items()))
def test_every_public_name_of_the_flat_layout_imports_by_its_old_path(module, names):
    old = importlib.import_module(module)
    for name in names:
        assert hasattr(old, name), f"{module}.{name}"


@pytest.mark.parametrize(("old", "new"), sorted(MOVED.items()))
def test_an_old_path_is_the_new_module_itself(old, new):
    assert importlib.import_module(old) is importlib.import_module(new)
    parent, _, name = old.rpartition(".")
    assert getattr(importlib.import_module(parent), name) is importlib.import_module(new)


def test_a_class_named_by_its_old_path_is_the_same_class():
    from skgranular.forecaster import CollapseForecaster
    from skgranular.frameworks.eulerian import EulerianStencilTransformer
    from skgranular.rollout import RolloutWarning

    assert CollapseForecaster is skgranular.CollapseForecaster
    assert EulerianStencilTransformer is skgranular.EulerianStencilTransformer
    assert RolloutWarning is skgranular.exceptions.RolloutWarning
