"""A third framework added in this file alone works everywhere a framework is used.

The toy framework reads Eulerian stencils without the outer velocities (four
columns); it is registered here, and the forecaster, GridSearchCV, the command line
and scikit-learn's checks take it without any change elsewhere.
"""

import warnings

import numpy as np
import pytest
from skgranular._resample import clip_dry, material_to_fixed
from skgranular.frameworks import (
    FRAMEWORKS,
    FrameworkState,
    StencilFramework,
    StepResult,
    register_framework,
    unregister_framework,
)
from skgranular.frameworks.eulerian import eulerian_rows
from sklearn.model_selection import GridSearchCV, PredefinedSplit
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import check_estimator

from skgranular import (
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    load_model,
    simulate_collapse,
)
from skgranular.cli import main

KEEP = [0, 1, 2, 4]  # H[i-1], H[i], H[i+1], U[i] of the Eulerian row


class ToyStencil(StencilFramework):
    """Heights at i-1, i, i+1 and the velocity at i, on fixed points."""

    def _site_columns_of(self, radius):
        return ("H[i-1]", "H[i]", "H[i+1]", "U[i]")

    def height_columns(self):
        return [0, 1, 2]

    def centre_columns(self):
        return [1, 3]

    def _eulerian(self):
        return EulerianStencilTransformer(dx=self.dx, dt=self.dt)

    def _collect_one(self, traj):
        rows, targets = self._eulerian()._collect_one(traj)
        return rows[:, KEEP], targets

    def _column_state(self, column_width, domain_length):
        return self._eulerian()._column_state(column_width, domain_length)

    def _trajectory_state(self, trajectory, domain_length):
        return self._eulerian()._trajectory_state(trajectory, domain_length)

    def advance(self, state, predictor, cache=None):
        rows = eulerian_rows(state.h[None, :], state.u[None, :])[:, KEEP]
        pred, wet = self.site_predictions(predictor, rows, cache)
        h, u = clip_dry(pred[:, 0], pred[:, 1], self.dry_depth)
        h_new, u_new = material_to_fixed(state.x + state.u * self.dt, h, u, state.x)
        return StepResult(FrameworkState(state.t + self.dt, state.x, h_new, u_new), pred[:, 0], wet)


@pytest.fixture(scope="module", autouse=True)
def registered():
    register_framework("toy", ToyStencil)
    yield
    unregister_framework("toy")


def toy_pipeline(epsilon=100.0):
    return make_pipeline(
        ToyStencil(dx=0.04, dt=0.01),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=epsilon, n_centers=1000, alpha=1e-4, random_state=0),
    )


def test_toy_framework_passes_sklearn_checks():
    check_estimator(ToyStencil())


def test_toy_collects_the_eulerian_columns_it_keeps():
    traj = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.02)
    X_toy, y_toy, _ = ToyStencil(dx=0.04, dt=0.02).collect(traj)
    X_eul, y_eul, _ = EulerianStencilTransformer(dx=0.04, dt=0.02).collect(traj)
    np.testing.assert_array_equal(X_toy, X_eul[:, KEEP])
    np.testing.assert_array_equal(y_toy, y_eul)


def test_toy_forecasts_a_collapse_and_scores_it(tmp_path):
    forecaster = CollapseForecaster(toy_pipeline(), solver_dx=0.01, memory=tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        forecaster.fit([0.5, 1.5])
    [pred] = forecaster.predict([1.0])
    assert pred.settings["framework"] == "ToyStencil"
    assert pred.settings["rollout_status"] == "ok"
    assert pred.front_position()[-1] > pred.front_position()[0] + 1.0  # it spreads
    assert abs(pred.mass()[-1] / pred.mass()[0] - 1) < 0.2  # within the mass guard
    assert -0.1 < forecaster.score([1.0]) < 0


def test_grid_search_over_the_toy_scores_as_by_hand(tmp_path):
    grid = {"pipeline__multiquadricrbfregressor__epsilon": [30.0, 100.0]}
    base = CollapseForecaster(toy_pipeline(), solver_dx=0.01, memory=tmp_path, on_failure="flag")
    search = GridSearchCV(base, grid, cv=PredefinedSplit([-1, -1, 0]), refit=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        search.fit([0.5, 1.5, 1.0])
        by_hand = [
            CollapseForecaster(
                toy_pipeline(eps), solver_dx=0.01, memory=tmp_path, on_failure="flag"
            )
            .fit([0.5, 1.5])
            .score([1.0])
            for eps in grid["pipeline__multiquadricrbfregressor__epsilon"]
        ]
    np.testing.assert_array_equal(search.cv_results_["mean_test_score"], by_hand)


def test_cli_fits_with_the_toy_framework(tmp_path):
    assert "toy" in FRAMEWORKS
    model = tmp_path / "toy.joblib"
    argv = ["fit", "--framework", "toy", "--aspect-ratios", "0.5", "1.5", "--dx", "0.04"]
    argv += ["--dt", "0.01", "--n-centers", "1000", "--epsilon", "100", "--solver-dx", "0.01"]
    assert main([*argv, "--output", str(model), "--quiet"]) == 0
    fitted = load_model(model)
    assert isinstance(fitted.pipeline_[0], ToyStencil)
    assert (
        fitted.n_training_rows_
        == ToyStencil(dx=0.04, dt=0.01).collect(fitted.training_trajectories_)[0].shape[0]
    )
