"""A 2.5D device layout: a planar fluid region (outline minus obstacles), extruded to a height.

The layout is plain, hashable data (frozen dataclasses, SI metres). :func:`flowfem.mesh.build_mesh`
turns it into a tetrahedral mesh with tagged boundaries:

``floor`` (z = 0), ``ceiling`` (z = height), ``wall`` (the outline's side walls), one group per
obstacle family (e.g. ``post``, ``sieve``), and one group per port (inlets and outlets).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import ClassVar, TypeVar

import numpy as np

from ..errors import GeometryError, ParameterError, check_positive
from .shapes import Shape

RESERVED_NAMES = ("floor", "ceiling", "wall", "fluid")
#: gmsh's tetrahedra have mean edges up to about 1.4x the requested size (measured on
#: channels and post arrays with gmsh 4.15); sizes are divided by it so that edges count.
EDGE_INFLATION = 1.45
ELEMENTS_ACROSS_GAP = 4


def size_for_gap(gap: float, n: int = ELEMENTS_ACROSS_GAP) -> float:
    """Mesh size that puts ``n`` tetrahedra (mean edge length) across a gap."""
    return gap / (n * EDGE_INFLATION)


@dataclass(frozen=True)
class Port:
    """An inlet or outlet: a straight segment ``p0 -> p1`` of the outline's boundary (metres).

    The port is the vertical face of the extruded device above this segment.
    """

    name: str
    p0: tuple[float, float]
    p1: tuple[float, float]

    def __post_init__(self):
        object.__setattr__(self, "p0", (float(self.p0[0]), float(self.p0[1])))
        object.__setattr__(self, "p1", (float(self.p1[0]), float(self.p1[1])))
        if not self.name or not isinstance(self.name, str):
            raise ParameterError("Port name", self.name, "a non-empty string")
        check_positive(f"length of port {self.name!r}", self.length, unit="m")

    @property
    def length(self) -> float:
        return math.dist(self.p0, self.p1)

    def distance(self, xy) -> np.ndarray:
        """Distance of points ``(N, 2)`` to the segment."""
        p = np.asarray(xy, float).reshape(-1, 2)
        a, b = np.asarray(self.p0), np.asarray(self.p1)
        t = np.clip(((p - a) @ (b - a)) / np.dot(b - a, b - a), 0.0, 1.0)
        return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


@dataclass(frozen=True)
class Obstacle:
    """A solid region removed from the fluid; ``family`` names its boundary group."""

    shape: Shape
    family: str = "obstacle"

    def __post_init__(self):
        if self.family in RESERVED_NAMES:
            raise ParameterError(
                "Obstacle family", self.family, f"a name other than {', '.join(RESERVED_NAMES)}"
            )


@dataclass(frozen=True)
class RefineZone:
    """Refine the mesh to ``size`` within ``radius`` of the vertical axis through ``(x, y)``."""

    x: float
    y: float
    radius: float
    size: float

    def __post_init__(self):
        check_positive("RefineZone radius", self.radius, unit="m")
        check_positive("RefineZone size", self.size, unit="m")


@dataclass(frozen=True)
class BuilderParams:
    """Base of the typed parameter record a layout builder attaches to its layout
    (:attr:`Layout.spec`): one frozen dataclass per builder, SI units.

    Code that needs a builder's dimensions reads them from the record
    (``layout.params_of(PostArrayParams).row_shift``), not by string from
    :attr:`Layout.params`, which stays the plain-dict copy kept in metadata and mesh keys.
    """

    #: the builder's name, as a case file's ``[layout].builder`` writes it
    builder: ClassVar[str] = "layout"

    def as_dict(self) -> dict:
        """The record as the builder's ``params`` dict (field name -> value)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


P = TypeVar("P", bound=BuilderParams)


def _plain(obj):
    """Recursively convert dataclasses / tuples to JSON-friendly data (for hashing/metadata)."""
    if is_dataclass(obj):
        return {"type": type(obj).__name__, **{k: _plain(v) for k, v in asdict(obj).items()}}
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


@dataclass(frozen=True)
class Layout:
    """A planar device drawn in the xy-plane and extruded from z = 0 to z = ``height``.

    Parameters
    ----------
    outline : Shape
        The channel region before obstacles are removed (metres).
    height : float
        Extrusion height H (m).
    inlets, outlets : tuple of Port
        Segments of the outline's boundary where fluid enters and leaves.
    obstacles : tuple of Obstacle
        Solid regions (posts, sieves) cut from the outline; each family is a boundary group.
    min_gap : float, optional
        The smallest fluid gap (m) the mesh must resolve; builders compute it. Mesh size
        defaults put at least 4 P2 elements across it.
    obstacle_size : float, optional
        Default mesh size next to obstacles (m); defaults to :func:`size_for_gap` of
        ``min_gap`` (4 elements across it).
    refine : tuple of RefineZone
        Extra local refinement (e.g. a sieve aperture).
    name : str
        A label used in file names and metadata.
    params : dict
        The builder's parameters, recorded in metadata (and in the mesh cache key); filled
        from ``spec`` when not given.
    spec : BuilderParams, optional
        The builder's typed parameter record (e.g.
        :class:`~flowfem.geometry.builders.PostArrayParams`); read it with
        :meth:`params_of`. Not part of equality, the hash or :meth:`describe`.
    """

    outline: Shape
    height: float
    inlets: tuple[Port, ...]
    outlets: tuple[Port, ...]
    obstacles: tuple[Obstacle, ...] = ()
    min_gap: float | None = None
    obstacle_size: float | None = None
    refine: tuple[RefineZone, ...] = ()
    name: str = "layout"
    params: dict = field(default_factory=dict, compare=False, hash=False)
    spec: BuilderParams | None = field(default=None, compare=False, hash=False, repr=False)

    def __post_init__(self):
        if self.spec is not None and not isinstance(self.spec, BuilderParams):
            raise ParameterError("spec", type(self.spec).__name__, "a BuilderParams record")
        if self.spec is not None and not self.params:
            object.__setattr__(self, "params", self.spec.as_dict())
        check_positive("height", self.height, unit="m")
        object.__setattr__(self, "inlets", tuple(self.inlets))
        object.__setattr__(self, "outlets", tuple(self.outlets))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        object.__setattr__(self, "refine", tuple(self.refine))
        if not isinstance(self.outline, Shape):
            raise ParameterError("outline", self.outline, "a flowfem.geometry Shape")
        if len(self.inlets) == 0:
            raise GeometryError("inlets", (), "at least one inlet Port")
        if len(self.outlets) == 0:
            raise GeometryError("outlets", (), "at least one outlet Port")
        names = [p.name for p in self.inlets + self.outlets]
        if len(set(names)) != len(names):
            raise GeometryError("port names", names, "unique names")
        fams = {o.family for o in self.obstacles}
        clash = (set(names) & fams) | (set(names) & set(RESERVED_NAMES))
        if clash:
            raise GeometryError(
                "port names",
                sorted(clash),
                "names distinct from obstacle families and " + ", ".join(RESERVED_NAMES),
            )
        if self.min_gap is not None:
            check_positive("min_gap", self.min_gap, unit="m")
        if self.obstacle_size is not None:
            check_positive("obstacle_size", self.obstacle_size, unit="m")
        for o in self.obstacles:
            if not isinstance(o, Obstacle):
                raise ParameterError("obstacles", o, "a tuple of Obstacle")

    def params_of(self, kind: type[P]) -> P:
        """The builder's parameter record, checked to be a ``kind`` (e.g.
        ``layout.params_of(SieveTrapParams)``); a :class:`ParameterError` names the layout
        otherwise."""
        if not isinstance(self.spec, kind):
            raise ParameterError("layout", self.name, f"a {kind.builder} layout")
        return self.spec

    @property
    def ports(self) -> tuple[Port, ...]:
        return self.inlets + self.outlets

    @property
    def families(self) -> tuple[str, ...]:
        """Obstacle families in order of first appearance."""
        return tuple(dict.fromkeys(o.family for o in self.obstacles))

    @property
    def wall_groups(self) -> tuple[str, ...]:
        """Boundary groups that are no-slip walls."""
        return ("floor", "ceiling", "wall") + self.families

    def bbox(self) -> tuple[float, float, float, float]:
        return self.outline.bbox()

    def fluid_contains(self, xy) -> np.ndarray:
        """Mask of points ``(N, 2)`` in the fluid region (outline minus obstacles)."""
        inside = self.outline.contains(xy)
        for o in self.obstacles:
            inside &= ~o.shape.contains(xy)
        return inside

    def describe(self) -> dict:
        """JSON-friendly description (used for the mesh cache key and metadata)."""
        d = _plain(
            {
                "outline": self.outline,
                "height": self.height,
                "inlets": self.inlets,
                "outlets": self.outlets,
                "obstacles": self.obstacles,
                "min_gap": self.min_gap,
                "obstacle_size": self.obstacle_size,
                "refine": self.refine,
                "name": self.name,
            }
        )
        d["params"] = _plain(self.params)
        return d

    def to_json(self) -> str:
        return json.dumps(self.describe(), sort_keys=True)
