"""Optional near-wall hydrodynamic corrections (``Physics(near_wall=True)``, off by default).

The paper uses free-space drag everywhere. Near a wall the resistance grows; for a sphere of
radius ``r`` whose surface is a gap ``delta`` from a plane wall (centre at ``h = r + delta``):

- perpendicular: Brenner (1961), Chem. Eng. Sci. 16:242, exact series; here the rational
  fit of Bevan & Prieve (2000), J. Chem. Phys. 113:1228,
  ``f_perp = (6 d^2 + 9 d + 2) / (6 d^2 + 2 d)``, ``d = delta / r`` (within 0.7 % of the
  series for all ``d``: tested);
- parallel: Faxen's series ``f_par = 1 / (1 - 9/16 x + 1/8 x^3 - 45/256 x^4 - 1/16 x^5)``,
  ``x = r / h``, valid away from contact, and Goldman, Cox & Brenner (1967), Chem. Eng.
  Sci. 22:637, near contact, ``f_par = -8/15 ln d + 0.9588``; we take the larger of the
  two, which switches at ``d ~ 0.03`` where they cross (continuous).

Spheroids (an approximation, not an exact result): the sphere of the same mean translational
drag (Stokes radius ``r_s = a (2 K11 + K22) / 18``) at the spheroid's exact surface-to-wall
gap ``delta = h - sqrt(a^2 + (b^2 - a^2) (p . n)^2)``.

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

from numba import njit

from . import fem_walls as _fem_walls  # noqa: F401 - registers the FEM wall record
from .dynamics import BETA, FB_W, K11, K22, A
from .state import q_at, x_at
from .wall_protocol import wall_at

GCB_PAR = (-8.0 / 15.0, 0.9588)
D_MIN = 1e-6  # gaps below this fraction of r are clamped (contact)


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
    ``dD_perp/dh`` for the cell in ``y`` at ``fb[FB_W:]`` (see the module docstring)."""
    xo = x_at(model)
    qo = q_at(model)
    x0, x1, x2 = y[xo], y[xo + 1], y[xo + 2]
    a, b = P[A], P[A] * P[BETA]
    h, n0, n1, n2 = wall_at(walls, ib, ws, x0, x1, x2, b)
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
    d = spheroid_gap(h, a, b, bn1) / rs
    fpa, fpe = f_par(d), f_perp(d)
    fb[FB_W] = 1.0 / math.sqrt(fpa)
    fb[FB_W + 1] = 1.0 / math.sqrt(fpe)
    fb[FB_W + 2], fb[FB_W + 3], fb[FB_W + 4] = n0, n1, n2
    dn = D[0] * bn0 * bn0 + D[1] * bn1 * bn1 + D[2] * bn2 * bn2  # free diffusivity along n
    fb[FB_W + 5] = -dn * f_perp_slope(d) / (fpe * fpe * rs)
