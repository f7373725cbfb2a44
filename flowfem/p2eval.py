"""Numba kernels evaluating a vector P2 field, its gradient, and a P1 scalar at points.

The P2 field is stored per element after the affine data, in one record ``rec`` ``(E, 14, 3)``
(see :class:`flowfem.locate.Locator`, ``payload``): rows 0-2 the inverse Jacobian, row 3
vertex 0, rows ``4 + k`` the velocity at local node ``k`` (``node_velocity[elem_nodes]``). A
random access then costs ~5 cache lines per point instead of ~14 for a gather through the
node map. Local nodes 0-3 are the vertices, 4-9 the edge midpoints in the order (0,1), (1,2),
(0,2), (0,3), (1,3), (2,3) (scikit-fem's ``ElementTetP2``). In barycentric
coordinates ``lam`` the basis is ``lam_i (2 lam_i - 1)`` at vertices and ``4 lam_a lam_b`` at
edges, so the value and gradient are exact (up to rounding) for the P2 field:

``grad u_c = sum_m w_mc grad lam_m`` with ``w_mc = (4 lam_m - 1) U_mc + 4 sum_b lam_b U_(mb)c``,

and ``grad lam_0 = -(grad lam_1 + grad lam_2 + grad lam_3)``; ``grad lam_k`` (k >= 1) is row
``k - 1`` of the element's affine inverse. ``grad[n, i, j] = du_i/dx_j`` (1/s).

Points outside the mesh (element ``-1``) give NaN.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .locate import OK, locate_range

CHUNK = 256
"""Points located per call of :func:`flowfem.locate.locate_range` before being evaluated."""


@njit(cache=True, inline="always")
def p2_component(l0, l1, l2, l3, u0, u1, u2, u3, u01, u12, u02, u03, u13, u23):
    """Value of one P2 component and ``(w1 - w0, w2 - w0, w3 - w0)`` (scalars only)."""
    value = (
        l0 * (2.0 * l0 - 1.0) * u0
        + l1 * (2.0 * l1 - 1.0) * u1
        + l2 * (2.0 * l2 - 1.0) * u2
        + l3 * (2.0 * l3 - 1.0) * u3
        + 4.0 * (l0 * (l1 * u01 + l2 * u02 + l3 * u03) + l1 * (l2 * u12 + l3 * u13) + l2 * l3 * u23)
    )
    w0 = (4.0 * l0 - 1.0) * u0 + 4.0 * (l1 * u01 + l2 * u02 + l3 * u03)
    w1 = (4.0 * l1 - 1.0) * u1 + 4.0 * (l0 * u01 + l2 * u12 + l3 * u13)
    w2 = (4.0 * l2 - 1.0) * u2 + 4.0 * (l0 * u02 + l1 * u12 + l3 * u23)
    w3 = (4.0 * l3 - 1.0) * u3 + 4.0 * (l0 * u03 + l1 * u13 + l2 * u23)
    return value, w1 - w0, w2 - w0, w3 - w0


@njit(cache=True)
def eval_range(points, elements, start, stop, rec, want_u, want_grad, u_out, g_out):
    """Evaluate rows ``start:stop`` at known elements (``-1``: NaN); fills ``u_out``/``g_out``."""
    for n in range(start, stop):
        e = elements[n]
        if e < 0:
            for c in range(3):
                for j in range(3):
                    if want_grad:
                        g_out[n, c, j] = np.nan
                if want_u:
                    u_out[n, c] = np.nan
            continue
        dx = points[n, 0] - rec[e, 3, 0]
        dy = points[n, 1] - rec[e, 3, 1]
        dz = points[n, 2] - rec[e, 3, 2]
        l1 = rec[e, 0, 0] * dx + rec[e, 0, 1] * dy + rec[e, 0, 2] * dz
        l2 = rec[e, 1, 0] * dx + rec[e, 1, 1] * dy + rec[e, 1, 2] * dz
        l3 = rec[e, 2, 0] * dx + rec[e, 2, 1] * dy + rec[e, 2, 2] * dz
        l0 = 1.0 - l1 - l2 - l3
        for c in range(3):
            val, a1, a2, a3 = p2_component(
                l0,
                l1,
                l2,
                l3,
                rec[e, 4, c],
                rec[e, 5, c],
                rec[e, 6, c],
                rec[e, 7, c],
                rec[e, 8, c],
                rec[e, 9, c],
                rec[e, 10, c],
                rec[e, 11, c],
                rec[e, 12, c],
                rec[e, 13, c],
            )
            if want_u:
                u_out[n, c] = val
            if want_grad:
                for j in range(3):
                    g_out[n, c, j] = a1 * rec[e, 0, j] + a2 * rec[e, 1, j] + a3 * rec[e, 2, j]


@njit(cache=True)
def locate_eval_kernel(
    points, guess, use_guess, loc, want_u, want_grad, out_e, u_out, g_out, stats
):
    """Locate each point (walking from ``guess`` if ``use_guess``) and evaluate the P2 field.

    ``loc`` is ``Locator.args`` of a locator whose ``aff`` is the record ``rec`` (payload: the
    velocity at the local nodes). Fills ``out_e`` (elements, -1 outside), ``u_out`` ``(N, 3)``
    if ``want_u`` and ``g_out`` ``(N, 3, 3)`` if ``want_grad`` (NaN outside); ``stats`` +=
    [walk hits, bin searches, outside]. Returns a status code of :mod:`flowfem.locate` (0 ok,
    1 non-finite point, 2 guess out of range). Points are handled in chunks of :data:`CHUNK`:
    locate a chunk, then evaluate it while the element records are still in cache.
    """
    n = points.shape[0]
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        code = locate_range(points, guess, use_guess, start, stop, loc, out_e, stats)
        if code != OK:
            return code
        if want_u or want_grad:
            eval_range(points, out_e, start, stop, loc[0], want_u, want_grad, u_out, g_out)
    return OK


@njit(cache=True)
def p1_kernel(points, elements, aff, tets, pvals, out):
    """Linear interpolation of vertex values ``pvals`` at located points (NaN outside)."""
    for n in range(points.shape[0]):
        e = elements[n]
        if e < 0:
            out[n] = np.nan
            continue
        dx = points[n, 0] - aff[e, 3, 0]
        dy = points[n, 1] - aff[e, 3, 1]
        dz = points[n, 2] - aff[e, 3, 2]
        l1 = aff[e, 0, 0] * dx + aff[e, 0, 1] * dy + aff[e, 0, 2] * dz
        l2 = aff[e, 1, 0] * dx + aff[e, 1, 1] * dy + aff[e, 1, 2] * dz
        l3 = aff[e, 2, 0] * dx + aff[e, 2, 1] * dy + aff[e, 2, 2] * dz
        l0 = 1.0 - l1 - l2 - l3
        out[n] = (
            l0 * pvals[tets[e, 0]]
            + l1 * pvals[tets[e, 1]]
            + l2 * pvals[tets[e, 2]]
            + l3 * pvals[tets[e, 3]]
        )
