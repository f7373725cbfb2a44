"""The wall protocol (:mod:`tracker.wall_protocol`) for a FEM field's own wall triangles.

The record is :class:`flowfem.field.FemWalls`; :class:`flowfem.lattice_field.LatticeWalls`
(a periodic lattice) wraps each point into its unit cell and forwards to the same functions.
Distances are exact: the nearest wall triangle by the binned search of
:func:`flowfem.walls.wall_kernel`, signed by the face normal when the closest point is inside
a face, else by locating the point in the mesh. Two exact shortcuts keep a cell near no wall
at O(1) per step: the clearance voxels (:mod:`flowfem.clearance`), a lower bound on the
distance, and per-bead lists of nearby triangles (:func:`bead_wall`), valid while the bead
stays within their radius.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flowfem.clearance import clearance_bound
from flowfem.field import FemWalls
from flowfem.lattice_field import LatticeWalls, wrap_point
from flowfem.locate import locate_range
from flowfem.numba_units import unit
from flowfem.walls import triangle_dist2, wall_candidates, wall_kernel

from .wall_protocol import register_walls


@njit(cache=True, inline="always")
def _search(rec):
    """The arguments of flowfem.walls' searches after the query: triangles, bins, scratch."""
    return (
        rec.tp,
        rec.tn,
        rec.glo,
        rec.ginvh,
        rec.gdims,
        rec.bstart,
        rec.belems,
        rec.stamp,
        rec.counter,
    )


@unit
def fem_wall_point(rec, ib, x, y, z, reach, pts, d, n, tri, face, e):
    """Signed distance to the nearest FEM wall triangle and the normal into the fluid.

    The sign comes from the closest point's face normal when it lies inside a triangle, else
    from locating the point in the mesh (walking from the cell's last element, ``ib[0]``). A
    point outside the mesh but farther than ``reach`` from every wall has left through a port
    (inlet/outlet), not into a wall: it counts as clear of the walls. ``pts .. e``: buffers."""
    tp, tn = rec.tp, rec.tn
    pts[0, 0], pts[0, 1], pts[0, 2] = x, y, z
    wall_kernel(pts, *_search(rec), d, n, tri, face)
    if face[0]:
        t = tri[0]
        dd = (
            (x - tp[t, 0, 0]) * tn[t, 0]
            + (y - tp[t, 0, 1]) * tn[t, 1]
            + (z - tp[t, 0, 2]) * tn[t, 2]
        )
        return dd, n[0, 0], n[0, 1], n[0, 2]
    # not literals: the same compiled kernel as FlowField's location
    code = locate_range(pts, ib[0:1], np.bool_(True), np.int64(0), np.int64(1), rec.loc, e, ib[1:4])
    if (code == 0 and e[0] >= 0) or d[0] > reach:
        return d[0], n[0, 0], n[0, 1], n[0, 2]
    return -d[0], -n[0, 0], -n[0, 1], -n[0, 2]


@njit(cache=True, inline="always")
def fem_wall_at(rec, ib, ws, x, y, z, reach):
    """Protocol ``wall_at``: :func:`fem_wall_point` with the workspace's query buffers."""
    return fem_wall_point(rec, ib, x, y, z, reach, ws.qp, ws.qd, ws.qn, ws.qt, ws.qf, ws.qe)


@njit(cache=True, inline="always")
def _list_point(rec, ws, k, x, y, z):
    """Distance and normal from bead ``k``'s neighbour list, with ``valid`` False when the
    list does not apply (see :func:`fem_bead_wall`)."""
    cand, ncand, cref, cskin = ws.cand, ws.ncand, ws.cref, ws.cskin
    tp, tn = rec.tp, rec.tn
    nc = ncand[k]
    if (
        nc > 0
        and (x - cref[k, 0]) ** 2 + (y - cref[k, 1]) ** 2 + (z - cref[k, 2]) ** 2 < cskin[k] ** 2
    ):
        best = np.inf
        bt = -1
        bface = False
        bqx = bqy = bqz = 0.0
        for j in range(nc):
            t = cand[k, j]
            d2, qx, qy, qz, face = triangle_dist2(x, y, z, tp, tn, t)
            if d2 < best:
                best, bt, bface = d2, t, face
                bqx, bqy, bqz = qx, qy, qz
        d = np.sqrt(best)
        if bface or d == 0.0:
            return d, tn[bt, 0], tn[bt, 1], tn[bt, 2], True
        return d, (x - bqx) / d, (y - bqy) / d, (z - bqz) / d, True
    return 0.0, 0.0, 0.0, 0.0, False


@njit(cache=True, inline="always")
def fem_bead_wall(rec, ib, ws, k, x, y, z, r_b):
    """Protocol ``bead_wall``: :func:`fem_wall_point` for bead ``k``, exact, through a
    neighbour list where valid. A bead that the clearance voxels already prove clear gets
    that lower bound (and no normal) instead.

    A full search at ``p0`` that finds the bead in the fluid at distance ``d0 < 2 r_b`` lists
    the triangles within ``d0 + 2 s`` (``s = min(r_b, d0) / 2``). While the bead stays within
    ``s`` of ``p0`` its nearest triangle is in that list (the old nearest is within
    ``d0 + s``, every unlisted one farther than ``d0 + s``) and it is still in the fluid
    (distance ``>= d0 - s > 0``), so the few listed triangles give the exact answer."""
    lbv = clearance_bound(rec.vox, rec.vlo, rec.vinvh, x, y, z)
    if lbv > r_b:  # the voxel bound alone shows the bead clear (no normal needed)
        return lbv, 0.0, 0.0, 0.0
    d, n0, n1, n2, valid = _list_point(rec, ws, k, x, y, z)
    if valid:
        return d, n0, n1, n2
    d, n0, n1, n2 = fem_wall_point(rec, ib, x, y, z, r_b, ws.qp, ws.qd, ws.qn, ws.qt, ws.qf, ws.qe)
    ws.ncand[k] = -1
    if 0.0 < d < 4.0 * r_b:  # near contact: worth a list
        s = 0.5 * min(r_b, d)
        m = wall_candidates(x, y, z, d + 2.0 * s, *_search(rec), ws.cand[k])
        ws.ncand[k] = m
        ws.cref[k, 0], ws.cref[k, 1], ws.cref[k, 2] = x, y, z
        ws.cskin[k] = s
    return d, n0, n1, n2


@njit(cache=True, inline="always")
def fem_quick_gap(rec, ws, k, x, y, z, r_b):
    """Protocol ``quick_gap``: the clearance voxels' bound, else the bead's neighbour list."""
    d = clearance_bound(rec.vox, rec.vlo, rec.vinvh, x, y, z)
    if d <= r_b:
        d, _, _, _, valid = _list_point(rec, ws, k, x, y, z)
        return d, valid
    return d, True


register_walls(FemWalls, fem_wall_at, fem_bead_wall, fem_quick_gap)


@njit(cache=True, inline="always")
def lattice_wall_at(rec, ib, ws, x, y, z, reach):
    """Protocol ``wall_at`` for :class:`flowfem.lattice_field.LatticeWalls`: the point wrapped
    into the cell, against the cell's walls and their images (normals are unchanged by the
    translation)."""
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, x, y)
    return fem_wall_at(rec.walls, ib, ws, xw, yw, z, reach)


@njit(cache=True, inline="always")
def lattice_bead_wall(rec, ib, ws, k, x, y, z, r_b):
    """Protocol ``bead_wall`` for a lattice: each bead wrapped on its own (its neighbour list
    is kept in wrapped coordinates and is rebuilt when the bead's wrap changes)."""
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, x, y)
    return fem_bead_wall(rec.walls, ib, ws, k, xw, yw, z, r_b)


@njit(cache=True, inline="always")
def lattice_quick_gap(rec, ws, k, x, y, z, r_b):
    """Protocol ``quick_gap`` for a lattice, on the wrapped point."""
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, x, y)
    return fem_quick_gap(rec.walls, ws, k, xw, yw, z, r_b)


register_walls(LatticeWalls, lattice_wall_at, lattice_bead_wall, lattice_quick_gap)
