"""Compiled point location in a planar triangle mesh and the depth-averaged field's record.

:func:`locate_tri` finds the triangle that contains a point: first the hint (the triangle
found last, which is where a tracked cell usually still is), else the triangles listed in the
point's bin of a uniform grid over the mesh's bounding box. A triangle is listed in every
bin its bounding box overlaps, so the containing triangle of any point is among its bin's
candidates: the search is exact, not a nearest guess. A point counts as inside when its
smallest barycentric coordinate is ``>= -1e-12`` (points on a shared edge belong to either
neighbour, where the conforming P2 field takes the same value). ``-1``: outside the mesh.

:class:`DepthAveragedKernel` is the compiled view of a
:class:`flowfem.depth_averaged.DepthAveragedField`; :func:`depth_averaged_point` evaluates
``u = U(x, y) 6 z (H - z) / H^2`` and its gradient from the per-triangle monomial
coefficients, as the Python path does.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

INSIDE_TOL = 1e-12


class DepthAveragedKernel(NamedTuple):
    """Arrays of a depth-averaged field for compiled evaluation (read-only by convention)."""

    coeffs: np.ndarray  # (E, 2, 6) monomial coefficients of U_x, U_y
    centre: np.ndarray  # (E, 2) triangle centroids (m)
    size: np.ndarray  # (E,) sqrt(2 area) (m): the monomials' length scale
    aff: np.ndarray  # (E, 3, 3) barycentric coordinates as affine maps of (x, y, 1)
    glo: np.ndarray  # (2,) grid origin (m)
    ginvh: np.ndarray  # (2,) inverse bin size (1/m)
    gdims: np.ndarray  # (2,) int64 bins per axis
    bstart: np.ndarray  # (nbins + 1,) int64 CSR start of each bin's triangle list
    belems: np.ndarray  # int64 triangles of the bins
    height: float  # H (m)


def triangle_grid(p, t, per_bin=4.0):
    """``(aff, glo, ginvh, gdims, bstart, belems)`` for :func:`locate_tri`: ``p`` (2, Nv)
    vertices, ``t`` (3, E) triangles; about ``per_bin`` triangles per bin."""
    V = p[:, t]  # (2, 3, E)
    E = t.shape[1]
    M = np.ones((E, 3, 3))
    M[:, 0, :], M[:, 1, :] = V[0].T, V[1].T  # columns: vertices as (x, y, 1)
    aff = np.linalg.inv(M)  # barycentric l = aff @ (x, y, 1)
    lo, hi = p.min(axis=1), p.max(axis=1)
    span = np.maximum(hi - lo, 1e-300)
    nb = max(1.0, E / per_bin)
    h = np.sqrt(span[0] * span[1] / nb)
    dims = np.maximum(1, np.ceil(span / h)).astype(np.int64)
    invh = dims / span
    tlo = np.floor((V.min(axis=1).T - lo) * invh).astype(np.int64)
    thi = np.floor((V.max(axis=1).T - lo) * invh).astype(np.int64)
    tlo = np.clip(tlo, 0, dims - 1)
    thi = np.clip(thi, 0, dims - 1)
    lists = [[] for _ in range(int(dims[0] * dims[1]))]
    for e in range(E):
        for i in range(tlo[e, 0], thi[e, 0] + 1):
            for j in range(tlo[e, 1], thi[e, 1] + 1):
                lists[i * dims[1] + j].append(e)
    bstart = np.zeros(len(lists) + 1, np.int64)
    bstart[1:] = np.cumsum([len(v) for v in lists])
    belems = np.array([e for v in lists for e in v], np.int64)
    return aff, lo.astype(np.float64), invh.astype(np.float64), dims, bstart, belems


@njit(cache=True)
def _inside(aff, e, x, y):
    for r in range(3):
        if aff[e, r, 0] * x + aff[e, r, 1] * y + aff[e, r, 2] < -INSIDE_TOL:
            return False
    return True


@njit(cache=True)
def locate_tri(rec, hint, x, y):
    """The triangle of ``rec`` containing ``(x, y)`` (``hint`` checked first), or -1."""
    if hint >= 0 and _inside(rec.aff, hint, x, y):
        return hint
    i = int(np.floor((x - rec.glo[0]) * rec.ginvh[0]))
    j = int(np.floor((y - rec.glo[1]) * rec.ginvh[1]))
    if i < 0 or j < 0 or i >= rec.gdims[0] or j >= rec.gdims[1]:
        return -1
    b = i * rec.gdims[1] + j
    for m in range(rec.bstart[b], rec.bstart[b + 1]):
        e = rec.belems[m]
        if _inside(rec.aff, e, x, y):
            return e
    return -1


@njit(cache=True)
def depth_averaged_point(rec, hint, x0, x1, x2, out, o):
    """Velocity (``out[o:o+3]``) and gradient (row-major ``out[o+3:o+12]``) at a point;
    returns the triangle (-1: outside the mesh or the height, nothing written)."""
    H = rec.height
    if not (0.0 <= x2 <= H):
        return -1
    e = locate_tri(rec, hint, x0, x1)
    if e < 0:
        return -1
    s = rec.size[e]
    X = (x0 - rec.centre[e, 0]) / s
    Y = (x1 - rec.centre[e, 1]) / s
    f = 6.0 * x2 * (H - x2) / (H * H)
    df = 6.0 * (H - 2.0 * x2) / (H * H)
    for i in range(12):
        out[o + i] = 0.0
    for r in range(2):
        c = rec.coeffs[e, r]
        U = c[0] + c[1] * X + c[2] * Y + c[3] * X * X + c[4] * X * Y + c[5] * Y * Y
        Ux = (c[1] + 2.0 * c[3] * X + c[4] * Y) / s
        Uy = (c[2] + c[4] * X + 2.0 * c[5] * Y) / s
        out[o + r] = U * f
        out[o + 3 + 3 * r] = Ux * f
        out[o + 4 + 3 * r] = Uy * f
        out[o + 5 + 3 * r] = U * df
    return e
