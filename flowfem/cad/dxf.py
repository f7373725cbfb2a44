"""DXF (ezdxf): read a drawing into contours and labels, write a layout.

Read: LINE, ARC, CIRCLE, ELLIPSE, LWPOLYLINE and 2D POLYLINE (bulges included), SPLINE,
TEXT and MTEXT (labels), and INSERT / MINSERT block references flattened recursively (an
entity on layer ``0`` inside a block takes the INSERT's layer, as in AutoCAD). CIRCLE, full
ELLIPSE and a closed two-vertex polyline of two half-circle bulges are kept as exact
circles and ellipses; other arcs, bulges and splines are flattened to ``chord_tol``. Any
other entity type is recorded as unsupported (refused if it lies on a mapped layer).

Units: ``$INSUNITS`` (codes of the DXF reference), or ``units`` given by the caller, which
wins (with a warning when the file says otherwise). Unitless files need ``units``.
"""

from __future__ import annotations

import io
import logging
import math

import numpy as np

from ..errors import ParameterError
from ..geometry import Circle, Ellipse, Polygon, Rectangle
from .drawing import CadError, Contour, Drawing, Label, require
from .planar import primitives, ring, rings_of

log = logging.getLogger(__name__)

#: $INSUNITS code -> (name, metres)
INSUNITS = {
    1: ("in", 0.0254),
    2: ("ft", 0.3048),
    4: ("mm", 1e-3),
    5: ("cm", 1e-2),
    6: ("m", 1.0),
    8: ("uin", 2.54e-8),
    9: ("mil", 2.54e-5),
    10: ("yd", 0.9144),
    11: ("angstrom", 1e-10),
    12: ("nm", 1e-9),
    13: ("um", 1e-6),
    14: ("dm", 0.1),
}
UNITS = {name: m for name, m in INSUNITS.values()}
CODE_OF = {name: code for code, (name, _) in INSUNITS.items()}
CURVES = ("ARC", "ELLIPSE", "SPLINE")


def unit_of(name: str, where: str) -> float:
    """Metres per drawing unit ``name`` (``"um"``, ``"mm"``, ...)."""
    if name not in UNITS:
        raise CadError(where, "units", f"one of {sorted(UNITS)}", hint=f"got {name!r}")
    return UNITS[name]


def _describe(e, block: str | None) -> str:
    handle = e.dxf.get("handle")
    where = f" #{handle}" if handle else ""
    return f"{e.dxftype()}{where}" + (f" in block {block!r}" if block else "")


def _flatten(entities, layer=None, block=None):
    """Yield (entity, layer, block) with INSERTs expanded recursively."""
    for e in entities:
        lay = e.dxf.get("layer", "0")
        if layer is not None and lay == "0":
            lay = layer
        if e.dxftype() == "INSERT":
            name = e.dxf.name
            for ins in e.multi_insert():
                yield from _flatten(ins.virtual_entities(), lay, name)
        else:
            yield e, lay, block


def _bulge_circle(e) -> Circle | None:
    """A closed 2-vertex polyline of two bulge +-1 arcs is a circle."""
    if e.dxftype() != "LWPOLYLINE" or not e.closed or len(e) != 2:
        return None
    (x0, y0, *_, b0), (x1, y1, *_, b1) = e.get_points("xyb")
    if abs(abs(b0) - 1) > 1e-12 or abs(b1 - b0) > 1e-12:
        return None
    return (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * math.hypot(x1 - x0, y1 - y0))


def _contour(e, lay, name, s, chord):
    """One DXF entity -> a Contour (metres), or None when the type is not geometry."""
    ez = require("ezdxf")
    from ezdxf import path as ezpath

    kind = e.dxftype()
    ocs = e.ocs() if hasattr(e, "ocs") else None
    if kind == "CIRCLE":
        c = ocs.to_wcs(e.dxf.center)
        shape = Circle(c.x * s, c.y * s, e.dxf.radius * s)
        return Contour(lay, name, ring(shape, chord), True, shape)
    if kind == "ELLIPSE" and abs((e.dxf.end_param - e.dxf.start_param) % (2 * math.pi)) < 1e-12:
        c, major = e.dxf.center, e.dxf.major_axis
        rx = major.magnitude * s
        shape = Ellipse(c.x * s, c.y * s, rx, rx * e.dxf.ratio, math.atan2(major.y, major.x))
        return Contour(lay, name, ring(shape, chord), True, shape)
    if kind == "LWPOLYLINE":
        circ = _bulge_circle(e)
        if circ is not None:
            c = ocs.to_wcs(ez.math.Vec3(circ[0], circ[1], 0))
            shape = Circle(c.x * s, c.y * s, circ[2] * s)
            return Contour(lay, name, ring(shape, chord), True, shape)
    if kind == "LINE":
        pts = [e.dxf.start, e.dxf.end]
        closed = False
    elif kind in ("LWPOLYLINE", "POLYLINE"):
        if kind == "POLYLINE" and not e.is_2d_polyline:
            return "unsupported"
        closed = bool(e.closed if kind == "LWPOLYLINE" else e.is_closed)
        trace = ezpath.make_path(e)
        pts = list(trace.flattening(chord / s)) or [trace.start]  # one vertex: no segment
    elif kind in CURVES:
        pts = list(e.flattening(chord / s))
        closed = False
    else:
        return None
    p = np.array([(v[0], v[1]) for v in pts], float) * s
    if closed and len(p) > 1 and np.allclose(p[0], p[-1], rtol=0, atol=1e-15):
        p = p[:-1]
    if not closed and len(p) > 2 and np.array_equal(p[0], p[-1]):
        p, closed = p[:-1], True  # a spline or polyline drawn back to its start
    return Contour(lay, name, p, closed)


def read_dxf(path, *, units: str | None = None, chord_tol: float, sha256: str) -> Drawing:
    """Read a DXF file (see the module docstring)."""
    ez = require("ezdxf")
    try:
        doc = ez.readfile(str(path))
    except (OSError, ez.DXFError, UnicodeDecodeError, ValueError) as exc:
        raise CadError(path, "file", "a readable DXF file", hint=str(exc)[:120]) from None
    code = doc.header.get("$INSUNITS", 0)
    declared = INSUNITS.get(code)
    if units is not None:
        s = unit_of(units, str(path))
        if declared is not None and declared[0] != units:
            log.warning("%s: $INSUNITS says %s; using units = %s", path, declared[0], units)
    elif declared is not None:
        s = declared[1]
    else:
        raise CadError(
            path,
            f"header $INSUNITS = {code}",
            f"a length unit: one of the codes {sorted(INSUNITS)} or units = one of "
            f"{sorted(UNITS)} in the layer mapping",
            hint="the file does not say its units",
        )
    drawing = Drawing(str(path), "dxf", s, sha256)
    for e, lay, block in _flatten(doc.modelspace()):
        name = _describe(e, block)
        kind = e.dxftype()
        if kind in ("TEXT", "MTEXT"):
            text = e.plain_text() if kind == "MTEXT" else e.dxf.text
            at = e.dxf.insert
            drawing.labels.append(Label(lay, text.strip(), (at.x * s, at.y * s), name))
            continue
        try:
            c = _contour(e, lay, name, s, chord_tol)
        except ParameterError as exc:  # Circle / Ellipse: radius or axis <= 0
            at = np.asarray(e.dxf.center)[:2] * s if e.dxf.hasattr("center") else None
            raise drawing.error(
                name, "a curve of positive radius", layer=lay, where=at, hint=str(exc)
            ) from None
        if c is None or c == "unsupported":
            drawing.unsupported.setdefault(lay, []).append(name)
        else:
            drawing.contours.append(c)
    return drawing


def write_dxf(layout, path, layers, *, units: str = "um", chord_tol: float = 1e-9) -> None:
    """Write ``layout`` as DXF R2010 in ``units``: circles as CIRCLE, ellipses as ELLIPSE,
    rectangles and polygons as closed LWPOLYLINE, each port as a LINE with a TEXT of its
    name, on the first layer of each role in ``layers``."""
    ez = require("ezdxf")
    from ..provenance import atomic_write_text

    s = unit_of(units, "units")
    doc = ez.new("R2010")
    doc.header["$INSUNITS"] = CODE_OF[units]
    msp = doc.modelspace()

    def name_of(spec):
        if not isinstance(spec, str):
            raise CadError(
                str(path), "layer map", "DXF layer names, not GDS numbers", hint=f"got {spec}"
            )
        if spec not in doc.layers:
            doc.layers.add(spec)
        return spec

    def add(shape, lay):
        for p in primitives(shape):
            at = {"layer": lay}
            if isinstance(p, Circle):
                msp.add_circle((p.cx / s, p.cy / s), p.r / s, dxfattribs=at)
            elif isinstance(p, Ellipse):
                rx, ry, ang = p.rx, p.ry, p.angle
                if ry > rx:
                    rx, ry, ang = ry, rx, ang + math.pi / 2
                major = (rx * math.cos(ang) / s, rx * math.sin(ang) / s)
                msp.add_ellipse((p.cx / s, p.cy / s), major, ry / rx, dxfattribs=at)
            elif isinstance(p, Rectangle | Polygon):
                v = ring(p, chord_tol) if isinstance(p, Rectangle) else p.vertices
                msp.add_lwpolyline([(x / s, y / s) for x, y in v], close=True, dxfattribs=at)
            else:
                for xy in rings_of(p, chord_tol):
                    msp.add_lwpolyline((xy / s).tolist(), close=True, dxfattribs=at)

    add(layout.outline, name_of(layers.outline[0]))
    for o in layout.obstacles:
        add(o.shape, name_of(layers.obstacles[o.family][0]))
    for ports, spec in ((layout.inlets, layers.inlets[0]), (layout.outlets, layers.outlets[0])):
        lay = name_of(spec)
        for p in ports:
            msp.add_line(np.divide(p.p0, s), np.divide(p.p1, s), dxfattribs={"layer": lay})
            mid = (0.5 * (p.p0[0] + p.p1[0]) / s, 0.5 * (p.p0[1] + p.p1[1]) / s)
            txt = msp.add_text(p.name, dxfattribs={"layer": lay, "height": p.length / s / 10})
            txt.set_placement(mid)
    buf = io.StringIO()
    doc.write(buf)
    atomic_write_text(path, buf.getvalue())
