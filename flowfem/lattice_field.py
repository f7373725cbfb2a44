"""The flow of an infinite post lattice, evaluated anywhere from one periodic cell.

:class:`LatticeField` wraps the :class:`~flowfem.field.FlowField` of one unit cell
(:class:`flowfem.lattice.LatticeCell`, solved with periodic faces) and answers for every
point of the unfolded plane at the cost of that one mesh:

* **values**: a point ``p`` maps into the cell, ``w = p - n1 a1 - n2 a2``
  (:meth:`~flowfem.lattice.LatticeCell.wrap`); the field is periodic, so ``u(p) = u(w)`` and
  ``grad u(p) = grad u(w)`` (a translation changes neither).
* **walls**: the walls near a point of the cell are the cell's own post, floor and ceiling
  and the posts of the neighbouring cells. The wall triangles of the cell and of its eight
  neighbours (the cell's triangles translated by ``i a1 + j a2``, ``|i|, |j| <= 1``) form one
  wall set, searched exactly by :mod:`flowfem.walls`. It holds the nearest wall of every
  point of the cell: the floor or ceiling is never farther than ``height / 2``, and every wall
  within that distance of the cell belongs to the cell or to a neighbour as long as
  ``height / 2`` is below the cell's smaller width (checked). The sign of the distance comes
  from locating the wrapped point in the cell's mesh, as for a plain field.
* **tracking**: the compiled flow and wall records (:meth:`kernel`, :meth:`wall_kernel`)
  wrap each point the same way inside the tracker, so cells carry unfolded positions:
  ``x / lambda_r`` counts rows and ``y`` is the lateral displacement. With ``rows`` given, a
  cell that passes ``x = (rows - 1/2) lambda_r`` leaves through the port ``"outlet"``.

The pressure returned is the periodic part ``p'``; the total pressure is ``p' - f . x`` with
``f`` the mean driving force per volume (``metadata["lattice"]["forcing"]``, Pa/m).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .errors import ParameterError, check_int, check_points
from .field import FemKernel, FemWalls, FlowField
from .lattice import LatticeCell
from .walls import WallIndex

BIG = 1e30
"""Stand-in for infinity in the JSON port boxes (m)."""


class LatticeKernel(NamedTuple):
    """Flow record of a :class:`LatticeField` (:mod:`tracker.flow_protocol`): the cell's
    :class:`~flowfem.field.FemKernel`, the lattice vectors ``a1 = (a1x, a1y)``,
    ``a2 = (0, a2y)`` (m) and ``x_stop`` (m): beyond it a point counts as outside (the
    tracked rows end)."""

    cell: FemKernel
    a1x: float
    a1y: float
    a2y: float
    x_stop: float


class LatticeWalls(NamedTuple):
    """Wall record of a :class:`LatticeField` (:mod:`tracker.wall_protocol`): the cell's wall
    triangles with their images in the eight neighbouring cells, as a
    :class:`~flowfem.field.FemWalls`, and the lattice vectors as in :class:`LatticeKernel`."""

    walls: FemWalls
    a1x: float
    a1y: float
    a2y: float


@njit(cache=True, inline="always")
def wrap_point(a1x, a1y, a2y, x, y):
    """``(x, y)`` mapped into the cell centred on the origin (see :mod:`flowfem.lattice`)."""
    s1 = x / a1x
    n1 = np.floor(s1 + 0.5)
    n2 = np.floor((y - s1 * a1y) / a2y + 0.5)
    return x - n1 * a1x, y - n1 * a1y - n2 * a2y


class LatticeField:
    """The flow of an infinite post lattice from the solved field of one unit cell.

    Parameters
    ----------
    cell_field : FlowField
        The periodic solution on the cell (its walls: post, floor, ceiling; no ports), e.g.
        ``LatticeSolution.field()`` of :mod:`flowfem.periodic_stokes`.
    cell : LatticeCell
        The cell the field was solved on.
    rows : int, optional
        Rows to track: a point beyond ``x = (rows - 1/2) row_period`` is outside, reached
        through the port ``"outlet"``; default none (unbounded).
    """

    def __init__(self, cell_field: FlowField, cell: LatticeCell, *, rows: int | None = None):
        if not isinstance(cell_field, FlowField):
            raise ParameterError("cell_field", type(cell_field).__name__, "a FlowField")
        if not isinstance(cell, LatticeCell):
            raise ParameterError("cell", type(cell).__name__, "a flowfem.lattice.LatticeCell")
        if not cell_field.has_walls:
            raise ParameterError(
                "cell_field", "a field without walls", "a cell with wall triangles"
            )
        narrow = cell.narrow_width
        if cell.height / 2 >= narrow:
            raise ParameterError(
                "cell.height",
                cell.height,
                f"< {2 * narrow:.4g} m, twice the cell's smaller width (the wall images "
                "searched are those of the eight neighbouring cells)",
            )
        self.cell = cell
        self.cell_field = cell_field
        self.rows = None if rows is None else check_int("rows", rows, 1)
        self._x_stop = np.inf if rows is None else (self.rows - 0.5) * cell.row_period
        self._images = _image_walls(cell_field, cell)
        self._clearance = None

    def tracked(self, rows: int) -> LatticeField:
        """The same lattice, tracked for ``rows`` rows (shares the cell field)."""
        out = LatticeField.__new__(LatticeField)
        out.__dict__.update(self.__dict__)
        out.rows = check_int("rows", rows, 1)
        out._x_stop = (out.rows - 0.5) * self.cell.row_period
        return out

    # ------------------------------------------------------------------ evaluation
    def wrap(self, points):
        """``(wrapped (N, 3), offsets (N, 2))``: see :meth:`LatticeCell.wrap`."""
        return self.cell.wrap(check_points("points", points))

    def _in_cell(self, points, evaluate):
        """``evaluate`` of the cell field at the wrapped points; NaN beyond the rows."""
        p = check_points("points", points)
        out = evaluate(self.cell.wrap(p)[0])
        beyond = p[:, 0] > self._x_stop
        if np.any(beyond):
            out[beyond] = np.nan
        return out

    def velocity(self, points):
        """Velocity (m/s) ``(N, 3)``; NaN in a post or beyond the tracked rows."""
        return self._in_cell(points, self.cell_field.velocity)

    def gradient(self, points):
        """Velocity gradient ``grad[n, i, j] = du_i/dx_j`` (1/s) ``(N, 3, 3)``; NaN outside."""
        return self._in_cell(points, self.cell_field.gradient)

    def pressure(self, points):
        """The periodic part of the pressure (Pa) ``(N,)`` (see the module docstring)."""
        return self._in_cell(points, self.cell_field.pressure)

    def contains(self, points):
        """Whether each point is in the fluid (and within the tracked rows)."""
        p = check_points("points", points)
        return self.cell_field.contains(self.cell.wrap(p)[0]) & (p[:, 0] <= self._x_stop)

    def wall_distance(self, points, signed=False):
        """Distance (m) to the nearest wall of the lattice, unit normal into the fluid and
        wall group, as :meth:`FlowField.wall_distance` (images of the post included)."""
        w, _ = self.wrap(points)
        d, nrm, tri, face = self._images.index.query(np.ascontiguousarray(w))
        if signed:
            outside = ~self.cell_field.contains(w)
            d[outside] *= -1.0
            nrm[outside & ~face] *= -1.0
        return d, nrm, self._images.groups[tri]

    # ------------------------------------------------------------------ lattice results
    def rows_crossed(self, points) -> np.ndarray:
        """Row index ``n1`` of the cell each point lies in (0: the cell of the first post)."""
        return self.wrap(points)[1][:, 0]

    def bump_fraction(self, start, end) -> np.ndarray:
        """Lateral displacement per row in units of the bump ``eps lambda``, between the
        points ``start`` and ``end`` (N, 3): 1 for a bumping cell, 0 for one that zigzags with
        the mean flow along x. NaN where no row was crossed."""
        s, e = check_points("start", start), check_points("end", end)
        rows = (e[:, 0] - s[:, 0]) / self.cell.row_period
        bump = self.cell.row_shift * self.cell.lateral_period
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.abs(rows) > 0, (e[:, 1] - s[:, 1]) / (rows * bump), np.nan)

    # ------------------------------------------------------------------ compiled records
    def kernel(self) -> LatticeKernel:
        """The record of the tracker's compiled flow protocol (:mod:`tracker.flow_protocol`)."""
        a1, a2 = self.cell.a1, self.cell.a2
        return LatticeKernel(
            self.cell_field.kernel(), float(a1[0]), float(a1[1]), float(a2[1]), self._x_stop
        )

    @property
    def has_walls(self) -> bool:
        return True

    @property
    def wall_kernel_args(self):
        """As :attr:`FlowField.wall_kernel_args`, for the cell's walls with their images."""
        ix = self._images.index
        return (ix.tp, ix.normals, *ix.grid, ix._stamp, ix._counter)

    def wall_kernel(self, voxels: bool = True) -> LatticeWalls:
        """The record of the tracker's compiled wall protocol (:mod:`tracker.wall_protocol`);
        ``voxels`` as for :meth:`FlowField.wall_kernel` (the cell's voxels built on first
        use)."""
        from .clearance import clearance_grid, no_clearance

        if self._clearance is None and voxels:
            self._clearance = clearance_grid(self)
        vox = no_clearance() if self._clearance is None else self._clearance
        walls = FemWalls(*self.wall_kernel_args, *vox, self.cell_field.kernel_args)
        a1, a2 = self.cell.a1, self.cell.a2
        return LatticeWalls(walls, float(a1[0]), float(a1[1]), float(a2[1]))

    # ------------------------------------------------------------------ description
    @property
    def bounds(self):
        """``(lo, hi)`` of the unit cell (m): the region the clearance voxels cover."""
        c = self.cell.corners()
        lo = np.array([c[:, 0].min(), c[:, 1].min(), 0.0])
        hi = np.array([c[:, 0].max(), c[:, 1].max(), self.cell.height])
        return lo, hi

    @property
    def wall_names(self):
        return self.cell_field.wall_names

    @property
    def n_nodes(self):
        """P2 nodes of the cell's mesh."""
        return self.cell_field.n_nodes

    def arrays(self):
        """The cell field's arrays (:meth:`FlowField.arrays`)."""
        return self.cell_field.arrays()

    def to_vtu(self, path, *, metadata=None, wall_distance=True):
        """The unit cell as a ``.vtu`` (ParaView), as :meth:`FlowField.to_vtu`; the wall
        distance is the lattice's (the neighbours' posts included)."""
        from .fieldio import write_vtu

        write_vtu(self, path, metadata=metadata, wall_distance=wall_distance)

    @property
    def metadata(self):
        """The cell field's metadata, with the port ``"outlet"`` when ``rows`` is set."""
        meta = self.cell_field.metadata
        ports = {}
        if np.isfinite(self._x_stop):
            ports["outlet"] = {"lo": [self._x_stop, -BIG, -BIG], "hi": [BIG, BIG, BIG]}
        meta["ports"] = ports
        meta["rows"] = self.rows
        return meta

    def __repr__(self):
        c = self.cell
        return (
            f"LatticeField(lambda_r {c.row_period:.4g} m, lambda {c.lateral_period:.4g} m, "
            f"eps {c.row_shift:.4g}, height {c.height:.4g} m, rows {self.rows}, "
            f"cell {self.cell_field.n_elements} tets)"
        )


class _Images(NamedTuple):
    index: WallIndex
    groups: np.ndarray


def _image_walls(field: FlowField, cell: LatticeCell) -> _Images:
    """The cell's wall triangles and their images in the 8 neighbouring cells."""
    tp, nrm = field.wall_kernel_args[:2]
    groups = field.arrays()["wall_groups"]
    shifts = [i * cell.a1 + j * cell.a2 for i in (-1, 0, 1) for j in (-1, 0, 1)]
    tps, nrms = [], []
    for s in shifts:
        t = tp.copy()
        t[:, :, 0] += s[0]
        t[:, :, 1] += s[1]
        tps.append(t)
        nrms.append(nrm)
    index = WallIndex.from_triangles(np.concatenate(tps), np.concatenate(nrms))
    return _Images(index, np.tile(np.asarray(groups), len(shifts)))


def lattice_field(solution, *, rows: int | None = None) -> LatticeField:
    """The :class:`LatticeField` of a :class:`flowfem.periodic_stokes.LatticeSolution`."""
    return LatticeField(solution.field(), solution.cell, rows=rows)


def from_cell_field(field: FlowField, *, rows: int | None = None) -> LatticeField:
    """The :class:`LatticeField` of a saved cell field (its ``metadata["lattice"]``, written
    by :meth:`flowfem.periodic_stokes.LatticeSolution.field`, describes the cell)."""
    from .lattice import cell_from_dict

    spec = field.metadata.get("lattice")
    if not isinstance(spec, dict):
        raise ParameterError("field", "no metadata['lattice']", "the field of a lattice cell")
    return LatticeField(field, cell_from_dict(spec), rows=rows)
