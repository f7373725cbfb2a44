"""Step-size control of the adaptive integrators (weighted RMS error norm, I-controller)."""

from __future__ import annotations

import numpy as np
from numba import njit

SAFETY, FAC_MIN, FAC_MAX = 0.9, 0.2, 5.0


@njit(cache=True, inline="always")
def error_norm(e, y0, y1, rtol, atol, ysc, w):
    """``rms(e_i / (atol s_i + rtol max(|y0_i|, |y1_i|)))`` over components with ``w_i != 0``
    (``s_i`` the component's scale: cell size, flow speed, shear rate, 1)."""
    s = 0.0
    nw = 0.0
    for i in range(e.shape[0]):
        if w[i] != 0.0:
            sc = atol * ysc[i] + rtol * max(abs(y0[i]), abs(y1[i]))
            s += (e[i] / sc) ** 2
            nw += 1.0
    return np.sqrt(s / max(nw, 1.0))


@njit(cache=True, inline="always")
def propose_step(h, err, order):
    """``(accepted, h_new)``: accept if ``err <= 1``; ``h_new = h * clip(0.9 err^(-1/order),
    0.2, 5)``. The driver caps the step after an accepted retry at the retried size (no growth
    right after a rejection, Hairer & Wanner II.4). A non-finite error estimate (a trial step
    so long that its stages overflow) is a rejection with the largest cut."""
    if not err <= 1.0:
        if not np.isfinite(err):
            return False, h * FAC_MIN
        return False, h * max(FAC_MIN, SAFETY * err ** (-1.0 / order))
    if err == 0.0:
        return True, h * FAC_MAX
    return True, h * min(FAC_MAX, max(FAC_MIN, SAFETY * err ** (-1.0 / order)))
