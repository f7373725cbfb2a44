"""Parametrised layouts used by the case studies: a straight channel, a U-sieve trap
(paper Fig. 3) and a staggered post array (paper Fig. 4). All lengths in metres.

Each builder attaches its typed parameter record to the layout (:attr:`Layout.spec`:
:class:`StraightChannelParams`, :class:`SieveTrapParams`, :class:`PostArrayParams`); read it
with ``layout.params_of(PostArrayParams)``. ``layout.params`` is the same record as a dict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, ParameterError, check_int, check_positive, check_range
from .layout import BuilderParams, Layout, Obstacle, Port, RefineZone, size_for_gap
from .shapes import Circle, Ellipse, Polygon, Rectangle, Union

UM = 1e-6


@dataclass(frozen=True)
class StraightChannelParams(BuilderParams):
    """The parameters of a :func:`straight_channel` layout (m)."""

    builder = "straight_channel"
    length: float
    width: float
    height: float


@dataclass(frozen=True)
class SieveTrapParams(BuilderParams):
    """The parameters of a :func:`sieve_trap` layout (m; see its arguments)."""

    builder = "sieve_trap"
    chamber_radius: float
    height: float
    channel_width: float
    channel_length: float
    sieve_width: float
    sieve_depth: float
    wall_thickness: float
    aperture_width: float
    aperture_offset: float
    sieve_center: tuple[float, float]
    mouth_size: float | None = None
    stream_size: float | None = None

    @property
    def aperture_x(self) -> float:
        """x of the aperture's centre (m)."""
        return self.sieve_center[0] + self.aperture_offset

    @property
    def mouth_y(self) -> float:
        """|y| (m) of the vertical edges where the channels' side walls meet the chamber."""
        return _mouth_y(self.chamber_radius, self.channel_width)


def _mouth_y(R: float, w: float) -> float:
    return math.sqrt(R**2 - (w / 2) ** 2)


@dataclass(frozen=True)
class PostArrayParams(BuilderParams):
    """The parameters of a :func:`post_array` layout (m, radians), defaults resolved.

    ``post_radii`` are the posts' semi-axes (rx, ry) before rotation, ``centres`` the
    (x, y) of every post kept (wall bumps included).
    """

    builder = "post_array"
    post_radii: tuple[float, float]
    post_angle: float
    gap: float
    row_shift: float
    n_rows: int
    n_posts: int
    lateral_period: float
    row_period: float
    height: float
    inlet_length: float
    outlet_length: float
    centres: tuple[tuple[float, float], ...]

    def as_dict(self) -> dict:
        """The record as ``layout.params`` (``centres`` as a list, as it always was)."""
        return super().as_dict() | {"centres": list(self.centres)}

    @property
    def width(self) -> float:
        """Channel width between the side walls, ``n_posts * lateral_period`` (m)."""
        return self.n_posts * self.lateral_period

    @property
    def bump(self) -> float:
        """Lateral displacement per row of a bumping particle, ``row_shift *
        lateral_period`` (m)."""
        return self.row_shift * self.lateral_period

    def row_starts(self) -> np.ndarray:
        """x of each row's upstream cell boundary (m)."""
        return self.inlet_length + np.arange(self.n_rows) * self.row_period

    def row_centres(self) -> np.ndarray:
        """x of each row's post centres (m)."""
        return self.inlet_length + (np.arange(self.n_rows) + 0.5) * self.row_period

    def row_offsets(self) -> np.ndarray:
        """Lateral shift of each row's posts, ``(i * eps * lambda) mod lambda`` (m)."""
        lam = self.lateral_period
        return (np.arange(self.n_rows) * self.row_shift * lam) % lam


def straight_channel(length: float, width: float, height: float, *, name: str = "channel"):
    """A rectangular duct along +x: ``[0, length] x [0, width] x [0, height]``.

    Inlet ``inlet`` at x = 0, outlet ``outlet`` at x = length.
    """
    L = check_positive("length", length, unit="m")
    W = check_positive("width", width, unit="m")
    H = check_positive("height", height, unit="m")
    return Layout(
        outline=Rectangle(0.0, 0.0, L, W),
        height=H,
        inlets=(Port("inlet", (0.0, 0.0), (0.0, W)),),
        outlets=(Port("outlet", (L, 0.0), (L, W)),),
        min_gap=min(W, H),
        name=name,
        spec=StraightChannelParams(length=L, width=W, height=H),
    )


def sieve_trap(
    *,
    chamber_radius: float = 80 * UM,
    height: float = 20 * UM,
    channel_width: float = 20 * UM,
    channel_length: float = 40 * UM,
    sieve_width: float = 30 * UM,
    sieve_depth: float = 15 * UM,
    wall_thickness: float = 3 * UM,
    aperture_width: float = 0.8 * UM,
    aperture_offset: float = 0.0,
    sieve_center: tuple[float, float] = (0.0, 0.0),
    mouth_size: float | None = None,
    stream_size: float | None = None,
    name: str = "sieve_trap",
):
    """A circular chamber with an inlet channel on top and an outlet below (flow along -y),
    holding a U-shaped sieve that opens upstream and has one aperture in its bottom bar.

    Parameters
    ----------
    chamber_radius, height : float
        Chamber radius and device height (m); the paper's trap is 80 um x 20 um.
    channel_width, channel_length : float
        Width and length (beyond the chamber's rim) of the inlet and outlet channels (m).
    sieve_width, sieve_depth, wall_thickness : float
        Outer width of the U (along x), length of its arms (along +y, upstream) and the
        thickness of its walls (m).
    aperture_width : float
        Width of the single gap in the bottom bar (m). Narrower than a cell's minor diameter
        (1 um for E. coli) so that a cell can be held.
    aperture_offset : float
        Position of the aperture's centre along the bar, relative to the sieve's centre (m).
    sieve_center : (float, float)
        Centre of the bottom bar (m).
    mouth_size : float or None
        Mesh size (m) within ``mouth_size`` of the four vertical edges where the channels
        meet the chamber, graded away from them by the mesh's grading; ``None`` leaves them
        at ``h_max``. These edges are re-entrant corners of the fluid, where the Stokes
        velocity gradient is singular (it grows as ``r^-0.46`` at a 270 deg corner) and
        Taylor-Hood's pointwise divergence error concentrates: on a coarse mesh the
        streamlines leaving the inlet channel carry it into the chamber.
    stream_size : float or None
        Mesh size (m) along the inlet stream's way to the sieve, graded beyond: over the
        inlet channel (a disc of radius ``max(channel_length, channel_width) / 2`` at its
        middle), where its jet spreads into the chamber (radius ``1.25 channel_width``,
        centred ``channel_width / 2`` inside the mouth) and before the sieve's opening
        (radius ``sieve_width / 2``, centred that far above the arms' tips); ``None``
        leaves them at ``h_max``. A streamline's place in the chamber is set by its share of
        the flux on this way (a cell 0.1 um off the axis is carried to one side of the U or
        the other), so these regions carry the field error into every path.

    Boundary groups: ``inlet``, ``outlet``, ``wall``, ``sieve``, ``floor``, ``ceiling``.
    """
    R = check_positive("chamber_radius", chamber_radius, unit="m")
    H = check_positive("height", height, unit="m")
    w = check_positive("channel_width", channel_width, unit="m")
    Lc = check_positive("channel_length", channel_length, unit="m")
    Ws = check_positive("sieve_width", sieve_width, unit="m")
    D = check_positive("sieve_depth", sieve_depth, unit="m")
    t = check_positive("wall_thickness", wall_thickness, unit="m")
    g = check_positive("aperture_width", aperture_width, unit="m")
    check_range("channel_width", w, 0.0, 2 * R, lo_open=True, hi_open=True, unit="m")
    if D <= t:
        raise ParameterError("sieve_depth", D, f"> wall_thickness = {t:g} m")
    inner = Ws - 2 * t
    if inner <= g:
        raise ParameterError("aperture_width", g, f"< sieve_width - 2*wall_thickness = {inner:g} m")
    xa_max = inner / 2 - g / 2
    check_range("aperture_offset", aperture_offset, -xa_max, xa_max, unit="m")
    xc, yc = float(sieve_center[0]), float(sieve_center[1])
    xl, xr = xc - Ws / 2, xc + Ws / 2
    yb, yt = yc - t / 2, yc - t / 2 + D
    corners = np.array([[xl, yb], [xr, yb], [xl, yt], [xr, yt]])
    clearance = R - np.linalg.norm(corners, axis=1).max()
    if clearance <= 0:
        raise GeometryError(
            "sieve_center / sieve_width / sieve_depth",
            (xc, yc, Ws, D),
            f"a sieve inside the chamber of radius {R:g} m",
        )
    xa = xc + aperture_offset
    left = Polygon(
        ((xl, yb), (xa - g / 2, yb), (xa - g / 2, yb + t), (xl + t, yb + t), (xl + t, yt), (xl, yt))
    )
    right = Polygon(
        ((xa + g / 2, yb), (xr, yb), (xr, yt), (xr - t, yt), (xr - t, yb + t), (xa + g / 2, yb + t))
    )
    ytop = R + Lc
    outline = Union(
        (
            Circle(0.0, 0.0, R),
            Rectangle(-w / 2, 0.0, w / 2, ytop),
            Rectangle(-w / 2, -ytop, w / 2, 0.0),
        )
    )
    min_gap = min(g, clearance, w, H)
    zones = (RefineZone(xa, yc, radius=max(g, t / 2), size=size_for_gap(g)),)
    zones += _sieve_zones(R, w, Lc, Ws, (xc, yt), mouth_size, stream_size)
    return Layout(
        outline=outline,
        height=H,
        inlets=(Port("inlet", (-w / 2, ytop), (w / 2, ytop)),),
        outlets=(Port("outlet", (-w / 2, -ytop), (w / 2, -ytop)),),
        obstacles=(Obstacle(left, "sieve"), Obstacle(right, "sieve")),
        min_gap=min_gap,
        obstacle_size=min(t / 2, H / 4),
        refine=zones,
        name=name,
        spec=SieveTrapParams(
            chamber_radius=R,
            height=H,
            channel_width=w,
            channel_length=Lc,
            sieve_width=Ws,
            sieve_depth=D,
            wall_thickness=t,
            aperture_width=g,
            aperture_offset=aperture_offset,
            sieve_center=(xc, yc),
            mouth_size=mouth_size,
            stream_size=stream_size,
        ),
    )


def _sieve_zones(R, w, Lc, Ws, tips, mouth_size, stream_size) -> tuple[RefineZone, ...]:
    """The refinement zones of :func:`sieve_trap`'s ``mouth_size`` and ``stream_size``
    (``tips``: the sieve's centre x and the y of its arms' tips)."""
    ym = _mouth_y(R, w)  # where the channels' side walls meet the chamber
    zones = ()
    if mouth_size is not None:
        h = check_positive("mouth_size", mouth_size, unit="m")
        zones += tuple(
            RefineZone(sx * w / 2, sy * ym, radius=h, size=h) for sy in (1, -1) for sx in (-1, 1)
        )
    if stream_size is not None:
        h = check_positive("stream_size", stream_size, unit="m")
        zones += (
            RefineZone(0.0, ym + Lc / 2, radius=max(Lc, w) / 2, size=h),
            RefineZone(0.0, ym - w / 2, radius=1.25 * w, size=h),
            RefineZone(tips[0], tips[1] + Ws / 2, radius=Ws / 2, size=h),
        )
    return zones


def _min_distance(a: np.ndarray, b: np.ndarray) -> float:
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(d.min())


def _post_outline(rx: float, ry: float, angle: float, n: int = 256) -> np.ndarray:
    s = np.linspace(0, 2 * np.pi, n, endpoint=False)
    c, si = math.cos(angle), math.sin(angle)
    x, y = rx * np.cos(s), ry * np.sin(s)
    return np.column_stack([c * x - si * y, si * x + c * y])


def _wall_post(shape, cx, cy, half_x, half_y, W, G):
    """The post, a post bridged to a side wall, or None (see :func:`post_array`)."""
    if cy - half_y >= G and cy + half_y <= W - G:
        return shape
    if cy < W / 2:  # near the wall y = 0
        if cy >= 0:
            return Union((shape, Rectangle(cx - half_x, -G, cx + half_x, cy)))
        return shape if cy + half_y >= G else None
    if cy <= W:
        return Union((shape, Rectangle(cx - half_x, cy, cx + half_x, W + G)))
    return shape if W - (cy - half_y) >= G else None


def post_radii(post_diameter, post_axes) -> tuple[float, float]:
    """Semi-axes ``(rx, ry)`` (m) of a post given by exactly one of ``post_diameter`` (a
    circle) and ``post_axes`` (an ellipse's full axes, before rotation)."""
    if (post_diameter is None) == (post_axes is None):
        raise ParameterError(
            "post_diameter / post_axes", (post_diameter, post_axes), "exactly one of them given"
        )
    if post_axes is not None:
        rx = check_positive("post_axes[0]", post_axes[0], unit="m") / 2
        return rx, check_positive("post_axes[1]", post_axes[1], unit="m") / 2
    r = check_positive("post_diameter", post_diameter, unit="m") / 2
    return r, r


def post_array(
    *,
    post_diameter: float | None = 8 * UM,
    post_axes: tuple[float, float] | None = None,
    post_angle: float = 0.0,
    gap: float = 4 * UM,
    row_shift: float = 0.1,
    n_rows: int = 20,
    n_posts: int = 4,
    lateral_period: float | None = None,
    row_period: float | None = None,
    height: float = 10 * UM,
    inlet_length: float = 20 * UM,
    outlet_length: float = 20 * UM,
    name: str = "post_array",
):
    """A staggered post array (deterministic lateral displacement type), flow along +x.

    Rows of posts stand at x = inlet_length + (i + 1/2) * row_period; in a row, posts are
    spaced ``lateral_period`` along y; row i is shifted by ``i * row_shift * lateral_period``
    in +y (wrapping). Side walls at y = 0 and y = n_posts * lateral_period. A post that comes
    closer than one gap to a side wall is joined to the wall by a bridge as wide as the post (a
    wall bump), so no gap narrower than ``gap`` and no cusp is left; a post whose centre lies
    beyond the wall is kept as a cap only if the cap is at least one gap high.

    Parameters
    ----------
    post_diameter : float or None
        Circular posts of this diameter (m); give ``post_axes`` instead for ellipses.
    post_axes : (float, float), optional
        Full axes (m) of elliptical posts, before rotation.
    post_angle : float
        Counter-clockwise rotation of elliptical posts (radians).
    gap : float
        Edge-to-edge gap between neighbouring posts of a row (m), along y.
    row_shift : float
        Row-shift fraction eps in (0, 1).
    n_rows, n_posts : int
        Number of rows (along the flow) and posts per row.
    lateral_period, row_period : float, optional
        Centre-to-centre spacings (m); defaults: post extent + gap.
    height, inlet_length, outlet_length : float
        Device height and the empty lengths before and after the array (m).
    """
    rx, ry = post_radii(post_diameter, post_axes)
    G = check_positive("gap", gap, unit="m")
    eps = check_range("row_shift", row_shift, 0.0, 1.0, lo_open=True, hi_open=True)
    n_rows = check_int("n_rows", n_rows, 1)
    n_posts = check_int("n_posts", n_posts, 1)
    H = check_positive("height", height, unit="m")
    Lin = check_positive("inlet_length", inlet_length, unit="m")
    Lout = check_positive("outlet_length", outlet_length, unit="m")
    ring = _post_outline(rx, ry, post_angle)
    ext_x, ext_y = np.ptp(ring[:, 0]), np.ptp(ring[:, 1])
    lam = ext_y + G if lateral_period is None else check_positive("lateral_period", lateral_period)
    lrow = ext_x + G if row_period is None else check_positive("row_period", row_period)
    if lam <= ext_y:
        raise GeometryError(
            "lateral_period",
            lam,
            f"> the post's lateral extent {ext_y:g} m (post wider than its cell)",
        )
    if lrow <= ext_x:
        raise GeometryError(
            "row_period",
            lrow,
            f"> the post's streamwise extent {ext_x:g} m (posts of a row would touch the next row)",
        )
    W = n_posts * lam
    shape_of = (
        (lambda cx, cy: Circle(cx, cy, rx))
        if post_axes is None
        else (lambda cx, cy: Ellipse(cx, cy, rx, ry, post_angle))
    )
    obstacles, centres = [], []
    half_y = ext_y / 2
    for i in range(n_rows):
        cx = Lin + (i + 0.5) * lrow
        shift = (i * eps * lam) % lam
        for j in range(-1, n_posts + 1):
            cy = (j + 0.5) * lam + shift
            post = _wall_post(shape_of(cx, cy), cx, cy, ext_x / 2, half_y, W, G)
            if post is not None:
                obstacles.append(Obstacle(post, "post"))
                centres.append((cx, cy))
    if not obstacles:
        raise GeometryError("n_posts", n_posts, "enough posts per row to hold at least one post")
    # Smallest gap between neighbouring posts (same row, next row) measured on the outlines.
    neigh = [(0.0, lam), (lrow, eps * lam), (lrow, eps * lam - lam), (lrow, eps * lam + lam)]
    min_gap = min(_min_distance(ring, ring + np.array(d)) for d in neigh)
    min_gap = min(min_gap, H, G)
    L = Lin + n_rows * lrow + Lout
    return Layout(
        outline=Rectangle(0.0, 0.0, L, W),
        height=H,
        inlets=(Port("inlet", (0.0, 0.0), (0.0, W)),),
        outlets=(Port("outlet", (L, 0.0), (L, W)),),
        obstacles=tuple(obstacles),
        min_gap=min_gap,
        name=name,
        spec=PostArrayParams(
            post_radii=(rx, ry),
            post_angle=post_angle,
            gap=G,
            row_shift=eps,
            n_rows=n_rows,
            n_posts=n_posts,
            lateral_period=lam,
            row_period=lrow,
            height=H,
            inlet_length=Lin,
            outlet_length=Lout,
            centres=tuple(centres),
        ),
    )
