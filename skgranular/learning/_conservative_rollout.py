"""Steps of a conservative rollout in one compiled call (private).

A step of :meth:`ConservativeStencilTransformer.advance
<skgranular.ConservativeStencilTransformer.advance>` through the rollout's
:class:`~skgranular.learning.frameworks.PredictionCache` and a fitted pipeline of
framework, :class:`~sklearn.preprocessing.StandardScaler` and
:class:`~skgranular.MultiquadricRBFRegressor` is some twenty numpy calls around one
kernel sum; at a rollout's few hundred sites their Python overhead cost about as much
as the kernel.  :func:`conservative_steps` runs the same arithmetic, operation for
operation, for many steps in one call: the site rows with their mirror and dry ghosts,
the wet sites, the reuse of the previous step's prediction where a stencil has not
changed, the scaler, the kernel (the regressor's own compiled sums, called on the same
standardised rows), the Rusanov baseline, the positivity limiter and the conservative
update.  After every step it screens the state against the built-in guards' thresholds
and hands the step back to the caller when one of them might fire, so that the guards
themselves decide; a rollout with guards of its own has every step handed back.

:func:`compiled_rollout` says whether a pipeline is one this covers and lays it out;
:func:`skgranular.forecasting.rollout.roll_out` falls back to the framework's
``advance`` otherwise.

numba's on-disk cache keys these functions by this file alone, not by the files of the
kernels and the limiter they call (``_rbf.py``, ``solver/_limiter.py``): after changing
one of those, touch this file so that the cached steps are compiled again.  The tests
that compare the compiled steps with the framework's own (``tests/test_fast_rollout.py``)
fail on a stale cache that computes otherwise.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange
from sklearn.preprocessing import StandardScaler

from skgranular.learning._rbf import (
    PARALLEL_MIN_TERMS,
    WIDE_BLOCK_ROWS,
    PreparedKernel,
    kernel_apply,
    kernel_apply_narrow,
    kernel_apply_narrow_serial,
    kernel_apply_serial,
    kernel_apply_wide,
    kernel_apply_wide_serial,
)
from skgranular.learning.frameworks.conservative import ConservativeStencilTransformer
from skgranular.learning.frameworks.state import FrameworkState, StepResult
from skgranular.learning.regressor import MultiquadricRBFRegressor
from skgranular.solver._limiter import limit_fluxes_compiled
from skgranular.solver.fluxes import LIMIT_PASSES, ROUND_OFF, VELOCITY_DEPTH

__all__ = [
    "CompiledRollout",
    "compiled_rollout",
    "conservative_steps",
    "conservative_steps_together",
    "run_together",
]

#: The flux baselines :func:`conservative_steps` computes (its ``rusanov`` flag).
COMPILED_BASELINES = ("rusanov", "none")
#: :class:`~skgranular.learning._rbf.PreparedKernel` kinds, as :func:`conservative_steps`
#: numbers them.
KERNEL_KINDS = {"narrow": 0, "wide": 1, "general": 2}
#: The mass screen's margin below ``mass_tolerance``: a sum in another order than numpy's
#: pairwise one differs by far less.
MASS_MARGIN = 1e-9


@njit(cache=True)
def _rusanov(hl, ul, hr, ur, ratio):
    """:func:`~skgranular.solver.fluxes.rusanov_flux` of one face, the same operations."""
    hl = max(hl, 0.0) if not math.isnan(hl) else hl
    hr = max(hr, 0.0) if not math.isnan(hr) else hr
    a = abs(ul) + math.sqrt(hl)
    b = abs(ur) + math.sqrt(hr)
    speed = b if (b > a or math.isnan(b)) and not math.isnan(a) else a
    return ratio * (0.5 * (hl * ul + hr * ur) - 0.5 * speed * (hr - hl))


@njit(cache=True)
def _sums(kind, parallel, points, eps, c8, w0, w1, c3, w3, first, second, block, ct, wt, out):
    """The regressor's kernel sum of ``points`` into ``out`` (n, 2), by kind."""
    n, d = points.shape
    if kind == 0:
        points8 = np.zeros((n, 8))
        points8[:, :d] = points
        if parallel:
            kernel_apply_narrow(points8, c8, w0, w1, eps, out)
        else:
            kernel_apply_narrow_serial(points8, c8, w0, w1, eps, out)
    elif kind == 1:
        if parallel:
            kernel_apply_wide(points, c3, w3, eps, out, first, second, block)
        else:
            kernel_apply_wide_serial(points, c3, w3, eps, out, first, second, block)
    elif parallel:
        kernel_apply(points, ct, wt, eps, out)
    else:
        kernel_apply_serial(points, ct, wt, eps, out)


@njit(cache=True)
def conservative_steps(
    h,
    u,
    t,
    n_first,
    n_last,
    dt,
    hold_after,
    numerics,
    radius,
    rusanov,
    mean,
    scale,
    kernel,
    c8,
    w0,
    w1,
    c3,
    w3,
    first,
    second,
    ct,
    wt,
    cache_rows,
    cache_wet,
    cache_pred,
    cached,
    H,
    U,
    wet,
    screen,
    limits,
):
    """Steps ``n_first .. n_last`` of a conservative rollout from the state ``t, h, u``.

    ``h`` and ``u`` are advanced in place and every step's state is written to ``H[n]``,
    ``U[n]``; a state beyond ``hold_after`` is held as it is, at rest.  ``numerics``
    holds ``dt / dx``, ``dry_depth``, the kernel's epsilon, the limiter's round-off and
    the velocity depth; ``kernel`` is ``(kind, share, passes, block, n_centres,
    min_terms)``, whose ``share`` and last two make the prepared kernel's choice of
    threads.  The cache (``cache_rows``, ``cache_wet``, ``cache_pred``, ``cached[0]``
    whether it holds a step) is read and written as
    :class:`~skgranular.learning.frameworks.PredictionCache` is.  ``screen`` False hands
    back every predicted step; else ``limits`` = (height cap, speed cap, negative
    tolerance, end height, initial mass, mass tolerance less its margin, grid spacing)
    decide which.

    Returns ``(n, t_before, t_after, handed_back, held_from)``: the last step run (or
    ``n_last`` when all ran), the times before and after it, whether the caller must
    check it, and the first held time (NaN if none was held).
    """
    m = h.size
    width = 2 * radius + 1
    d = 2 * width
    ratio, dry_depth, eps, round_off, velocity_depth = numerics
    kind, share, passes, block, n_centres, min_terms = kernel
    rows = np.empty((m, d))
    pred = np.empty((m, 2))
    flux = np.empty(m)
    todo = np.empty(m, dtype=np.int64)
    held_from = np.nan
    t_before = t
    for n in range(n_first, n_last + 1):
        t_before = t
        if t > hold_after:
            if math.isnan(held_from):
                held_from = t + dt
            t = t + dt
            for i in range(m):
                u[i] = 0.0
                H[n, i] = h[i]
                U[n, i] = 0.0
            continue
        # site rows: mirror ghosts at the wall (heights even, velocities odd), dry beyond
        for i in range(m):
            for k in range(width):
                j = i - radius + k
                if j < 0:
                    hv, uv = h[-1 - j], -u[-1 - j]
                elif j < m:
                    hv, uv = h[j], u[j]
                else:
                    hv, uv = 0.0, 0.0
                rows[i, k] = hv
                rows[i, width + k] = uv
        # wet sites (a NaN height makes its stencils' maximum NaN, so not wet), and the
        # previous predictions of unchanged stencils
        n_todo = 0
        for i in range(m):
            top = rows[i, 0]
            nan = math.isnan(top)
            for k in range(1, width):
                v = rows[i, k]
                if math.isnan(v):
                    nan = True
                elif v > top:
                    top = v
            wet_i = not nan and top > dry_depth
            wet[i] = wet_i
            pred[i, 0] = 0.0
            pred[i, 1] = 0.0
            if not wet_i:
                continue
            same = cached[0] and cache_wet[i]
            if same:
                for k in range(d):
                    if rows[i, k] != cache_rows[i, k]:
                        same = False
                        break
            if same:
                pred[i, 0] = cache_pred[i, 0]
                pred[i, 1] = cache_pred[i, 1]
            else:
                todo[n_todo] = i
                n_todo += 1
        if n_todo > 0:
            points = np.empty((n_todo, d))
            for q in range(n_todo):
                for k in range(d):
                    points[q, k] = (rows[todo[q], k] - mean[k]) / scale[k]
            out = np.empty((n_todo, 2))
            # the prepared kernel's own choice of threads for a call of n_todo rows
            parallel = share or n_todo * n_centres >= min_terms
            _sums(
                kind, parallel, points, eps, c8, w0, w1, c3, w3, first, second, block, ct, wt, out
            )
            for q in range(n_todo):
                pred[todo[q], 0] = out[q, 0]
                pred[todo[q], 1] = out[q, 1]
        cache_rows[:, :] = rows
        cache_wet[:] = wet
        cache_pred[:, :] = pred
        cached[0] = True
        # fluxes: the learned correction plus the baseline at wet stencils, none at dry
        for i in range(m):
            if wet[i]:
                base = 0.0
                if rusanov:
                    hl, hr = rows[i, radius], rows[i, radius + 1]
                    ul, ur = rows[i, 3 * radius + 1], rows[i, 3 * radius + 2]
                    base = _rusanov(hl, ul, hr, ur, ratio)
                flux[i] = pred[i, 0] + base
            else:
                flux[i] = 0.0
        limited = limit_fluxes_compiled(h, flux, passes, round_off)
        left = 0.0
        for i in range(m):
            v = h[i] - (limited[i] - left)
            left = limited[i]
            if v < 0.0:
                v = 0.0  # round-off only
            h[i] = v
            u[i] = pred[i, 1] + 0.0 if v > velocity_depth else 0.0
            H[n, i] = h[i]
            U[n, i] = u[i]
        t = t + dt
        if not screen:
            return n, t_before, t, True, held_from
        cap, speed_cap, negative, end_height, mass0, mass_tolerance, spacing = limits
        look = False
        top, fastest, lowest, total = -np.inf, 0.0, np.inf, 0.0
        for i in range(m):
            if not (math.isfinite(h[i]) and math.isfinite(u[i])):
                look = True
            top = max(top, h[i])
            fastest = max(fastest, abs(u[i]))
            if wet[i]:
                lowest = min(lowest, h[i])
            total += h[i]
        drift = abs(total * spacing - mass0) / mass0
        look = (
            look
            or not top <= cap
            or not fastest <= speed_cap
            or lowest < -negative
            or not h[m - 1] <= end_height
            or not drift <= mass_tolerance
        )
        if look:
            return n, t_before, t, True, held_from
    return n_last, t_before, t, False, held_from


@njit(parallel=True, cache=True)
def conservative_steps_together(
    h,
    u,
    t,
    n_first,
    n_last,
    dt,
    hold_after,
    numerics,
    radius,
    rusanov,
    mean,
    scale,
    kernel,
    c8,
    w0,
    w1,
    c3,
    w3,
    first,
    second,
    ct,
    wt,
    cache_rows,
    cache_wet,
    cache_pred,
    cached,
    H,
    U,
    wet,
    screen,
    limits,
    out,
    handed_back,
):
    """:func:`conservative_steps` of many rollouts at once, a thread per rollout.

    Each argument of :func:`conservative_steps` that differs between the rollouts is
    stacked along a first axis of one row per rollout (``H`` and ``U`` are lists of
    their arrays, ``numerics`` and ``limits`` arrays of their tuples); ``kernel`` must
    ask for the serial kernels.  Rollout ``k``'s ``(n, t_before, t_after, held_from)``
    go to ``out[k]`` and whether it is handed back to ``handed_back[k]``."""
    for j in prange(h.shape[0]):
        k = np.int64(j)  # a typed list's index (prange's is unsigned)
        num = numerics[k]
        lim = limits[k]
        n, t_before, t_after, back, held = conservative_steps(
            h[k],
            u[k],
            t[k],
            n_first[k],
            n_last[k],
            dt[k],
            hold_after[k],
            (num[0], num[1], num[2], num[3], num[4]),
            radius,
            rusanov,
            mean[k],
            scale[k],
            kernel,
            c8[k],
            w0[k],
            w1[k],
            c3[k],
            w3[k],
            first,
            second,
            ct[k],
            wt[k],
            cache_rows[k],
            cache_wet[k],
            cache_pred[k],
            cached[k : k + 1],
            H[k],
            U[k],
            wet[k],
            screen[k],
            (lim[0], lim[1], lim[2], lim[3], lim[4], lim[5], lim[6]),
        )
        out[k, 0] = n
        out[k, 1] = t_before
        out[k, 2] = t_after
        out[k, 3] = held
        handed_back[k] = back


class CompiledRollout:
    """A conservative rollout's state and cache, advanced by :func:`conservative_steps`.

    Parameters
    ----------
    framework : ConservativeStencilTransformer
    mean, scale : ndarray of shape (n_features,)
        The scaler's (zeros and ones without one).
    kernel : PreparedKernel
        The regressor's, for two outputs.
    state : FrameworkState
        The rollout's initial state (copied).
    """

    def __init__(self, framework, mean, scale, kernel: PreparedKernel, state) -> None:
        self.framework = framework
        self.x = state.x
        self.t = float(state.t)
        self.h = np.array(state.h, dtype=float)
        self.u = np.array(state.u, dtype=float)
        m = self.h.size
        d = 2 * (2 * framework.stencil_radius() + 1)
        self.mean, self.scale = mean, scale
        self.numerics = (
            float(framework.dt) / float(framework.dx),
            float(framework.dry_depth),
            kernel.epsilon,
            ROUND_OFF,
            VELOCITY_DEPTH,
        )
        # the parallel kernels called from compiled code find numba's threads only if a
        # call from Python launched them (a fresh worker process has none): launch them
        numba.get_num_threads()
        self.kernel = (
            KERNEL_KINDS[kernel.kind],
            bool(kernel.share_small_calls),
            LIMIT_PASSES,
            WIDE_BLOCK_ROWS,
            kernel.n_centres,
            PARALLEL_MIN_TERMS,
        )
        none2, none3, none1 = np.zeros((1, 1)), np.zeros((1, 1, 1)), np.zeros(1)
        self.layout = (
            getattr(kernel, "centres8", none2),
            getattr(kernel, "w0", none1),
            getattr(kernel, "w1", none1),
            getattr(kernel, "centres3", none3),
            getattr(kernel, "weights3", none3),
            getattr(kernel, "first", (0,)),
            getattr(kernel, "second", (0,)),
            getattr(kernel, "centres_t", none2),
            getattr(kernel, "weights_t", none2),
        )
        self.cache = (np.zeros((m, d)), np.zeros(m, dtype=np.bool_), np.zeros((m, 2)))
        self.cached = np.zeros(1, dtype=np.bool_)
        self.wet = np.zeros(m, dtype=np.bool_)
        self.t_before = self.t

    def pending(self, n_first, n_last, H, U, hold_after, screen, limits):
        """Itself, holding the arguments of a :meth:`run` to come (``run_pending``)."""
        self.arguments = (n_first, n_last, H, U, hold_after, screen, limits)
        return self

    def run_pending(self):
        """:meth:`run` of the arguments :meth:`pending` holds."""
        return self.run(*self.arguments)

    def key(self):
        """What rollouts that run together share: shapes, kernel and framework."""
        shapes = tuple(a.shape for a in self.layout if isinstance(a, np.ndarray))
        framework = (self.framework.stencil_radius(), self.framework.flux_baseline)
        _, _, H, U, _, _, _ = self.arguments
        return (self.h.size, H.shape, U.shape, self.kernel, self.layout[5:7], shapes, framework)

    def run(self, n_first, n_last, H, U, hold_after, screen, limits):
        """:func:`conservative_steps` from the current state; returns ``(n, handed_back,
        held_from)`` and keeps the times before and after step ``n``."""
        n, self.t_before, self.t, back, held = conservative_steps(
            self.h,
            self.u,
            self.t,
            n_first,
            n_last,
            float(self.framework.dt),
            hold_after,
            self.numerics,
            self.framework.stencil_radius(),
            self.framework.flux_baseline == "rusanov",
            self.mean,
            self.scale,
            self.kernel,
            *self.layout,
            *self.cache,
            self.cached,
            H,
            U,
            self.wet,
            screen,
            limits,
        )
        return n, back, None if math.isnan(held) else float(held)

    def result(self) -> StepResult:
        """The last step as :meth:`ConservativeStencilTransformer.advance
        <skgranular.ConservativeStencilTransformer.advance>` returns it."""
        h = self.h.copy()
        return StepResult(FrameworkState(self.t, self.x, h, self.u.copy()), h, self.wet.copy())


def compiled_rollout(pipe, framework, state):
    """A :class:`CompiledRollout` of a fitted pipeline from ``state``, or None when the
    pipeline is not one :func:`conservative_steps` covers: a
    :class:`~skgranular.ConservativeStencilTransformer` itself (no subclass) with
    ``flux_baseline`` "rusanov" or "none", optionally a plain
    :class:`~sklearn.preprocessing.StandardScaler`, then a
    :class:`~skgranular.MultiquadricRBFRegressor` of two outputs, on a domain of at
    least ``radius`` points.

    Examples
    --------
    >>> from skgranular.forecasting.forecaster import default_pipeline
    >>> from skgranular.learning._conservative_rollout import compiled_rollout
    >>> pipe = default_pipeline()
    >>> compiled_rollout(pipe, pipe[0], None) is None  # not fitted
    True
    """
    steps = [step for _, step in pipe.steps if step not in (None, "passthrough")]
    if type(framework) is not ConservativeStencilTransformer or steps[0] is not framework:
        return None
    if framework.flux_baseline not in COMPILED_BASELINES or framework.targets != "absolute":
        return None
    regressor = steps[-1]
    if type(regressor) is not MultiquadricRBFRegressor or not hasattr(regressor, "dual_coef_"):
        return None
    if regressor._y_1d or regressor.dual_coef_.shape[1] != 2 or len(steps) > 3:
        return None
    d = 2 * (2 * framework.stencil_radius() + 1)
    mean, scale = np.zeros(d), np.ones(d)
    if len(steps) == 3:
        scaler = steps[1]
        if type(scaler) is not StandardScaler or hasattr(scaler, "feature_names_in_"):
            return None
        if not hasattr(scaler, "n_features_in_") or scaler.n_features_in_ != d:
            return None
        if scaler.with_mean:
            mean = np.array(scaler.mean_, dtype=float)
        if scaler.with_std:
            scale = np.array(scaler.scale_, dtype=float)
    if regressor.centers_.shape[1] != d or state.h.size < framework.stencil_radius():
        return None
    kernel = PreparedKernel(regressor.centers_, regressor.dual_coef_, float(regressor.epsilon))
    return CompiledRollout(framework, mean, scale, kernel, state)


def run_together(rollouts: list) -> list:
    """The pending steps (:meth:`CompiledRollout.pending`) of many rollouts, those of one
    :meth:`~CompiledRollout.key` in one call of :func:`conservative_steps_together` on
    serial kernels; returns each one's :meth:`~CompiledRollout.run` outcome, in order.

    Each rollout does the same arithmetic as :meth:`CompiledRollout.run` alone (the
    serial kernels sum as the shared ones do), so the same states."""
    outcomes = [None] * len(rollouts)
    groups = {}
    for k, rollout in enumerate(rollouts):
        groups.setdefault(rollout.key(), []).append(k)
    for ids in groups.values():
        if len(ids) == 1:
            outcomes[ids[0]] = rollouts[ids[0]].run_pending()
            continue
        group = [rollouts[k] for k in ids]
        one = group[0]
        kind, _, passes, block, n_centres, _ = one.kernel
        serial = (kind, False, passes, block, n_centres, np.iinfo(np.int64).max)

        def stacked(get, dtype=float, group=group):
            return np.stack([np.asarray(get(r), dtype=dtype) for r in group])

        def listed(get, group=group):
            return numba.typed.List([get(r) for r in group])

        h, u = stacked(lambda r: r.h), stacked(lambda r: r.u)
        cache_rows = stacked(lambda r: r.cache[0])
        cache_wet = stacked(lambda r: r.cache[1], np.bool_)
        cache_pred = stacked(lambda r: r.cache[2])
        cached = stacked(lambda r: r.cached[0], np.bool_)
        wet = stacked(lambda r: r.wet, np.bool_)
        layout = [stacked(lambda r, i=i: r.layout[i]) for i in (0, 1, 2, 3, 4)]
        layout += [one.layout[5], one.layout[6]]
        layout += [stacked(lambda r, i=i: r.layout[i]) for i in (7, 8)]
        out = np.empty((len(group), 4))
        back = np.zeros(len(group), dtype=np.bool_)
        conservative_steps_together(
            h,
            u,
            stacked(lambda r: r.t),
            stacked(lambda r: r.arguments[0], np.int64),
            stacked(lambda r: r.arguments[1], np.int64),
            stacked(lambda r: r.framework.dt),
            stacked(lambda r: r.arguments[4]),
            stacked(lambda r: r.numerics),
            one.framework.stencil_radius(),
            one.framework.flux_baseline == "rusanov",
            stacked(lambda r: r.mean),
            stacked(lambda r: r.scale),
            serial,
            *layout,
            cache_rows,
            cache_wet,
            cache_pred,
            cached,
            listed(lambda r: r.arguments[2]),
            listed(lambda r: r.arguments[3]),
            wet,
            stacked(lambda r: r.arguments[5], np.bool_),
            stacked(lambda r: r.arguments[6]),
            out,
            back,
        )
        for j, (k, r) in enumerate(zip(ids, group, strict=True)):
            r.h[:], r.u[:], r.wet[:] = h[j], u[j], wet[j]
            r.cache[0][:], r.cache[1][:], r.cache[2][:] = cache_rows[j], cache_wet[j], cache_pred[j]
            r.cached[0] = cached[j]
            n, r.t_before, r.t, held = out[j]
            outcomes[k] = (int(n), bool(back[j]), None if math.isnan(held) else float(held))
    return outcomes
