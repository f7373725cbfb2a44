"""The 32-bead model of a cell (paper Fig. 1C) and the spring contact of eq. 7.

Bead centres follow Fig. 1C's parametrisation of the spheroid,

    x = a' sin(sigma) cos(nu),   y = b' sin(nu),   z = a' cos(sigma) cos(nu),

on semi-axes inset by the bead radius, ``a' = a - r_b`` and ``b' = b - r_b``, so that the beads'
outer surfaces reach the cell's surface along the sampled directions. The grid: 8 rings at
``nu_k = -90 + (k + 1/2) 180/8`` degrees (the poles themselves are skipped: every sigma maps to
the same point there) with 4 beads each at ``sigma = 90 j`` degrees. The grid is symmetric
fore and aft (rings at +-nu share their sigma), so a cell lying on a flat wall rests level; a
staggered grid tilted a settled rod by 1.4 degrees. The paper's cell (a = 0.5 um, b = 2 um)
has r_b = 0.285 um; other shapes scale it as ``r_b = 0.57 min(a, b)``.

Eq. 7: between a bead k of cell i and a bead m of cell j closer than the bead diameter
``d_b``, a spring of stiffness ``k_p = 3.2e-4 N/m`` pushes them apart,
``f_km = k_p (d_b - d_km) n_km`` (``n_km`` from m to k); the torque on cell i about its centre
is ``sum (x_k - x_i) x f_km``. Forces act along the line of centres, so the pair's forces and
torques (about any common point) cancel: momentum and angular momentum are conserved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from flowfem.errors import ParameterError, check_positive

from .quaternion import rotation_matrix
from .shape import CellShape

K_P = 3.2e-4  # N/m, effective stiffness of a transformed cell line (paper ref. 23)
RB_OVER_A = 0.285 / 0.5


@dataclass(frozen=True)
class BeadModel:
    """Beads of a :class:`CellShape`: ``n_rings * per_ring`` spheres of radius ``bead_radius``.

    Parameters
    ----------
    shape : CellShape
    bead_radius : float, optional
        Bead radius r_b (m); default ``0.57 min(a, b)`` (0.285 um for E. coli).
    stiffness : float
        Spring constant k_p of eq. 7 (N/m).
    n_rings, per_ring : int
        The grid of Fig. 1C's parametrisation (default 8 x 4 = 32 beads).
    """

    shape: CellShape
    bead_radius: float | None = None
    stiffness: float = K_P
    n_rings: int = 8
    per_ring: int = 4

    def __post_init__(self):
        if not isinstance(self.shape, CellShape):
            raise ParameterError("shape", type(self.shape).__name__, "a tracker.CellShape")
        small = min(self.shape.a, self.shape.b)
        rb = RB_OVER_A * small if self.bead_radius is None else self.bead_radius
        rb = check_positive("bead_radius", rb, unit="m")
        if rb >= small:
            raise ParameterError("bead_radius", rb, f"< min(a, b) = {small:g} m")
        object.__setattr__(self, "bead_radius", rb)
        check_positive("stiffness", self.stiffness, unit="N/m")
        for name in ("n_rings", "per_ring"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(name, v, "an integer >= 1")

    @property
    def n_beads(self) -> int:
        return self.n_rings * self.per_ring

    def body_positions(self) -> np.ndarray:
        """Bead centres ``(n_beads, 3)`` in the body frame (m); symmetry axis = body x2."""
        a1 = self.shape.a - self.bead_radius
        b1 = self.shape.b - self.bead_radius
        out = []
        for k in range(self.n_rings):
            nu = math.radians(-90 + (k + 0.5) * 180 / self.n_rings)
            for j in range(self.per_ring):
                sg = math.radians(360 * j / self.per_ring)
                out.append(
                    (
                        a1 * math.sin(sg) * math.cos(nu),
                        b1 * math.sin(nu),
                        a1 * math.cos(sg) * math.cos(nu),
                    )
                )
        return np.array(out)

    def world_positions(self, center, q) -> np.ndarray:
        """Bead centres in the global frame for a cell at ``center`` with quaternion ``q``."""
        R = rotation_matrix(np.asarray(q, dtype=float))
        return np.asarray(center, dtype=float) + self.body_positions() @ R

    def wall_gaps(self, centers, quaternions, walls) -> np.ndarray:
        """Signed gap (m) between every bead's surface and ``walls`` (anything with
        ``signed_distance(points)``, e.g. :class:`tracker.walls.Walls`), for states of any
        leading shape (``centers[..., 3]``, ``quaternions[..., 4]``, e.g. a Result's
        ``position`` and ``quaternion``); negative where a bead overlaps a wall. Non-finite
        states (cells that have left) give NaN."""
        x = np.asarray(centers, dtype=float)
        q = np.asarray(quaternions, dtype=float)
        lead = x.shape[:-1]
        x, q = x.reshape(-1, 3), q.reshape(-1, 4)
        ok = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(q), axis=1)
        out = np.full((len(x), self.n_beads), np.nan)
        if ok.any():
            R = np.atleast_3d(rotation_matrix(q[ok])).reshape(-1, 3, 3)
            beads = x[ok][:, None, :] + np.einsum("kj,nji->nki", self.body_positions(), R)
            d = np.asarray(walls.signed_distance(beads.reshape(-1, 3)))
            out[ok] = d.reshape(beads.shape[:2]) - self.bead_radius
        return out.reshape(lead + (self.n_beads,))

    def union_volume(self, n: int = 400_000, seed: int = 0) -> tuple[float, float]:
        """Monte Carlo volume of the union of the beads and its standard error (m^3)."""
        rng = np.random.default_rng(seed)
        x = self.body_positions()
        r = self.bead_radius
        lo, hi = x.min(axis=0) - r, x.max(axis=0) + r
        pts = lo + (hi - lo) * rng.random((n, 3))
        inside = np.zeros(n, dtype=bool)
        for c in x:
            inside |= np.sum((pts - c) ** 2, axis=1) <= r * r
        box = float(np.prod(hi - lo))
        f = inside.mean()
        return f * box, box * math.sqrt(f * (1 - f) / n)


@njit(cache=True)
def spring_contact(xa, ra, xb, rb, k_p, center_a):
    """Eq. 7: force and torque (about ``center_a``) on cell A from cell B's beads.

    ``xa`` (Na, 3), ``xb`` (Nb, 3) bead centres; ``ra``, ``rb`` bead radii (contact when the
    centres are closer than ``ra + rb``). Returns ``(F (3,), T (3,), n_pairs, max_overlap)``.
    """
    F = np.zeros(3)
    T = np.zeros(3)
    n_pairs = 0
    worst = 0.0
    db = ra + rb
    for k in range(xa.shape[0]):
        for m in range(xb.shape[0]):
            d0 = xa[k, 0] - xb[m, 0]
            d1 = xa[k, 1] - xb[m, 1]
            d2 = xa[k, 2] - xb[m, 2]
            d = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if d >= db or d == 0.0:
                continue
            n_pairs += 1
            worst = max(worst, db - d)
            s = k_p * (db - d) / d
            f0, f1, f2 = s * d0, s * d1, s * d2
            F[0] += f0
            F[1] += f1
            F[2] += f2
            r0 = xa[k, 0] - center_a[0]
            r1 = xa[k, 1] - center_a[1]
            r2 = xa[k, 2] - center_a[2]
            T[0] += r1 * f2 - r2 * f1
            T[1] += r2 * f0 - r0 * f2
            T[2] += r0 * f1 - r1 * f0
    return F, T, n_pairs, worst
