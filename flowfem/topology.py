"""A tetrahedral mesh's facets and edges for scikit-fem, built once and by integer keys.

scikit-fem builds a mesh's entities (facets, edges, the facets' edges) on first use with
``numpy.unique(rows, axis=1)``, which sorts the rows of a structured view field by field. On
the sieve's 2x finer mesh (922850 tets) those sorts took 32 s of the 147 s its Stokes solve
spent outside GMRES, and they ran again for every mesh object holding the same tets:
``with_boundaries`` returns a ``dataclasses.replace`` copy without them, and the solver's
rescaled copy starts empty.

Here an entity with sorted vertex indices ``v0 < v1 (< v2)`` is the single ``int64`` key
``(v0 n + v1) n + v2`` (``n`` the number of vertices), so the unique is a one-dimensional
integer sort. The keys order as the rows do lexicographically, which is the order
``numpy.unique(axis=1)`` returns, so the entities, their numbering and the element-to-entity
maps are equal to scikit-fem's, value and dtype (``tests/test_topology.py`` compares them
array for array on meshes with unused vertices too). Keys need ``n^3 < 2^63``, i.e. fewer than
2,097,152 vertices; a larger mesh keeps scikit-fem's own construction.

:func:`attach` stores the arrays under the attribute names scikit-fem's ``Mesh`` caches them
in (``TOPOLOGY``); :func:`share` copies them to another mesh object with the same tets. A
scikit-fem that renamed those attributes would rebuild the entities itself (slower, same
numbers); the test checks that the attached arrays are the ones it reads.
"""

from __future__ import annotations

import numpy as np
import skfem

TOPOLOGY = ("_facets", "_t2f", "_edges", "_t2e", "_f2e")
"""scikit-fem's cache attributes for ``facets``, ``t2f``, ``edges``, ``t2e``, ``f2e``."""

MAX_VERTICES = 2_097_151
"""Largest vertex count whose facet keys fit in ``int64`` (``(n + 1)^3 < 2^63``)."""


def entities(t: np.ndarray, local, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """``(entities, mapping)`` as scikit-fem's ``Mesh.build_entities(t, local)`` (sorted).

    ``t``: ``(k, n_cells)`` vertex indices; ``local``: the entity's local vertex index lists
    (e.g. a tet's four facets). ``entities`` is ``(len(local[0]), n_entities)`` with the
    vertices of each entity in increasing order, the entities in lexicographic order;
    ``mapping[i, c]`` is the number of entity ``i`` of cell ``c``.
    """
    rows = np.sort(np.hstack([t[list(ix)] for ix in local]), axis=0)
    n = np.int64(n_vertices)
    key = rows[0].astype(np.int64)
    for r in rows[1:]:
        key = key * n + r
    uniq, inverse = np.unique(key, return_inverse=True)
    out = np.empty((rows.shape[0], uniq.shape[0]), dtype=rows.dtype)
    for i in range(rows.shape[0] - 1, -1, -1):
        out[i] = uniq % n
        uniq = uniq // n
    return np.ascontiguousarray(out), inverse.reshape(len(local), t.shape[1])


def attach(mesh: skfem.MeshTet) -> skfem.MeshTet:
    """Build ``mesh``'s facets, edges and facet edges by :func:`entities` and store them where
    scikit-fem looks for them; returns ``mesh``. Meshes of other element types, and tet meshes
    of more than ``MAX_VERTICES`` vertices, are returned untouched (scikit-fem builds them)."""
    if not isinstance(mesh, skfem.MeshTet) or mesh.nvertices > MAX_VERTICES:
        return mesh
    if all(hasattr(mesh, a) for a in TOPOLOGY):
        return mesh
    n = mesh.nvertices
    facets, t2f = entities(mesh.t, mesh.elem.refdom.facets, n)
    edges, t2e = entities(mesh.t, mesh.elem.refdom.edges, n)
    _, f2e = entities(facets, mesh.bndelem.refdom.facets, n)
    for name, value in zip(TOPOLOGY, (facets, t2f, edges, t2e, f2e), strict=True):
        setattr(mesh, name, value)
    return mesh


def share(source: skfem.MeshTet, target: skfem.MeshTet) -> skfem.MeshTet:
    """Give ``target`` the entities ``source`` holds (built first if missing), when both have the
    same tets (e.g. a ``with_boundaries`` copy, or the same mesh in other units); returns
    ``target``. Different tets are refused: their entities differ."""
    if source.t.shape != target.t.shape or not np.array_equal(source.t, target.t):
        raise ValueError("topology.share: the meshes have different tets")
    attach(source)
    for name in TOPOLOGY:
        if hasattr(source, name):
            setattr(target, name, getattr(source, name))
    return target
