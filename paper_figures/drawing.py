"""Shared drawing helpers of the Fig. 3, Fig. 4 and movie scripts.

Cell outlines (a spheroid projected on a plane), the boundaries of a
:class:`~flowfem.geometry.Layout` as polylines, the mid-height speed grid, and writing the data
files. Lengths in the data files are in um, speeds in mm/s.
"""

from __future__ import annotations

import json
import math

import numpy as np

from flowfem.geometry import Circle, Difference, Ellipse, Polygon, Rectangle, Union
from flowfem.provenance import atomic_savez, atomic_write_text

UM = 1e-6
MM_S = 1e-3  # m/s per mm/s
FLUID_CMAP = "viridis"
CELL_CMAP = "autumn"  # red (slow) to yellow (fast), against the fluid's viridis


def outline_xy(centre, axis, a, b, n=49, plane=(0, 1)):
    """Outline of a spheroid projected on a coordinate plane.

    Parameters
    ----------
    centre, axis : (..., 3) array_like
        Centres and unit symmetry axes of the cells.
    a, b : float
        Semi-minor and semi-major (along ``axis``) semi-axes, in the unit of ``centre``.
    n : int
        Points of each outline (closed: the last repeats the first; with ``n - 1`` a
        multiple of 4 the ends of both axes are on it).
    plane : (int, int)
        The coordinates kept: ``(0, 1)`` the xy plane (top view), ``(0, 2)`` the xz plane.

    Returns
    -------
    (..., n, 2) ndarray
        The projected ellipse: semi-axis ``sqrt(b^2 s^2 + a^2 (1 - s^2))`` along the axis'
        projection of length ``s`` (so ``b`` for a cell in the plane, ``a`` for one normal
        to it) and ``a`` across.
    """
    c = np.asarray(centre, float)[..., list(plane)]
    p = np.asarray(axis, float)[..., list(plane)]
    s = np.linalg.norm(p, axis=-1, keepdims=True)
    e = np.where(s > 1e-12, p / np.maximum(s, 1e-12), [1.0, 0.0])
    f = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    along = np.sqrt(b**2 * s**2 + a**2 * (1 - np.minimum(s, 1.0) ** 2))
    th = np.linspace(0, 2 * np.pi, n)
    ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
    return c[..., None, :] + ct * (along[..., None, :] * e[..., None, :]) + st * a * f[..., None, :]


# ------------------------------------------------------------------ layout boundaries
def _ring(shape, step):
    """Closed boundary ring (k, 2) of a primitive shape, points about ``step`` apart."""
    if isinstance(shape, (Circle, Ellipse)):
        rx, ry = (shape.r, shape.r) if isinstance(shape, Circle) else (shape.rx, shape.ry)
        ang = getattr(shape, "angle", 0.0)
        n = max(48, int(2 * math.pi * max(rx, ry) / step))
        s = np.linspace(0, 2 * np.pi, n + 1)
        x, y = rx * np.cos(s), ry * np.sin(s)
        c, si = math.cos(ang), math.sin(ang)
        return np.column_stack([shape.cx + c * x - si * y, shape.cy + si * x + c * y])
    if isinstance(shape, Rectangle):
        v = [(shape.x0, shape.y0), (shape.x1, shape.y0), (shape.x1, shape.y1), (shape.x0, shape.y1)]
    elif isinstance(shape, Polygon):
        v = list(shape.vertices)
    else:
        raise TypeError(f"not a primitive shape: {type(shape).__name__}")
    v = np.asarray(v + v[:1], float)
    pts = []
    for p0, p1 in zip(v[:-1], v[1:], strict=True):
        k = max(1, int(np.linalg.norm(p1 - p0) / step))
        pts.append(p0 + np.linspace(0, 1, k, endpoint=False)[:, None] * (p1 - p0))
    return np.vstack(pts + [v[-1:]])


def _runs(pts, keep):
    """The runs of consecutive kept points of a polyline, as polylines."""
    if keep.all():
        return [pts]
    out, start = [], None
    for i, k in enumerate(np.append(keep, False)):
        if k and start is None:
            start = i
        elif not k and start is not None:
            if i - start > 1:
                out.append(pts[start:i])
            start = None
    return out


def fill_rings(shape, step):
    """Rings of the primitive parts of ``shape`` (filling them all fills a union)."""
    if isinstance(shape, Union):
        return [r for p in shape.parts for r in fill_rings(p, step)]
    if isinstance(shape, Difference):
        return fill_rings(shape.base, step)  # approximate: the cut is not shown
    return [_ring(shape, step)]


def edges(shape, step):
    """Polylines of the true boundary of ``shape`` (edges inside a union are left out)."""
    if isinstance(shape, Union):
        out = []
        for i, part in enumerate(shape.parts):
            others = [q for j, q in enumerate(shape.parts) if j != i]
            for line in edges(part, step):
                inside = np.logical_or.reduce([q.contains(line) for q in others])
                out += _runs(line, ~inside)
        return out
    if isinstance(shape, Difference):
        out = [
            r for line in edges(shape.base, step) for r in _runs(line, ~shape.cut.contains(line))
        ]
        return out + [
            r for line in edges(shape.cut, step) for r in _runs(line, shape.base.contains(line))
        ]
    return [_ring(shape, step)]


def pack(lines):
    """Polylines -> one (M, 2) array, NaN rows between them (``ax.plot`` breaks there)."""
    if not lines:
        return np.zeros((0, 2))
    nan = np.full((1, 2), np.nan)
    return np.vstack([np.vstack([ln, nan]) for ln in lines])[:-1]


def unpack(arr):
    """Inverse of :func:`pack`."""
    arr = np.asarray(arr, float)
    bad = np.nonzero(np.isnan(arr[:, 0]))[0]
    parts = [p[np.isfinite(p[:, 0])] for p in np.split(arr, bad)]
    return [p for p in parts if len(p) > 1]


def layout_polygons(layout, step=0.2 * UM):
    """The layout's boundaries in um, as packed polylines (see :func:`pack`).

    Returns a dict: ``wall`` (the outline's side walls, ports left out), ``ports``,
    ``obstacle_fill`` (rings to fill) and ``obstacle_edge`` (obstacle boundaries inside the
    outline).
    """
    wall = []
    for line in edges(layout.outline, step):
        on_port = np.zeros(len(line), bool)
        for port in layout.ports:
            on_port |= port.distance(line) < 0.6 * step
        wall += _runs(line, ~on_port)
    fill, edge = [], []
    for o in layout.obstacles:
        fill += fill_rings(o.shape, step)
        for line in edges(o.shape, step):
            edge += _runs(line, layout.outline.contains(line))
    ports = [np.array([p.p0, p.p1]) for p in layout.ports]
    return {
        k: pack(v) / UM
        for k, v in (
            ("wall", wall),
            ("ports", ports),
            ("obstacle_fill", fill),
            ("obstacle_edge", edge),
        )
    }


def draw_layout(ax, polys, *, lw=1.0):
    """Draw the boundaries of :func:`layout_polygons` on ``ax``: obstacles filled grey, walls
    solid, ports dashed."""
    from matplotlib.collections import PolyCollection

    rings = unpack(polys["obstacle_fill"])
    ax.add_collection(PolyCollection(rings, facecolors="0.6", edgecolors="none", zorder=3))
    ax.plot(*polys["obstacle_edge"].T, "k-", lw=0.7 * lw, zorder=4)
    ax.plot(*polys["wall"].T, "k-", lw=lw, zorder=4)
    ax.plot(*polys["ports"].T, "k--", lw=0.6 * lw, zorder=4)


# ------------------------------------------------------------------ flow grid
def speed_grid(field, layout, box=None, step=0.5 * UM, z=None):
    """Velocity on a regular grid of the plane ``z`` (default mid-height).

    Parameters
    ----------
    field : FlowField
        Anything with ``velocity((N, 3)) -> (N, 3)`` (NaN outside the fluid).
    layout : Layout
        Gives the default box (its bounding box) and height.
    box : (x0, y0, x1, y1), optional
        Region (m).
    step : float
        Grid spacing (m).

    Returns
    -------
    dict
        ``x``, ``y`` (um, 1D), ``speed``, ``ux``, ``uy`` ((ny, nx), mm/s, NaN outside).
    """
    x0, y0, x1, y1 = layout.bbox() if box is None else box
    z = layout.height / 2 if z is None else z
    xs = np.linspace(x0, x1, max(2, int(round((x1 - x0) / step)) + 1))
    ys = np.linspace(y0, y1, max(2, int(round((y1 - y0) / step)) + 1))
    X, Y = np.meshgrid(xs, ys)
    u = field.velocity(np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)]))
    u = u.reshape(X.shape + (3,)) / MM_S
    return {
        "x": xs / UM,
        "y": ys / UM,
        "speed": np.linalg.norm(u, axis=-1),
        "ux": u[..., 0],
        "uy": u[..., 1],
    }


def speed_norm(vmax, vmin=None):
    """Colour scale of speeds (mm/s): linear from 0, or logarithmic from ``vmin``."""
    from matplotlib.colors import LogNorm, Normalize

    return Normalize(0.0, vmax) if vmin is None else LogNorm(vmin, vmax)


def draw_speed(ax, x, y, speed, ux=None, uy=None, *, norm=None, density=1.0, stream="w"):
    """Filled speed contours (mm/s) and, given ``ux, uy``, streamlines; returns the contours.

    ``norm`` (:func:`speed_norm`) defaults to linear up to the largest speed.
    """
    from matplotlib.colors import LogNorm

    norm = speed_norm(float(np.nanmax(speed))) if norm is None else norm
    if isinstance(norm, LogNorm):
        levels = np.geomspace(norm.vmin, norm.vmax, 25)
    else:
        levels = np.linspace(norm.vmin, norm.vmax, 25)
    sp = np.clip(speed, levels[0], levels[-1])
    cs = ax.contourf(x, y, sp, levels=levels, norm=norm, cmap=FLUID_CMAP, zorder=1)
    if ux is not None:
        ax.streamplot(
            x,
            y,
            np.ma.masked_invalid(ux),
            np.ma.masked_invalid(uy),
            color=stream,
            density=density,
            linewidth=0.5,
            arrowsize=0.6,
            zorder=2,
        )
    ax.set_facecolor("0.6")  # solids: the obstacles are filled with the same grey
    return cs


# ------------------------------------------------------------------ files
def save_data(stem, arrays, summary):
    """Write ``stem.npz`` and ``stem.json`` (atomically); return the npz path."""
    npz = stem + ".npz"
    atomic_savez(npz, **arrays)
    atomic_write_text(stem + ".json", json.dumps(summary, indent=1))
    return npz
