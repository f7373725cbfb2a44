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
normal (3), Ito drift speed), ``FB_C`` onward the active contact rows of the true-shape
rule's constrained rates and their scratch (see below), ``FB_MX`` (3) the point at which
``FB_UF`` and ``FB_G`` were evaluated (:func:`tracker.dynamics.rhs` evaluates the flow again
only at a new point). Integer scratch ``ib``
(``IB_SIZE``): the element hint and lookup statistics, then ``IB_ACT``.

The pose array ``st`` of a cell's contact workspace (:mod:`tracker.wall_projection`):
``ST_ACC`` the motion bound accumulated since the start (m), ``ST_X`` / ``ST_Q`` the pose it
was last brought up to, ``ST_MIN`` the gap lower bound plus ``ST_ACC`` at its query,
``ST_ETA`` (6) a projection's motion, ``ST_NEAR`` 1 if the last query found walls within
reach. The wall records' spheroid queries read ``st[ST_ACC]`` as the cell's current motion
bound (:mod:`tracker.spheroid_walls`).
"""

from __future__ import annotations

from numba import njit

INERTIAL, OVERDAMPED = 0, 1
N_STATE = (13, 7)
X_OFFSET = (3, 0)
Q_OFFSET = (9, 3)
FB_PTS, FB_UB, FB_GB, FB_UF, FB_G = 0, 3, 6, 16, 19
FB_W = 28
# contact constraints of the overdamped rates (tracker.shape_projection.load_constraints):
# the count of rows, 1 / the step, the rows (n (3), r (3), gap each, global frame), the square
# roots of the body mobilities, then the scratch of the constrained-velocity problem
N_CROWS = 6
FB_C = 40
FB_CH = FB_C + 1
FB_CR = FB_C + 2
FB_SQ = FB_CR + 7 * N_CROWS
FB_CB = FB_SQ + 6
FB_CG = FB_CB + 36
FB_CE = FB_CG + 6
FB_CGG = FB_CE + 6
FB_CL = FB_CGG + 36
FB_CM = FB_CL + 6  # the last true-shape contact treatment's local error estimate (m)
FB_CV = FB_CM + 1  # speed of the constrained rates' last correction (m/s)
FB_MX = FB_CV + 1  # (3) the point whose flow FB_UF / FB_G hold (NaN: none; flows are steady)
FB_CRM = FB_MX + 3  # (9) the rotation of the constrained rates (scratch, no allocation per call)
FB_SIZE = FB_CRM + 9
IB_ACT = 8  # ib[8:14]: the active set of the constrained-velocity problem
IB_SIZE = 16
ST_ACC, ST_X, ST_Q, ST_MIN, ST_ETA, ST_NEAR = 0, 1, 4, 8, 9, 15


@njit(cache=True, inline="always")
def x_at(model):
    """Offset of the position ``x_p`` in the state of ``model``."""
    return 3 if model == INERTIAL else 0


@njit(cache=True, inline="always")
def q_at(model):
    """Offset of the quaternion ``q`` in the state of ``model``."""
    return 9 if model == INERTIAL else 3
