"""Two drawings as researchers make them, for the tests, the docs and the bundled case
``cases/drawn_posts`` (``python -m flowfem.cad.samples OUT.dxf|OUT.gds`` writes one).

- :func:`hand_drawn_dxf`: a channel in millimetres whose outline is LINEs and an ARC (a
  half-round chamber on the top wall), CIRCLE posts, a circle drawn as a polyline of two
  half-circle bulges, rounded-rectangle posts as LWPOLYLINE with bulges, ports as LINEs
  named by TEXT, and a notes layer the layer map leaves out.
- :func:`arrayed_gds`: a GDSII library in um (1 nm database unit) whose top cell holds the
  outline and a 4 x 2 array reference of a post cell (a 64-gon), ports as paths with labels.

Layer maps: :data:`DXF_LAYERS` and :data:`GDS_LAYERS`.
"""

from __future__ import annotations

import math
import sys

from .drawing import require
from .layers import LayerMap

DXF_LAYERS = LayerMap("CHANNEL", {"post": "POSTS"}, "INLET", "OUTLET")
GDS_LAYERS = LayerMap(1, {"post": "2/0"}, "10/0", "11/0")
HEIGHT = 10e-6


def hand_drawn_dxf(path) -> None:
    """The DXF (mm): 200 x 60 um channel, a half-round chamber of radius 30 um on its top wall,
    three CIRCLE posts of 10 um, a bulge circle, two rounded 12 x 8 um posts."""
    ez = require("ezdxf")
    doc = ez.new("R2010")
    doc.header["$INSUNITS"] = 4  # millimetres
    for name in ("CHANNEL", "POSTS", "INLET", "OUTLET", "NOTES"):
        doc.layers.add(name)
    m = doc.modelspace()
    ch = {"layer": "CHANNEL"}
    m.add_line((0, 0), (0.2, 0), dxfattribs=ch)
    m.add_line((0.2, 0), (0.2, 0.06), dxfattribs=ch)
    m.add_line((0.2, 0.06), (0.13, 0.06), dxfattribs=ch)
    m.add_arc((0.1, 0.06), 0.03, 0, 180, dxfattribs=ch)  # (0.13, 0.06) -> (0.07, 0.06)
    m.add_line((0.0, 0.06), (0.07, 0.06), dxfattribs=ch)  # drawn the other way round
    m.add_line((0, 0.06), (0, 0), dxfattribs=ch)
    posts = {"layer": "POSTS"}
    for x, y in ((0.04, 0.02), (0.04, 0.045), (0.1, 0.07)):
        m.add_circle((x, y), 0.005, dxfattribs=posts)
    m.add_lwpolyline(
        [(0.075, 0.03, 1.0), (0.085, 0.03, 1.0)], format="xyb", close=True, dxfattribs=posts
    )  # a circle of 10 um as two bulges
    b = math.tan(math.pi / 8)  # bulge of a quarter-circle corner
    for cx, cy in ((0.15, 0.02), (0.15, 0.042)):
        w, h, r = 0.006, 0.004, 0.002
        pts = [
            (cx - w + r, cy - h, 0),
            (cx + w - r, cy - h, b),
            (cx + w, cy - h + r, 0),
            (cx + w, cy + h - r, b),
            (cx + w - r, cy + h, 0),
            (cx - w + r, cy + h, b),
            (cx - w, cy + h - r, 0),
            (cx - w, cy - h + r, b),
        ]
        m.add_lwpolyline(pts, format="xyb", close=True, dxfattribs=posts)
    m.add_line((0, 0), (0, 0.06), dxfattribs={"layer": "INLET"})
    m.add_line((0.2, 0), (0.2, 0.06), dxfattribs={"layer": "OUTLET"})
    m.add_text("in", dxfattribs={"layer": "INLET", "height": 0.003}).set_placement((0.002, 0.03))
    m.add_text("out", dxfattribs={"layer": "OUTLET", "height": 0.003}).set_placement((0.195, 0.03))
    m.add_text("posts 10 um, H = 10 um", dxfattribs={"layer": "NOTES", "height": 0.004})
    doc.saveas(str(path))


def arrayed_gds(path) -> None:
    """The GDS (um, 1 nm grid): a 120 x 40 um channel with a 4 x 2 array of 8 um posts."""
    gdstk = require("gdstk")
    lib = gdstk.Library(unit=1e-6, precision=1e-9)
    post = lib.new_cell("POST")
    post.add(gdstk.ellipse((0, 0), 4.0, tolerance=1e-3, layer=2, datatype=0))
    top = lib.new_cell("DEVICE")
    top.add(gdstk.rectangle((0, 0), (120, 40), layer=1, datatype=0))
    top.add(gdstk.Reference(post, origin=(24, 10), columns=4, rows=2, spacing=(24, 20)))
    top.add(gdstk.FlexPath([(0, 0), (0, 40)], 1.0, layer=10, datatype=0, simple_path=True))
    top.add(gdstk.FlexPath([(120, 0), (120, 40)], 1.0, layer=11, datatype=0, simple_path=True))
    top.add(gdstk.Label("feed", (0, 20), layer=10, texttype=0))
    top.add(gdstk.Label("drain", (120, 20), layer=11, texttype=0))
    lib.write_gds(str(path))


if __name__ == "__main__":  # pragma: no cover
    out = sys.argv[1]
    (arrayed_gds if out.lower().endswith(".gds") else hand_drawn_dxf)(out)
    print("wrote", out)
