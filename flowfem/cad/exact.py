"""Exact shapes carried through GDSII and OASIS, which store only integer polygons.

A GDS file keeps every vertex on its database grid (1 pm as written here) and has no curves,
so a layout written and read back moves by up to half a grid step, and gmsh, whose mesh
changes with the last bit of a coordinate, meshes it differently.
:func:`flowfem.cad.gds.write_gds` therefore adds, for each polygon, a text label on the
annotation layer ``LAYER`` / ``TEXTTYPE`` (a documentation layer: masks are made from the
mapped layers; ``exact=False`` leaves it out) at the polygon's first vertex, holding the
polygon's layer and the primitive it was made from: kind and float64 parameters (metres;
circle ``cx cy r``, ellipse ``cx cy rx ry angle``, rectangle ``x0 y0 x1 y1``, polygon
``x0 y0 x1 y1 ...``), base64-encoded. A label holds at most ``MAX_TEXT`` characters (GDSII's
limit); larger polygons are written without one, on the grid.

On reading, an annotation is used only for the polygon of its layer that starts at its
origin and still is that primitive: every vertex within two grid steps of the primitive's
boundary (curves) or of its vertex (polygons). A polygon edited elsewhere fails the test and
is read as drawn, with a warning.
"""

from __future__ import annotations

import base64
import math

import numpy as np

from ..geometry import Circle, Ellipse, Polygon, Rectangle
from .heal import ellipse_distance

LAYER, TEXTTYPE = 255, 255
KEY = f"{LAYER}/{TEXTTYPE}"
TAG = "bactosim1"
MAX_TEXT = 512
KINDS = {"circle": Circle, "ellipse": Ellipse, "rectangle": Rectangle, "polygon": Polygon}


def _values(shape) -> tuple[str, np.ndarray]:
    if isinstance(shape, Circle):
        return "circle", np.array([shape.cx, shape.cy, shape.r])
    if isinstance(shape, Ellipse):
        return "ellipse", np.array([shape.cx, shape.cy, shape.rx, shape.ry, shape.angle])
    if isinstance(shape, Rectangle):
        return "rectangle", np.array([shape.x0, shape.y0, shape.x1, shape.y1])
    return "polygon", np.asarray(shape.vertices, float).ravel()


def encode(shape, layer: str) -> str | None:
    """The annotation text of a primitive on ``layer`` (None when it is too long)."""
    kind, v = _values(shape)
    text = f"{TAG} {layer} {kind} " + base64.b64encode(v.astype("<f8").tobytes()).decode()
    return text if len(text) <= MAX_TEXT else None


def decode(text: str):
    """``(layer, primitive)`` of an annotation text, or None when it is not one."""
    parts = text.split(" ")
    if len(parts) != 4 or parts[0] != TAG or parts[2] not in KINDS:
        return None
    try:
        v = np.frombuffer(base64.b64decode(parts[3], validate=True), dtype="<f8")
    except ValueError:
        return None
    if not np.all(np.isfinite(v)):
        return None
    try:
        if parts[2] == "polygon":
            return parts[1], Polygon(tuple(map(tuple, v.reshape(-1, 2))))
        return parts[1], KINDS[parts[2]](*map(float, v))
    except (TypeError, ValueError):
        return None


def matches(shape, points: np.ndarray, tol: float) -> bool:
    """Is the polygon ``points`` (metres) the primitive ``shape``, to ``tol``?"""
    if isinstance(shape, Circle):
        d = np.abs(np.hypot(points[:, 0] - shape.cx, points[:, 1] - shape.cy) - shape.r)
        return bool(d.max() <= tol)
    if isinstance(shape, Ellipse):
        return bool(ellipse_distance(shape, points).max() <= tol)
    from .planar import ring

    v = ring(shape, math.inf) if isinstance(shape, Rectangle) else np.asarray(shape.vertices)
    if len(v) != len(points):
        return False
    # the same vertices, possibly starting elsewhere or in the other direction
    for cand in (v, v[::-1]):
        k = int(np.argmin(np.hypot(*(cand - points[0]).T)))
        rolled = np.roll(cand, -k, axis=0)
        if np.abs(rolled - points).max() <= tol:
            return True
    return False
