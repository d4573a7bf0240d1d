"""The rollout's shortcuts change nothing (issue 22).

Each shortcut that makes a step cheaper is checked against the plain computation it
replaces: the compiled positivity limiter against the vectorised rule, the directly
assembled stencil ghosts against numpy's padding, the prepared kernel against the
regressor's own ``predict``, and a rollout that skips dry sites and reuses the
predictions of unchanged stencils against one that evaluates the model at every site
of every step, and the compiled steps of a conservative rollout against the framework's
own ``advance``."""

import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import MinMaxScaler, StandardScaler

from skgranular import (
    CollapseEnsemble,
    CollapseForecaster,
    ConservativeStencilTransformer,
    EulerianStencilTransformer,
    MultiquadricRBFRegressor,
    RolloutError,
    RolloutWarning,
)
from skgranular.forecasting import ensemble as ensemble_module
from skgranular.forecasting import rollout
from skgranular.learning import _conservative_rollout
from skgranular.learning.frameworks import state as state_module
from skgranular.learning.frameworks.eulerian import padded_stencil
from skgranular.solver.fluxes import LIMIT_PASSES, ROUND_OFF, limit_fluxes


def reference_limit(H, F):
    """The limiter's rule as whole-array numpy operations (its form before it was
    compiled): proportional passes, then the strict cap."""
    F = np.array(F, dtype=float)
    F[-1] = 0.0
    cells = np.arange(F.size)
    donor = np.where(F > 0.0, cells, np.minimum(cells + 1, F.size - 1))
    slack = ROUND_OFF * max(1.0, float(np.max(H, initial=0.0)))
    for _ in range(LIMIT_PASSES):
        left = np.concatenate(([0.0], F[:-1]))
        out = np.maximum(F, 0.0) + np.maximum(-left, 0.0)
        held = H + np.maximum(left, 0.0) + np.maximum(-F, 0.0)
        over = out > held + slack
        if not over.any():
            return F
        scale = np.ones_like(H)
        scale[over] = held[over] / out[over]
        F = F * scale[donor]
    left = np.concatenate(([0.0], F[:-1]))
    out = np.maximum(F, 0.0) + np.maximum(-left, 0.0)
    scale = np.ones_like(H)
    over = out > H
    scale[over] = H[over] / out[over]
    return F * scale[donor]


@settings(max_examples=300, deadline=None)
@given(
    h=st.lists(st.one_of(st.just(0.0), st.floats(0, 2)), min_size=1, max_size=40),
    seed=st.integers(0, 2**31 - 1),
    size=st.sampled_from([1e-3, 0.3, 3.0, 50.0]),
)
def test_compiled_limiter_is_the_vectorised_rule_bit_for_bit(h, seed, size):
    H = np.array(h)
    F = np.random.default_rng(seed).normal(scale=size, size=H.size)
    np.testing.assert_array_equal(limit_fluxes(H, F), reference_limit(H, F))


def test_limiter_that_needs_its_strict_cap_matches_too():
    # a long chain of cells drained one after the other: more passes than LIMIT_PASSES
    n = LIMIT_PASSES + 20
    H = np.full(n, 1e-3)
    F = np.full(n, 1.0)
    np.testing.assert_array_equal(limit_fluxes(H, F), reference_limit(H, F))
    new = H - np.diff(limit_fluxes(H, F), prepend=0.0)
    assert new.min() >= 0.0 and abs(new.sum() - H.sum()) < 1e-15


def test_limiter_refuses_arrays_of_two_shapes():
    with pytest.raises(ValueError, match=r"H and F must be 1-D of one shape, got \(3,\) and"):
        limit_fluxes(np.zeros(3), np.zeros(4))


@pytest.mark.parametrize("n_points", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("radius", [0, 1, 2, 3, 6])
def test_stencil_ghosts_are_numpys_symmetric_padding(n_points, radius):
    rng = np.random.default_rng(n_points * 10 + radius)
    H, U = rng.uniform(size=(3, n_points)), rng.normal(size=(3, n_points))
    pad = ((0, 0), (radius, 0))
    Hp = np.pad(np.pad(H, pad, mode="symmetric"), ((0, 0), (0, radius)))
    Up = np.pad(U, pad, mode="symmetric")
    Up[:, :radius] *= -1.0
    Up = np.pad(Up, ((0, 0), (0, radius)))
    got_h, got_u = padded_stencil(H, U, radius)
    np.testing.assert_array_equal(got_h, Hp)
    np.testing.assert_array_equal(got_u, Up)


@pytest.mark.parametrize(("n_features", "n_outputs"), [(3, 1), (6, 2), (14, 2), (14, 1), (20, 2)])
def test_prepared_kernel_is_predict(n_features, n_outputs):
    rng = np.random.default_rng(n_features)
    X = rng.normal(size=(300, n_features))
    y = rng.normal(size=(300, n_outputs)) if n_outputs > 1 else rng.normal(size=300)
    model = MultiquadricRBFRegressor(epsilon=2.0, n_centers=80, random_state=0).fit(X, y)
    rows = rng.normal(size=(57, n_features))
    np.testing.assert_array_equal(model._prepared()(rows), model.predict(rows))


def _small_conservative(frame=ConservativeStencilTransformer, **params):
    pipe = make_pipeline(
        frame(dx=0.04, dt=0.02, **params),
        StandardScaler(),
        MultiquadricRBFRegressor(epsilon=10.0, n_centers=300, alpha=1e-3, random_state=0),
    )
    forecaster = CollapseForecaster(pipe, solver_dx=0.02, t_end=1.0, extrapolation_share=None)
    return forecaster.fit([0.5, 1.5])


@pytest.mark.parametrize(
    ("frame", "params"),
    [
        (ConservativeStencilTransformer, {"radius": 2, "flux_baseline": "rusanov"}),
        (EulerianStencilTransformer, {}),
    ],
)
def test_skipping_dry_and_unchanged_sites_gives_the_same_forecast(monkeypatch, frame, params):
    monkeypatch.setattr(rollout, "COMPILED_STEPS", False)  # the framework's own steps
    forecaster = _small_conservative(frame, **params)
    evaluated = [0]
    original = state_module.PredictionCache.predict

    def counting(self, predictor, rows, wet):
        evaluated[0] += int(wet.sum())
        return original(self, predictor, rows, wet)

    monkeypatch.setattr(state_module.PredictionCache, "predict", counting)
    [fast] = forecaster.predict([1.0])
    skipped_total = evaluated[0]

    def every_site(self, predictor, rows, wet):
        # the model at every site of every step, dry ones too; then the dry sites'
        # predictions set to zero, as the framework treats them
        pred = state_module.predict_targets(predictor, rows)
        evaluated[0] += rows.shape[0]
        return np.where(wet[:, None], pred, 0.0)

    evaluated[0] = 0
    monkeypatch.setattr(state_module.PredictionCache, "predict", every_site)
    [full] = forecaster.predict([1.0])
    assert fast.settings["rollout_status"] == full.settings["rollout_status"] == "ok"
    assert evaluated[0] > skipped_total  # the shortcut did skip work
    np.testing.assert_allclose(fast.h, full.h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.u, full.u, rtol=0, atol=1e-12)


def test_serial_twins_do_not_share_the_parallel_kernels_cache():
    # numba's cache keys a function by its name and line: a twin of the same name would
    # load the parallel machine code (or the parallel kernel the serial one)
    from skgranular.learning import _rbf

    for name in ("kernel_apply", "kernel_apply_narrow", "kernel_apply_wide"):
        parallel, serial = getattr(_rbf, name), getattr(_rbf, f"{name}_serial")
        assert serial.py_func.__qualname__ == f"{name}_serial" != parallel.py_func.__qualname__
        assert parallel.targetoptions.get("parallel") and not serial.targetoptions.get("parallel")


@pytest.mark.parametrize("n_features", [3, 6, 14, 20])
def test_serial_and_parallel_kernels_agree(monkeypatch, n_features):
    # small calls (a rollout's step) run on one thread, large ones on all: the same sums
    from skgranular.learning import _rbf

    rng = np.random.default_rng(n_features)
    centres, weights = rng.normal(size=(200, n_features)), rng.normal(size=(200, 2))
    points = rng.normal(size=(150, n_features))
    monkeypatch.setattr(_rbf, "other_cores_idle", lambda: False)  # a busy machine
    kernel = _rbf.PreparedKernel(centres, weights, 0.7)
    monkeypatch.setattr(_rbf, "PARALLEL_MIN_TERMS", 0)
    parallel = kernel(points)
    monkeypatch.setattr(_rbf, "PARALLEL_MIN_TERMS", 10**12)
    serial = kernel(points)
    # the same sums in the same order per row: a forecast does not depend on the load
    np.testing.assert_array_equal(serial, parallel)
    monkeypatch.setattr(_rbf, "other_cores_idle", lambda: True)  # an idle one: shared
    np.testing.assert_array_equal(_rbf.PreparedKernel(centres, weights, 0.7)(points), serial)
    d2 = ((points[:, None, :] - centres[None]) ** 2).sum(axis=-1)
    np.testing.assert_allclose(serial, np.sqrt(1.0 + 0.7 * d2) @ weights, rtol=1e-11)


@pytest.mark.parametrize("n_jobs", [None, 2])
def test_forecasts_together_and_one_by_one_are_identical(n_jobs):
    forecaster = _small_conservative(radius=2, flux_baseline="rusanov")
    forecaster.set_params(n_jobs=n_jobs)
    together = forecaster.predict([0.75, 1.0, 1.25])
    for a, batched in zip([0.75, 1.0, 1.25], together, strict=True):
        [alone] = forecaster.predict([a])
        np.testing.assert_array_equal(batched.h, alone.h)
        np.testing.assert_array_equal(batched.u, alone.u)


def _both_ways(monkeypatch, forecaster, configs, **kwargs):
    """Forecasts of the framework's own steps, then of the compiled ones."""
    out = []
    for compiled in (False, True):
        monkeypatch.setattr(rollout, "COMPILED_STEPS", compiled)
        out.append(forecaster.predict(configs, **kwargs))
    return out


def _assert_same_forecasts(plain, compiled):
    for a, b in zip(plain, compiled, strict=True):
        assert a.h.shape == b.h.shape
        np.testing.assert_allclose(b.h, a.h, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(b.t, a.t)
        assert b.settings == a.settings


@pytest.mark.parametrize(
    ("params", "scaled", "kind"),
    [
        ({"radius": 1, "flux_baseline": "rusanov"}, True, "narrow"),  # 6 features
        ({"radius": 2, "flux_baseline": "rusanov"}, True, "wide"),  # 10
        ({"radius": 3, "flux_baseline": "none"}, True, "wide"),  # 14
        ({"radius": 3, "flux_baseline": "rusanov"}, False, "wide"),  # no scaler
        ({"radius": 4, "flux_baseline": "rusanov"}, True, "general"),  # 18
    ],
)
def test_compiled_conservative_steps_are_the_frameworks_own(monkeypatch, params, scaled, kind):
    steps = [ConservativeStencilTransformer(dx=0.04, dt=0.02, **params)]
    steps += [StandardScaler()] if scaled else []
    steps += [MultiquadricRBFRegressor(epsilon=10.0, n_centers=300, alpha=1e-3, random_state=0)]
    forecaster = CollapseForecaster(
        make_pipeline(*steps), solver_dx=0.02, t_end=3.0, extrapolation_share=None
    ).fit([0.5, 1.5])
    plan = _conservative_rollout.compiled_rollout(
        forecaster.pipeline_, forecaster.pipeline_[0], forecaster.pipeline_[0].initial_state(0.5)
    )
    assert plan is not None and plan.kernel[0] == _conservative_rollout.KERNEL_KINDS[kind]
    # beyond the data's rest, so that the rest hold takes over part of the way
    assert forecaster.rest_time_ is not None and forecaster.rest_time_ < 3.0
    plain, compiled = _both_ways(monkeypatch, forecaster, [0.6, 1.0, 1.7])
    assert any(f.settings["held_from"] is not None for f in plain)
    _assert_same_forecasts(plain, compiled)
    forecaster.set_params(hold_after_rest=False)
    _assert_same_forecasts(*_both_ways(monkeypatch, forecaster, [1.0]))


def test_compiled_steps_stop_where_the_guards_do(monkeypatch):
    forecaster = _small_conservative(radius=2, flux_baseline="rusanov")
    [free] = forecaster.predict([1.0])
    speed = float(np.abs(free.u).max())
    # a speed cap the rollout passes halfway: the guard stops it at the same step
    forecaster.set_params(max_speed=0.5 * speed, on_failure="flag")
    with pytest.warns(RolloutWarning) as caught:
        plain, compiled = _both_ways(monkeypatch, forecaster, [1.0])
    messages = [str(w.message) for w in caught]
    assert len(messages) == 2 and messages[0] == messages[1]
    failed = plain[0].settings["rollout_failed_step"]
    assert failed is not None and 1 < failed < free.t.size - 1
    _assert_same_forecasts(plain, compiled)
    forecaster.set_params(on_failure="raise")
    for flag in (False, True):
        monkeypatch.setattr(rollout, "COMPILED_STEPS", flag)
        with pytest.raises(RolloutError, match=f"at step {failed} "):
            forecaster.predict([1.0])


def test_compiled_steps_run_guards_of_your_own_at_every_step(monkeypatch):
    seen = {False: [], True: []}
    compiled = [False]

    def watching(step):
        seen[compiled[0]].append((step.n, step.state.t, step.state.h.sum(), step.result.wet.sum()))
        return "late enough" if step.state.t > 0.5 else None

    forecaster = _small_conservative(radius=3, flux_baseline="rusanov")
    forecaster.set_params(extra_guards=[watching], on_failure="flag")
    out = {}
    for flag in (False, True):
        monkeypatch.setattr(rollout, "COMPILED_STEPS", flag)
        compiled[0] = flag
        with pytest.warns(RolloutWarning, match="late enough"):
            [out[flag]] = forecaster.predict([1.0])
    assert len(seen[True]) == len(seen[False]) > 5
    np.testing.assert_allclose(np.array(seen[True]), np.array(seen[False]), rtol=0, atol=1e-12)
    _assert_same_forecasts([out[False]], [out[True]])


def test_roll_out_takes_the_compiled_steps_only_where_they_apply(monkeypatch):
    calls = []
    original = _conservative_rollout.conservative_steps

    def counting(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(_conservative_rollout, "conservative_steps", counting)
    cases = [
        ({"radius": 2, "flux_baseline": "rusanov"}, ConservativeStencilTransformer, True),
        ({"radius": 2, "flux_baseline": "none"}, ConservativeStencilTransformer, True),
        ({"radius": 2, "flux_baseline": "hll"}, ConservativeStencilTransformer, False),
        ({"radius": 2}, EulerianStencilTransformer, False),
    ]
    for params, frame, expected in cases:
        forecaster = _small_conservative(frame, **params)
        calls.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RolloutWarning)  # what it forecasts is not tested
            forecaster.predict([1.0], on_failure="flag")
        assert bool(calls) is expected, (frame.__name__, params)
    monkeypatch.setattr(rollout, "COMPILED_STEPS", False)
    calls.clear()
    _small_conservative(radius=2).predict([1.0])
    assert not calls

    class Renamed(ConservativeStencilTransformer):  # a subclass may step otherwise
        pass

    pipe = _small_conservative(Renamed, radius=2).pipeline_
    state = pipe[0].initial_state(0.5)
    assert _conservative_rollout.compiled_rollout(pipe, pipe[0], state) is None
    plain = _small_conservative(radius=2).pipeline_
    other_scaler = make_pipeline(plain[0], StandardScaler(with_std=False), plain[-1])
    other_scaler[1].fit(np.zeros((3, 10)))
    assert _conservative_rollout.compiled_rollout(other_scaler, plain[0], state) is not None
    odd = make_pipeline(plain[0], MinMaxScaler().fit(np.zeros((3, 10))), plain[-1])
    assert _conservative_rollout.compiled_rollout(odd, plain[0], state) is None


def test_compiled_steps_share_their_kernel_in_a_fresh_process(tmp_path):
    # parallel kernels called from compiled code crashed a process whose numba threads no
    # call from Python had launched yet (a joblib worker's, given a fitted model): the
    # rollout launches them
    forecaster = _small_conservative(radius=2, flux_baseline="rusanov")
    [here] = forecaster.predict([1.0])
    with open(tmp_path / "pipe.pkl", "wb") as fh:
        pickle.dump(forecaster.pipeline_, fh)
    script = f"""
import pickle, sys
import numpy as np
from skgranular.learning import _rbf
_rbf.other_cores_idle = lambda: True  # an idle machine: every kernel call is shared
from skgranular.forecasting.rollout import roll_out
with open({str(tmp_path / "pipe.pkl")!r}, "rb") as fh:
    pipe = pickle.load(fh)
forecast = roll_out(pipe, 1.0, t_end={float(here.t[-1])!r})
np.save(sys.argv[1], forecast.h)
"""
    out = tmp_path / "h.npy"
    done = subprocess.run([sys.executable, "-c", script, str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    np.testing.assert_allclose(np.load(out), here.h, rtol=0, atol=1e-12)


def _ensemble(**params):
    return CollapseEnsemble(
        _small_conservative(radius=2, flux_baseline="rusanov"), random_state=0, **params
    )


def _one_by_one_and_together(monkeypatch, fit_or_predict):
    out = {}
    for together in (False, True):
        monkeypatch.setattr(ensemble_module, "ROLL_OUT_TOGETHER", together)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = fit_or_predict()
        out[together] = result, [(w.category, str(w.message)) for w in caught]
    return out[False], out[True]


def test_members_rolled_out_together_forecast_as_one_by_one(monkeypatch):
    ensemble = _ensemble(n_members=5, bootstrap=True).fit([0.5, 1.0, 1.5])
    calls = []
    original = _conservative_rollout.conservative_steps_together

    def counting(*args):
        calls.append(args[0].shape[0])
        return original(*args)

    monkeypatch.setattr(_conservative_rollout, "conservative_steps_together", counting)
    # a member of its own speed cap fails halfway, and is left out of both
    [free] = ensemble.members_[3].predict([1.0])
    ensemble.members_[3].set_params(max_speed=0.5 * float(np.abs(free.u).max()))
    (alone, warned_alone), (together, warned_together) = _one_by_one_and_together(
        monkeypatch, lambda: ensemble.predict([0.8, 1.2])
    )
    # every member's rollout of each column in a call with the others (member 3 stops in
    # it, handed back to its guards, which fail it)
    assert sum(calls) == 10 and min(calls) >= 5
    assert warned_together == warned_alone
    assert any("member 3 failed" in message for _, message in warned_alone)
    for a, b in zip(alone, together, strict=True):
        assert a.member_ids == b.member_ids == [0, 1, 2, 4] and a.failed == b.failed
        np.testing.assert_array_equal(b.heights, a.heights)
        for ma, mb in zip(a.members, b.members, strict=True):
            np.testing.assert_array_equal(mb.u, ma.u)
            assert mb.settings == ma.settings


def test_conformal_members_rolled_out_together_calibrate_as_one_by_one(monkeypatch):
    ensemble = _ensemble(n_members=4, interval="conformal", calibration_folds=2)
    (alone, _), (together, _) = _one_by_one_and_together(
        monkeypatch, lambda: clone(ensemble).fit([0.5, 0.75, 1.25, 1.5]).calibration_
    )
    assert len(alone.height_errors) == 4
    for a, b in zip(alone.height_errors, together.height_errors, strict=True):
        np.testing.assert_array_equal(b, a)
    for name, values in alone.residuals.items():
        np.testing.assert_array_equal(together.residuals[name], values)
