"""Exact distance to the nearest wall triangle, with the wall normal (numba).

The walls are boundary faces of the tetrahedral mesh. For each query point the nearest
triangle is found exactly: triangles are binned on a uniform grid and the bins are searched in
expanding shells around the point's bin until the best distance found is no larger than the
distance from the point to any bin not yet searched.

The normal returned points into the fluid: for a closest point in a triangle's interior it is
the triangle's normal oriented toward the mesh; on an edge or vertex it is ``(x - q) / d``
(``q`` the closest point, ``d > 0``), the gradient of the distance, which points into the fluid
for points inside the domain.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import ParameterError
from .locate import build_bins


@njit(cache=True, inline="always")
def closest_on_triangle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point of triangle ``abc`` to ``p``: ``(qx, qy, qz, in_interior)``.

    Voronoi-region classification after C. Ericson, *Real-Time Collision Detection* (5.1.5).
    Scalars only: numba functions with array arguments cost reference counting per call.
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, False
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, False
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, False
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, False
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, False
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), False
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, True


@njit(cache=True, inline="always")
def triangle_dist2(px, py, pz, tp, tn, t):
    """Squared distance from ``p`` to wall triangle ``t`` (vertices ``tp[t]``, normal
    ``tn[t]``) and the closest point: ``(d2, qx, qy, qz, in_interior)``. For a closest point
    inside the face the distance is taken to the plane (no cancellation in ``p - q``).
    Inlined: the array arguments cost nothing per call."""
    qx, qy, qz, face = closest_on_triangle(
        px,
        py,
        pz,
        tp[t, 0, 0],
        tp[t, 0, 1],
        tp[t, 0, 2],
        tp[t, 1, 0],
        tp[t, 1, 1],
        tp[t, 1, 2],
        tp[t, 2, 0],
        tp[t, 2, 1],
        tp[t, 2, 2],
    )
    if face:
        dd = (
            (px - tp[t, 0, 0]) * tn[t, 0]
            + (py - tp[t, 0, 1]) * tn[t, 1]
            + (pz - tp[t, 0, 2]) * tn[t, 2]
        )
        return dd * dd, qx, qy, qz, face
    return (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2, qx, qy, qz, face


@njit(cache=True, inline="always")
def _gap2(x, lo, h):
    """Squared distance from coordinate ``x`` to the interval ``[lo, lo + h]``."""
    if x < lo:
        return (lo - x) ** 2
    if x > lo + h:
        return (x - lo - h) ** 2
    return 0.0


@njit(cache=True, inline="always")
def _unsearched(x, c, r, lo, h, dims):
    """Distance from ``x`` to the bins beyond ``c - r .. c + r`` on one axis (inf: none)."""
    out = np.inf
    if c - r > 0:
        out = x - (lo + (c - r) * h)
    if c + r < dims - 1:
        out = min(out, lo + (c + r + 1) * h - x)
    return out


@njit(cache=True, inline="always")
def _bin(x, lo, invh, dims):
    return min(max(int(np.floor((x - lo) * invh)), 0), dims - 1)


@njit(cache=True)
def wall_kernel(
    points, tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter, out_d, out_n, out_t, out_face
):
    """Nearest wall triangle of each point: distance, normal, triangle, interior-of-face flag.

    Bins are searched in shells of growing Chebyshev radius ``r`` around the point's bin
    (clamped to the grid); the search stops when the best squared distance is no larger than
    the squared distance to every bin outside the shells searched so far, so it is exact.
    ``stamp`` ``(T,)`` and ``counter`` ``(1,)`` mark triangles already tested for a point.
    """
    hx, hy, hz = 1.0 / ginvh[0], 1.0 / ginvh[1], 1.0 / ginvh[2]
    nx, ny, nz = gdims[0], gdims[1], gdims[2]
    for n in range(points.shape[0]):
        px, py, pz = points[n, 0], points[n, 1], points[n, 2]
        counter[0] += 1
        mark = counter[0]
        cx = _bin(px, glo[0], ginvh[0], nx)
        cy = _bin(py, glo[1], ginvh[1], ny)
        cz = _bin(pz, glo[2], ginvh[2], nz)
        best2 = np.inf
        bt = -1
        bface = False
        bqx = bqy = bqz = 0.0
        r = 0
        while True:
            for ix in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
                gx = _gap2(px, glo[0] + ix * hx, hx)
                for iy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                    gxy = gx + _gap2(py, glo[1] + iy * hy, hy)
                    rim = abs(ix - cx) == r or abs(iy - cy) == r
                    step = 1 if rim else max(2 * r, 1)  # inside the rim: only z = cz +- r
                    for iz in range(cz - r, cz + r + 1, step):
                        if iz < 0 or iz >= nz:
                            continue
                        if gxy + _gap2(pz, glo[2] + iz * hz, hz) >= best2:
                            continue  # the whole bin is farther than the best so far
                        b = (ix * ny + iy) * nz + iz
                        for k in range(bstart[b], bstart[b + 1]):
                            t = belems[k]
                            if stamp[t] == mark:
                                continue
                            stamp[t] = mark
                            d2, qx, qy, qz, face = triangle_dist2(px, py, pz, tp, tn, t)
                            if d2 < best2:
                                best2, bt, bface = d2, t, face
                                bqx, bqy, bqz = qx, qy, qz
            lower = min(
                _unsearched(px, cx, r, glo[0], hx, nx),
                _unsearched(py, cy, r, glo[1], hy, ny),
                _unsearched(pz, cz, r, glo[2], hz, nz),
            )
            if lower == np.inf or (lower >= 0.0 and best2 <= lower * lower):
                break
            r += 1
        d = np.sqrt(best2)
        out_d[n] = d
        out_t[n] = bt
        out_face[n] = bface
        if bface or d == 0.0:
            out_n[n, 0], out_n[n, 1], out_n[n, 2] = tn[bt, 0], tn[bt, 1], tn[bt, 2]
        else:
            out_n[n, 0], out_n[n, 1], out_n[n, 2] = (px - bqx) / d, (py - bqy) / d, (pz - bqz) / d


@njit(cache=True)
def wall_candidates(
    px, py, pz, rho, tp, tn, glo, ginvh, gdims, bstart, belems, stamp, counter, out
):
    """Indices of the wall triangles within ``rho`` of ``p`` into ``out``; returns their
    number, or ``-1`` if more than ``out.shape[0]`` (a neighbour list for repeated queries
    near one point: see :func:`tracker.wall_projection.resolve_walls`)."""
    hx, hy, hz = 1.0 / ginvh[0], 1.0 / ginvh[1], 1.0 / ginvh[2]
    nx, ny, nz = gdims[0], gdims[1], gdims[2]
    counter[0] += 1
    mark = counter[0]
    r2 = rho * rho
    m = 0
    for ix in range(_bin(px - rho, glo[0], ginvh[0], nx), _bin(px + rho, glo[0], ginvh[0], nx) + 1):
        gx = _gap2(px, glo[0] + ix * hx, hx)
        for iy in range(
            _bin(py - rho, glo[1], ginvh[1], ny), _bin(py + rho, glo[1], ginvh[1], ny) + 1
        ):
            gxy = gx + _gap2(py, glo[1] + iy * hy, hy)
            for iz in range(
                _bin(pz - rho, glo[2], ginvh[2], nz), _bin(pz + rho, glo[2], ginvh[2], nz) + 1
            ):
                if gxy + _gap2(pz, glo[2] + iz * hz, hz) > r2:
                    continue
                b = (ix * ny + iy) * nz + iz
                for k in range(bstart[b], bstart[b + 1]):
                    t = belems[k]
                    if stamp[t] == mark:
                        continue
                    stamp[t] = mark
                    if triangle_dist2(px, py, pz, tp, tn, t)[0] <= r2:
                        if m == out.shape[0]:
                            return -1
                        out[m] = t
                        m += 1
    return m


def inward_normals(vertices, tets, neigh, tris, name="wall_facets"):
    """Unit normals of boundary triangles ``tris`` ``(T, 3)`` pointing into the mesh.

    Raises :class:`ParameterError` (naming ``name``) if a triangle is not a boundary face.
    """
    e, i = np.nonzero(neigh < 0)
    faces = np.sort(_face_of(tets[e], i), axis=1)
    opp = tets[e, i]
    key = np.concatenate([faces, np.sort(tris, axis=1)])
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))  # stable: faces before triangles
    ks = key[order]
    start = np.concatenate([[True], np.any(ks[1:] != ks[:-1], axis=1)])
    first = order[np.flatnonzero(start)][np.cumsum(start) - 1]  # first entry of each key group
    nf = faces.shape[0]
    match = np.full(tris.shape[0], -1, dtype=np.int64)
    is_tri = order >= nf
    match[order[is_tri] - nf] = np.where(first[is_tri] < nf, first[is_tri], -1)
    if np.any(match < 0):
        t = int(np.flatnonzero(match < 0)[0])
        raise ParameterError(
            name, f"triangle {t} with vertices {tris[t].tolist()}", "boundary faces of the mesh"
        )
    v = vertices[tris]
    nrm = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    side = np.einsum("ij,ij->i", nrm, vertices[opp[match]] - v[:, 0])
    nrm[side < 0] *= -1.0
    return nrm


def _face_of(tets, i):
    """Vertices of the face of each ``tets`` row opposite local vertex ``i`` (``(K, 3)``)."""
    keep = np.ones((tets.shape[0], 4), dtype=bool)
    keep[np.arange(tets.shape[0]), i] = False
    return tets[keep].reshape(-1, 3)


class WallIndex:
    """Nearest-wall queries over boundary triangles.

    Parameters
    ----------
    vertices : numpy.ndarray
        ``(Nv, 3)`` mesh vertices (m).
    tets, neigh : numpy.ndarray
        ``(E, 4)`` elements and their face neighbours (see :mod:`flowfem.locate`).
    tris : numpy.ndarray
        ``(T, 3)`` vertex indices of the wall triangles (boundary faces), ``T >= 1``.
    cell : float, optional
        Bin size (m); default twice the median longest triangle edge.
    """

    def __init__(self, vertices, tets, neigh, tris, cell=None):
        tris = np.asarray(tris, dtype=np.int64)
        self._build(vertices[tris], inward_normals(vertices, tets, neigh, tris), cell)

    @classmethod
    def from_triangles(cls, tp, normals, cell=None) -> WallIndex:
        """An index over explicit triangles ``tp`` ``(T, 3, 3)`` (m) with unit normals into
        the fluid ``(T, 3)``, e.g. a wall set and its periodic images."""
        out = cls.__new__(cls)
        out._build(np.asarray(tp, dtype=np.float64), np.asarray(normals, dtype=np.float64), cell)
        return out

    def _build(self, tp, normals, cell):
        self.normals = np.ascontiguousarray(normals)
        self.tp = np.ascontiguousarray(tp)
        lo, hi = self.tp.min(axis=1), self.tp.max(axis=1)
        edge = np.linalg.norm(self.tp - np.roll(self.tp, 1, axis=1), axis=2).max(axis=1)
        cell = 2.0 * float(np.median(edge)) if cell is None else float(cell)
        self.grid = build_bins(lo, hi, cell=cell, max_bins=max(8 * len(tp), 4096))
        self._stamp = np.full(len(tp), -1, dtype=np.int64)
        self._counter = np.zeros(1, dtype=np.int64)

    def query(self, points):
        """Distance (m), unit normal, triangle index and interior-of-face flag per point."""
        n = points.shape[0]
        d = np.empty(n)
        nrm = np.empty((n, 3))
        tri = np.empty(n, dtype=np.int64)
        face = np.empty(n, dtype=np.bool_)
        wall_kernel(
            points, self.tp, self.normals, *self.grid, self._stamp, self._counter, d, nrm, tri, face
        )
        return d, nrm, tri, face
