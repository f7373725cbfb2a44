"""The no-tunnelling guard of fixed steps: the largest step a wall rule allows in a flow.

With walls no point of a cell may move further than ``step_motion`` in one step
(:func:`tracker.contacts.step_motion`). Adaptive methods check each step's actual motion; a
fixed step ``dt`` that holds everywhere the cell can go is bounded by the flow's largest
speed, the settling speed and the speed of the cell's farthest surface point when it turns:

    dt <= step_motion / (U_max + v_settle + L (1 + |lam|) G_max),

(the first two terms give :func:`fixed_step_cap`; the turning term, whose ``G_max`` sits at a
mesh's sharpest corner, is checked step by step by the driver, which takes a fixed step again
shorter where the cell's motion toward a wall exceeded ``step_motion``). The true-shape rule
checks every step so: a ``dt`` above :func:`fixed_step_cap` is the largest step, and where the
cell moves fast its steps are sized by their motion (``StepControl.motion_steps``: the step
after a shortened one is ``0.9 h step_motion / motion``); the bead rule refuses it.

``L = |b^2 - a^2| / b`` the sensitivity of the spheroid's gap to its axis
(:func:`tracker.shape_projection.shape_motion_bound`; 0 for a sphere, whose turning moves no
surface) and ``(1 + |lam|) G_max`` a bound on the axis's rate of turn (Jeffery: ``de/dt = W e
+ lam (E e - (e . E e) e)``, ``|W|, |E| <= |grad u|``), ``G_max`` the largest Frobenius norm
of the velocity gradient. This is the guard of the true-shape rule; the bead rule keeps its
own (a quarter bead radius at the speed at the cells, no rotation: kept as it was, for
comparison). For a field with P2 node velocities (:class:`flowfem.field.FlowField`,
:class:`flowfem.lattice_field.LatticeField`) ``U_max`` is the largest nodal speed and ``G_max``
the exact maximum of the piecewise-linear gradient (its norm is convex on an element: the
maximum is at a vertex), both over the whole device; for analytic flows, whose domains may be
unbounded, the largest at the cells.
"""

from __future__ import annotations

import weakref

import numpy as np

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _p2_vertex_gradient_max(vertices, tets, elem_nodes, u):
    """Largest Frobenius norm of the P2 velocity gradient at the elements' vertices."""
    X = vertices[tets]  # (E, 4, 3)
    J = X[:, 1:, :] - X[:, :1, :]  # rows: x_k - x_0
    # grad lambda_k (k = 1..3) are the columns of J^-1; grad lambda_0 = -sum
    Jinv = np.linalg.inv(J)  # (E, 3, 3): columns grad lambda_1..3
    gl = np.empty((len(tets), 4, 3))
    gl[:, 1:, :] = np.transpose(Jinv, (0, 2, 1))
    gl[:, 0, :] = -gl[:, 1:, :].sum(axis=1)
    U = u[elem_nodes]  # (E, 10, 3): vertices 0-3, edges (0,1),(1,2),(0,2),(0,3),(1,3),(2,3)
    edges = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
    best = 0.0
    for i in range(4):
        # at vertex i: grad phi_i = 3 grad l_i, grad phi_j = -grad l_j (j != i),
        # grad phi_(i,j) = 4 grad l_j, edges without i: 0
        G = 3.0 * np.einsum("ec,ed->ecd", U[:, i], gl[:, i])
        for j in range(4):
            if j != i:
                G -= np.einsum("ec,ed->ecd", U[:, j], gl[:, j])
        for m, (p, q) in enumerate(edges):
            if i in (p, q):
                j = q if p == i else p
                G += 4.0 * np.einsum("ec,ed->ecd", U[:, 4 + m], gl[:, j])
        best = max(best, float(np.sqrt((G * G).sum(axis=(1, 2))).max()))
    return best


def device_speeds(flow):
    """``(U_max, G_max)`` over the whole device for a field with P2 node velocities (cached
    per field object), else None."""
    arrays = getattr(flow, "arrays", None)
    if not callable(arrays):
        return None
    try:
        hit = _CACHE.get(flow)
    except TypeError:  # not weakly referable
        hit = None
    if hit is not None:
        return hit
    arr = arrays()
    if "node_velocity" not in arr:
        return None
    u = np.asarray(arr["node_velocity"])
    out = (
        float(np.linalg.norm(u, axis=-1).max()),
        _p2_vertex_gradient_max(
            np.asarray(arr["vertices"]), np.asarray(arr["tets"]), np.asarray(arr["elem_nodes"]), u
        ),
    )
    try:
        _CACHE[flow] = out
    except TypeError:
        pass
    return out


def fixed_step_cap(shape, step_motion, speed, gradient, v_settle=0.0):
    """The largest fixed step (s) that the true-shape rule takes as given: ``step_motion`` at
    the device's largest speed plus the settling speed (above it the steps are sized by their
    motion, module docstring). A rod's turning (the tip term of the
    module docstring, with ``gradient``) is covered at run time instead: a fixed step that
    moved the cell toward a wall by more than ``step_motion`` is taken again shorter
    (:func:`tracker.driver.integrate_cell`), since the largest gradient anywhere (at a
    mesh's sharpest corner) would cap every step of every cell."""
    del shape, gradient  # the turning is checked step by step
    return step_motion / (speed + v_settle)


def turning_speed(shape, gradient):
    """Bound (m/s) on how fast the axis's turning moves the spheroid's surface toward a wall,
    ``|b^2 - a^2| / b (1 + |lam|) G`` (module docstring)."""
    lam = abs(shape.beta**2 - 1.0) / (shape.beta**2 + 1.0)
    return abs(shape.b**2 - shape.a**2) / shape.b * (1.0 + lam) * gradient
