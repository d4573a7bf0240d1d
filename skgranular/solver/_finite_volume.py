"""The finite-volume numerics of the bundled solver (private).

HLL fluxes with Einfeldt's wave-speed bounds and dry-state speeds, MUSCL-minmod
reconstruction of ``h`` and ``u``, the two-stage SSP Runge-Kutta method, the
friction split step (Coulomb, with an optional rate-dependent drag) and locked static
interfaces, as a compiled (numba) kernel and a plain-numpy twin kept as a reference.
:mod:`skgranular.solver` is the interface: it validates, lays out the grid and owns the
output times.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "DRY_DEPTH",
    "ENGINES",
    "advance_compiled",
    "advance_numpy",
    "friction_speed",
    "friction_speeds",
]

#: Heights below this are dry: their velocity is taken as zero.
DRY_DEPTH = 1e-12


def minmod(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.where(a * b > 0.0, np.where(np.abs(a) < np.abs(b), a, b), 0.0)


@njit(cache=True)
def friction_speed(speed: float, dt: float, drag: float) -> float:
    """The speed after ``dt`` of basal friction alone, ``d|u|/dt = -(1 + drag |u|)``.

    The friction split step of the scheme, integrated exactly for the cell's height
    held (it does not change in this step): with ``drag = 0`` it is Coulomb's
    ``max(|u| - dt, 0)``, computed as before the drag existed; with ``drag > 0``,
    ``|u(dt)| = (|u| + 1/drag) exp(-drag dt) - 1/drag`` until it reaches zero, which
    is unconditionally stable however large ``drag`` (a thin layer) is.

    Parameters
    ----------
    speed : float
        ``|u|`` before the step, non-negative.
    dt : float
        The step.
    drag : float
        ``rate_friction / h**1.5`` of the cell, non-negative.

    Returns
    -------
    float
        ``|u|`` after the step, non-negative.
    """
    if drag > 0.0:
        x = drag * dt
        # (speed + 1/drag) e^-x - 1/drag, with expm1 for the thick layers' small x
        return max(speed * math.exp(-x) + math.expm1(-x) / drag, 0.0)
    return max(speed - dt, 0.0)


def friction_speeds(speed: np.ndarray, dt: float, drag: np.ndarray | None) -> np.ndarray:
    """:func:`friction_speed` of arrays, the numpy twin's (``drag=None``: Coulomb alone).

    Parameters
    ----------
    speed : ndarray
        ``|u|`` of every cell before the step.
    dt : float
        The step.
    drag : ndarray or None
        ``rate_friction / h**1.5`` of every cell (positive), or ``None`` for none.

    Returns
    -------
    ndarray
        ``|u|`` of every cell after the step.
    """
    if drag is None:
        return np.maximum(speed - dt, 0.0)
    x = drag * dt
    return np.maximum(speed * np.exp(-x) + np.expm1(-x) / drag, 0.0)


@njit(cache=True, inline="always")
def mirror(i: int, m: int) -> int:
    """Index of the interior cell that ghost cell ``i`` mirrors (walls at both ends)."""
    if i < 0:
        return -i - 1
    if i >= m:
        return 2 * m - 1 - i
    return i


@njit(cache=True)
def rhs_compiled(h, q, m, dx, locked, use_lock, dh, dq, u, sh, su):
    """L(U) of the HLL-MUSCL scheme on cells [0, m) into dh, dq; the compiled twin of
    :meth:`FiniteVolumeCollapse._rhs`."""
    for i in range(m):
        u[i] = q[i] / h[i] if h[i] > DRY_DEPTH else 0.0
    # half-slopes of cells -1 .. m, stored at offset 1; ghosts mirror h and negate u
    for i in range(-1, m + 1):
        im = mirror(i - 1, m)
        ic = mirror(i, m)
        ip = mirror(i + 1, m)
        sgn_m = -1.0 if (i - 1 < 0 or i - 1 >= m) else 1.0
        sgn_c = -1.0 if (i < 0 or i >= m) else 1.0
        sgn_p = -1.0 if (i + 1 < 0 or i + 1 >= m) else 1.0
        a = h[ic] - h[im]
        b = h[ip] - h[ic]
        sh[i + 1] = 0.5 * (0.0 if a * b <= 0.0 else (a if abs(a) < abs(b) else b))
        a = sgn_c * u[ic] - sgn_m * u[im]
        b = sgn_p * u[ip] - sgn_c * u[ic]
        su[i + 1] = 0.5 * (0.0 if a * b <= 0.0 else (a if abs(a) < abs(b) else b))
    rdx = 1.0 / dx
    fm_prev = 0.0
    fq_prev = 0.0
    for k in range(m + 1):  # interface between cells k-1 and k
        il = mirror(k - 1, m)
        ir = mirror(k, m)
        sg_l = -1.0 if k - 1 < 0 else 1.0
        sg_r = -1.0 if k >= m else 1.0
        hl = h[il] + sh[k]
        hr = h[ir] - sh[k + 1]
        ul = sg_l * u[il] + su[k]
        ur = sg_r * u[ir] - su[k + 1]
        cl = np.sqrt(hl)
        cr = np.sqrt(hr)
        sl = min(ul - cl, ur - cr)
        sr = max(ul + cl, ur + cr)
        if hr <= DRY_DEPTH:
            sr = ul + 2.0 * cl
        if hl <= DRY_DEPTH:
            sl = ur - 2.0 * cr
        sl = min(sl, 0.0)
        sr = max(sr, 0.0)
        ql = hl * ul
        qr = hr * ur
        pl = ql * ul + 0.5 * hl * hl
        pr = qr * ur + 0.5 * hr * hr
        denom = sr - sl
        if denom > 0.0:
            inv = 1.0 / denom
            slsr = sl * sr
            f_mass = (sr * ql - sl * qr + slsr * (hr - hl)) * inv
            f_mom = (sr * pl - sl * pr + slsr * (qr - ql)) * inv
        else:
            f_mass = 0.0
            f_mom = 0.5 * (pl + pr)
        if k == 0 or k == m:
            f_mass = 0.0
        if use_lock and locked[k]:
            # static interface: pressure of the unreconstructed cell averages, so a
            # limiter kink at a heap's crest cannot exceed the friction
            f_mass = 0.0
            f_mom = 0.25 * (h[il] * h[il] + h[ir] * h[ir])
        if k > 0:
            dh[k - 1] = -(f_mass - fm_prev) * rdx
            dq[k - 1] = -(f_mom - fq_prev) * rdx
        fm_prev = f_mass
        fq_prev = f_mom


@njit(cache=True)
def advance_compiled(h, q, dx, cfl, friction, rate_friction, t, t_target, max_steps):
    """Step the scheme from t to t_target (or until the deposit rests), at most
    ``max_steps`` steps, so that the caller gets control back (Ctrl-C, step limits).

    With ``friction``, the basal friction of a cell of height ``h`` moving at ``u`` is
    ``1 + rate_friction |u| / h**1.5`` (scaled units; Coulomb's alone for 0).

    Returns ``(t, n_steps, at_rest, reached_end)``."""
    n = h.size
    m_max = n
    dh = np.empty(n)
    dq = np.empty(n)
    u = np.empty(n)
    sh = np.empty(n + 2)
    su = np.empty(n + 2)
    h0 = np.empty(n)
    q0 = np.empty(n)
    locked = np.zeros(n + 1, dtype=np.bool_)
    n_steps = 0
    while t < t_target and n_steps < max_steps:
        last = 0
        for i in range(n - 1, -1, -1):
            if h[i] > 0.0:
                last = i
                break
        m = min(m_max, last + 4)
        speed = 0.0
        for i in range(m):
            ui = q[i] / h[i] if h[i] > DRY_DEPTH else 0.0
            speed = max(speed, abs(ui) + np.sqrt(h[i]))
        dt = cfl * dx / max(speed, 1e-12)
        landing = t + dt >= t_target - 1e-12 * max(1.0, t_target)
        if landing:
            dt = t_target - t
        any_lock = False
        for i in range(m):
            h0[i] = h[i]
            q0[i] = q[i]
        if friction:
            for k in range(m + 1):
                il = mirror(k - 1, m)
                ir = k if k < m else -1
                rest_l = q0[il] == 0.0
                rest_r = True if ir < 0 else q0[ir] == 0.0
                h_r = 0.0 if ir < 0 else h0[ir]
                locked[k] = rest_l and rest_r and abs(h_r - h0[il]) <= dx
                any_lock = any_lock or locked[k]
        rhs_compiled(h0, q0, m, dx, locked, any_lock, dh, dq, u, sh, su)
        for i in range(m):
            h[i] = max(h0[i] + dt * dh[i], 0.0)
            q[i] = q0[i] + dt * dq[i]
        rhs_compiled(h, q, m, dx, locked, any_lock, dh, dq, u, sh, su)
        moved = False
        for i in range(m):
            h2 = max(0.5 * (h0[i] + h[i] + dt * dh[i]), 0.0)
            q2 = 0.5 * (q0[i] + q[i] + dt * dq[i])
            if h2 > DRY_DEPTH:
                if friction:
                    ui = q2 / h2
                    drag = rate_friction / (h2 * np.sqrt(h2)) if rate_friction > 0.0 else 0.0
                    speed_i = friction_speed(abs(ui), dt, drag)
                    ui = speed_i if ui > 0.0 else -speed_i
                    q2 = h2 * ui
            else:
                q2 = 0.0
            h[i] = h2
            q[i] = q2
            if q2 != 0.0 or h2 != h0[i]:
                moved = True
        n_steps += 1
        t = t_target if landing else t + dt
        if h[n - 1] > 0.0 or h[n - 2] > 0.0 or h[n - 3] > 0.0:
            return t, n_steps, False, True
        if friction and not moved:
            return t, n_steps, True, False
    return t, n_steps, False, False


class FiniteVolumeCollapse:
    """State and one-step update of the finite-volume scheme (private).

    Works on padded arrays with two ghost cells at either end; all per-step work
    is vectorised over the active part of the grid (the wet cells plus a margin).
    """

    def __init__(
        self, h: np.ndarray, q: np.ndarray, dx: float, friction: bool, rate_friction: float = 0.0
    ) -> None:
        # works on the caller's arrays in place, like the compiled twin
        self.n = h.size
        self.dx = dx
        self.friction = friction
        self.rate_friction = rate_friction
        self.h = h
        self.q = q

    # The right-hand side L(U) of dU/dt = L(U) on cells [0, m)
    def _rhs(self, h: np.ndarray, q: np.ndarray, locked: np.ndarray | None):
        m = h.size
        hp = np.empty(m + 4)
        up = np.empty(m + 4)
        hp[2:-2] = h
        u = np.divide(q, h, out=np.zeros_like(q), where=h > DRY_DEPTH)
        up[2:-2] = u
        # wall at x = 0: mirror h, negate u; the same at the active edge, which is dry
        hp[1], hp[0] = h[0], h[1]
        up[1], up[0] = -u[0], -u[1]
        hp[-2], hp[-1] = h[-1], h[-2]
        up[-2], up[-1] = -u[-1], -u[-2]
        dh = np.diff(hp)
        du = np.diff(up)
        sh = 0.5 * minmod(dh[:-1], dh[1:])  # half-slopes of cells -1 .. m
        su = 0.5 * minmod(du[:-1], du[1:])
        hc = hp[1:-1]
        uc = up[1:-1]
        # interfaces j + 1/2 for j = -1 .. m-1  (m + 1 of them)
        hl = hc[:-1] + sh[:-1]
        hr = hc[1:] - sh[1:]
        ul = uc[:-1] + su[:-1]
        ur = uc[1:] - su[1:]
        cl = np.sqrt(hl)
        cr = np.sqrt(hr)
        sl = np.minimum(ul - cl, ur - cr)
        sr = np.maximum(ul + cl, ur + cr)
        # dry states: the front moves at u +/- 2 sqrt(h) of the wet side
        dry_r = hr <= DRY_DEPTH
        dry_l = hl <= DRY_DEPTH
        sr = np.where(dry_r, ul + 2.0 * cl, sr)
        sl = np.where(dry_l, ur - 2.0 * cr, sl)
        sl = np.minimum(sl, 0.0)
        sr = np.maximum(sr, 0.0)
        ql = hl * ul
        qr = hr * ur
        pl = ql * ul + 0.5 * hl * hl
        pr = qr * ur + 0.5 * hr * hr
        denom = sr - sl
        safe = denom > 0.0
        inv = np.divide(1.0, denom, out=np.zeros_like(denom), where=safe)
        slsr = sl * sr
        f_mass = (sr * ql - sl * qr + slsr * (hr - hl)) * inv
        f_mom = (sr * pl - sl * pr + slsr * (qr - ql)) * inv
        f_mom = np.where(safe, f_mom, 0.5 * (pl + pr))
        f_mass[0] = 0.0  # the wall lets nothing through
        f_mass[-1] = 0.0  # nor does the far edge of the active part (it is dry)
        if locked is not None:
            f_mass[locked] = 0.0
            # static interface: pressure of the unreconstructed cell averages, so a
            # limiter kink at a heap's crest cannot exceed the friction
            f_mom[locked] = 0.25 * (hc[:-1][locked] ** 2 + hc[1:][locked] ** 2)
        rdx = 1.0 / self.dx
        return -(f_mass[1:] - f_mass[:-1]) * rdx, -(f_mom[1:] - f_mom[:-1]) * rdx

    def max_speed(self, m: int) -> float:
        h = self.h[:m]
        u = np.divide(self.q[:m], h, out=np.zeros(m), where=h > DRY_DEPTH)
        return float(np.max(np.abs(u) + np.sqrt(h)))

    def active_cells(self) -> int:
        wet = np.flatnonzero(self.h > 0.0)
        last = int(wet[-1]) if wet.size else 0
        return min(self.n, last + 4)

    def step(self, dt: float, m: int) -> None:
        """Advance cells [0, m) by dt; cells beyond m are dry and stay so."""
        h0 = self.h[:m].copy()
        q0 = self.q[:m].copy()
        locked = None
        if self.friction:
            rest = q0 == 0.0
            # interfaces j+1/2, j = -1..m-1; the wall (j = -1) mirrors cell 0 and the
            # active edge borders dry ghosts
            rest_p = np.concatenate(([rest[0]], rest, [True]))
            h_p = np.concatenate(([h0[0]], h0, [0.0]))
            locked = rest_p[:-1] & rest_p[1:] & (np.abs(np.diff(h_p)) <= self.dx)
            if not locked.any():
                locked = None
        dh, dq = self._rhs(h0, q0, locked)
        h1 = h0 + dt * dh
        q1 = q0 + dt * dq
        np.maximum(h1, 0.0, out=h1)  # only round-off can make it negative
        dh, dq = self._rhs(h1, q1, locked)
        h2 = 0.5 * (h0 + h1 + dt * dh)
        q2 = 0.5 * (q0 + q1 + dt * dq)
        np.maximum(h2, 0.0, out=h2)
        wet = h2 > DRY_DEPTH
        if self.friction:
            u = np.divide(q2, h2, out=np.zeros_like(q2), where=wet)
            drag = None
            if self.rate_friction > 0.0:
                thick = np.where(wet, h2, 1.0)
                drag = self.rate_friction / (thick * np.sqrt(thick))
            u = np.sign(u) * friction_speeds(np.abs(u), dt, drag)
            q2 = h2 * u
        q2[~wet] = 0.0
        self.h[:m] = h2
        self.q[:m] = q2


def advance_numpy(h, q, dx, cfl, friction, rate_friction, t, t_target, max_steps):
    """Reference twin of :func:`advance_compiled` in plain numpy (slower)."""
    scheme = FiniteVolumeCollapse(h, q, dx, friction, rate_friction)
    n_steps = 0
    while t < t_target and n_steps < max_steps:
        m = scheme.active_cells()
        dt = cfl * dx / max(scheme.max_speed(m), 1e-12)
        landing = t + dt >= t_target - 1e-12 * max(1.0, t_target)
        if landing:
            dt = t_target - t
        h_before = h[:m].copy()
        scheme.step(dt, m)
        n_steps += 1
        t = t_target if landing else t + dt
        if h[-3:].max() > 0.0:
            return t, n_steps, False, True
        if friction and not q.any() and np.array_equal(h[:m], h_before):
            return t, n_steps, True, False
    return t, n_steps, False, False


ENGINES = {"compiled": advance_compiled, "numpy": advance_numpy}
