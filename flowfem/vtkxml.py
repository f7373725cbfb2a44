"""Minimal VTK XML files (``.vtu`` unstructured grids, ``.vtp`` poly data) with metadata.

The writer produces what ParaView and VTK read (file version 1.0, UInt64 headers, zlib-
compressed inline binary arrays) and what :mod:`meshio` reads for ``.vtu`` files. Metadata
is a JSON document stored twice: as the field-data array ``metadata_json`` (UTF-8 bytes,
``UInt8``; meshio returns it in ``mesh.field_data``) and, for people, in an XML comment at the
top of the file. :func:`read` reads back the files this module writes (and other inline
ASCII or binary VTK XML files); meshio 5.3 has no ``.vtp`` reader.
"""

from __future__ import annotations

import base64
import json
import os
import sys
import zlib
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from .errors import ParameterError
from .provenance import atomic_write

BLOCK = 32768
"""Uncompressed bytes per zlib block (VTK's default)."""
VTK_TYPES = {
    np.dtype(t): n
    for t, n in (
        (np.float32, "Float32"),
        (np.float64, "Float64"),
        (np.int8, "Int8"),
        (np.int16, "Int16"),
        (np.int32, "Int32"),
        (np.int64, "Int64"),
        (np.uint8, "UInt8"),
        (np.uint16, "UInt16"),
        (np.uint32, "UInt32"),
        (np.uint64, "UInt64"),
    )
}
NUMPY_TYPES = {n: t for t, n in VTK_TYPES.items()}
TOPOLOGY = {"UnstructuredGrid": ("Cells", "NumberOfCells"), "PolyData": ("Lines", "NumberOfLines")}
METADATA_KEY = "metadata_json"


def output_path(path, suffixes, name="path"):
    """``Path(path)`` if it can be written: a file (its suffix in ``suffixes`` unless that is
    None) in an existing folder; else :class:`~flowfem.errors.ParameterError` naming ``name``."""
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise ParameterError(name, path, "a file path (str or os.PathLike)") from None
    want = "a file name" + (f" ending in {' or '.join(suffixes)}" if suffixes else "")
    if suffixes and p.suffix.lower() not in suffixes:
        raise ParameterError(name, str(p), want)
    if p.is_dir() or not p.name:
        raise ParameterError(name, str(p), f"{want}, not a folder")
    if not p.absolute().parent.is_dir():
        raise ParameterError(name, str(p), "a file in an existing folder")
    return p


def _encode(arr):
    """zlib-compressed VTK binary: base64(header) + base64(blocks), UInt64 header."""
    raw = np.ascontiguousarray(arr).tobytes()
    blocks = [zlib.compress(raw[i : i + BLOCK]) for i in range(0, len(raw), BLOCK)]
    last = len(raw) - (len(blocks) - 1) * BLOCK if blocks else 0
    header = np.array([len(blocks), BLOCK, last] + [len(b) for b in blocks], dtype=np.uint64)
    return base64.b64encode(header.tobytes()).decode() + base64.b64encode(b"".join(blocks)).decode()


def _data_array(fh, name, arr, extra=""):
    arr = np.asarray(arr)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
    arr = arr.astype(arr.dtype.newbyteorder("="), copy=False)
    if arr.dtype not in VTK_TYPES:
        raise TypeError(f"array {name!r} of dtype {arr.dtype} has no VTK type")
    comps = f' NumberOfComponents="{arr.shape[1]}"' if arr.ndim == 2 else ""
    fh.write(
        f'<DataArray type="{VTK_TYPES[arr.dtype]}" Name="{name}"{comps}{extra} format="binary">'
        f"{_encode(arr)}</DataArray>\n"
    )


def write(
    path,
    grid,
    points,
    connectivity,
    offsets,
    *,
    types=None,
    point_data=None,
    cell_data=None,
    metadata=None,
):
    """Write a VTK XML file atomically.

    Parameters
    ----------
    path : path-like
        Output file (no suffix check here).
    grid : {"UnstructuredGrid", "PolyData"}
        ``UnstructuredGrid`` writes ``<Cells>`` (``types`` required); ``PolyData`` writes
        each cell as a polyline (``<Lines>``).
    points : (P, 3) array
    connectivity, offsets : 1-D int arrays
        Point indices of all cells, concatenated, and the end of each cell in them.
    types : 1-D uint8 array, optional
        VTK cell types (``UnstructuredGrid`` only).
    point_data, cell_data : dict of str to array, optional
        Arrays with one row per point / cell.
    metadata : dict, optional
        JSON-serialisable; stored as field data ``metadata_json`` and in a comment.
    """
    if grid not in TOPOLOGY:
        raise ValueError(f"grid must be one of {sorted(TOPOLOGY)}, not {grid!r}")
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    offsets = np.asarray(offsets, dtype=np.int64)
    text = json.dumps(metadata or {}, sort_keys=True)
    blob = np.frombuffer(text.encode(), dtype=np.uint8)
    # readable copy: "--" may occur only inside JSON strings, where "-\u002d" means the same
    comment = text.replace("--", "-\\u002d")
    tag, count = TOPOLOGY[grid]
    order = "LittleEndian" if sys.byteorder == "little" else "BigEndian"

    def emit(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write('<?xml version="1.0"?>\n')
            fh.write(f"<!-- metadata: {comment} -->\n")
            fh.write(
                f'<VTKFile type="{grid}" version="1.0" byte_order="{order}" '
                'header_type="UInt64" compressor="vtkZLibDataCompressor">\n'
            )
            fh.write(f"<{grid}>\n<FieldData>\n")
            _data_array(fh, METADATA_KEY, blob, f' NumberOfTuples="{blob.size}"')
            fh.write("</FieldData>\n")
            lines = ' NumberOfVerts="0" NumberOfStrips="0" NumberOfPolys="0"'
            fh.write(
                f'<Piece NumberOfPoints="{len(points)}" {count}="{len(offsets)}"'
                f"{lines if grid == 'PolyData' else ''}>\n"
            )
            for section, data in (("PointData", point_data), ("CellData", cell_data)):
                fh.write(f"<{section}>\n")
                for key, arr in (data or {}).items():
                    _data_array(fh, key, arr)
                fh.write(f"</{section}>\n")
            fh.write("<Points>\n")
            _data_array(fh, "Points", points)
            fh.write(f"</Points>\n<{tag}>\n")
            _data_array(fh, "connectivity", np.asarray(connectivity, dtype=np.int64))
            _data_array(fh, "offsets", offsets)
            if grid == "UnstructuredGrid":
                _data_array(fh, "types", np.asarray(types, dtype=np.uint8))
            fh.write(f"</{tag}>\n</Piece>\n</{grid}>\n</VTKFile>\n")

    atomic_write(path, emit)


def _decode(el, header, compressed, order):
    dtype = NUMPY_TYPES[el.get("type")].newbyteorder(order)
    fmt = el.get("format", "ascii")
    text = (el.text or "").strip()
    if fmt == "ascii":
        data = np.array(text.split(), dtype=dtype)
    elif fmt != "binary":
        raise ParameterError("path", f"a {fmt!r} data array", "inline ascii or binary data")
    elif compressed:
        hd = header.newbyteorder(order)
        nh = 4 * ((hd.itemsize + 2) // 3)
        nblocks = int(np.frombuffer(base64.b64decode(text[:nh])[: hd.itemsize], hd)[0])
        nh = 4 * ((hd.itemsize * (3 + nblocks) + 2) // 3)
        sizes = np.frombuffer(base64.b64decode(text[:nh]), hd)[3 : 3 + nblocks].astype(np.int64)
        body = base64.b64decode(text[nh:])
        ends = np.cumsum(sizes)
        raw = b"".join(zlib.decompress(body[e - s : e]) for s, e in zip(sizes, ends, strict=True))
        data = np.frombuffer(raw, dtype)
    else:
        hd = header.newbyteorder(order)
        nh = 4 * ((hd.itemsize + 2) // 3)
        if text[nh - 1 : nh] == "=":  # header encoded on its own
            size = int(np.frombuffer(base64.b64decode(text[:nh])[: hd.itemsize], hd)[0])
            raw = base64.b64decode(text[nh:])
        else:
            raw = base64.b64decode(text)
            size, raw = int(np.frombuffer(raw[: hd.itemsize], hd)[0]), raw[hd.itemsize :]
        data = np.frombuffer(raw[:size], dtype)
    data = data.astype(dtype.newbyteorder("="))
    comps = int(el.get("NumberOfComponents", 1))
    return data.reshape(-1, comps) if "NumberOfComponents" in el.attrib else data


def read(path):
    """Read a VTK XML file written by :func:`write` (or any inline ascii / binary one).

    Returns
    -------
    dict
        ``grid`` (str), ``points`` (P, 3), ``connectivity``, ``offsets``, ``types`` (None
        for poly data), ``point_data``, ``cell_data``, ``field_data`` (dicts of arrays) and
        ``metadata`` (the decoded ``metadata_json`` field data, or ``{}``).
    """
    try:
        root = ET.parse(os.fspath(path)).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ParameterError("path", os.fspath(path), f"a readable VTK XML file ({exc})") from None
    grid = root.get("type")
    if root.tag != "VTKFile" or grid not in TOPOLOGY:
        raise ParameterError("path", os.fspath(path), f"a VTK XML file of type {sorted(TOPOLOGY)}")
    order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
    header = NUMPY_TYPES[root.get("header_type", "UInt32")]
    comp = root.get("compressor")
    if comp not in (None, "vtkZLibDataCompressor"):
        raise ParameterError("path", os.fspath(path), f"zlib-compressed or raw data, not {comp}")

    def arrays(el):
        return {} if el is None else {a.get("Name"): dec(a) for a in el.findall("DataArray")}

    def dec(el):
        return _decode(el, header, comp is not None, order)

    body = root.find(grid)
    pieces = body.findall("Piece")
    if len(pieces) != 1:
        raise ParameterError("path", os.fspath(path), f"one Piece, not {len(pieces)}")
    piece = pieces[0]
    topo = arrays(piece.find(TOPOLOGY[grid][0]))
    field = arrays(body.find("FieldData"))
    meta = field.get(METADATA_KEY)
    return {
        "grid": grid,
        "points": dec(piece.find("Points").find("DataArray")).reshape(-1, 3),
        "connectivity": topo.get("connectivity", np.zeros(0, np.int64)),
        "offsets": topo.get("offsets", np.zeros(0, np.int64)),
        "types": topo.get("types"),
        "point_data": arrays(piece.find("PointData")),
        "cell_data": arrays(piece.find("CellData")),
        "field_data": field,
        "metadata": {} if meta is None else json.loads(meta.astype(np.uint8).tobytes()),
    }


def read_metadata(path):
    """The metadata dict of a file written by :func:`write`, without decoding its arrays."""
    root = None
    try:
        for event, el in ET.iterparse(os.fspath(path), events=("start", "end")):
            if event == "start":
                root = el if root is None else root
            elif el.tag == "DataArray" and el.get("Name") == METADATA_KEY:
                order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
                header = NUMPY_TYPES[root.get("header_type", "UInt32")]
                blob = _decode(el, header, root.get("compressor") is not None, order)
                return metadata_from_field_data({METADATA_KEY: blob})
            elif el.tag == "Piece":
                break
    except (OSError, ET.ParseError) as exc:
        raise ParameterError("path", os.fspath(path), f"a readable VTK XML file ({exc})") from None
    return {}


def metadata_from_field_data(field_data):
    """The metadata dict from meshio's ``mesh.field_data`` of a file written here."""
    blob = field_data.get(METADATA_KEY)
    return {} if blob is None else json.loads(np.asarray(blob, dtype=np.uint8).tobytes())
