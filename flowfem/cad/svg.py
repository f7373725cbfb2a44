"""A quick look at a layout: SVG in micrometres, y up, the fluid white on grey solid, obstacles
coloured by family, inlets blue and outlets red, names beside the ports."""

from __future__ import annotations

import numpy as np

from ..provenance import atomic_write_text
from .planar import to_shapely

COLOURS = ("#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _path(geom, s) -> str:
    out = []
    for g in getattr(geom, "geoms", [geom]):
        for r in [g.exterior, *g.interiors]:
            xy = np.asarray(r.coords) * s
            out.append("M " + " L ".join(f"{x:.4f} {-y:.4f}" for x, y in xy) + " Z")
    return " ".join(out)


def write_svg(layout, path, *, chord_tol: float = 1e-8) -> None:
    s = 1e6
    x0, y0, x1, y1 = layout.bbox()
    pad = 0.05 * max(x1 - x0, y1 - y0)
    vb = (x0 - pad) * s, -(y1 + pad) * s, (x1 - x0 + 2 * pad) * s, (y1 - y0 + 2 * pad) * s
    parts = [
        '<svg xmlns="http://www.w3.org/2000/svg" viewBox="'
        + " ".join(f"{v:.4f}" for v in vb)
        + f'" width="800" height="{800 * vb[3] / vb[2]:.0f}">',
        f"<title>{layout.name} (um, height {layout.height * s:g} um)</title>",
        f'<rect x="{vb[0]}" y="{vb[1]}" width="{vb[2]}" height="{vb[3]}" fill="#bbbbbb"/>',
        f'<path d="{_path(to_shapely(layout.outline, chord_tol), s)}" fill="white" '
        'stroke="black" stroke-width="0.2"/>',
    ]
    for k, fam in enumerate(layout.families):
        geoms = [to_shapely(o.shape, chord_tol) for o in layout.obstacles if o.family == fam]
        col = COLOURS[k % len(COLOURS)]
        parts.append(
            f'<g id="{fam}" fill="{col}" fill-opacity="0.6" stroke="{col}" stroke-width="0.1">'
        )
        parts += [f'<path d="{_path(g, s)}"/>' for g in geoms]
        parts.append("</g>")
    size = 0.02 * max(x1 - x0, y1 - y0) * s
    for ports, col in ((layout.inlets, "blue"), (layout.outlets, "red")):
        for p in ports:
            (a, b), (c, d) = np.multiply(p.p0, s), np.multiply(p.p1, s)
            parts.append(
                f'<line x1="{a}" y1="{-b}" x2="{c}" y2="{-d}" stroke="{col}" stroke-width="1"/>'
            )
            parts.append(
                f'<text x="{(a + c) / 2}" y="{-(b + d) / 2}" font-size="{size:.3g}" '
                f'fill="{col}">{p.name}</text>'
            )
    parts.append("</svg>")
    atomic_write_text(path, "\n".join(parts) + "\n")
