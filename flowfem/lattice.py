"""The unit cell of a DLD post lattice: its vectors, its post, and the map into it.

A deterministic-lateral-displacement array is a lattice of posts. Rows stand ``lambda_r``
apart along the flow (x); in a row, posts stand ``lambda`` apart along y; each row is shifted
by ``eps * lambda`` in +y against the previous one. The post centres are therefore

    c(n1, n2) = n1 a1 + n2 a2,    a1 = (lambda_r, eps lambda),   a2 = (0, lambda),

with the same convention as :func:`flowfem.geometry.post_array` (row i shifted by
``i * eps * lambda``). The fundamental cell is the parallelogram

    P = { s1 a1 + s2 a2 : -1/2 <= s1, s2 < 1/2 }

centred on the post ``c(0, 0) = 0``, times ``0 <= z <= height``. Its faces ``s1 = -1/2`` and
``s1 = +1/2`` ("left", "right", the planes ``x = -+lambda_r / 2``) are images of each other
under ``a1``; its faces ``s2 = -1/2`` and ``s2 = +1/2`` ("front", "back", parallel to
``a1``) under ``a2``. A point ``p`` of the unfolded plane maps into ``P`` by
``p - n1 a1 - n2 a2`` with ``n1 = round(s1)``, ``n2 = round(s2)`` (:meth:`LatticeCell.wrap`),
and a flow that is periodic on the lattice takes the same value there.

Reference: the periodic unit-cell method for DLD arrays, e.g. Vernekar et al., Lab Chip 17,
3318 (2017).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import GeometryError, ParameterError, check_positive, check_range
from .geometry.shapes import Circle, Ellipse, Polygon, Shape

POST_SHAPES = (Circle, Ellipse, Polygon)


def support(post: Shape, nx: float, ny: float) -> float:
    """Support function ``max_{p in post} p . n`` of a post about the origin (m), for a unit
    normal ``(nx, ny)``: exact for :class:`Circle`, :class:`Ellipse` and :class:`Polygon`."""
    if isinstance(post, Circle):
        return post.cx * nx + post.cy * ny + post.r
    if isinstance(post, Ellipse):
        c, s = math.cos(post.angle), math.sin(post.angle)
        u, v = c * nx + s * ny, -s * nx + c * ny
        return post.cx * nx + post.cy * ny + math.hypot(post.rx * u, post.ry * v)
    if isinstance(post, Polygon):
        v = np.asarray(post.vertices)
        return float((v[:, 0] * nx + v[:, 1] * ny).max())
    raise ParameterError(
        "post", type(post).__name__, "a Circle, Ellipse or Polygon centred in its cell"
    )


@dataclass(frozen=True)
class LatticeCell:
    """One periodic cell of a post lattice (SI units: m; ``row_shift`` dimensionless).

    Parameters
    ----------
    row_period : float
        ``lambda_r``, centre-to-centre distance of the rows along the flow (m).
    lateral_period : float
        ``lambda``, centre-to-centre distance of the posts of a row (m).
    row_shift : float
        ``eps`` in (0, 1): the lateral shift of a row against the previous one, as a fraction
        of ``lambda``.
    height : float
        Channel height (m); no-slip floor ``z = 0`` and ceiling ``z = height``.
    post : Circle, Ellipse or Polygon
        The post's outline, centred near the origin (the cell's centre). It must lie inside
        the cell with a fluid gap on every side (checked exactly with its support function).
    """

    row_period: float
    lateral_period: float
    row_shift: float
    height: float
    post: Shape

    def __post_init__(self):
        check_positive("row_period", self.row_period, unit="m")
        check_positive("lateral_period", self.lateral_period, unit="m")
        check_range("row_shift", self.row_shift, 0.0, 1.0, lo_open=True, hi_open=True)
        check_positive("height", self.height, unit="m")
        if not isinstance(self.post, POST_SHAPES):
            raise ParameterError("post", type(self.post).__name__, "a Circle, Ellipse or Polygon")
        for name, (nx, ny), half in self.half_widths():
            reach = max(support(self.post, nx, ny), support(self.post, -nx, -ny))
            if reach >= half:
                raise GeometryError(
                    "post",
                    f"reaches {reach:.4g} m from the centre toward the {name} faces",
                    f"< {half:.4g} m, half the cell's width there (the post must not touch "
                    "its images)",
                )

    @property
    def a1(self) -> np.ndarray:
        """Lattice vector from one row's post to the next row's: ``(lambda_r, eps lambda)``."""
        return np.array([self.row_period, self.row_shift * self.lateral_period])

    @property
    def a2(self) -> np.ndarray:
        """Lattice vector between the posts of a row: ``(0, lambda)``."""
        return np.array([0.0, self.lateral_period])

    @property
    def area(self) -> float:
        """Area of the cell in the plane, ``lambda_r lambda`` (m^2)."""
        return self.row_period * self.lateral_period

    def half_widths(self):
        """``(faces, unit normal, half width)`` of the two face pairs: the cell is
        ``|x . n| < half`` for both."""
        lr, lam, eps = self.row_period, self.lateral_period, self.row_shift
        na = math.hypot(lr, eps * lam)
        return (
            ("left/right", (1.0, 0.0), lr / 2),
            ("front/back", (-eps * lam / na, lr / na), lr * lam / (2 * na)),
        )

    @property
    def narrow_width(self) -> float:
        """The cell's narrower width (m): the smaller distance between opposite faces."""
        return min(2.0 * half for _, _, half in self.half_widths())

    def corners(self) -> np.ndarray:
        """The cell's corners in the plane, counter-clockwise from ``-(a1 + a2)/2`` (4, 2)."""
        a1, a2 = self.a1, self.a2
        return np.array([-a1 - a2, a1 - a2, a1 + a2, a2 - a1]) / 2

    def fractional(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Lattice coordinates ``(s1, s2)`` of points ``(N, >= 2)``: ``p = s1 a1 + s2 a2``."""
        p = np.asarray(points, dtype=float)
        s1 = p[..., 0] / self.row_period
        s2 = (p[..., 1] - s1 * self.row_shift * self.lateral_period) / self.lateral_period
        return s1, s2

    def wrap(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Map points (N, 3) of the unfolded lattice into the cell.

        Returns ``(wrapped (N, 3), offsets (N, 2) int64)`` with
        ``points = wrapped + n1 a1 + n2 a2`` for ``(n1, n2) = offsets``; z is unchanged."""
        p = np.array(points, dtype=float, ndmin=2)
        s1, s2 = self.fractional(p)
        n1 = np.floor(s1 + 0.5)
        n2 = np.floor(s2 + 0.5)
        w = p.copy()
        w[:, 0] -= n1 * self.row_period
        w[:, 1] -= n1 * self.row_shift * self.lateral_period + n2 * self.lateral_period
        return w, np.column_stack([n1, n2]).astype(np.int64)

    def unwrap(self, wrapped, offsets) -> np.ndarray:
        """Inverse of :meth:`wrap`: ``wrapped + n1 a1 + n2 a2`` (N, 3)."""
        w = np.array(wrapped, dtype=float, ndmin=2).copy()
        o = np.asarray(offsets, dtype=float).reshape(-1, 2)
        w[:, 0] += o[:, 0] * self.row_period
        w[:, 1] += o[:, 0] * self.row_shift * self.lateral_period + o[:, 1] * self.lateral_period
        return w

    def as_dict(self) -> dict:
        """JSON-ready description (for metadata and cache keys)."""
        post = {"shape": type(self.post).__name__, **_plain(self.post)}
        return {
            "row_period": self.row_period,
            "lateral_period": self.lateral_period,
            "row_shift": self.row_shift,
            "height": self.height,
            "post": post,
        }


def cell_from_dict(d: dict) -> LatticeCell:
    """Inverse of :meth:`LatticeCell.as_dict` (e.g. from a saved field's metadata)."""
    post = dict(d["post"])
    kind = {c.__name__: c for c in POST_SHAPES}.get(post.pop("shape", None))
    if kind is None:
        raise ParameterError("post.shape", d["post"].get("shape"), "Circle, Ellipse or Polygon")
    if kind is Polygon:
        post["vertices"] = tuple(tuple(v) for v in post["vertices"])
    keys = ("row_period", "lateral_period", "row_shift", "height")
    return LatticeCell(*(float(d[k]) for k in keys), kind(**post))


def _plain(post: Shape) -> dict:
    from dataclasses import asdict

    d = asdict(post)
    if "vertices" in d:
        d["vertices"] = [list(v) for v in d["vertices"]]
    return d


def circular_post_cell(
    *, post_diameter: float, gap: float, row_shift: float, height: float
) -> LatticeCell:
    """The square lattice of circular posts of a DLD design: ``lambda = lambda_r = D + G``."""
    return dld_lattice_cell(
        post_diameter=post_diameter, gap=gap, row_shift=row_shift, height=height
    )


def dld_lattice_cell(
    *,
    post_diameter: float | None = 8e-6,
    post_axes: tuple[float, float] | None = None,
    post_angle: float = 0.0,
    gap: float = 4e-6,
    row_shift: float = 0.1,
    height: float = 10e-6,
    lateral_period: float | None = None,
    row_period: float | None = None,
) -> LatticeCell:
    """The unit cell of the lattice that :func:`flowfem.geometry.post_array` repeats.

    Same parameters and defaults (m, radians), the same post outline and the same periods:
    ``lambda = (lateral extent of the post) + gap`` and ``lambda_r = (streamwise extent) +
    gap`` unless given, so that a lattice case and a finite array of the same design share
    their geometry."""
    from .geometry.builders import _post_outline, post_radii

    rx, ry = post_radii(post_diameter, post_axes)
    if post_axes is not None:
        if not math.isfinite(post_angle):
            raise ParameterError("post_angle", post_angle, "a finite angle in radians")
        post = Ellipse(0.0, 0.0, rx, ry, float(post_angle))
    else:
        post = Circle(0.0, 0.0, rx)
    g = check_positive("gap", gap, unit="m")
    ring = _post_outline(rx, ry, post_angle if post_axes is not None else 0.0)
    lam = np.ptp(ring[:, 1]) + g if lateral_period is None else lateral_period
    lrow = np.ptp(ring[:, 0]) + g if row_period is None else row_period
    lam = check_positive("lateral_period", lam, unit="m")
    lrow = check_positive("row_period", lrow, unit="m")
    return LatticeCell(float(lrow), float(lam), row_shift, height, post)
