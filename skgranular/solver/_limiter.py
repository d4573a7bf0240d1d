"""The positivity limiter of conservative steps, compiled (private).

:func:`skgranular.solver.fluxes.limit_fluxes` is the interface and documents the rule;
this is its loop over the faces, compiled so that a rollout's step pays no Python-level
work per face.  The arithmetic is that of the vectorised rule it replaced, term for
term and in the same order, so the fluxes are the same to the last bit (NaN inputs
aside, which the rollout's guards refuse either way).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["limit_fluxes_compiled"]


@njit(cache=True, inline="always")
def _positive(x: float) -> float:
    return x if x > 0.0 else 0.0


@njit(cache=True)
def limit_fluxes_compiled(H, F, passes, round_off):
    """Fluxes ``F`` (a copy, the far face zeroed) scaled so that no cell of ``H`` ends
    below zero: at most ``passes`` passes of the proportional rule, then the strict cap."""
    n = F.size
    F = F.copy()
    F[n - 1] = 0.0
    h_max = 0.0
    for i in range(n):
        if H[i] > h_max:
            h_max = H[i]
    slack = round_off * max(1.0, h_max)
    scale = np.ones(n)
    donor = np.empty(n, dtype=np.int64)
    for i in range(n):  # the cell each face draws from: signs are kept by the scaling
        donor[i] = i if F[i] > 0.0 else min(i + 1, n - 1)
    for _ in range(passes):
        over = False
        left = 0.0
        for i in range(n):
            out = _positive(F[i]) + _positive(-left)
            held = H[i] + _positive(left) + _positive(-F[i])
            if out > held + slack:
                scale[i] = held / out
                over = True
            else:
                scale[i] = 1.0
            left = F[i]
        if not over:
            return F
        for i in range(n):
            F[i] = F[i] * scale[donor[i]]
    left = 0.0
    for i in range(n):
        out = _positive(F[i]) + _positive(-left)
        scale[i] = H[i] / out if out > H[i] else 1.0
        left = F[i]
    for i in range(n):
        F[i] = F[i] * scale[donor[i]]
    return F
