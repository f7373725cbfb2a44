"""GDSII and OASIS (gdstk): read a drawing into contours and labels, write a layout.

Read: the top cell (or the one named), flattened through every reference and array
(repetitions applied); boundaries as closed contours, paths with their width (a path of
non-zero width is its outline polygon on a geometry layer; its spine is a port marker on a
port layer), labels. Coordinates are in the library's user unit (``lib.unit`` metres);
layer keys are ``"layer/datatype"``.

Write: user unit 1 um, database unit the finest power of ten (down to 1 pm) that keeps every
coordinate inside GDS's 32-bit integers. GDS has no curves: circles and ellipses are written
as polygons with their vertices on the curve and chord error <= ``chord_tol`` (the reader's
circle and ellipse recognition, :mod:`flowfem.cad.heal`, gives them back exactly); each port
is a path along its segment plus a label with its name. With ``with_exact`` (default) each
polygon gets a label on a documentation layer holding the exact primitive it was made from
(:mod:`flowfem.cad.exact`), so that a layout written and read back is the same to the last
bit, not only to the grid.
"""

from __future__ import annotations

import math
import re

import numpy as np

from . import exact
from .drawing import CadError, Contour, Drawing, Label, require
from .planar import primitives, rings_of

INT32 = 2**31 - 1
MAX_POINTS = 8190  # GDSII's limit on a boundary's vertices (8191 with the closing one)


def read_gds(path, *, kind: str, cell: str | None = None, sha256: str) -> Drawing:
    gdstk = require("gdstk")
    reader = gdstk.read_oas if kind == "oas" else gdstk.read_gds
    try:
        lib = reader(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        what = "an OASIS file" if kind == "oas" else "a GDSII stream file"
        raise CadError(path, "file", what, hint=str(exc)[:120]) from None
    unit = float(lib.unit)
    if not (math.isfinite(unit) and 1e-12 <= unit <= 1.0):
        raise CadError(path, "library units", "a user unit in [1e-12, 1] m", hint=f"{unit!r} m")
    if cell is not None:
        found = [c for c in lib.cells if c.name == cell]
        if not found:
            names = [c.name for c in lib.cells]
            raise CadError(path, f"cell {cell!r}", f"one of the cells {names}")
        top = found[0]
    else:
        tops = lib.top_level()
        if len(tops) != 1:
            names = [c.name for c in tops]
            raise CadError(
                path,
                "top cells",
                f"exactly one top cell, or cell = one of {names}",
                hint=f"{len(tops)} top cells",
            )
        top = tops[0]
    d = Drawing(str(path), kind, unit, sha256)
    where = f"cell {top.name!r}"
    step = float(lib.precision)  # metres per database unit
    notes = {}  # exact-shape annotations by (layer, first vertex on the grid)
    labels = top.get_labels(apply_repetitions=True)
    for lab in labels:
        if (lab.layer, lab.texttype) == (exact.LAYER, exact.TEXTTYPE):
            got = exact.decode(lab.text)
            if got is not None:
                at = tuple(np.round(np.asarray(lab.origin) * unit / step).astype(np.int64))
                notes[got[0], at] = got[1]
    for i, poly in enumerate(top.get_polygons(apply_repetitions=True, include_paths=False)):
        key = f"{poly.layer}/{poly.datatype}"
        name = f"polygon {i} of {where}"
        pts = poly.points * unit
        at = tuple(np.round(pts[0] / step).astype(np.int64))
        shape = notes.pop((key, at), None)
        if shape is not None:
            if exact.matches(shape, pts, 2.0 * step):
                d.exact += 1
            else:
                d.warnings.append(
                    f"{name} on {key!r}: its exact-shape annotation does not match the polygon "
                    "(edited since it was written); read as drawn"
                )
                shape = None
        d.contours.append(Contour(key, name, pts, True, shape))
    if notes:
        d.warnings.append(
            f"{len(notes)} exact-shape label(s) on {exact.KEY!r} match no polygon (the drawing "
            "was edited since it was written); those polygons are read as drawn"
        )
    for i, path_ in enumerate(top.get_paths(apply_repetitions=True)):
        spine = path_.spine() * unit
        widths = np.atleast_2d(path_.widths()) * unit
        for k, (layer, dtype) in enumerate(zip(path_.layers, path_.datatypes, strict=True)):
            w = float(np.max(widths[:, k])) if widths.size else 0.0
            key = f"{layer}/{dtype}"
            outline = None
            if w > 0:
                polys = [p for p in path_.to_polygons() if (p.layer, p.datatype) == (layer, dtype)]
                outline = polys[0].points * unit if len(polys) == 1 else None
            d.contours.append(
                Contour(key, f"path {i} of {where}", spine, False, width=w, outline=outline)
            )
    for i, lab in enumerate(labels):
        key = f"{lab.layer}/{lab.texttype}"
        if key == exact.KEY and lab.text.startswith(exact.TAG):
            continue
        x, y = lab.origin
        d.labels.append(Label(key, lab.text.strip(), (x * unit, y * unit), f"label {i}"))
    return d


def _pair(spec, path):
    if isinstance(spec, str):
        raise CadError(
            str(path),
            "layer map",
            "GDS layer numbers ('2/0' or 2), not DXF names",
            hint=f"got {spec!r}",
        )
    return spec[0], 0 if spec[1] is None else spec[1]


def write_gds(layout, path, layers, *, chord_tol: float = 1e-9, with_exact: bool = True) -> None:
    """Write ``layout`` as GDSII (``.gds``) or OASIS (``.oas``) (see the module docstring)."""
    gdstk = require("gdstk")
    from ..provenance import atomic_write

    x0, y0, x1, y1 = layout.bbox()
    reach = max(abs(x0), abs(y0), abs(x1), abs(y1)) * 1.01
    precision = 1e-12
    while reach / precision > INT32:
        precision *= 10
    lib = gdstk.Library(unit=1e-6, precision=precision)
    top = lib.new_cell(re.sub(r"[^A-Za-z0-9_?$]", "_", layout.name)[:32] or "TOP")

    def add(shape, spec):
        layer, dtype = _pair(spec, path)
        for p in primitives(shape):
            rings = rings_of(p, chord_tol)
            note = exact.encode(p, f"{layer}/{dtype}") if with_exact and len(rings) == 1 else None
            for v in rings:
                xy = np.asarray(v) * 1e6
                top.add(gdstk.Polygon(xy, layer=layer, datatype=dtype))
                if note is not None:
                    top.add(gdstk.Label(note, xy[0], layer=exact.LAYER, texttype=exact.TEXTTYPE))

    add(layout.outline, layers.outline[0])
    for o in layout.obstacles:
        add(o.shape, layers.obstacles[o.family][0])
    for ports, spec in ((layout.inlets, layers.inlets[0]), (layout.outlets, layers.outlets[0])):
        layer, dtype = _pair(spec, path)
        for p in ports:
            pts = np.array([p.p0, p.p1]) * 1e6
            top.add(
                gdstk.FlexPath(
                    pts, p.length * 1e6 / 20, layer=layer, datatype=dtype, simple_path=True
                )
            )
            top.add(gdstk.Label(p.name, pts.mean(axis=0), layer=layer, texttype=dtype))
    oas = str(path).lower().endswith((".oas", ".oasis"))
    atomic_write(
        path,
        lambda tmp: (
            lib.write_oas(str(tmp)) if oas else lib.write_gds(str(tmp), max_points=MAX_POINTS)
        ),
    )
