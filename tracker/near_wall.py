"""Optional near-wall hydrodynamic corrections (``Physics(near_wall=True)``, off by default).

The paper uses free-space drag everywhere. Near a wall the resistance grows; for a sphere of
radius ``r`` whose surface is a gap ``delta`` from a plane wall (centre at ``h = r + delta``):

- perpendicular: Brenner (1961), Chem. Eng. Sci. 16:242, exact series; here the rational
  fit of Bevan & Prieve (2000), J. Chem. Phys. 113:1228,
  ``f_perp = (6 d^2 + 9 d + 2) / (6 d^2 + 2 d)``, ``d = delta / r`` (within 0.71 % of the
  series for all ``d``: tested);
- parallel: Faxen's series ``f_par = 1 / (1 - 9/16 x + 1/8 x^3 - 45/256 x^4 - 1/16 x^5)``,
  ``x = r / h``, valid away from contact, and Goldman, Cox & Brenner (1967), Chem. Eng.
  Sci. 22:637, near contact, ``f_par = -8/15 ln d + 0.9588``; we take the larger of the
  two, which switches at ``d ~ 0.03`` where they cross (continuous).

Spheroids (an approximation, not an exact result): the sphere of the same mean translational
drag (Stokes radius ``r_s = a (2 K11 + K22) / 18``) at the spheroid's surface-to-wall gap.
With the true-shape contact rule (``wall_shape="spheroid"``) that gap is exact
(:mod:`tracker.spheroid_geometry`) within the contact rows' reach of a wall, and never below
``MIN_GAP``; farther away, and with the bead rule, it is the plane formula
``delta = h - sqrt(a^2 + (b^2 - a^2) (p . n)^2)`` at the centre's nearest wall (exact for a
plane wall). With the bead rule a cell in contact may have ``delta < 0`` (the envelope is not
the cell), clamped to ``D_MIN r_s``.

How it enters (``C = P_par / sqrt(f_par) + P_perp / sqrt(f_perp)`` with the projections on
and normal to the nearest wall): the mobility becomes ``C M C`` (overdamped: ``u_p = u_f +
C M C F``; inertial: drag ``C^-1 R C^-1 (u_f - u_p)``), Brownian displacements are ``C`` times
the free ones plus the drift ``dD_perp/dh n dt`` that position-dependent diffusion needs (Ito),
so hindered diffusion and slowed sedimentation come out right for spheres. Left out: the
change of the translational velocity of a force-free cell in a flow (the wall-induced lag of
a sphere in shear, also from Goldman, Cox & Brenner), and the wall's effect on rotation.
The factors are frozen over a step (evaluated after each accepted step).
"""

from __future__ import annotations

import math

from numba import njit, types

from flowfem.numba_units import unit

from . import fem_walls as _fem_walls  # noqa: F401 - registers the FEM wall record
from .dynamics import BETA, FB_W, K11, K22, A
from .state import q_at, x_at
from .wall_protocol import wall_at

GCB_PAR = (-8.0 / 15.0, 0.9588)
D_MIN = 1e-6  # gaps below this fraction of r are clamped (contact)
# the true-shape rule's physical minimum gap (m): surface roughness and the molecular layers
# on a cell and a PDMS or glass wall are of order 10 nm, below which the lubrication
# resistances diverge without physical meaning; the bead rule keeps D_MIN (its spheroid gap
# may be negative in contact)
MIN_GAP = 10e-9


@njit(cache=True)
def f_perp(d):
    """Perpendicular resistance factor of a sphere at gap ``d = delta / r`` (Bevan-Prieve)."""
    d = max(d, D_MIN)
    return (6.0 * d * d + 9.0 * d + 2.0) / (6.0 * d * d + 2.0 * d)


@njit(cache=True)
def f_perp_slope(d):
    """``d f_perp / d d``."""
    d = max(d, D_MIN)
    num = 6.0 * d * d + 9.0 * d + 2.0
    den = 6.0 * d * d + 2.0 * d
    return ((12.0 * d + 9.0) * den - num * (12.0 * d + 2.0)) / (den * den)


@njit(cache=True)
def f_par(d):
    """Parallel resistance factor: max(Faxen, Goldman-Cox-Brenner) at ``d = delta / r``."""
    d = max(d, D_MIN)
    x = 1.0 / (1.0 + d)
    fax = 1.0 / (1.0 - 9.0 / 16.0 * x + x**3 / 8.0 - 45.0 / 256.0 * x**4 - x**5 / 16.0)
    gcb = GCB_PAR[0] * math.log(d) + GCB_PAR[1]
    return max(fax, gcb)


@njit(cache=True)
def spheroid_gap(h, a, b, pn):
    """Surface-to-plane gap of a spheroid (centre at distance ``h``, ``pn = p . n``)."""
    return h - math.sqrt(a * a + (b * b - a * a) * pn * pn)


def brenner_series(h_over_r, terms=None):
    """Brenner's exact perpendicular factor (for tests), ``cosh(alpha) = h / r``."""
    al = math.acosh(h_over_r)
    n_max = terms or max(5, int(300.0 / al))
    s = 0.0
    for n in range(1, n_max):
        num = 2.0 * math.sinh((2 * n + 1) * al) + (2 * n + 1) * math.sinh(2 * al)
        den = 4.0 * math.sinh((n + 0.5) * al) ** 2 - (2 * n + 1) ** 2 * math.sinh(al) ** 2
        s += n * (n + 1) / ((2 * n - 1) * (2 * n + 3)) * (num / den - 1.0)
    return 4.0 / 3.0 * math.sinh(al) * s


@njit(cache=True)
def update_wall_factors(model, y, P, walls, ib, ws, fb, D):
    """Store ``1/sqrt(f_par)``, ``1/sqrt(f_perp)``, the wall normal and the Ito drift speed
    ``dD_perp/dh`` for the cell in ``y`` at ``fb[FB_W:]`` (see the module docstring): the
    gap of the 32-bead rule, from the centre's wall distance and the plane formula."""
    xo = x_at(model)
    x0, x1, x2 = y[xo], y[xo + 1], y[xo + 2]
    h, n0, n1, n2 = wall_at(walls, ib, ws, x0, x1, x2, P[A] * P[BETA])
    _store_factors(model, y, P, h, n0, n1, n2, fb, D, False, 0.0)


@unit(returns=types.none, lazy=True)  # compiled for a run with near-wall factors only
def update_wall_factors_exact(model, y, P, walls, ib, ws, fb, D, gap, g0, g1, g2, exact):
    """As :func:`update_wall_factors` for the true-shape rule: the exact gap ``gap`` and
    normal ``g`` of the nearest contact row where ``exact`` (the cell is within the rows'
    reach of a wall), else the plane formula at the centre's nearest wall; either way at
    least ``MIN_GAP``."""
    if exact:
        _store_factors(model, y, P, 0.0, g0, g1, g2, fb, D, True, max(gap, 0.0))
    else:
        xo = x_at(model)
        h, n0, n1, n2 = wall_at(walls, ib, ws, y[xo], y[xo + 1], y[xo + 2], P[A] * P[BETA])
        _store_factors(model, y, P, h, n0, n1, n2, fb, D, True, -1.0)


@njit(cache=True, inline="always")
def _store_factors(model, y, P, h, n0, n1, n2, fb, D, floor, gap):
    """The factors at ``fb[FB_W:]`` from the centre's wall distance ``h`` (or from ``gap``
    where ``gap >= 0`` and ``floor``) and the normal ``n``; ``floor``: gaps below
    ``MIN_GAP`` count as ``MIN_GAP``."""
    qo = q_at(model)
    a, b = P[A], P[A] * P[BETA]
    e1, e2, e3, et = y[qo], y[qo + 1], y[qo + 2], y[qo + 3]
    # rows of R (eq. 4) dotted with n: the normal in body coordinates
    bn0 = (
        (1 - 2 * (e2 * e2 + e3 * e3)) * n0
        + 2 * (e1 * e2 + e3 * et) * n1
        + 2 * (e1 * e3 - e2 * et) * n2
    )
    bn1 = (
        2 * (e2 * e1 - e3 * et) * n0
        + (1 - 2 * (e3 * e3 + e1 * e1)) * n1
        + 2 * (e2 * e3 + e1 * et) * n2
    )
    bn2 = (
        2 * (e3 * e1 + e2 * et) * n0
        + 2 * (e3 * e2 - e1 * et) * n1
        + (1 - 2 * (e1 * e1 + e2 * e2)) * n2
    )
    rs = a * (2.0 * P[K11] + P[K22]) / 18.0
    if floor:
        g = gap if gap >= 0.0 else spheroid_gap(h, a, b, bn1)
        d = max(g, MIN_GAP) / rs
    else:
        d = spheroid_gap(h, a, b, bn1) / rs
    fpa, fpe = f_par(d), f_perp(d)
    fb[FB_W] = 1.0 / math.sqrt(fpa)
    fb[FB_W + 1] = 1.0 / math.sqrt(fpe)
    fb[FB_W + 2], fb[FB_W + 3], fb[FB_W + 4] = n0, n1, n2
    dn = D[0] * bn0 * bn0 + D[1] * bn1 * bn1 + D[2] * bn2 * bn2  # free diffusivity along n
    fb[FB_W + 5] = -dn * f_perp_slope(d) / (fpe * fpe * rs)
