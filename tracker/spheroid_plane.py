"""Contact geometry of a spheroidal cell against a plane: the exact gap and the paper's eq. 17.

The cell (:mod:`tracker.shape` conventions) is the spheroid ``(x - c)^T A^{-1} (x - c) <= 1``,
``A = a^2 I + (b^2 - a^2) p p^T``, with centre ``c``, unit orientation ``p`` (symmetry axis,
semi-axis ``b``) and equatorial semi-axis ``a``. The wall is a plane through ``q`` with unit
normal ``n_w`` into the fluid: for a curved wall, the tangent plane at the wall point nearest
the centre (:func:`tracker.walls.wall_point`).

Exact test. The support function gives the spheroid's extent along ``-n_w``,
``S = sqrt(n_w^T A n_w) = sqrt(a^2 + (b^2 - a^2) (n_w . p)^2)``, so the gap (least distance of
the surface to the plane, negative for penetration) is ``n_w . (c - q) - S`` and the touching
point is ``c - A n_w / S``, where the surface normal is ``-n_w``. Contact iff ``gap <= 0``.

Eq. 17. ``h_p = n_w . (c - q)`` is the centre's height; the near-wall region is
``h_p < max(a, b)`` (the semi-major axis: ``b`` for the paper's rods). Contact iff
``h_p <= h_c = sqrt(a^2 sin^2 th + b^2 cos^2 th) |n_w . n_c|``, where here the contact
direction ``n_c`` is the unit vector from the centre to the exact touching point and ``th``
the angle between ``n_c`` and ``p``. With ``th`` the *geometric* angle, the radical exceeds the
true centre-to-point distance (it is exact only if ``th`` is the eccentric anomaly), so eq. 17
reports contact in a band ``S < h_p <= h_c`` where there is none; it is exact for a sphere and
for the cell exactly flat or upright. With ``direction="normal"`` (``n_c = -n_w``, the
"vertically projected" reading) ``h_c = S`` and eq. 17 is exact.

Mode (Fig. 2). ``"standing"`` if the touching point lies within ``mode_angle`` (default 45
degrees) of a pole in the parametric (eccentric-anomaly) latitude, i.e. its axial coordinate
exceeds ``b cos(mode_angle)``: equivalently ``b |n_w . p| / S > cos(mode_angle)``; else
``"lying"``. For a sphere this is the geometric ``|cos th| > cos 45``. The geometric angle is
not used because for a rod it places the boundary near the middle (for ``beta = 4`` the point
at ``th = 45`` deg has axial coordinate ``0.24 b``: a rod tilted 4 degrees would "stand").
Mode codes ``LYING = 1``, ``STANDING = 2`` are those of :mod:`tracker.contacts`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.integrate import quad

from flowfem.errors import ParameterError, check_choice, check_int, check_positive, check_range

from .contacts import LYING, STANDING
from .result import CONTACT_NAMES

__all__ = [
    "LYING",
    "STANDING",
    "Eq17Contact",
    "eq17_agreement",
    "eq17_disagreement_expected",
    "exact_contact",
    "nb_paper_contact",
    "nb_spheroid_plane_gap",
    "paper_contact",
    "spheroid_plane_gap",
]

_MODES = np.array(["", *CONTACT_NAMES[1:]])  # mode code -> name ("" for no contact)


@njit(cache=True)
def nb_spheroid_plane_gap(cx, cy, cz, px, py, pz, a, b, qx, qy, qz, nx, ny, nz):
    """``(gap, xx, xy, xz)``: exact signed gap and touching point (unit ``p``, ``n``)."""
    c = nx * px + ny * py + nz * pz
    k = (b - a) * (b + a) * c
    s = math.sqrt(a * a + k * c)
    gap = nx * (cx - qx) + ny * (cy - qy) + nz * (cz - qz) - s
    a2 = a * a
    return (
        gap,
        cx - (a2 * nx + k * px) / s,
        cy - (a2 * ny + k * py) / s,
        cz - (a2 * nz + k * pz) / s,
    )


@njit(cache=True)
def _eq17(h_p, c, a, b, normal_dir, cos_mode):
    """``(in_contact, h_c, mode)`` from the height and ``c = n_w . p`` (shared by all paths)."""
    c = min(abs(c), 1.0)
    s2 = a * a + (b - a) * (b + a) * c * c
    s = math.sqrt(s2)
    if normal_dir:
        h_c = s
    else:
        par, perp = b * b * c, a * a * math.sqrt(max(0.0, 1.0 - c * c))  # s * (touching point)
        r = math.hypot(par, perp)
        cos_t, sin_t = par / r, perp / r
        h_c = math.sqrt(a * a * sin_t * sin_t + b * b * cos_t * cos_t) * s2 / r
    inside = h_p < max(a, b) and h_p <= h_c
    return inside, h_c, STANDING if b * c > cos_mode * s else LYING


@njit(cache=True)
def nb_paper_contact(cx, cy, cz, px, py, pz, a, b, qx, qy, qz, nx, ny, nz, normal_dir, cos_mode):
    """``(in_contact, h_p, h_c, mode)`` of eq. 17 (unit ``p``, ``n``; mode LYING/STANDING)."""
    h_p = nx * (cx - qx) + ny * (cy - qy) + nz * (cz - qz)
    inside, h_c, mode = _eq17(h_p, nx * px + ny * py + nz * pz, a, b, normal_dir, cos_mode)
    return inside, h_p, h_c, mode


@njit(cache=True)
def _eq17_many(h_p, c, a, b, normal_dir, cos_mode):
    n = h_p.shape[0]
    inside, h_c, mode = np.empty(n, np.bool_), np.empty(n), np.empty(n, np.int64)
    for i in range(n):
        inside[i], h_c[i], mode[i] = _eq17(h_p[i], c[i], a, b, normal_dir, cos_mode)
    return inside, h_c, mode


def _vec(name, x, unit=False):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, x, "an array of shape (..., 3)") from None
    if arr.ndim < 1 or arr.shape[-1] != 3 or not np.all(np.isfinite(arr)):
        raise ParameterError(name, x, "an array of shape (..., 3) of finite numbers")
    if unit:
        length = np.linalg.norm(arr, axis=-1, keepdims=True)
        if np.any(length <= 0.0):
            raise ParameterError(name, x, "nonzero vectors (they are normalised)")
        arr = arr / length
    return arr


def _inputs(center, p, a, b, plane_point, n_w):
    vs = [
        _vec("center", center),
        _vec("p", p, unit=True),
        _vec("plane_point", plane_point),
        _vec("n_w", n_w, unit=True),
    ]
    a, b = check_positive("a", a, unit="m"), check_positive("b", b, unit="m")
    lead = np.broadcast_shapes(*(v.shape[:-1] for v in vs))
    c, p, q, n = (np.broadcast_to(v, lead + (3,)) for v in vs)
    return c, p, a, b, q, n, lead


def _out(x, lead):
    return x.item() if lead == () else x


def spheroid_plane_gap(center, p, a, b, plane_point, n_w):
    """Exact signed gap between a spheroid and a plane, and the touching point.

    Parameters
    ----------
    center, p : array_like
        ``(..., 3)`` cell centres (m) and orientations (nonzero; normalised here).
    a, b : float
        Equatorial and axial semi-axes (m), > 0.
    plane_point, n_w : array_like
        ``(..., 3)`` a point of the plane (m) and its normal into the fluid (nonzero).
        All four arrays broadcast together.

    Returns
    -------
    gap : float or numpy.ndarray
        ``n_w . (center - plane_point) - sqrt(n_w^T A n_w)`` (m); negative = penetration.
    point : numpy.ndarray
        ``(..., 3)`` the surface point nearest the plane, ``center - A n_w / sqrt(n_w^T A n_w)``
        (the deepest point when penetrating); unique unless the cell is exactly flat or upright
        on a degenerate axis, and always a minimiser.
    """
    c, p, a, b, q, n, lead = _inputs(center, p, a, b, plane_point, n_w)
    cos = np.sum(n * p, axis=-1)
    k = ((b - a) * (b + a) * cos)[..., None]
    s = np.sqrt(a * a + k[..., 0] * cos)
    gap = np.sum(n * (c - q), axis=-1) - s
    point = c - (a * a * n + k * p) / s[..., None]
    return _out(gap, lead), point


def exact_contact(center, p, a, b, plane_point, n_w):
    """``(in_contact, gap)``: exact ``gap <= 0`` (arguments: :func:`spheroid_plane_gap`)."""
    gap = spheroid_plane_gap(center, p, a, b, plane_point, n_w)[0]
    return (gap <= 0.0) if np.ndim(gap) else bool(gap <= 0.0), gap


class Eq17Contact(NamedTuple):
    """Verdict of eq. 17: contact flag, centre height ``h_p``, ``h_c`` (m) and Fig. 2 mode."""

    in_contact: bool | np.ndarray
    h_p: float | np.ndarray
    h_c: float | np.ndarray
    mode: str | np.ndarray


def paper_contact(
    center, p, a, b, plane_point, n_w, *, direction="contact", mode_angle=45.0, codes=False
):
    """The paper's eq. 17 contact test (module docstring); arguments as :func:`spheroid_plane_gap`.

    Parameters
    ----------
    direction : {"contact", "normal"}
        The contact direction ``n_c``: toward the exact touching point (default), or ``-n_w``.
    mode_angle : float
        Polar cap (degrees, in (0, 90)) of parametric latitude in which a contact is "standing".
    codes : bool
        Return the mode as the integer ``LYING``/``STANDING`` instead of a string.

    Returns
    -------
    Eq17Contact
        ``(in_contact, h_p, h_c, mode)``; scalars for one cell, ``(...)`` arrays for many. The
        mode is that of the point of the cell nearest the wall, also when it does not touch.
    """
    check_choice("direction", direction, ("contact", "normal"))
    ang = check_range("mode_angle", mode_angle, 0.0, 90.0, lo_open=True, hi_open=True)
    c, p, a, b, q, n, lead = _inputs(center, p, a, b, plane_point, n_w)
    h_p = np.sum(n * (c - q), axis=-1).ravel()
    cos = np.sum(n * p, axis=-1).ravel()
    cos_mode = math.cos(math.radians(ang))
    inside, h_c, mode = _eq17_many(h_p, cos, a, b, direction == "normal", cos_mode)
    mode = mode if codes else _MODES[mode]
    parts = (x.reshape(lead) for x in (inside, h_p, h_c, mode))
    return Eq17Contact(*(_out(x, lead) for x in parts))


def _samples(n, rng, beta):
    check_int("n", n, 1)
    beta = check_positive("beta", beta)
    if not isinstance(rng, np.random.Generator):
        raise ParameterError("rng", rng, "a numpy.random.Generator")
    p = rng.normal(size=(n, 3))
    h = rng.uniform(0.0, max(1.0, beta), n)
    return p, h, beta


def eq17_agreement(n, rng, beta=4.0, *, direction="contact"):
    """Fraction of random cells for which eq. 17 and the exact test DISAGREE.

    Cells of ``a = 1``, ``b = beta`` (the fraction is scale-free) with orientations uniform on
    the sphere and centre heights uniform in ``[0, max(a, b))`` (the near-wall region) above
    the plane ``z = 0``. The standard error is ``sqrt(f (1 - f) / n)``; the limit for large
    ``n`` is :func:`eq17_disagreement_expected`.
    """
    p, h, beta = _samples(n, rng, beta)
    centers = np.column_stack([np.zeros(n), np.zeros(n), h])
    args = (centers, p, 1.0, beta, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    eq17 = paper_contact(*args, direction=direction).in_contact
    return float(np.mean(eq17 != exact_contact(*args)[0]))


def eq17_disagreement_expected(beta, *, direction="contact"):
    """The large-``n`` limit of :func:`eq17_agreement`, by quadrature over ``c = |n_w . p|``.

    With ``h`` uniform on ``[0, H)``, ``H = max(a, b)``, and ``c`` uniform on ``[0, 1]``, the
    two tests disagree for ``h`` between ``S(c)`` and ``h_c(c)``: the probability is
    ``int_0^1 |h_c - S| dc / H``. With ``a = 1``, ``w = 1 - c^2``, ``D = w + b^4 c^2``,
    ``h_c = sqrt(w + b^6 c^2) S^2 / D`` and ``S^2 = w + b^2 c^2``.
    """
    b = check_positive("beta", beta)
    check_choice("direction", direction, ("contact", "normal"))
    if direction == "normal":
        return 0.0

    def band(c):
        w = 1.0 - c * c
        s2 = w + b * b * c * c
        return abs(math.sqrt(w + b**6 * c * c) * s2 / (w + b**4 * c * c) - math.sqrt(s2))

    return quad(band, 0.0, 1.0, epsabs=1e-13, epsrel=1e-11, limit=200)[0] / max(1.0, b)
