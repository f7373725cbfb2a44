"""Input validation, scikit-fem import, and files (``.npz``, ``.vtu``) for :mod:`flowfem.field`."""

from __future__ import annotations

import datetime
import json
import os

import numpy as np

from .errors import ParameterError
from .provenance import atomic_write, git_hash, package_version

FORMAT = "flowfem.FlowField/1"
EDGES = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
"""Local vertex pairs of the P2 edge nodes 4-9 (scikit-fem ``ElementTetP2`` order)."""
ARRAY_ATTRS = {
    "vertices": "vertices",
    "tets": "tets",
    "elem_nodes": "enodes",
    "node_velocity": "uvals",
    "vertex_pressure": "pvals",
    "wall_facets": "wall_tris",
    "wall_groups": "wall_groups",
}
"""Constructor argument -> ``FlowField`` attribute (without the leading underscore)."""


def _floats(name, value, shape):
    arr = np.asarray(value)
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        raise ParameterError(name, f"array of shape {arr.shape}", f"of shape {want}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ParameterError(name, f"array of dtype {arr.dtype}", "real numbers")
    arr = np.array(arr, dtype=float, order="C")  # a copy: later edits by the caller are harmless
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, f"{int((~np.isfinite(arr)).sum())} non-finite entries", "finite")
    return arr


def _indices(name, value, ncols, upper, allow_empty=False):
    arr = np.asarray(value)
    shape = (None,) if ncols is None else (None, ncols)
    want = "(N,)" if ncols is None else f"(N, {ncols})"
    if arr.ndim != len(shape) or (ncols is not None and arr.shape[1] != ncols):
        raise ParameterError(name, f"array of shape {arr.shape}", f"of shape {want}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise ParameterError(name, f"array of dtype {arr.dtype}", "integers")
    if arr.shape[0] == 0 and not allow_empty:
        raise ParameterError(name, "an empty array", "non-empty")
    arr = np.array(arr, dtype=np.int64, order="C")
    if arr.size and (arr.min() < 0 or arr.max() >= upper):
        raise ParameterError(name, f"indices in [{arr.min()}, {arr.max()}]", f"in [0, {upper - 1}]")
    return arr


def validate_arrays(
    vertices, tets, elem_nodes, node_velocity, vertex_pressure, wall_facets, wall_groups, wall_names
):
    """Check the :class:`~flowfem.field.FlowField` arguments; return them as clean arrays."""
    v = _floats("vertices", vertices, (None, 3))
    t = _indices("tets", tets, 4, v.shape[0])
    u = _floats("node_velocity", node_velocity, (None, 3))
    en = _indices("elem_nodes", elem_nodes, 10, u.shape[0])
    if en.shape[0] != t.shape[0]:
        raise ParameterError(
            "elem_nodes", f"{en.shape[0]} rows", f"{t.shape[0]} rows (one per tet)"
        )
    p = _floats("vertex_pressure", vertex_pressure, (v.shape[0],))
    used = np.unique(en).size
    if used != u.shape[0]:
        raise ParameterError(
            "elem_nodes",
            f"a map using {used} nodes",
            f"a map using all {u.shape[0]} rows of node_velocity",
        )
    pos = node_positions_per_element(v, t)
    nodes = np.empty((u.shape[0], 3))
    nodes[en.ravel()] = pos.reshape(-1, 3)
    ext = float(np.ptp(v, axis=0).max())
    if np.abs(nodes[en] - pos).max() > 1e-12 * ext:
        raise ParameterError(
            "elem_nodes",
            "a map placing a node at two positions",
            "conforming: shared vertices and edge midpoints share a node",
        )
    wt = np.zeros((0, 3), dtype=np.int64) if wall_facets is None else wall_facets
    wt = _indices("wall_facets", wt, 3, v.shape[0], allow_empty=True)
    names = (str(wall_names),) if isinstance(wall_names, str) else tuple(wall_names)
    if not all(isinstance(s, str) for s in names) or len(set(names)) != len(names):
        raise ParameterError("wall_names", names, "a sequence of distinct strings")
    if wall_groups is None:
        wg = np.zeros(wt.shape[0], dtype=np.int64)
        names = names or (("wall",) if len(wt) else ())
    else:
        wg = _indices("wall_groups", wall_groups, None, max(len(names), 1), allow_empty=True)
    if wg.shape[0] != wt.shape[0] or (len(wt) and not names):
        raise ParameterError(
            "wall_groups",
            f"{wg.shape[0]} entries for {len(names)} names",
            f"{wt.shape[0]} indices into wall_names",
        )
    return {
        "vertices": v,
        "tets": t,
        "elem_nodes": en,
        "node_velocity": u,
        "vertex_pressure": p,
        "wall_facets": wt,
        "wall_groups": wg,
        "wall_names": names,
    }


def node_positions_per_element(vertices, tets):
    """``(E, 10, 3)`` positions of the local P2 nodes: vertices, then edge midpoints."""
    v = vertices[tets]
    mids = [0.5 * (v[:, a] + v[:, b]) for a, b in EDGES]
    return np.concatenate([v, np.stack(mids, axis=1)], axis=1)


def arrays_from_skfem(mesh, velocity, pressure, ports):
    """Constructor arguments of :class:`~flowfem.field.FlowField` from a scikit-fem solution."""
    from skfem import ElementTetP1, ElementTetP2, MeshTet
    from skfem.assembly import Dofs

    if not isinstance(mesh, MeshTet) or mesh.elem is not ElementTetP1:
        raise ParameterError("mesh", type(mesh).__name__, "an affine skfem.MeshTet")
    ports = (ports,) if isinstance(ports, str) else tuple(ports)
    if not all(isinstance(s, str) for s in ports):
        raise ParameterError("ports", ports, "a sequence of boundary names (str)")
    elem = ElementTetP2()
    dofs = Dofs(mesh, elem)
    # Local DOF order from the reference DOF locations: vertices, then EDGES midpoints.
    ref = np.vstack([np.zeros(3), np.eye(3)])
    want = np.vstack([ref] + [0.5 * (ref[a] + ref[b]) for a, b in EDGES])
    perm = [int(np.argmin(np.abs(elem.doflocs - w).sum(axis=1))) for w in want]
    if not np.allclose(elem.doflocs[perm], want) or len(set(perm)) != 10:
        raise RuntimeError("unsupported scikit-fem ElementTetP2 DOF layout")
    u = np.asarray(velocity)
    if u.shape != (3, dofs.N):
        raise ParameterError(
            "velocity",
            f"array of shape {u.shape}",
            f"of shape (3, {dofs.N})",
            "for a vector-P2 DOF array u use u.reshape(-1, 3).T",
        )
    u = _floats("velocity", u, (3, dofs.N))
    p = _floats("pressure", pressure, (mesh.p.shape[1],))
    bnd = dict(mesh.boundaries or {})
    names = tuple(k for k in bnd if k not in ports)
    tris = [mesh.facets[:, np.asarray(bnd[k], dtype=np.int64)].T for k in names]
    groups = [np.full(len(f), i, dtype=np.int64) for i, f in enumerate(tris)]
    return {
        "vertices": mesh.p.T,
        "tets": mesh.t.T,
        "elem_nodes": dofs.element_dofs[perm].T,
        "node_velocity": u.T,
        "vertex_pressure": p,
        "wall_facets": np.concatenate(tris) if tris else None,
        "wall_groups": np.concatenate(groups) if groups else None,
        "wall_names": names,
    }


def port_boxes(mesh, ports):
    """``{name: {"lo": [x, y, z], "hi": [...]}}``: bounding boxes (m) of the port facets."""
    ports = (ports,) if isinstance(ports, str) else tuple(ports)
    bnd = dict(mesh.boundaries or {})
    out = {}
    for name in ports:
        if name in bnd and len(bnd[name]):
            pts = mesh.p[:, np.unique(mesh.facets[:, np.asarray(bnd[name], dtype=np.int64)])]
            out[name] = {"lo": pts.min(axis=1).tolist(), "hi": pts.max(axis=1).tolist()}
    return out


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def json_copy(obj):
    """Deep copy through JSON (numpy scalars and arrays become Python numbers and lists)."""
    return json.loads(json.dumps(obj, default=_json_default))


def with_provenance(metadata):
    """Copy of ``metadata`` with ``"provenance"`` (version, git commit, creation time) added."""
    if metadata is None:
        metadata = {}
    if not isinstance(metadata, dict):
        raise ParameterError("metadata", type(metadata).__name__, "a dict or None")
    try:
        meta = json_copy(metadata)
    except (TypeError, ValueError) as exc:
        raise ParameterError("metadata", str(exc), "a JSON-serialisable dict") from None
    if "provenance" not in meta:
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        meta["provenance"] = {
            "package": "bactosim",
            "version": package_version(),
            "git_commit": git_hash(),
            "created": now,
        }
    return meta


def save_npz(field, path):
    """Write ``field`` as a compressed ``.npz`` at exactly ``path`` (no suffix added)."""
    payload = {k: np.asarray(v) for k, v in field.arrays().items() if k != "wall_names"}
    payload["wall_names"] = np.array(field.wall_names, dtype=np.str_)
    payload["metadata_json"] = np.array(json.dumps(field.metadata, sort_keys=True))
    payload["format"] = np.array(FORMAT)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **payload)

    atomic_write(path, write)


def load_npz(path):
    """Constructor arguments of a field written by :func:`save_npz`."""
    with np.load(os.fspath(path), allow_pickle=False) as z:
        if "format" not in z.files or str(z["format"]) != FORMAT:
            raise ParameterError("path", os.fspath(path), f"a {FORMAT} .npz (FlowField.save)")
        kwargs = {k: z[k] for k in ARRAY_ATTRS}
        kwargs["wall_names"] = tuple(str(s) for s in z["wall_names"])
        kwargs["metadata"] = json.loads(str(z["metadata_json"]))
    return kwargs


VTU_FORMAT = "bactosim.field.vtu/1"
VTU_UNITS = {"velocity": "m/s", "speed": "m/s", "pressure": "Pa", "wall_distance": "m"}


def write_vtu(field, path, metadata=None, wall_distance=True):
    """Write quadratic tets (VTK ``tetra10``) with velocity, speed, pressure and wall distance.

    Point data are given at the P2 nodes: the nodal velocity, its magnitude, the P1 pressure
    (vertex values, interpolated at edge midpoints) and, if ``wall_distance`` and the field
    has walls, the exact distance (m) from each node to the nearest wall triangle. The file's
    field data ``metadata_json`` (see :mod:`flowfem.vtkxml`) holds ``metadata`` (e.g.
    ``case``, ``case_hash``, ``seed``) with the writer's provenance, the field's own metadata
    under ``"field"``, the units of the arrays and the wall names.
    """
    from .vtkxml import output_path, write

    path = output_path(path, None)
    meta = with_provenance(metadata)
    meta.update(
        format=VTU_FORMAT,
        field=field.metadata,
        units=VTU_UNITS,
        wall_names=list(field.wall_names),
    )
    a = field.arrays()
    v, t, en = a["vertices"], a["tets"], a["elem_nodes"]
    pos = node_positions_per_element(v, t)
    nodes = np.empty((field.n_nodes, 3))
    nodes[en.ravel()] = pos.reshape(-1, 3)
    pv = a["vertex_pressure"][t]
    pe = np.concatenate([pv, np.stack([0.5 * (pv[:, i] + pv[:, j]) for i, j in EDGES], 1)], 1)
    pn = np.empty(field.n_nodes)
    pn[en.ravel()] = pe.ravel()
    # VTK: edges (0,1), (1,2), (2,0), (0,3), (1,3), (2,3), positive volume. Swapping local
    # vertices 1 and 2 of negatively oriented tets maps the edges to 6, 5, 4, 7, 9, 8.
    d = pos[:, 1:4] - pos[:, :1]
    neg = np.einsum("ij,ij->i", np.cross(d[:, 0], d[:, 1]), d[:, 2]) < 0
    flip = np.array([0, 2, 1, 3, 6, 5, 4, 7, 9, 8])
    conn = np.where(neg[:, None], en[:, flip], en)
    u = a["node_velocity"]
    data = {"velocity": u, "speed": np.sqrt((u**2).sum(axis=1)), "pressure": pn}
    if wall_distance and len(a["wall_facets"]):
        data["wall_distance"] = field.wall_distance(nodes)[0]
    write(
        path,
        "UnstructuredGrid",
        nodes,
        conn.ravel(),
        10 * np.arange(1, len(conn) + 1),
        types=np.full(len(conn), 24, dtype=np.uint8),
        point_data=data,
        metadata=meta,
    )
