"""The compiled wall protocol: what a wall set implements for contacts in the compiled tracker.

A wall set (:class:`tracker.walls.Walls`, a :class:`flowfem.field.FlowField`'s own walls)
gives a **wall record**, a ``typing.NamedTuple`` of arrays, registered here with three
compiled functions (SI units; the signed distance is positive in the fluid, the normal is
its gradient, pointing into the fluid)::

    wall_at(rec, ib, ws, x, y, z, reach) -> (d, nx, ny, nz)
        exact signed distance and normal at a point; a point outside the flow domain but
        farther than ``reach`` from every wall has left through a port and counts as clear.
    bead_wall(rec, ib, ws, k, x, y, z, r_b) -> (d, nx, ny, nz)
        the same for bead ``k`` of radius ``r_b``, which may use per-bead caches in the
        contact workspace ``ws`` (:class:`tracker.wall_projection.ContactWorkspace`) and may
        return a lower bound ``d > r_b`` without a normal when the bead is provably clear.
    quick_gap(rec, ws, k, x, y, z, r_b) -> (d, valid)
        a cheap exact distance if one is at hand (``valid``), else ``valid`` False.

A wall record may also register the exact spheroid contacts (:func:`register_spheroid`,
:mod:`tracker.spheroid_walls`), the walls' view of the cell's true shape::

    spheroid_contacts(rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb) -> m
        contact rows of the spheroid with centre ``c``, unit axis ``e`` and semi-axes ``a``
        (across), ``b`` (along): ``cb[j] = (gap, n (3), r (3))`` for every wall primitive
        whose gap is below ``reach``, ``m`` of them (see :mod:`tracker.spheroid_geometry`);
        ``aux`` is the record's auxiliary array (:func:`tracker.spheroid_walls.wall_aux`).

``ib`` is the cell's integer scratch
(``ib[0]`` its mesh element hint, as in :mod:`tracker.flow_protocol`). The contact code
(:mod:`tracker.wall_projection`, :mod:`tracker.paper_contact`, :mod:`tracker.near_wall`)
calls only these, resolved at compile time from the record's class.

Registered: :class:`tracker.walls.AnalyticWalls` (planes, circular and elliptical posts:
closed-form distances) and :class:`flowfem.field.FemWalls` (wall triangles: exact
nearest-triangle search, clearance voxels and per-bead neighbour lists, see
:mod:`tracker.fem_walls`). To add a wall type, define its record, write the three functions
with ``@njit(cache=True)`` and call :func:`register_walls`. A run without walls passes
:class:`tracker.walls.NoWalls`, for which the driver compiles no contact code.
"""

from __future__ import annotations

import functools

from numba.extending import overload

from flowfem.numba_units import Unit

_IMPLS: dict[type, tuple] = {}


def register_walls(record_class: type, wall_at, bead_wall, quick_gap) -> None:
    """Register the compiled functions of a wall record class (see the module docstring)."""
    if not (isinstance(record_class, type) and hasattr(record_class, "_fields")):
        raise TypeError(f"a wall record is a NamedTuple class, not {record_class!r}")
    _IMPLS[record_class] = (wall_at, bead_wall, quick_gap)


_SPHEROID: dict[type, object] = {}


def register_spheroid(record_class: type, spheroid_contacts) -> None:
    """Register the exact spheroid contacts of a wall record class (module docstring)."""
    if record_class not in _IMPLS:
        raise TypeError(f"{record_class!r} is not a registered wall record")
    _SPHEROID[record_class] = spheroid_contacts


def has_spheroid(rec) -> bool:
    """True if the wall record's class has exact spheroid contacts."""
    return type(rec) in _SPHEROID


@functools.cache
def _spheroid_call(f):
    return lambda rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb: f(
        rec, aux, ib, ws, c0, c1, c2, e0, e1, e2, a, b, reach, cb
    )


def _resolve_spheroid(rec, *args):
    f = _SPHEROID.get(getattr(rec, "instance_class", None))
    return None if f is None else _spheroid_call(f)


# a unit (flowfem.numba_units): compiled once per wall record, called through a pointer
spheroid_contacts = Unit("spheroid_contacts", __name__, _resolve_spheroid)
spheroid_contacts.__doc__ = """The registered exact spheroid contacts of the wall record
``rec`` (module docstring), resolved at compile time from its class."""


def is_wall_record(rec) -> bool:
    return type(rec) in _IMPLS


def _impl(rec, i):
    impls = _IMPLS.get(getattr(rec, "instance_class", None))
    return None if impls is None else impls[i]


def wall_at(rec, ib, ws, x, y, z, reach):  # pragma: no cover - compiled code only
    raise NotImplementedError


def bead_wall(rec, ib, ws, k, x, y, z, r_b):  # pragma: no cover - compiled code only
    raise NotImplementedError


def quick_gap(rec, ws, k, x, y, z, r_b):  # pragma: no cover - compiled code only
    raise NotImplementedError


@overload(wall_at, jit_options={"cache": True}, inline="always")
def _wall_at(rec, ib, ws, x, y, z, reach):
    f = _impl(rec, 0)
    if f is None:
        return None
    return lambda rec, ib, ws, x, y, z, reach: f(rec, ib, ws, x, y, z, reach)


@overload(bead_wall, jit_options={"cache": True}, inline="always")
def _bead_wall(rec, ib, ws, k, x, y, z, r_b):
    f = _impl(rec, 1)
    if f is None:
        return None
    return lambda rec, ib, ws, k, x, y, z, r_b: f(rec, ib, ws, k, x, y, z, r_b)


@overload(quick_gap, jit_options={"cache": True}, inline="always")
def _quick_gap(rec, ws, k, x, y, z, r_b):
    f = _impl(rec, 2)
    if f is None:
        return None
    return lambda rec, ws, k, x, y, z, r_b: f(rec, ws, k, x, y, z, r_b)
