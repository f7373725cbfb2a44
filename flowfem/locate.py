"""Point location in a tetrahedral mesh (numba).

A :class:`Locator` precomputes, once per mesh,

* the affine inverse of every element, so that the barycentric coordinates of a point are
  ``lam[1:] = inv @ (x - v0)`` and ``lam[0] = 1 - lam[1:].sum()``;
* the face-neighbour array ``(E, 4)``: the element across the face opposite local vertex ``i``
  (``-1`` on the boundary);
* a uniform bin grid over the mesh bounding box holding, in CSR form, every element whose
  (slightly enlarged) bounding box overlaps the bin. Any element that contains a point overlaps
  the point's bin, so testing the elements of that one bin is an *exact* global search.

A point is inside an element when all four barycentric coordinates are ``>= -tol`` (``tol``
is dimensionless, i.e. relative to the element size, default :data:`BARY_TOL`), so points
exactly on shared faces, edges, vertices and on the boundary are found. Points outside the
mesh get element ``-1``; nothing is extrapolated.

A warm-started search walks from a guessed element (e.g. the previous step's) through face
neighbours for at most ``max_steps`` steps, then falls back to the bin grid (the walk fails
when it would leave a non-convex mesh, e.g. around posts).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import ParameterError

BARY_TOL = 1e-10
"""Default tolerance on barycentric coordinates (dimensionless)."""

WALK_STEPS = 8
"""Default maximum number of face crossings of a warm-started walk before the bin search."""

# Status codes returned by the kernels.
OK, BAD_POINT, BAD_GUESS = 0, 1, 2


@njit(cache=True, inline="always")
def min_bary(aff, e, x, y, z):
    """Return ``(min barycentric coordinate, its local vertex)`` of point ``(x, y, z)`` in ``e``."""
    dx = x - aff[e, 3, 0]
    dy = y - aff[e, 3, 1]
    dz = z - aff[e, 3, 2]
    l1 = aff[e, 0, 0] * dx + aff[e, 0, 1] * dy + aff[e, 0, 2] * dz
    l2 = aff[e, 1, 0] * dx + aff[e, 1, 1] * dy + aff[e, 1, 2] * dz
    l3 = aff[e, 2, 0] * dx + aff[e, 2, 1] * dy + aff[e, 2, 2] * dz
    m = 1.0 - l1 - l2 - l3
    i = 0
    if l1 < m:
        m = l1
        i = 1
    if l2 < m:
        m = l2
        i = 2
    if l3 < m:
        m = l3
        i = 3
    return m, i


@njit(cache=True)
def locate_range(points, guess, use_guess, start, stop, loc, out, stats):
    """Locate ``points[start:stop]`` into ``out[start:stop]`` (``-1`` outside the mesh).

    With ``use_guess``, walk from ``guess[n]`` (``-1``: no guess) through face neighbours for
    at most ``max_steps`` crossings, then fall back to the exact bin search. ``loc`` is
    ``Locator.args``; ``stats`` += [found by walking, found by the bins, outside].
    Returns a status code: 0 ok, 1 a non-finite point, 2 a guess outside ``[-1, E)``.

    The walk and the bin search are written inline: a call per point of a numba function
    with array arguments and loops costs ~70 ns of reference counting.
    """
    aff, neigh, glo, ginvh, gdims, bstart, belems, tol, max_steps = loc  # aff: (E, >= 4, 3)
    ne = aff.shape[0]
    for n in range(start, stop):
        x, y, z = points[n, 0], points[n, 1], points[n, 2]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            return BAD_POINT
        e = -1
        if use_guess:
            e = guess[n]
            if e < -1 or e >= ne:
                return BAD_GUESS
        found = False
        if e >= 0:
            for step in range(max_steps + 1):
                m, i = min_bary(aff, e, x, y, z)
                if m >= -tol:
                    found = True
                    break
                if step == max_steps:
                    break
                e = neigh[e, i]
                if e < 0:
                    break
        if found:
            stats[0] += 1
        else:
            # Exact search: every element containing the point overlaps the point's bin.
            e = -1
            ix = int(np.floor((x - glo[0]) * ginvh[0]))
            iy = int(np.floor((y - glo[1]) * ginvh[1]))
            iz = int(np.floor((z - glo[2]) * ginvh[2]))
            if 0 <= ix < gdims[0] and 0 <= iy < gdims[1] and 0 <= iz < gdims[2]:
                b = (ix * gdims[1] + iy) * gdims[2] + iz
                best_m = -np.inf
                for k in range(bstart[b], bstart[b + 1]):
                    c = belems[k]
                    m, _ = min_bary(aff, c, x, y, z)
                    if m >= -tol and m > best_m:
                        e = c
                        best_m = m
                        if m > tol:
                            break  # strictly inside: no other element contains the point
            stats[1 if e >= 0 else 2] += 1
        out[n] = e
    return OK


@njit(cache=True)
def _fill_bins(lo_idx, hi_idx, gdims, count_only, bstart, belems):
    """Count (``count_only``) or fill the CSR bin arrays from per-element bin index ranges."""
    fill = bstart[:-1].copy()
    for e in range(lo_idx.shape[0]):
        for ix in range(lo_idx[e, 0], hi_idx[e, 0] + 1):
            for iy in range(lo_idx[e, 1], hi_idx[e, 1] + 1):
                for iz in range(lo_idx[e, 2], hi_idx[e, 2] + 1):
                    b = (ix * gdims[1] + iy) * gdims[2] + iz
                    if count_only:
                        bstart[b + 1] += 1
                    else:
                        belems[fill[b]] = e
                        fill[b] += 1


def build_bins(boxes_lo, boxes_hi, *, per_bin=1.0, cell=None, max_bins=2**24):
    """Uniform bin grid over axis-aligned boxes, as CSR arrays of box indices per bin.

    Parameters
    ----------
    boxes_lo, boxes_hi : numpy.ndarray
        ``(M, 3)`` box corners (m); they are enlarged by ``1e-8`` of their size.
    per_bin : float
        Target number of boxes per bin, counted by volume of the covered region (used when
        ``cell`` is None).
    cell : float, optional
        Target bin edge length (m).
    max_bins : int
        Upper bound on the number of bins (the bins grow to respect it).

    Returns
    -------
    glo, ginvh : numpy.ndarray
        ``(3,)`` grid origin (m) and inverse bin size per axis (1/m).
    gdims : numpy.ndarray
        ``(3,)`` number of bins per axis.
    bstart, belems : numpy.ndarray
        CSR arrays: the boxes of bin ``b`` are ``belems[bstart[b]:bstart[b + 1]]``.
    """
    m = boxes_lo.shape[0]
    lo = boxes_lo.min(axis=0)
    hi = boxes_hi.max(axis=0)
    ext = hi - lo
    pad = 1e-9 * max(ext.max(), np.finfo(float).tiny)
    lo = lo - pad
    ext = ext + 2 * pad
    if cell is None:
        nbins = min(max(m / per_bin, 1.0), float(max_bins))
        h = (np.prod(ext) / nbins) ** (1.0 / 3.0)
    else:
        h = max(float(cell), (np.prod(ext) / max_bins) ** (1.0 / 3.0))
    gdims = np.clip(np.ceil(ext / h), 1, 2048).astype(np.int64)
    ginvh = gdims / ext
    eps = 1e-8 * (boxes_hi - boxes_lo).max(axis=1, keepdims=True)
    lo_idx = np.floor((boxes_lo - eps - lo) * ginvh).astype(np.int64)
    hi_idx = np.floor((boxes_hi + eps - lo) * ginvh).astype(np.int64)
    np.clip(lo_idx, 0, gdims - 1, out=lo_idx)
    np.clip(hi_idx, 0, gdims - 1, out=hi_idx)
    bstart = np.zeros(int(np.prod(gdims)) + 1, dtype=np.int64)
    belems = np.zeros(0, dtype=np.int32)
    _fill_bins(lo_idx, hi_idx, gdims, True, bstart, belems)
    np.cumsum(bstart, out=bstart)
    belems = np.empty(bstart[-1], dtype=np.int32)
    _fill_bins(lo_idx, hi_idx, gdims, False, bstart, belems)
    return lo, ginvh, gdims, bstart, belems


def face_neighbours(tets):
    """``(E, 4)`` element across the face opposite local vertex ``i`` (-1: boundary face)."""
    ne = tets.shape[0]
    faces = np.empty((ne, 4, 3), dtype=np.int64)
    for i in range(4):
        faces[:, i, :] = np.delete(tets, i, axis=1)
    faces = np.sort(faces.reshape(-1, 3), axis=1)
    order = np.lexsort((faces[:, 2], faces[:, 1], faces[:, 0]))
    fs = faces[order]
    same = np.all(fs[1:] == fs[:-1], axis=1)
    if np.any(same[1:] & same[:-1]):
        raise ParameterError("tets", "a non-manifold mesh", "a mesh whose faces have <= 2 tets")
    neigh = np.full(4 * ne, -1, dtype=np.int64)
    k = np.flatnonzero(same)
    a, b = order[k], order[k + 1]
    neigh[a] = b // 4
    neigh[b] = a // 4
    return neigh.reshape(ne, 4)


def affine_inverses(vertices, tets, payload=None):
    """Per-element affine data ``(E, 4 + P, 3)``: rows 0-2 the inverse Jacobian, row 3 vertex 0,
    then the rows of ``payload`` ``(E, P, 3)`` if given (one contiguous record per element).

    Raises :class:`ParameterError` for degenerate (zero-volume) elements.
    """
    v = vertices[tets]  # (E, 4, 3)
    jac = np.transpose(v[:, 1:, :] - v[:, :1, :], (0, 2, 1))  # columns v_k - v_0
    det = np.linalg.det(jac)
    scale = np.abs(v[:, 1:, :] - v[:, :1, :]).max(axis=(1, 2)) ** 3
    bad = ~(np.abs(det) > 1e-12 * scale)
    if np.any(bad):
        e = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            "tets", f"element {e} with volume {det[e] / 6:.3g} m^3", "non-degenerate tetrahedra"
        )
    extra = np.zeros((tets.shape[0], 0, 3)) if payload is None else payload
    return np.concatenate([np.linalg.inv(jac), v[:, :1, :], extra], axis=1)


class Locator:
    """Exact point location in a tetrahedral mesh with warm-started walks.

    Parameters
    ----------
    vertices : numpy.ndarray
        ``(Nv, 3)`` vertex coordinates (m).
    tets : numpy.ndarray
        ``(E, 4)`` vertex indices of each element (non-degenerate, manifold mesh).
    tol : float
        Tolerance on barycentric coordinates (dimensionless).
    max_steps : int
        Maximum number of face crossings of a warm-started walk.
    per_bin : float
        Target number of elements per bin of the grid.
    payload : numpy.ndarray, optional
        ``(E, P, 3)`` per-element data stored in ``aff[:, 4:]`` after the affine rows, so that
        a kernel reading both touches one contiguous record per element.
    """

    def __init__(
        self, vertices, tets, *, tol=BARY_TOL, max_steps=WALK_STEPS, per_bin=1.0, payload=None
    ):
        self.vertices = np.ascontiguousarray(vertices, dtype=float)
        self.tets = np.ascontiguousarray(tets, dtype=np.int64)
        self.tol = float(tol)
        self.max_steps = int(max_steps)
        self.aff = affine_inverses(self.vertices, self.tets, payload)
        self.neigh = face_neighbours(self.tets)
        v = self.vertices[self.tets]
        self.grid = build_bins(v.min(axis=1), v.max(axis=1), per_bin=per_bin)
        self.stats = np.zeros(3, dtype=np.int64)  # found by walking, by the bins, outside
        self._noguess = np.zeros(0, dtype=np.int64)
        self.args = (self.aff, self.neigh, *self.grid, self.tol, self.max_steps)  # kernels: loc

    def locate(self, points, guess=None):
        """``(N,)`` int64 element of each point (``-1`` outside the mesh).

        ``points`` must be a float64 C-contiguous ``(N, 3)`` array (m) and ``guess``, if given,
        an ``(N,)`` int64 array of elements to walk from (``-1``: global search).
        """
        out = np.empty(points.shape[0], dtype=np.int64)
        use = guess is not None
        g = guess if use else self._noguess
        code = locate_range(points, g, use, 0, points.shape[0], self.args, out, self.stats)
        raise_status(code, points, guess, self.aff.shape[0])
        return out


def raise_status(code, points, guess, n_elements, guess_name="guess"):
    """Raise the :class:`ParameterError` that a kernel status code stands for."""
    if code == BAD_POINT:
        bad = ~np.all(np.isfinite(points), axis=1)
        raise ParameterError(
            "points",
            f"{int(bad.sum())} non-finite point(s), first at row {np.argmax(bad)}",
            "finite coordinates in m",
        )
    if code == BAD_GUESS:
        g = np.asarray(guess)
        bad = (g < -1) | (g >= n_elements)
        raise ParameterError(
            guess_name,
            f"element {int(g[bad][0])} at row {int(np.argmax(bad))}",
            f"element indices in [-1, {n_elements - 1}]",
        )
