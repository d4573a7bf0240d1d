"""The guards, each on a step made by hand, and guards of one's own that go wrong."""

import functools
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sklearn.pipeline import make_pipeline

from skgranular import (
    CollapseForecaster,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    RolloutError,
    RolloutWarning,
)


def test_round_off_at_the_end_of_the_domain_is_not_material():
    from types import SimpleNamespace

    from skgranular.guards import domain_end

    def step(end_height, last_point=0.9):
        h = np.zeros(10)
        h[-1] = end_height
        return SimpleNamespace(state=SimpleNamespace(x=np.array([last_point])),
                               grid=np.linspace(0.05, 0.95, 10), profiles=(h, 0 * h),
                               initial_max_height=1.0)  # fmt: skip

    assert domain_end(step(9e-16)) is None  # a remap's residue
    assert domain_end(step(1e-9)) == "material reached the end of the domain"
    assert domain_end(step(0.0, last_point=0.96)) is not None


@pytest.mark.parametrize("compiled", [True, False])
def test_noise_at_the_end_of_a_measured_first_profile_has_not_reached_it(monkeypatch, compiled):
    """Measured data hold noise on the dry bed, the last bin included: every rollout from
    such a first profile failed at its first step, "material reached the end of the
    domain" (and fit_recipe's every candidate with it).  Material reaches the end when
    it grows there beyond what the first profile held.  The conservative framework (the
    recipe's) leaves that noise in place, in its compiled steps as in its own; a
    framework that predicts every wet site's height moves it, and may still fail."""
    from types import SimpleNamespace

    from skgranular.guards import domain_end

    from skgranular import CollapseTrajectory, ConservativeStencilTransformer, simulate_collapse
    from skgranular.forecasting import rollout

    monkeypatch.setattr(rollout, "COMPILED_STEPS", compiled)

    h = np.zeros(10)
    h[-1] = 0.01
    at_start = SimpleNamespace(state=SimpleNamespace(x=np.array([0.9])),
                               grid=np.linspace(0.05, 0.95, 10), profiles=(h, 0 * h),
                               initial_max_height=1.0, initial_end_height=0.01)  # fmt: skip
    assert domain_end(at_start) is None
    at_start.profiles = (h + 1e-9, 0 * h)
    assert domain_end(at_start) == "material reached the end of the domain"

    run = simulate_collapse(column_width=0.5, dx=0.02, output_interval=0.02)
    first = run.h[:1].copy()
    first[0, run.x > 0.6] = 0.004 * (1 + np.sin(37.0 * run.x[run.x > 0.6]))  # noise, >= 0
    noisy = CollapseTrajectory(t=run.t[:1], x=run.x, h=first, u=0 * first,
                               column_width=run.column_width)  # fmt: skip
    for framework in (
        ConservativeStencilTransformer(dx=0.04, dt=0.02, radius=2),
        ConservativeStencilTransformer(dx=0.04, dt=0.02, radius=2, dry_depth=0.02),
    ):
        pipe = make_pipeline(
            framework,
            MultiquadricRBFRegressor(epsilon=30, n_centers=300, alpha=1e-2, random_state=0),
        )
        forecaster = CollapseForecaster(pipe, t_end=0.5, extrapolation_share=None).fit([run])
        [forecast] = forecaster.predict([noisy])
        assert forecast.rollout_status.ok, forecast.rollout_status
        # a domain too short for the collapse still fails
        short = CollapseTrajectory(t=run.t[:1], x=run.x[:40], h=first[:, :40],
                                   u=0 * first[:, :40], column_width=run.column_width)  # fmt: skip
        [cut] = (
            CollapseForecaster(pipe, t_end=2.0, extrapolation_share=None)
            .fit([run])
            .predict([short], on_failure="flag")
        )
        assert cut.rollout_status.cause == "material reached the end of the domain"


# --- guards of one's own that go wrong: the configuration and the step named, and with
# on_failure="flag" only the rollout they checked is lost -------------------------------

CONFIGS = [1.0, 0.5, 2.0]  # initial masses 0.5, 1.0 and 0.25: the guards below tell them apart
N_STEPS = 50  # t_end = 1.0 at dt = 0.02


@pytest.fixture(scope="module")
def model():
    pipe = make_pipeline(
        EulerianStencilTransformer(dx=0.04, dt=0.02),
        MultiquadricRBFRegressor(epsilon=30, n_centers=300, alpha=1e-2, random_state=0),
    )
    forecaster = CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0, extrapolation_share=None)
    return forecaster.fit([0.5, 1.5])


@pytest.fixture(scope="module")
def unguarded(model):
    forecasts = model.predict(CONFIGS)
    assert all(f.rollout_status.ok for f in forecasts)
    return forecasts


def exploding(step, at=3):
    """Raises at step ``at`` of the rollout of A = 0.5 (initial mass 1), only."""
    if step.initial_mass > 0.75 and step.n == at:
        raise ZeroDivisionError("boom")
    return None


def guarded(model, *guards, **params):
    return CollapseForecaster(model.pipeline_, t_end=1.0, extrapolation_share=None,
                              extra_guards=list(guards), **params)  # fmt: skip


def flagged(forecaster, configs=CONFIGS):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        forecasts = forecaster.predict(configs, on_failure="flag")
    return forecasts, [str(w.message) for w in caught if issubclass(w.category, RolloutWarning)]


def test_a_guard_that_raises_names_the_configuration_and_the_step(model):
    with pytest.raises(RolloutError) as e:
        guarded(model, exploding).predict(CONFIGS)
    message = str(e.value)
    assert message.startswith("rollout of configuration 1 (A=0.5) failed at step 3 (t=0.06)")
    assert message.endswith("the guard exploding raised ZeroDivisionError: boom")
    assert "\n" not in message and isinstance(e.value.__cause__, ZeroDivisionError)


@pytest.mark.parametrize("n_jobs", [None, 2])
def test_with_flag_only_the_configuration_whose_guard_raised_is_lost(model, unguarded, n_jobs):
    forecasts, said = flagged(guarded(model, exploding, n_jobs=n_jobs))
    [message] = said
    assert "configuration 1 (A=0.5) failed at step 3" in message and "boom" in message
    status = forecasts[1].rollout_status
    assert status.failed_step == 3 and status.cause.startswith("the guard exploding raised")
    assert forecasts[1].n_times == 3  # the initial profile and the two good steps
    np.testing.assert_array_equal(forecasts[1].h, unguarded[1].h[:3])
    for k in (0, 2):  # the others, as without the guard, to the bit
        assert forecasts[k].rollout_status.ok
        np.testing.assert_array_equal(forecasts[k].h, unguarded[k].h)
        np.testing.assert_array_equal(forecasts[k].u, unguarded[k].u)


@given(at=st.integers(1, N_STEPS))
def test_a_guard_raising_at_any_step_fails_there_and_keeps_the_steps_before(model, unguarded, at):
    forecasts, _ = flagged(guarded(model, functools.partial(exploding, at=at)), [0.5])
    status = forecasts[0].rollout_status
    assert status.failed_step == at and forecasts[0].n_times == at
    np.testing.assert_array_equal(forecasts[0].h, unguarded[1].h[:at])
    assert "functools.partial" in status.cause  # a guard without a __name__ is its repr


@pytest.mark.parametrize(
    ("returned", "cause"),
    [
        (True, "returned True (bool), not a cause (a string) or None"),
        (False, "returned False (bool)"),
        (0, "returned 0 (int)"),
        ("", "returned an empty cause"),
        ("too thin", "too thin"),
    ],
)
def test_a_guard_returning_anything_but_a_cause_or_none_fails_the_rollout(model, returned, cause):
    def odd(step):
        return returned if step.n == 2 else None

    forecasts, said = flagged(guarded(model, odd), [1.0])
    assert forecasts[0].rollout_status.failed_step == 2
    assert cause in forecasts[0].rollout_status.cause and len(said) == 1
    with pytest.raises(RolloutError, match=r"configuration 0 \(A=1\) failed at step 2 "):
        guarded(model, odd).predict([1.0])


def test_a_guard_that_passes_changes_nothing_and_an_interrupt_is_not_a_failure(model, unguarded):
    calls = []

    def watching(step):
        calls.append(step.n)
        return None

    forecasts = guarded(model, watching).predict(CONFIGS)
    assert calls == list(range(1, N_STEPS + 1)) * len(CONFIGS)
    for a, b in zip(forecasts, unguarded, strict=True):
        np.testing.assert_array_equal(a.h, b.h)

    def interrupted(step):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        guarded(model, interrupted).predict([1.0], on_failure="flag")


def test_scoring_charges_the_configuration_whose_guard_raised(model):
    with pytest.warns(RolloutWarning, match="the guard exploding raised"):
        score = guarded(model, exploding).score(CONFIGS)
    assert score < -100  # one of three charged FAILED_ROLLOUT_ERROR (1000)
