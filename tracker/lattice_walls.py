"""A DLD lattice's walls as designed: the post's closed form, floor and ceiling (no mesh).

A :class:`flowfem.lattice_field.LatticeField`'s own walls (``walls="field"``) are the wall
triangles of its cell's mesh and their images: exact for the mesh, searched through a
triangle index. Where the cell's post is a circle or an ellipse, ``walls="design"`` gives the
tracker the designed post instead: :class:`LatticeDesignWalls`, eleven closed-form
primitives of :mod:`tracker.walls` (the cell's post and its images in the eight neighbouring
cells, the floor ``z = 0`` and the ceiling ``z = height``), reached by wrapping the query
point into the cell (:func:`flowfem.lattice_field.wrap_point`; gaps, normals and contact
offsets do not change under a lattice translation).

Why the eight neighbours suffice: the post lies inside its own cell
(:class:`flowfem.lattice.LatticeCell` checks it), and a cell outside the 3 x 3 block about the
query's cell is at least the cell's narrower width ``w`` away from every point of it. So
every post within ``w`` of the query point is listed; the floor or ceiling is never farther
than ``height / 2 < w`` (checked by the field), which makes ``wall_at`` exact, and the
spheroid's rows are complete while ``b_max + reach < w`` (:func:`check_reach`, which
:func:`tracker.simulate` applies to every record of this class, however it was given).

What changes against the mesh's walls: the flow's no-slip surface is the mesh's, whose post
facets are chords of the designed outline, inside it by at most the sagitta ``h^2 / (8 R)``
(0.011 um for ``h = 0.6`` um and ``R = 4`` um). The design walls keep cells out of that sliver;
everything else (the flow, the floor and ceiling) is the same. Cost: a query is a handful of
closed forms where the triangles' is a search (``benchmarks/bench_lattice.py walls``).

The protocol functions are those of :class:`tracker.walls.AnalyticWalls` on the wrapped
point; the spheroid rows are registered in :mod:`tracker.spheroid_walls`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from flowfem.errors import ParameterError
from flowfem.geometry.shapes import Circle, Ellipse
from flowfem.lattice import LatticeCell
from flowfem.lattice_field import wrap_point

from .wall_protocol import register_walls
from .walls import CircularPost, EllipticalPost, PlaneWall, Walls, wall_point


class LatticeDesignWalls(NamedTuple):
    """Wall record (:mod:`tracker.wall_protocol`) of a lattice's designed walls: ``kinds``
    and ``params`` as :class:`tracker.walls.AnalyticWalls` (nine posts, floor, ceiling), the
    lattice vectors ``a1 = (a1x, a1y)``, ``a2 = (0, a2y)`` and the cell's narrower width
    ``narrow`` (m; the listed posts are complete within it, :func:`check_reach`)."""

    kinds: np.ndarray
    params: np.ndarray
    a1x: float
    a1y: float
    a2y: float
    narrow: float


def _cell_of(flow) -> LatticeCell:
    cell = getattr(flow, "cell", None)
    if not isinstance(cell, LatticeCell):
        raise ParameterError(
            "walls",
            "'design'",
            f"'field' for a {type(flow).__name__} ('design' needs a LatticeField: the walls of "
            "a lattice cell's designed post)",
        )
    return cell


def design_wall_set(cell: LatticeCell) -> Walls:
    """The :class:`tracker.walls.Walls` of the cell: its post and the post's images in the
    eight neighbouring cells, the floor and the ceiling (in the cell's wrapped frame)."""
    post = cell.post
    if not isinstance(post, (Circle, Ellipse)):
        raise ParameterError(
            "walls",
            "'design'",
            f"'field' for a lattice of {type(post).__name__} posts ('design' has closed forms "
            "for Circle and Ellipse posts only)",
        )
    walls = []
    for i in (-1, 0, 1):
        for j in (-1, 0, 1):
            sx, sy = i * cell.a1 + j * cell.a2
            c = (post.cx + sx, post.cy + sy)
            if isinstance(post, Circle):
                walls.append(CircularPost(c, post.r, name="post"))
            else:
                walls.append(EllipticalPost(c, post.rx, post.ry, post.angle, name="post"))
    walls.append(PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), name="floor"))
    walls.append(PlaneWall((0.0, 0.0, cell.height), (0.0, 0.0, -1.0), name="ceiling"))
    return Walls(*walls)


class DesignWalls:
    """The designed walls of a lattice field as a wall set (``walls="design"`` of
    :func:`tracker.simulate`; also for :func:`tracker.shape_projection.spheroid_gaps`).

    Parameters
    ----------
    flow : flowfem.lattice_field.LatticeField
        A lattice field whose cell's post is a :class:`~flowfem.geometry.shapes.Circle` or an
        :class:`~flowfem.geometry.shapes.Ellipse` (others are refused, naming ``walls``).
    """

    def __init__(self, flow):
        self.cell = _cell_of(flow)
        self._set = design_wall_set(self.cell)

    def kernel(self) -> LatticeDesignWalls:
        """The wall record of :mod:`tracker.wall_protocol`."""
        rec = self._set.kernel()
        a1, a2 = self.cell.a1, self.cell.a2
        return LatticeDesignWalls(
            rec.kinds, rec.params, float(a1[0]), float(a1[1]), float(a2[1]),
            self.cell.narrow_width,
        )  # fmt: skip

    def wall_distance(self, points, signed=False):
        """Distance (m), unit normal into the fluid and wall index (:attr:`wall_names`) of
        points of the unfolded plane, as :meth:`tracker.walls.Walls.wall_distance`."""
        w, _ = self.cell.wrap(np.asarray(points, float))
        return self._set.wall_distance(w, signed=signed)

    @property
    def wall_names(self) -> tuple[str, ...]:
        return self._set.wall_names

    def __repr__(self):
        return f"DesignWalls({type(self.cell.post).__name__} post, {len(self.wall_names)} walls)"


def check_reach(rec, b_max: float, reach: float) -> None:
    """Refuse a cell whose contact rows could need a post beyond the eight neighbours listed
    in ``rec`` (a :class:`LatticeDesignWalls`; any other wall record passes)."""
    if not isinstance(rec, LatticeDesignWalls):
        return
    w = rec.narrow
    if b_max + reach >= w:
        raise ParameterError(
            "walls",
            "'design'",
            f"'field' for a cell of half-length {b_max:.4g} m: 'design' lists the posts of the "
            f"eight neighbouring cells, complete while b_max + reach < {w:.4g} m",
        )


@njit(cache=True, inline="always")
def _at(rec, x, y, z):
    xw, yw = wrap_point(rec.a1x, rec.a1y, rec.a2y, x, y)
    d, n0, n1, n2, _ = wall_point(rec.kinds, rec.params, xw, yw, z)
    return d, n0, n1, n2


@njit(cache=True, inline="always")
def _design_wall_at(rec, ib, ws, x, y, z, reach):
    return _at(rec, x, y, z)


@njit(cache=True, inline="always")
def _design_bead_wall(rec, ib, ws, k, x, y, z, r_b):
    return _at(rec, x, y, z)


@njit(cache=True, inline="always")
def _design_quick_gap(rec, ws, k, x, y, z, r_b):
    d, _, _, _ = _at(rec, x, y, z)
    return d, True


register_walls(LatticeDesignWalls, _design_wall_at, _design_bead_wall, _design_quick_gap)
