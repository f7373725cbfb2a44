"""The least-norm complementarity problem of the contact rules (compiled, at most 6 active rows).

``min_norm(B, g, m, eta, act, G, lam, tol)``: the least ``|eta|`` with ``B_r . eta >= -g_r``
for rows ``0..m-1``, ``eta = B_A^T lam``, ``lam >= 0`` on an active set ``A``: the KKT
conditions of a mobility-weighted projection (``B = J M^(1/2)``). Used for positions by the
wall projections (:mod:`tracker.wall_projection`, :mod:`tracker.shape_projection`; ``g`` the
gaps) and for velocities by the constrained rates (:func:`tracker.dynamics.constrain_rates`;
``g`` the rates of the gaps).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flowfem.numba_units import unit


@unit
def min_norm(B, g, m, eta, act, G, lam, tol):
    """Least generalised displacement closing every overlap to first order: ``eta`` minimises
    ``|eta|^2`` subject to ``B_r . eta >= -g_r`` (rows ``0..m-1``), ``eta = B_A^T lam`` with
    ``lam >= 0`` on an active set ``A`` (KKT conditions of the projection).

    Dual active set: the most violated row joins ``A``; ``(B_A B_A^T) lam = -g_A`` is solved
    (Cholesky, at most 6 rows: ``eta`` has 6 components); a row that would need a pull
    (``lam < 0``) leaves. Rows satisfied within ``tol / 10`` count as satisfied."""
    na = 0
    for i in range(6):
        eta[i] = 0.0
    for _ in range(2 * m + 6):
        j = -1
        vmax = 0.1 * tol
        for r in range(m):
            v = -g[r]
            for i in range(6):
                v -= B[r, i] * eta[i]
            if v > vmax:
                vmax, j = v, r
        if j < 0 or na == 6:
            return
        for i in range(na):
            if act[i] == j:  # round-off: no progress possible
                return
        act[na] = j
        na += 1
        while True:
            solve_active(B, g, act, na, G, lam)
            jm = 0
            for i in range(1, na):
                if lam[i] < lam[jm]:
                    jm = i
            if lam[jm] >= 0.0 or na == 1:
                break
            for i in range(jm, na - 1):
                act[i] = act[i + 1]
            na -= 1
        for i in range(6):
            eta[i] = 0.0
            for r in range(na):
                eta[i] += max(lam[r], 0.0) * B[act[r], i]


@njit(cache=True, inline="always")
def solve_active(B, g, act, na, G, lam):
    """``(B_A B_A^T + eps I) lam = -g_A`` by Cholesky in the (6, 6) buffer ``G``."""
    tr = 0.0
    for r in range(na):
        for c in range(r + 1):
            v = 0.0
            for i in range(6):
                v += B[act[r], i] * B[act[c], i]
            G[r, c] = v
        tr += G[r, r]
    eps = 1e-12 * tr + 1e-300
    for r in range(na):  # in-place Cholesky, lower triangle
        for c in range(r + 1):
            v = G[r, c] + (eps if r == c else 0.0)
            for i in range(c):
                v -= G[r, i] * G[c, i]
            G[r, c] = np.sqrt(max(v, eps)) if r == c else v / G[c, c]
    for r in range(na):
        v = -g[act[r]]
        for i in range(r):
            v -= G[r, i] * lam[i]
        lam[r] = v / G[r, r]
    for r in range(na - 1, -1, -1):
        v = lam[r]
        for i in range(r + 1, na):
            v -= G[i, r] * lam[i]
        lam[r] = v / G[r, r]
