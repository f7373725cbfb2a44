"""The ``dld_lattice`` case family: a DLD design as an infinite post lattice (issue 16).

A ``[layout] builder = "dld_lattice"`` case is the lattice that
:func:`flowfem.geometry.post_array` repeats (same keys and conventions:
:func:`flowfem.lattice.dld_lattice_cell`), solved once on its periodic unit cell
(:mod:`flowfem.periodic_stokes`) and tracked for ``rows`` rows through the unfolded plane
(:class:`flowfem.lattice_field.LatticeField`): no side walls, no inlet or outlet transients,
the flow of the array's interior everywhere.

Coordinates: the post of row 0 stands at the origin, row ``i``'s posts at
``(i lambda_r, i eps lambda + j lambda)``; row ``i``'s cell spans
``(i - 1/2) lambda_r <= x < (i + 1/2) lambda_r`` (:meth:`DldLatticeParams.row_starts`). A cell
passing ``x = (rows - 1/2) lambda_r`` leaves through the port ``"outlet"``.

The layout record (:class:`LatticeLayout`) carries what the case machinery reads from a
:class:`~flowfem.geometry.Layout`: ``name``, ``height``, ``spec`` (a
:class:`DldLatticeParams` with the row geometry of :mod:`cases.analysis`), ``inlets``
(the cell face upstream of row 0, for ``inlet_flux`` seeding), ``outlets`` (the outlet plane,
for :class:`cases.ensemble.OutletAxis`), ``params_of`` and ``fluid_contains``. It has no
outline and is never meshed by :func:`flowfem.mesh.build_mesh`: :func:`cases.build.case_field`
meshes its cell with :func:`flowfem.lattice_mesh.build_lattice_mesh`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from flowfem.errors import ParameterError, check_int
from flowfem.geometry import BuilderParams, Port
from flowfem.lattice import LatticeCell, dld_lattice_cell

DEFAULT_DIAMETER = 8e-6  # post_array's default post (m)


@dataclass(frozen=True)
class DldLatticeParams(BuilderParams):
    """The parameters of a ``dld_lattice`` layout (m, radians), defaults resolved.

    ``post_radii`` are the post's semi-axes (rx, ry) before rotation (equal for a circle),
    ``n_rows`` the rows tracked. The row geometry (``row_starts``, ``row_shift``,
    ``lateral_period``, ``row_period``, ``n_rows``, ``bump``) is that of
    :class:`flowfem.geometry.PostArrayParams`, which :func:`cases.analysis.displacement_per_row`
    reads."""

    builder: ClassVar[str] = "dld_lattice"
    post_radii: tuple[float, float]
    post_angle: float
    circular: bool
    gap: float
    row_shift: float
    n_rows: int
    lateral_period: float
    row_period: float
    height: float

    @property
    def bump(self) -> float:
        """Lateral displacement per row of a bumping particle, ``row_shift *
        lateral_period`` (m)."""
        return self.row_shift * self.lateral_period

    def row_starts(self) -> np.ndarray:
        """x of each row's upstream cell boundary, ``(i - 1/2) lambda_r`` (m)."""
        return (np.arange(self.n_rows) - 0.5) * self.row_period

    def row_centres(self) -> np.ndarray:
        """x of each row's post centres, ``i lambda_r`` (m)."""
        return np.arange(self.n_rows) * self.row_period

    @property
    def x_outlet(self) -> float:
        """x of the outlet plane, ``(n_rows - 1/2) lambda_r`` (m)."""
        return (self.n_rows - 0.5) * self.row_period

    def cell(self) -> LatticeCell:
        """The unit cell (:func:`flowfem.lattice.dld_lattice_cell`)."""
        rx, ry = self.post_radii
        kw = (
            dict(post_diameter=2 * rx)
            if self.circular
            else dict(post_diameter=None, post_axes=(2 * rx, 2 * ry), post_angle=self.post_angle)
        )
        return dld_lattice_cell(
            **kw,
            gap=self.gap,
            row_shift=self.row_shift,
            height=self.height,
            lateral_period=self.lateral_period,
            row_period=self.row_period,
        )


@dataclass(frozen=True)
class LatticeLayout:
    """The layout of a ``dld_lattice`` case (see the module docstring).

    ``inlets[0]``: the cell face ``x = -lambda_r / 2`` upstream of row 0, one lateral period
    long. ``outlets[0]``: the plane ``x = (rows - 1/2) lambda_r`` from ``y = -lambda`` to
    ``y = rows eps lambda + lambda``, which holds every exit of a cell seeded across the
    lateral period about ``y = 0``, from zigzag (no net displacement) to full bumping (``eps
    lambda`` per row); along it, "lateral" is the displacement in y."""

    name: str
    spec: DldLatticeParams
    lattice: LatticeCell = field(repr=False)

    @property
    def height(self) -> float:
        return self.spec.height

    @property
    def params(self) -> dict:
        return self.spec.as_dict()

    @property
    def inlets(self) -> tuple[Port, ...]:
        c, x = self.lattice, -0.5 * self.spec.row_period
        y0 = -0.5 * (1.0 + c.row_shift) * c.lateral_period  # the face's corners (s2 = -+1/2)
        # drawn from +y to -y: its left normal, which flowfem.inlet.port_normal keeps when
        # both sides are fluid, points downstream (+x)
        return (Port("inlet", (x, y0 + c.lateral_period), (x, y0)),)

    @property
    def outlets(self) -> tuple[Port, ...]:
        s, x = self.spec, self.spec.x_outlet
        lam = s.lateral_period
        return (Port("outlet", (x, -lam), (x, s.n_rows * s.bump + lam)),)

    @property
    def ports(self) -> tuple[Port, ...]:
        return self.inlets + self.outlets

    def params_of(self, kind):
        """The parameter record, checked to be a ``kind`` (as
        :meth:`flowfem.geometry.Layout.params_of`)."""
        if not isinstance(self.spec, kind):
            raise ParameterError("layout", self.name, f"a {kind.builder} layout")
        return self.spec

    def fluid_contains(self, xy) -> np.ndarray:
        """Mask of points ``(N, 2)`` of the plane outside every post of the lattice."""
        p = np.asarray(xy, float).reshape(-1, 2)
        w, _ = self.lattice.wrap(np.column_stack([p, np.zeros(len(p))]))
        return ~np.asarray(self.lattice.post.contains(w[:, :2]), bool)

    def describe(self) -> dict:
        """JSON-friendly description: the builder, the cell and the rows."""
        return {"builder": "dld_lattice", "cell": self.lattice.as_dict(), "rows": self.spec.n_rows}


def dld_lattice(
    *,
    name: str = "dld_lattice",
    post_diameter: float | None = None,
    post_axes: tuple[float, float] | None = None,
    post_angle: float = 0.0,
    gap: float = 4e-6,
    row_shift: float = 0.1,
    height: float = 10e-6,
    lateral_period: float | None = None,
    row_period: float | None = None,
    rows: int | None = None,
) -> LatticeLayout:
    """The layout of a DLD lattice tracked for ``rows`` rows (m, radians).

    The post keys are :func:`flowfem.geometry.post_array`'s: ``post_diameter`` (a circle,
    default 8 um when ``post_axes`` is not given) or ``post_axes`` (full axes of an ellipse)
    with ``post_angle``; ``lateral_period`` and ``row_period`` default to the post's extent
    plus ``gap``. ``rows``: rows to track, an integer >= 1 (required)."""
    if rows is None:
        raise ParameterError("[layout].rows", "missing", "the number of rows to track, >= 1")
    n_rows = check_int("rows", rows, 1)
    if post_diameter is None and post_axes is None:
        post_diameter = DEFAULT_DIAMETER
    cell = dld_lattice_cell(
        post_diameter=post_diameter,
        post_axes=post_axes,
        post_angle=post_angle,
        gap=gap,
        row_shift=row_shift,
        height=height,
        lateral_period=lateral_period,
        row_period=row_period,
    )
    circular = post_axes is None
    if circular:
        radii = (cell.post.r, cell.post.r)
        angle = 0.0
    else:
        radii = (cell.post.rx, cell.post.ry)
        angle = float(post_angle)
    spec = DldLatticeParams(
        post_radii=(float(radii[0]), float(radii[1])),
        post_angle=angle,
        circular=circular,
        gap=float(gap),
        row_shift=float(cell.row_shift),
        n_rows=n_rows,
        lateral_period=cell.lateral_period,
        row_period=cell.row_period,
        height=cell.height,
    )
    return LatticeLayout(name=name, spec=spec, lattice=cell)
