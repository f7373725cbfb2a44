"""Fully developed inlet profile: a 2D Poisson solve on the inlet face.

For unidirectional Stokes flow through a prismatic channel, the axial velocity solves
``-mu lap_2D w = G`` on the cross-section with ``w = 0`` on its rim. We solve it with P2
triangles on the inlet facets themselves, so the profile is exactly representable by the 3D
P2 space, and scale it to the requested flow rate. Works for any cross-section shape.
"""

from __future__ import annotations

import numpy as np
import skfem
from scipy.spatial import cKDTree

from .stokes_forms import laplace


@skfem.LinearForm
def _unit_load(v, w):
    return v


@skfem.Functional
def _integral(w):
    return w["u"]


def port_normal(port, layout) -> np.ndarray:
    """Unit normal (3,) of the port's face pointing into the fluid."""
    a, b = np.asarray(port.p0), np.asarray(port.p1)
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    mid = 0.5 * (a + b)
    step = 1e-3 * port.length
    if not layout.fluid_contains((mid + step * n)[None])[0]:
        n = -n
    return np.array([n[0], n[1], 0.0])


def inlet_profile(mesh: skfem.MeshTet, basis: skfem.CellBasis, port, layout):
    """Return ``(dofs, normal, w)``: P2 DOFs on the port, inward normal and a profile ``w``
    at those DOFs with unit integral over the face (in the mesh's units)."""
    facets = mesh.boundaries[port.name]
    tri = mesh.facets[:, facets]
    verts, local = np.unique(tri, return_inverse=True)
    normal = port_normal(port, layout)
    e1 = np.array([-normal[1], normal[0], 0.0])
    e2 = np.array([0.0, 0.0, 1.0])
    X = mesh.p[:, verts]
    p2d = np.vstack([e1 @ X, e2 @ X])
    m2 = skfem.MeshTri(p2d, local.reshape(3, -1))
    b2 = skfem.Basis(m2, skfem.ElementTriP2(), intorder=4)
    A = laplace.assemble(b2)
    f = _unit_load.assemble(b2)
    w2 = skfem.solve(*skfem.condense(A, f, D=b2.get_dofs()))
    total = float(_integral.assemble(b2, u=b2.interpolate(w2)))
    dofs = basis.get_dofs(facets).all()
    loc3 = basis.doflocs[:, dofs]
    loc2 = np.vstack([e1 @ loc3, e2 @ loc3])
    dist, idx = cKDTree(b2.doflocs.T).query(loc2.T)
    scale = np.ptp(p2d, axis=1).max()
    if dist.max() > 1e-9 * scale:
        raise RuntimeError(f"inlet {port.name!r}: 3D and 2D P2 nodes do not match")
    return dofs, normal, w2[idx] / total
