"""Rolling a learned map out: the forecaster and everything it runs.

- ``configurations.py``: what is learned from and forecast (validation, solving);
- ``guards.py`` and ``rollout.py``: the checks and the rollout loop (the controller);
- ``forecaster.py``: :class:`~skgranular.CollapseForecaster`, the thin estimator;
- ``extrapolation.py``: the training range and the warning for leaving it;
- ``search.py``: the refit rule for searches with failed candidates;
- ``ensemble.py``, ``ensemble_forecast.py``: members, bands and their quantities;
- ``conformal.py``: calibrated intervals from columns the members did not learn;
- ``persistence.py``: model files (:func:`save_model`, :func:`load_model`);
- ``recipe.py``: :func:`fit_recipe`, every choice made by leave-one-column-out;
- ``similarity.py``: columns of any width, on a grid that follows the column;
- ``regimes.py``: :class:`~skgranular.TwoGridForecaster`, narrow columns on a grid of
  their own;
- ``calibration.py``: the solver's friction angles fitted to columns in metres.

A new guard is a function passed as ``CollapseForecaster(extra_guards=[...])``, or one
beside the built-in ones in ``guards.py``.
"""

from skgranular.forecasting.ensemble import CollapseEnsemble
from skgranular.forecasting.ensemble_forecast import EnsembleForecast
from skgranular.forecasting.forecaster import CollapseForecaster, default_pipeline, rbf_pipeline

__all__ = [
    "CollapseEnsemble",
    "CollapseForecaster",
    "EnsembleForecast",
    "default_pipeline",
    "rbf_pipeline",
]
