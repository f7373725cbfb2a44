"""Layout of the state vector and of a cell's float scratch (named offsets, SI units).

State vectors (see :mod:`tracker.dynamics` for the equations):

- inertial model (``INERTIAL``, 13 unknowns): ``[u_p (3), x_p (3), omega_body (3), q (4)]``
- overdamped model (``OVERDAMPED``, 7 unknowns): ``[x_p (3), q (4)]``

``q = (eps1, eps2, eps3, eta)``. :func:`x_at` and :func:`q_at` give the offset of the
position and of the quaternion for a model (compiled code and Python alike);
``X_OFFSET[model]`` and ``Q_OFFSET[model]`` are the same numbers as tuples.

Float scratch ``fb`` of one cell (``FB_SIZE`` floats, :func:`tracker.dynamics.workspace`):
``FB_PTS`` (3) a query point, ``FB_UB`` (3) / ``FB_GB`` (9) lookup buffers, ``FB_UF`` (3) the
fluid velocity at the cell's centre, ``FB_G`` (9) its gradient (row-major), ``FB_W`` (6) the
near-wall factors (:mod:`tracker.near_wall`: ``1/sqrt(f_par)``, ``1/sqrt(f_perp)``, wall
normal (3), Ito drift speed).
"""

from __future__ import annotations

from numba import njit

INERTIAL, OVERDAMPED = 0, 1
N_STATE = (13, 7)
X_OFFSET = (3, 0)
Q_OFFSET = (9, 3)
FB_PTS, FB_UB, FB_GB, FB_UF, FB_G = 0, 3, 6, 16, 19
FB_W = 28
FB_SIZE = 40


@njit(cache=True, inline="always")
def x_at(model):
    """Offset of the position ``x_p`` in the state of ``model``."""
    return 3 if model == INERTIAL else 0


@njit(cache=True, inline="always")
def q_at(model):
    """Offset of the quaternion ``q`` in the state of ``model``."""
    return 9 if model == INERTIAL else 3
