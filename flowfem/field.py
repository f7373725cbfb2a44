"""A solved Stokes flow as a field that can be evaluated anywhere: :class:`FlowField`.

The velocity is a vector P2 field and the pressure a P1 field on a tetrahedral mesh (SI units:
m, m/s, Pa). Point location is exact (see :mod:`flowfem.locate`), values and gradients are
exact for the P2 field (see :mod:`flowfem.p2eval`), and points outside the mesh give element
``-1`` and NaN values: nothing is extrapolated.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import fieldio
from .errors import ParameterError, check_points
from .locate import Locator, raise_status
from .p2eval import locate_eval_kernel, p1_kernel
from .walls import WallIndex


class FemKernel(NamedTuple):
    """Compiled view of a :class:`FlowField` (read-only by convention): ``loc``, the
    arguments of :func:`flowfem.p2eval.locate_eval_kernel` after the points."""

    loc: tuple


class FemWalls(NamedTuple):
    """Compiled view of a :class:`FlowField`'s wall triangles (read-only by convention).

    ``tp`` (T, 3, 3) triangle vertices, ``tn`` (T, 3) unit normals into the fluid, the bins
    ``glo, ginvh, gdims, bstart, belems`` and the search scratch ``stamp, counter`` of
    :func:`flowfem.walls.wall_kernel`; ``vox, vlo, vinvh`` the clearance voxels of
    :func:`flowfem.clearance.clearance_grid`; ``loc`` as in :class:`FemKernel` (a point that
    is not beside a face is signed by locating it in the mesh)."""

    tp: np.ndarray
    tn: np.ndarray
    glo: np.ndarray
    ginvh: np.ndarray
    gdims: np.ndarray
    bstart: np.ndarray
    belems: np.ndarray
    stamp: np.ndarray
    counter: np.ndarray
    vox: np.ndarray
    vlo: np.ndarray
    vinvh: np.ndarray
    loc: tuple


class FlowField:
    """Velocity (P2) and pressure (P1) on a tetrahedral mesh, with wall queries.

    Parameters
    ----------
    vertices : array_like
        ``(Nv, 3)`` vertex coordinates (m).
    tets : array_like
        ``(E, 4)`` vertex indices of each (affine) tetrahedron.
    elem_nodes : array_like
        ``(E, 10)`` P2 node indices of each element: its 4 vertices, then the midpoints of
        the edges (0,1), (1,2), (0,2), (0,3), (1,3), (2,3) (local vertex numbers).
    node_velocity : array_like
        ``(Nn, 3)`` velocity at the P2 nodes (m/s).
    vertex_pressure : array_like
        ``(Nv,)`` pressure at the vertices (Pa).
    wall_facets : array_like, optional
        ``(T, 3)`` vertex indices of the wall triangles (boundary faces).
    wall_groups : array_like, optional
        ``(T,)`` index into ``wall_names`` of each wall triangle.
    wall_names : sequence of str
        Names of the wall groups.
    metadata : dict, optional
        JSON-serialisable information kept with the field; provenance (package version, git
        commit, creation time) is added under ``"provenance"`` unless present.
    """

    def __init__(
        self,
        vertices,
        tets,
        elem_nodes,
        node_velocity,
        vertex_pressure,
        *,
        wall_facets=None,
        wall_groups=None,
        wall_names=(),
        metadata=None,
    ):
        a = fieldio.validate_arrays(
            vertices,
            tets,
            elem_nodes,
            node_velocity,
            vertex_pressure,
            wall_facets,
            wall_groups,
            wall_names,
        )
        self._vertices, self._tets, self._enodes = a["vertices"], a["tets"], a["elem_nodes"]
        self._uvals, self._pvals = a["node_velocity"], a["vertex_pressure"]
        self._wall_tris, self._wall_groups = a["wall_facets"], a["wall_groups"]
        self._wall_names = a["wall_names"]
        self._metadata = fieldio.with_provenance(metadata)
        # per-element record (E, 14, 3): affine data, then the velocity at the 10 local nodes
        self._loc = Locator(self._vertices, self._tets, payload=self._uvals[self._enodes])
        self._args = self._loc.args
        self._walls = None
        if len(self._wall_tris):
            self._walls = WallIndex(self._vertices, self._tets, self._loc.neigh, self._wall_tris)
        self._noguess = np.zeros(0, dtype=np.int64)
        self._nou = np.zeros((0, 3))
        self._nog = np.zeros((0, 3, 3))

    @classmethod
    def from_skfem(cls, mesh, velocity, pressure, *, ports=("inlet", "outlet"), metadata=None):
        """Build from a scikit-fem solution.

        Parameters
        ----------
        mesh : skfem.MeshTet
            Affine tetrahedral mesh in metres; ``mesh.boundaries`` maps names to facet indices.
        velocity : array_like
            ``(3, Nn)``: component ``c`` at the DOFs of ``skfem.Basis(mesh, ElementTetP2())``
            (m/s).
        pressure : array_like
            ``(Nv,)`` P1 pressure at the mesh vertices (Pa).
        ports : sequence of str
            Boundary names that are not walls; every other boundary is a wall. Their bounding
            boxes go into ``metadata["ports"]`` (``{name: {"lo", "hi"}}``, m), which lets the
            tracker say through which port a cell left.
        metadata : dict, optional
            See :class:`FlowField`.
        """
        arrays = fieldio.arrays_from_skfem(mesh, velocity, pressure, ports)
        if metadata is None or isinstance(metadata, dict):  # else the constructor refuses it
            metadata = {"ports": fieldio.port_boxes(mesh, ports), **(metadata or {})}
        return cls(**arrays, metadata=metadata)

    @property
    def wall_kernel_args(self):
        """Arguments of :func:`flowfem.walls.wall_kernel` after ``points`` (triangles, normals,
        bins, scratch), or None without walls; for compiled consumers."""
        if self._walls is None:
            return None
        w = self._walls
        return (w.tp, w.normals, *w.grid, w._stamp, w._counter)

    @property
    def wall_clearance_args(self):
        """``(distances, lo, inv_spacing)`` of :func:`flowfem.clearance.clearance_grid`, built
        on first use (one wall query per voxel) and kept; None without walls."""
        if self._walls is None:
            return None
        if getattr(self, "_clearance", None) is None:
            from .clearance import clearance_grid

            self._clearance = clearance_grid(self)
        return self._clearance

    def save_clearance(self, path) -> Path:
        """Write the clearance voxels (:attr:`wall_clearance_args`, built here if needed) to
        ``path`` (``.npz``, atomically): a later process reads them with
        :meth:`load_clearance` instead of one wall query per voxel (about 1e6 queries: ~50 s
        for a 6e5-DOF sieve field, ~160 s at 3.6e6 DOFs)."""
        from .provenance import atomic_savez

        dist, lo, inv_h = self.wall_clearance_args
        return atomic_savez(path, dist=dist, lo=lo, inv_spacing=inv_h)

    def load_clearance(self, path) -> bool:
        """Use the clearance voxels :meth:`save_clearance` wrote for this field, if ``path``
        exists; True when loaded. The arrays are the ones built, bit for bit."""
        if self._walls is None or not Path(path).exists():
            return False
        with np.load(path) as d:
            self._clearance = (d["dist"], d["lo"], d["inv_spacing"])
        return True

    def kernel(self) -> FemKernel:
        """The record of the tracker's compiled flow protocol (:mod:`tracker.flow_protocol`)."""
        return FemKernel(self._args)

    @property
    def has_walls(self) -> bool:
        """True if the field knows its wall triangles (``wall_distance`` works)."""
        return self._walls is not None

    def wall_kernel(self, voxels: bool = True) -> FemWalls | None:
        """The record of the tracker's compiled wall protocol (:mod:`tracker.wall_protocol`),
        or None without wall triangles. With ``voxels`` it carries the clearance voxels,
        built on first use (one wall query per voxel); without, the voxels built or loaded
        so far, else :func:`flowfem.clearance.no_clearance` (only the bead rule reads them)."""
        args = self.wall_kernel_args
        if args is None:
            return None
        if voxels or getattr(self, "_clearance", None) is not None:
            return FemWalls(*args, *self.wall_clearance_args, self._args)
        from .clearance import no_clearance

        return FemWalls(*args, *no_clearance(), self._args)

    @property
    def kernel_args(self):
        """Arguments of :func:`flowfem.p2eval.locate_eval_kernel` (``loc``), for compiled
        consumers such as the tracker: read-only by convention."""
        return self._args

    # ------------------------------------------------------------------ input handling
    def _points(self, points):
        # Fast path for the tracker's calls: one float64 point or a C-contiguous (N, 3) array.
        if type(points) is np.ndarray and points.dtype == np.float64 and points.flags.c_contiguous:
            if points.shape == (3,):
                return points.reshape(1, 3)
            if points.ndim == 2 and points.shape[1] == 3:
                return points
        return np.ascontiguousarray(check_points("points", points))

    def _guess(self, guess, n, name):
        if guess is None:
            return self._noguess, False
        if n == 1 and type(guess) is int:
            return np.array((guess,), dtype=np.int64), True
        g = np.asarray(guess)
        if g.ndim == 0:
            g = g.reshape(1)
        if g.shape != (n,) or g.dtype.kind not in "iu":
            raise ParameterError(
                name,
                f"array of shape {g.shape} and dtype {g.dtype}",
                f"integer element indices of shape ({n},)",
            )
        return np.ascontiguousarray(g, dtype=np.int64), True

    def _run(self, points, guess, name, want_u, want_grad):
        pts = self._points(points)
        n = pts.shape[0]
        g, use = self._guess(guess, n, name)
        e = np.empty(n, dtype=np.int64)
        u = np.empty((n, 3)) if want_u else self._nou
        gr = np.empty((n, 3, 3)) if want_grad else self._nog
        code = locate_eval_kernel(
            pts, g, use, self._args, want_u, want_grad, e, u, gr, self._loc.stats
        )
        if code:
            raise_status(code, pts, g, self.n_elements, name)
        return pts, u, gr, e

    # ------------------------------------------------------------------ evaluation
    def locate(self, points, guess=None):
        """Element containing each point, ``-1`` outside (``(N,)`` int64).

        ``guess`` (``(N,)`` int, ``-1`` for none), e.g. the elements of the previous step,
        starts a short walk through face neighbours; the exact bin search is the fallback.
        """
        return self._run(points, guess, "guess", False, False)[3]

    def contains(self, points):
        """Whether each point lies in the mesh (``(N,)`` bool)."""
        return self.locate(points) >= 0

    def velocity(self, points, elements=None):
        """Velocity (m/s) ``(N, 3)``; NaN outside the mesh.

        ``elements`` (e.g. from :meth:`locate`) are verified and used as walk starts, so a
        wrong element never extrapolates.
        """
        return self._run(points, elements, "elements", True, False)[1]

    def gradient(self, points, elements=None):
        """Velocity gradient ``grad[n, i, j] = du_i/dx_j`` (1/s), ``(N, 3, 3)``; NaN outside."""
        return self._run(points, elements, "elements", False, True)[2]

    def evaluate(self, points, guess=None):
        """Velocity, gradient and elements with one lookup: ``(u (N,3), grad (N,3,3), e (N,))``."""
        _, u, gr, e = self._run(points, guess, "guess", True, True)
        return u, gr, e

    def pressure(self, points, elements=None):
        """P1 pressure (Pa) ``(N,)``; NaN outside the mesh."""
        pts, _, _, e = self._run(points, elements, "elements", False, False)
        out = np.empty(pts.shape[0])
        p1_kernel(pts, e, self._loc.aff, self._tets, self._pvals, out)
        return out

    def wall_distance(self, points, signed=False):
        """Distance to the nearest wall triangle, wall normal and wall group.

        Parameters
        ----------
        points : array_like
            ``(N, 3)`` points (m).
        signed : bool
            If True the distance is negative for points outside the mesh and the normal is
            the gradient of the signed distance (into the fluid on both sides).

        Returns
        -------
        distance : numpy.ndarray
            ``(N,)`` exact distance (m) to the nearest wall triangle (ports are not walls).
        normal : numpy.ndarray
            ``(N, 3)`` unit normal into the fluid: the face normal if the closest point is
            inside a triangle, else ``(x - closest) / distance``.
        wall : numpy.ndarray
            ``(N,)`` index into :attr:`wall_names` of the nearest triangle's group.
        """
        pts = self._points(points)
        if not np.all(np.isfinite(pts)):
            raise_status(1, pts, None, self.n_elements)
        if self._walls is None:
            raise ParameterError("wall_facets", "no wall triangles", "non-empty for wall queries")
        d, nrm, tri, face = self._walls.query(pts)
        if signed:
            outside = self.locate(pts) < 0
            d[outside] *= -1.0
            nrm[outside & ~face] *= -1.0
        return d, nrm, self._wall_groups[tri]

    # ------------------------------------------------------------------ description
    @property
    def wall_names(self):
        """Names of the wall groups (tuple of str)."""
        return self._wall_names

    @property
    def bounds(self):
        """``(lo, hi)``: corners (m) of the mesh bounding box, each ``(3,)``."""
        return self._vertices.min(axis=0), self._vertices.max(axis=0)

    @property
    def n_elements(self):
        """Number of tetrahedra."""
        return self._tets.shape[0]

    @property
    def n_nodes(self):
        """Number of P2 nodes."""
        return self._uvals.shape[0]

    @property
    def metadata(self):
        """Metadata dict (a copy)."""
        return fieldio.json_copy(self._metadata)

    @property
    def locate_stats(self):
        """Counts since creation: points found by walking, by the bin grid, outside the mesh."""
        w, b, o = (int(v) for v in self._loc.stats)
        return {"walk": w, "bins": b, "outside": o}

    def arrays(self):
        """The constructor's arguments (arrays as read-only views) as a dict."""
        out = {"wall_names": self._wall_names}
        for key, attr in fieldio.ARRAY_ATTRS.items():
            view = getattr(self, "_" + attr).view()
            view.flags.writeable = False
            out[key] = view
        return out

    def __repr__(self):
        lo, hi = self.bounds
        box = " x ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi, strict=True))
        umax = float(np.sqrt((self._uvals**2).sum(axis=1)).max())
        return (
            f"FlowField({self.n_elements} tets, {self.n_nodes} P2 nodes, box {box} m, "
            f"max |u| {umax:.3g} m/s, walls {list(self._wall_names)})"
        )

    # ------------------------------------------------------------------ files
    def save(self, path):
        """Write a compressed ``.npz`` (all arrays + JSON metadata), atomically."""
        fieldio.save_npz(self, path)

    @classmethod
    def load(cls, path):
        """Read a field written by :meth:`save`."""
        kwargs = fieldio.load_npz(path)
        return cls(**kwargs)

    def to_vtu(self, path, *, metadata=None, wall_distance=True):
        """Write a ``.vtu`` (ParaView, meshio) with quadratic tets, atomically.

        Parameters
        ----------
        path : path-like
            Output file, in an existing folder.
        metadata : dict, optional
            JSON-serialisable information to store in the file, e.g. ``{"case": name,
            "case_hash": key, "seed": 1}``; provenance (package version, git commit, time) is
            added under ``"provenance"``. Read it back with
            :func:`flowfem.vtkxml.read_metadata` (or from meshio's
            ``mesh.field_data["metadata_json"]``, JSON as UTF-8 bytes).
        wall_distance : bool
            Add the point data ``wall_distance`` (m, exact distance from each P2 node to the
            nearest wall triangle; skipped for a field without walls).

        Notes
        -----
        Point data at the P2 nodes: ``velocity`` (m/s), ``speed`` (m/s), ``pressure`` (Pa, P1:
        edge nodes carry the mean of their end vertices) and ``wall_distance``.
        """
        fieldio.write_vtu(self, path, metadata=metadata, wall_distance=wall_distance)
