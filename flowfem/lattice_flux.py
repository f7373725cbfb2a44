"""Fluxes through the sections of a lattice cell: plane integrals and the conservative flux.

A DLD lattice cell passes one gap's flow ``Q`` per row: in steady incompressible flow the
flux through every section ``x = c`` of the cell (it crosses the post and one gap) equals the
flux through its left and right faces. Two ways of measuring it give different answers for a
Taylor-Hood field ``u_h``.

**Plane integral** (:func:`plane_flux`), ``int_S u_h . n dA`` over the cut of the mesh by the
plane, exact for the P2 field. Taylor-Hood satisfies continuity only weakly,
``int q div u_h dV = 0`` for the periodic P1 functions ``q``, so ``div u_h`` is not zero
pointwise and two planes differ by ``int div u_h`` over the slab between them: the
discretisation error (about ``h^3`` on the DLD cell; ``solve_lattice`` reports it as
``section_flux_imbalance_rms``).

**Conservative (variational) flux** (:func:`conservative_fluxes`; T. J. R. Hughes,
G. Engel, L. Mazzei, M. G. Larson, "The continuous Galerkin method is locally conservative",
J. Comput. Phys. 163, 467-488 (2000)). For a family of sections ``s = c`` (``s`` a lattice
coordinate, :meth:`flowfem.lattice.LatticeCell.fractional`) let ``psi_c`` be the P1 function
equal to 1 at the vertices with ``s < c`` and 0 at the others, and

    F(c) = - int u_h . grad psi_c dV.

``grad psi_c`` lives in the one layer of tetrahedra that straddles the section. For an exact
divergence-free ``u`` that vanishes on the walls, integrating by parts gives
``F(c) = int_left u . e dA``, the flux through the section, whatever the layer's shape. For
``u_h`` it is exactly conservative: for ``c < c'``, ``psi_c' - psi_c`` is 1 at the vertices
with ``c <= s < c'`` and 0 on both periodic faces, so it is one of the test functions ``q``,
and

    F(c') - F(c) = - int u_h . grad(psi_c' - psi_c) dV = int (psi_c' - psi_c) div u_h dV = 0

(no boundary term: ``u_h = 0`` on the walls and ``psi_c' - psi_c = 0`` on the faces) up to
the solver's residual of the continuity equations. The faces themselves are the sections just
inside them (``c = -1/2 + tol``: the left face's vertices only; ``c = 1/2 - tol``: all but the
right face's), so gaps and faces balance to the solver residual, not to the mesh error. The
same holds for the sections along ``a1`` (constant ``s2``), which carry the lattice's lateral
flux.
"""

from __future__ import annotations

import numpy as np
import skfem
from skfem.helpers import grad

from .stokes_forms import interpolate

FACE_TOL = 1e-9
"""Lattice-coordinate offset that puts a face's section just inside the cell (vertices lie on
the faces to about 1e-12 of the cell: :data:`flowfem.lattice_mesh.MATCH_RTOL` is 1e-9)."""


@skfem.LinearForm
def _flux_density(q, w):
    """``u . grad q`` for the P1 test function ``q`` and the interpolated P2 velocity."""
    g = grad(q)
    return w["u0"] * g[0] + w["u1"] * g[1] + w["u2"] * g[2]


def flux_moments(basis_u: skfem.CellBasis, basis_p: skfem.CellBasis, U: np.ndarray) -> np.ndarray:
    """``b_i = int u . grad phi_i dV`` (Nv,) for each P1 basis function ``phi_i``, in the units
    of ``U`` times the mesh's length unit squared. The quadrature of ``basis_u`` (order 2)
    integrates the P2 x constant integrand exactly; ``basis_p`` must share it."""
    fields = {f"u{c}": interpolate(basis_u, U[c]) for c in range(3)}
    return _flux_density.assemble(basis_p, **fields)


def conservative_fluxes(moments: np.ndarray, s: np.ndarray, levels) -> np.ndarray:
    """``F(c) = - sum_{s_i < c} b_i`` for each level ``c``: the conservative flux through the
    sections ``s = c`` (module docstring), from :func:`flux_moments` and the vertices' lattice
    coordinate ``s`` (Nv,)."""
    order = np.argsort(s, kind="stable")
    cum = np.concatenate([[0.0], np.cumsum(moments[order])])
    return -cum[np.searchsorted(s[order], np.asarray(levels, dtype=float), side="left")]


def section_levels(n_planes: int) -> np.ndarray:
    """The two faces' sections (just inside) and ``n_planes`` evenly spaced between them."""
    inner = np.linspace(-0.5, 0.5, n_planes + 2)[1:-1]
    return np.concatenate([[-0.5 + FACE_TOL], inner, [0.5 - FACE_TOL]])


def _plane_cut(vertices: np.ndarray, tets: np.ndarray, x0: float):
    """Triangles of the section of the tets by the plane ``x = x0``.

    Returns ``(corners (T, 3, 3), element (T,))``: each cut tet gives one triangle (three
    cut edges) or two (four). A vertex on the plane counts as ``x >= x0``, so a face lying in
    the plane belongs to the tet on its ``x < x0`` side only."""
    side = vertices[tets, 0] >= x0  # (E, 4)
    cut = np.flatnonzero(side.any(axis=1) & ~side.all(axis=1))
    tris, elems = [], []
    for e in cut:
        v = vertices[tets[e]]
        neg, pos = np.flatnonzero(~side[e]), np.flatnonzero(side[e])
        pts = []
        for a in neg:
            for b in pos:
                t = (x0 - v[a, 0]) / (v[b, 0] - v[a, 0])
                pts.append(v[a] + t * (v[b] - v[a]))
        pts = np.array(pts)
        c = pts.mean(axis=0)
        pts = pts[np.argsort(np.arctan2(pts[:, 2] - c[2], pts[:, 1] - c[1]))]
        for k in range(1, len(pts) - 1):
            tris.append(pts[[0, k, k + 1]])
            elems.append(e)
    return np.array(tris).reshape(-1, 3, 3), np.array(elems, dtype=np.int64)


def plane_flux(fieldobj, vertices: np.ndarray, tets: np.ndarray, x0: float = 0.0) -> float:
    """``int u_x dA`` (m^3/s) over the cell's section ``x = x0``: exact for the P2 field
    (the 3-point edge-midpoint rule integrates quadratics exactly on each cut triangle)."""
    tri, elem = _plane_cut(vertices, tets, x0)
    mids = np.concatenate([0.5 * (tri[:, i] + tri[:, (i + 1) % 3]) for i in range(3)])
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    ux = fieldobj.velocity(mids, np.tile(elem, 3))[:, 0].reshape(3, -1)
    return float((area * ux.mean(axis=0)).sum())
