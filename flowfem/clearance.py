"""A voxel grid of signed wall distances: O(1) lower bounds on the distance to the walls.

The signed wall distance ``d`` is 1-Lipschitz, so a voxel centre ``c`` in the fluid with
``d(c) > 0`` proves ``d(p) >= d(c) - |p - c|`` for every point ``p``. Compiled consumers (the
tracker's wall projection) look up the voxel of ``p`` and skip the exact nearest-triangle
search whenever that bound already shows ``p`` clear of the walls; nothing is approximated.
Voxel centres outside the fluid, or beyond the ports, store 0 (no information).
"""

from __future__ import annotations

import logging

import numpy as np
from numba import njit

log = logging.getLogger(__name__)
MAX_VOXELS = 1_000_000


def no_clearance():
    """A one-voxel grid that knows nothing (0 everywhere: :func:`clearance_bound` is ``-inf``),
    of the types :func:`clearance_grid` returns: for wall rules that never read the voxels
    (the spheroid's), so that none is built for them."""
    return np.zeros((1, 1, 1), np.float32), np.zeros(3), np.ones(3)


def clearance_grid(field, spacing=None, max_voxels=MAX_VOXELS):
    """``(dist (nx, ny, nz) float32, lo (3,), inv_spacing (3,))`` for ``field``'s walls.

    ``spacing`` (m) defaults to the median wall-triangle edge, coarsened so that the grid has
    at most ``max_voxels`` voxels. Cost: one exact signed wall query per voxel.
    """
    lo, hi = field.bounds
    ext = hi - lo
    if spacing is None:
        tp = field.wall_kernel_args[0]
        spacing = float(np.median(np.linalg.norm(tp[:, 1] - tp[:, 0], axis=1)))
    spacing = max(float(spacing), float(np.cbrt(np.prod(ext) / max_voxels)))
    dims = np.maximum(np.ceil(ext / spacing).astype(np.int64), 1)
    h = ext / dims
    axes = [lo[i] + (np.arange(dims[i]) + 0.5) * h[i] for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d = np.empty(len(pts))
    chunk = 200_000
    for s in range(0, len(pts), chunk):
        d[s : s + chunk] = field.wall_distance(pts[s : s + chunk], signed=True)[0]
    log.info("wall clearance grid: %s voxels of %.3g m", dims.tolist(), float(h.max()))
    dist = np.maximum(d, 0.0).astype(np.float32).reshape(tuple(dims))
    return dist, lo.astype(np.float64), 1.0 / h


@njit(cache=True, inline="always")
def clearance_bound(vox, vlo, vinvh, x, y, z):
    """Lower bound on the signed wall distance at ``(x, y, z)`` (``-inf``: none known)."""
    fx, fy, fz = (x - vlo[0]) * vinvh[0], (y - vlo[1]) * vinvh[1], (z - vlo[2]) * vinvh[2]
    ix, iy, iz = int(np.floor(fx)), int(np.floor(fy)), int(np.floor(fz))
    if ix < 0 or iy < 0 or iz < 0:
        return -np.inf
    if ix >= vox.shape[0] or iy >= vox.shape[1] or iz >= vox.shape[2]:
        return -np.inf
    dc = vox[ix, iy, iz]
    if dc <= 0.0:
        return -np.inf
    dx = (fx - ix - 0.5) / vinvh[0]
    dy = (fy - iy - 0.5) / vinvh[1]
    dz = (fz - iz - 0.5) / vinvh[2]
    # float32 storage: the distance is rounded by at most 2^-24 relative; subtract it
    return dc * (1.0 - 1.2e-7) - np.sqrt(dx * dx + dy * dy + dz * dz)
