"""Trajectory files: VTK poly lines for ParaView, a line-segment ``.vtu`` for meshio, tables.

Every writer keeps only the finite samples of each cell (a cell's position is NaN after it
stops, e.g. after it left the device) and writes atomically (a temporary file beside the
target, then a rename). Each file carries JSON metadata: the caller's (e.g. ``{"case": name,
"case_hash": key, "seed": 1}``), the writer's provenance (package version, git commit, time),
the result's solver settings, the save times, the status and contact-mode names and the
units.

- :func:`write_vtp`: VTK XML poly data, one poly line per cell (what ParaView expects). meshio
  (5.3) has no ``.vtp`` reader: read it back with :func:`read_vtp`.
- :func:`write_vtu`: the same points and point data as an unstructured grid of 2-point
  ``line`` cells (one per step between saves), which ``meshio.read`` reads.
- :func:`write_table` / :func:`read_table`: one row per sample, ``.npz`` or ``.csv``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from flowfem import vtkxml
from flowfem.errors import ParameterError
from flowfem.fieldio import json_copy, with_provenance
from flowfem.provenance import atomic_write

from .result import CONTACT_NAMES, STATUS_NAMES

VTP_FORMAT = "bactosim.trajectories.vtp/1"
VTU_FORMAT = "bactosim.trajectories.vtu/1"
TABLE_FORMAT = "bactosim.trajectories.table/1"
TABLE_COLUMNS = {
    "cell": np.int64,
    "t": np.float64,
    "x": np.float64,
    "y": np.float64,
    "z": np.float64,
    "px": np.float64,
    "py": np.float64,
    "pz": np.float64,
    "status": np.int64,
    "contact": np.int64,
}
"""Table columns and their types: cell index, time (s), centre (m), unit symmetry axis, the
cell's final status code (:data:`~tracker.result.STATUS_NAMES`) and the contact mode over the
interval ending at the sample (0 moving, 1 lying, 2 standing)."""
UNITS = dict.fromkeys(("points", "final_position"), "m") | dict.fromkeys(("time", "t_final"), "s")
UNITS |= {"velocity": "m/s", "angular_velocity": "1/s (body frame)"}


@dataclass(frozen=True)
class Table:
    """Columns (``name -> 1-D array``, :data:`TABLE_COLUMNS`) and the file's metadata."""

    columns: dict
    metadata: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["cell"])


def _samples(result):
    """``(cells, saves)`` indices of the finite samples, cell by cell in time order."""
    need = ("t", "position", "orientation", "quaternion", "status", "t_final")
    if not all(hasattr(result, k) for k in need):
        raise ParameterError("result", type(result).__name__, "a tracker.result.Result")
    pos = np.asarray(result.position, dtype=float)
    if pos.ndim != 3 or pos.shape[0] == 0 or pos.shape[1] == 0:
        raise ParameterError(
            "result", f"positions of shape {pos.shape}", "at least one cell and one save time"
        )
    cells, saves = np.nonzero(np.isfinite(pos).all(axis=2))
    if cells.size == 0:
        raise ParameterError("result", "no finite position", "at least one finite sample")
    return cells, saves


def _ports(result):
    names = [None] * result.n_cells if result.exit_port is None else list(result.exit_port)
    ports = sorted({str(p) for p in names if p is not None})
    return ports, np.array([-1 if p is None else ports.index(str(p)) for p in names], np.int32)


def _metadata(result, metadata, fmt, ports):
    meta = with_provenance(metadata)
    try:
        settings = json_copy(result.settings or {})
    except (TypeError, ValueError):
        settings = {str(k): repr(v) for k, v in dict(result.settings or {}).items()}
    t = np.asarray(result.t, dtype=float)
    meta.update(
        format=fmt,
        n_cells=int(result.n_cells),
        settings=settings,
        saves={"n": len(t), "t_first": float(t[0]), "t_last": float(t[-1])},
        status_names={str(k): v for k, v in STATUS_NAMES.items()},
        contact_names=list(CONTACT_NAMES),
        exit_ports=ports,
        units=UNITS,
    )
    return meta


def _vtk_arrays(result):
    cells, saves = _samples(result)
    ports, port_index = _ports(result)
    contact = result.contact
    if contact is None:
        contact = np.zeros(np.shape(result.position)[:2], np.int8)
    point_data = {
        "cell": cells.astype(np.int64),
        "time": np.asarray(result.t, dtype=float)[saves],
        "velocity": np.asarray(result.velocity, dtype=float)[cells, saves],
        "orientation": np.asarray(result.orientation, dtype=float)[cells, saves],
        "quaternion": np.asarray(result.quaternion, dtype=float)[cells, saves],
        "angular_velocity": np.asarray(result.angular_velocity, dtype=float)[cells, saves],
        "contact": np.asarray(contact, dtype=np.int8)[cells, saves],
    }
    n = result.n_cells
    final = result.final_position
    cell_data = {
        "cell": np.arange(n, dtype=np.int64),
        "status": np.asarray(result.status, dtype=np.int32),
        "t_final": np.asarray(result.t_final, dtype=float),
        "exit_port": port_index,
        "n_samples": np.bincount(cells, minlength=n).astype(np.int64),
        "final_position": np.full((n, 3), np.nan) if final is None else np.asarray(final, float),
    }
    points = np.asarray(result.position, dtype=float)[cells, saves]
    return points, cells, point_data, cell_data, ports


def write_vtp(result, path, *, metadata=None):
    """Write the trajectories as VTK XML poly data: one poly line per cell.

    Parameters
    ----------
    result : tracker.result.Result
        A simulation's result; only finite samples are written.
    path : path-like
        Output ``.vtp`` file in an existing folder.
    metadata : dict, optional
        JSON-serialisable information to store (``case``, ``case_hash``, ``seed``, ...);
        provenance, settings and name tables are added (see the module docstring).

    Notes
    -----
    Point data: ``cell``, ``time``, ``velocity``, ``orientation`` (unit axis),
    ``quaternion`` ``(eps1, eps2, eps3, eta)``, ``angular_velocity``, ``contact`` (mode code).
    Cell data, one row per cell (in cell order, also for cells with no finite sample, which
    get an empty line): ``cell``, ``status`` (code; names in ``metadata["status_names"]``),
    ``t_final``, ``exit_port`` (index into ``metadata["exit_ports"]``, -1 for none),
    ``n_samples``, ``final_position``.
    """
    path = vtkxml.output_path(path, (".vtp",))
    points, cells, pdata, cdata, ports = _vtk_arrays(result)
    meta = _metadata(result, metadata, VTP_FORMAT, ports)
    offsets = np.cumsum(cdata["n_samples"])
    vtkxml.write(
        path,
        "PolyData",
        points,
        np.arange(len(points)),
        offsets,
        point_data=pdata,
        cell_data=cdata,
        metadata=meta,
    )


def write_vtu(result, path, *, metadata=None):
    """Write the trajectories as a ``.vtu`` of 2-point ``line`` cells that meshio reads.

    Same points, point data and metadata as :func:`write_vtp`; each cell of the file is the
    step between two consecutive finite saves of one simulated cell, and carries that cell's
    ``cell``, ``status``, ``t_final`` and ``exit_port`` as cell data. A simulated cell with a
    single finite sample has its point but no line.
    """
    path = vtkxml.output_path(path, (".vtu",))
    points, cells, pdata, cdata, ports = _vtk_arrays(result)
    meta = _metadata(result, metadata, VTU_FORMAT, ports)
    start = np.flatnonzero(cells[:-1] == cells[1:])
    conn = np.stack([start, start + 1], axis=1)
    owner = cells[start]
    vtkxml.write(
        path,
        "UnstructuredGrid",
        points,
        conn.ravel(),
        2 * np.arange(1, len(conn) + 1),
        types=np.full(len(conn), 3, dtype=np.uint8),
        point_data=pdata,
        cell_data={k: cdata[k][owner] for k in ("cell", "status", "t_final", "exit_port")},
        metadata=meta,
    )


def read_vtp(path):
    """Read a file written by :func:`write_vtp` (or :func:`write_vtu`).

    Returns
    -------
    dict
        ``points`` (P, 3), ``lines`` (list of point-index arrays, one per VTK cell),
        ``point_data``, ``cell_data`` (dicts of arrays) and ``metadata`` (dict).
    """
    if not os.path.isfile(os.fspath(path)):
        raise ParameterError("path", os.fspath(path), "an existing .vtp or .vtu file")
    d = vtkxml.read(path)
    starts = np.concatenate([[0], d["offsets"][:-1]]).astype(np.int64)
    lines = [d["connectivity"][a:b] for a, b in zip(starts, d["offsets"], strict=True)]
    keys = ("points", "point_data", "cell_data", "metadata")
    return {"lines": lines} | {k: d[k] for k in keys}


def table_columns(result):
    """The :data:`TABLE_COLUMNS` of ``result`` (finite samples only) as a dict of arrays."""
    cells, saves = _samples(result)
    pos = np.asarray(result.position, dtype=float)[cells, saves]
    axis = np.asarray(result.orientation, dtype=float)[cells, saves]
    contact = np.zeros(len(cells)) if result.contact is None else result.contact[cells, saves]
    cols = dict(cell=cells, t=np.asarray(result.t, dtype=float)[saves], status=result.status[cells])
    cols |= dict(zip(("x", "y", "z"), pos.T, strict=True))
    cols |= dict(zip(("px", "py", "pz"), axis.T, strict=True), contact=contact)
    return {k: np.asarray(cols[k]).astype(dt) for k, dt in TABLE_COLUMNS.items()}


def write_table(result, path, *, metadata=None):
    """Write one row per finite sample: ``.npz`` (compressed) or ``.csv``.

    Parameters
    ----------
    result : tracker.result.Result
    path : path-like
        ``.npz`` (one array per column, plus ``metadata_json`` and ``format``) or ``.csv``
        (a ``# {metadata JSON}`` first line, a header line, then rows with 17 significant
        digits, so that floats read back exactly).
    metadata : dict, optional
        As for :func:`write_vtp`.
    """
    path = vtkxml.output_path(path, (".npz", ".csv"))
    cols = table_columns(result)
    ports, _ = _ports(result)
    text = json.dumps(_metadata(result, metadata, TABLE_FORMAT, ports), sort_keys=True)
    if path.suffix.lower() == ".npz":
        payload = cols | {"metadata_json": np.array(text), "format": np.array(TABLE_FORMAT)}

        def emit(tmp):
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **payload)

    else:
        fmt = ["%d" if np.issubdtype(dt, np.integer) else "%.17g" for dt in TABLE_COLUMNS.values()]
        data = np.column_stack([cols[k].astype(float) for k in TABLE_COLUMNS])

        def emit(tmp):
            with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                fh.write("# " + text + "\n")
                np.savetxt(
                    fh, data, fmt=fmt, delimiter=",", header=",".join(TABLE_COLUMNS), comments=""
                )

    atomic_write(path, emit)


def read_table(path):
    """Read a table written by :func:`write_table`; returns a :class:`Table`."""
    p = os.fspath(path)
    if not os.path.isfile(p) or os.path.splitext(p)[1].lower() not in (".npz", ".csv"):
        raise ParameterError("path", p, "an existing .npz or .csv file from write_table")
    if p.lower().endswith(".npz"):
        with np.load(p, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != TABLE_FORMAT:
                raise ParameterError("path", p, f"a {TABLE_FORMAT} .npz (write_table)")
            cols = {k: z[k].astype(dt) for k, dt in TABLE_COLUMNS.items()}
            meta = json.loads(str(z["metadata_json"]))
        return Table(cols, meta)
    with open(p, encoding="utf-8") as fh:
        first, header = fh.readline(), fh.readline().strip().split(",")
        if not first.startswith("# ") or header != list(TABLE_COLUMNS):
            raise ParameterError("path", p, f"a {TABLE_FORMAT} .csv (write_table)")
        data = np.loadtxt(fh, delimiter=",", ndmin=2)
    cols = {k: data[:, i].astype(dt) for i, (k, dt) in enumerate(TABLE_COLUMNS.items())}
    return Table(cols, json.loads(first[2:]))


def write_trajectories(result, path, *, metadata=None):
    """Write ``result`` in the format that ``path``'s suffix names: ``.vtp``
    (:func:`write_vtp`), ``.vtu`` (:func:`write_vtu`), ``.npz`` or ``.csv``
    (:func:`write_table`)."""
    writers = {".vtp": write_vtp, ".vtu": write_vtu, ".npz": write_table, ".csv": write_table}
    suffix = vtkxml.output_path(path, tuple(writers)).suffix.lower()
    writers[suffix](result, path, metadata=metadata)
