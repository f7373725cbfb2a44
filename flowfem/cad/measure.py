"""Smallest gap and feature of an imported layout, and the mesh size defaults they set.

The fluid region (outline minus obstacles) is bounded by rings: the outer wall (side walls
and any obstacles joined to it) and one ring per free-standing obstacle.

All lengths are rounded to 1 pm, so that a layout read twice, or from two formats, gets the
same mesh (gmsh's mesh changes with the last bit of a size).

- **Gap between rings**: the exact distance between the (polygonised) rings, via shapely.
- **Gap within a ring** (a channel's width, the inside of a U) and **feature width** (an
  obstacle's thinnest part): for every vertex v and every edge e not touching it, the
  closest point c of e. The pair counts when the ring's arc between v and c exceeds twice
  |v - c| (so a corner or a gentle curve is not a gap) and the midpoint of v-c lies in the
  fluid (a gap) or in the obstacle (a feature), and the disc on v-c as diameter holds no
  boundary (a slit between walls, not the tip of a wedge, whose width tends to zero); per
  vertex its nearest such pair. A free-standing obstacle's width is also at most the short
  side of its minimum rotated rectangle (a post's diameter). Between straight edges the distance is
  attained at a vertex, so this is exact for polygons; curves are polygonised with chord
  error <= ``chord``, the error of the measurement.

Mesh defaults (:class:`~flowfem.geometry.Layout` ``min_gap``, ``obstacle_size``, ``refine``),
as the built-in builders choose them: each free-standing obstacle's nearest gap g either
spans the obstacle's scale (g >= ``LOCAL_GAP`` x its equivalent diameter: an array
spacing, which sets the size next to every obstacle, :func:`size_for_gap` of the smallest
such g) or is a local feature (an aperture: a :class:`RefineZone` of size
``size_for_gap(g)`` and radius max(g, feature / 2) at the gap's middle). The narrowest place
within the outer wall (a channel's width, the gap between posts joined to the wall) is a
spacing too, unless it is below ``LOCAL_GAP`` x the smallest feature (a notch where a post
meets its wall bridge: a refine zone). The size next to
obstacles is at most half the smallest feature and a quarter of the height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import RefineZone
from ..geometry.layout import size_for_gap
from .drawing import require

LOCAL_GAP = 0.25
BLOCK = 256
PM = 1e12  # measurements are rounded to 1 pm: far below the chord error, and stable


def _pm(x: float) -> float:
    return round(x * PM) / PM if math.isfinite(x) else x


@dataclass
class Measures:
    """What :func:`measure` found (metres); ``*_at`` is the midpoint of the narrowest place."""

    min_gap: float
    min_gap_at: tuple
    min_feature: float
    min_feature_at: tuple
    obstacle_size: float
    refine: list = field(default_factory=list)

    def describe(self) -> dict:
        return {
            "min_gap_um": self.min_gap * 1e6,
            "min_gap_at_um": [v * 1e6 for v in self.min_gap_at],
            "min_feature_um": self.min_feature * 1e6,
            "min_feature_at_um": [v * 1e6 for v in self.min_feature_at],
            "obstacle_size_um": self.obstacle_size * 1e6,
            "refine_zones": len(self.refine),
        }


def _ring_widths(xy: np.ndarray, fluid, solid, chord: float = 1e-9):
    """(gap, at, feature, at) within one closed ring (see the module docstring)."""
    sg = require("shapely")
    a = xy
    b = np.roll(xy, -1, axis=0)
    seg = b - a
    L = np.linalg.norm(seg, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(L)[:-1]])
    total = L.sum()
    n = len(a)
    best = {"gap": (math.inf, None), "feature": (math.inf, None)}
    for i0 in range(0, n, BLOCK):
        v = a[i0 : i0 + BLOCK]
        idx = np.arange(i0, i0 + len(v))
        d = v[:, None, :] - a[None, :, :]
        t = np.clip(np.einsum("ijk,jk->ij", d, seg) / (L * L), 0.0, 1.0)
        c = a[None] + t[..., None] * seg[None]
        dist = np.linalg.norm(v[:, None, :] - c, axis=2)
        arc = np.abs(s0[idx][:, None] - (s0[None] + t * L[None]))
        arc = np.minimum(arc, total - arc)
        touch = (np.arange(n)[None] == idx[:, None]) | (
            np.arange(n)[None] == (idx[:, None] - 1) % n
        )
        ok = (arc > 2.0 * dist) & ~touch & (dist > 0)
        ii, jj = np.nonzero(ok)
        if not len(ii):
            continue
        mid = 0.5 * (v[ii] + c[ii, jj])
        dd = dist[ii, jj]
        for kind, region in (("gap", fluid), ("feature", solid)):
            if region is None:
                continue
            inside = sg.contains_xy(region, mid[:, 0], mid[:, 1])
            if not inside.any():
                continue
            # per vertex, its nearest pair inside the region; kept if the disc on it is empty
            key = np.where(inside, dd, np.inf)
            order = np.lexsort((key, ii))
            first = order[np.r_[True, ii[order][1:] != ii[order][:-1]]]
            first = first[np.isfinite(key[first])]
            clear = sg.distance(sg.points(mid[first]), region.boundary)
            ok = clear >= 0.5 * dd[first] - (1e-6 * dd[first] + 2 * chord)
            if ok.any():
                k = first[ok][np.argmin(dd[first][ok])]
                if dd[k] < best[kind][0]:
                    best[kind] = (float(dd[k]), tuple(mid[k]))
    return best["gap"], best["feature"]


def measure(outline, obstacles, height: float, chord: float) -> Measures:
    """Measure the layout given as shapely geometries (see the module docstring)."""
    sg = require("shapely")
    solid = sg.unary_union(obstacles) if obstacles else sg.Polygon()
    fluid = outline.difference(solid)
    pieces = list(getattr(fluid, "geoms", [fluid]))
    gaps, features = [], []  # (value, at)
    rings, kinds = [], []
    for piece in pieces:
        rings.append(piece.exterior)
        kinds.append(None)
        for hole in piece.interiors:
            rings.append(hole)
            kinds.append(sg.Polygon(hole))
    walls = []  # the narrowest place within each outer wall (a channel, between wall bumps)
    for r, hole in zip(rings, kinds, strict=True):
        xy = np.asarray(r.coords)[:-1]
        (g, gat), (f, fat) = _ring_widths(xy, fluid, hole if hole is not None else solid)
        g, f = _pm(g), _pm(f)
        gaps.append((g, gat))
        features.append((f, fat))
        if hole is not None:  # the width of a convex obstacle (a post: its diameter)
            box = np.asarray(hole.minimum_rotated_rectangle.exterior.coords)
            sides = np.linalg.norm(np.diff(box[:3], axis=0), axis=1)
            features.append((_pm(float(sides.min())), tuple(hole.centroid.coords[0])))
        if hole is None and math.isfinite(g):
            walls.append((g, gat))
    tree = sg.STRtree(rings)
    local, spacing = [], []
    for k, (r, hole) in enumerate(zip(rings, kinds, strict=True)):
        others = [int(j) for j in tree.query(r.envelope.buffer(_reach(r))) if j != k]
        if not others:
            others = [j for j in range(len(rings)) if j != k]
        if not others:
            continue
        dist = [r.distance(rings[j]) for j in others]
        j = others[int(np.argmin(dist))]
        at = tuple(map(_pm, _gap_centre(r, rings[j], float(min(dist)))))
        g = _pm(float(min(dist)))
        gaps.append((g, at))
        if hole is not None:
            size = 2.0 * math.sqrt(hole.area / math.pi)
            (local if g < LOCAL_GAP * size else spacing).append((g, at))
    g, gat = min(gaps, key=lambda t: t[0])
    f, fat = min(features, key=lambda t: t[0]) if features else (math.inf, None)
    for wg, at in walls:  # a notch narrower than the features is local, a channel is not
        (local if math.isfinite(f) and wg < LOCAL_GAP * f else spacing).append((wg, at))
    if not math.isfinite(g):
        g, gat = height, None
    h_obs = min(height / 4, f / 2 if math.isfinite(f) else math.inf)
    if spacing:
        h_obs = min(h_obs, size_for_gap(min(s for s, _ in spacing)))
    refine = []
    seen = set()
    for lg, at in sorted(local):
        key = tuple(np.round(np.asarray(at) / max(lg, 1e-12)).astype(int))
        if key in seen:
            continue  # the same gap seen from its two sides
        seen.add(key)
        radius = max(lg, f / 2 if math.isfinite(f) else lg)
        refine.append(RefineZone(float(at[0]), float(at[1]), radius, size_for_gap(lg)))
    return Measures(
        min_gap=min(g, height),
        min_gap_at=tuple(gat) if gat is not None else (math.nan, math.nan),
        min_feature=f,
        min_feature_at=tuple(fat) if fat is not None else (math.nan, math.nan),
        obstacle_size=h_obs,
        refine=refine,
    )


def _gap_centre(r1, r2, g: float) -> tuple:
    """Middle of a gap: the mean midpoint over the vertices of either ring that lie at the gap
    distance from the other (the middle of a slit between parallel walls, not one end)."""
    sg = require("shapely")
    mids = []
    for a, b in ((r1, r2), (r2, r1)):
        xy = np.asarray(a.coords)[:-1]
        d = sg.distance(sg.points(xy), b)
        for p in xy[d <= g * (1 + 1e-9) + 1e-15]:
            q = np.asarray(sg.shortest_line(sg.Point(p), b).coords)[-1]
            mids.append(0.5 * (p + q))
    if not mids:
        mids = [np.asarray(sg.shortest_line(r1, r2).coords).mean(axis=0)]
    return tuple(np.mean(mids, axis=0))


def _reach(ring) -> float:
    x0, y0, x1, y1 = ring.bounds
    return max(x1 - x0, y1 - y0)
