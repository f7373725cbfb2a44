"""Which layer of a drawing is what: the channel outline, obstacles by family, inlets, outlets.

A layer is named as the file names it: a DXF layer name (``"POSTS"``; DXF compares names
without case), or for GDS / OASIS a layer number (``2``: every datatype of layer 2) or a
layer / datatype pair (``"2/0"`` or ``(2, 0)``). Each role may list several layers. The same
map reads a file and writes one (:func:`flowfem.cad.write_layout` writes each role to its
first layer).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ParameterError

ROLES = ("outline", "obstacles", "inlets", "outlets")


def _spec(role: str, value) -> tuple:
    """A role's layers as a tuple of normalised specs (str names or (layer, datatype|None))."""
    items = list(value) if isinstance(value, list | tuple) and not _is_pair(value) else [value]
    if not items:
        raise ParameterError(f"layers.{role}", value, "one or more layers")
    out = []
    for v in items:
        if isinstance(v, bool):
            raise ParameterError(f"layers.{role}", v, "a layer name, number or 'layer/datatype'")
        if isinstance(v, int):
            out.append(_gds(role, v, None))
        elif _is_pair(v):
            out.append(_gds(role, v[0], v[1]))
        elif isinstance(v, str) and v.strip():
            s = v.strip()
            parts = s.split("/")
            if len(parts) == 2 and all(p.strip().isdigit() for p in parts):
                out.append(_gds(role, int(parts[0]), int(parts[1])))
            elif s.isdigit():
                out.append(_gds(role, int(s), None))
            else:
                out.append(s)
        else:
            raise ParameterError(
                f"layers.{role}", v, "a layer name (DXF), a number or 'layer/datatype' (GDS)"
            )
    return tuple(out)


def _is_pair(v) -> bool:
    return isinstance(v, list | tuple) and len(v) == 2 and all(isinstance(x, int) for x in v)


def _gds(role, layer, datatype):
    for what, n in (("layer", layer), ("datatype", datatype)):
        if n is not None and not 0 <= n <= 65535:
            raise ParameterError(f"layers.{role}", n, f"a GDS {what} number in [0, 65535]")
    return (int(layer), None if datatype is None else int(datatype))


def matches(spec, key: str) -> bool:
    """Does the normalised ``spec`` select the drawing's layer ``key``?"""
    if isinstance(spec, str):
        return spec.casefold() == key.casefold()
    layer, _, datatype = key.partition("/")
    if not datatype:
        return False
    return int(layer) == spec[0] and (spec[1] is None or int(datatype) == spec[1])


def spelled(spec) -> str:
    """A spec as the user wrote it (for messages)."""
    if isinstance(spec, str):
        return spec
    return str(spec[0]) if spec[1] is None else f"{spec[0]}/{spec[1]}"


@dataclass(frozen=True)
class LayerMap:
    """The roles of a drawing's layers.

    Parameters
    ----------
    outline
        The layer(s) of the channel outline: closed contours whose union is the fluid region
        before obstacles (mask semantics: overlapping shapes of a layer add up).
    obstacles : dict
        Obstacle family (the boundary group's name, e.g. ``"post"``, ``"sieve"``) -> its
        layer(s). Touching or overlapping contours of one family are one obstacle.
    inlets, outlets
        The layer(s) of port markers: lines (DXF LINE or a two-point polyline, a GDS path)
        along the outline, or small closed marker polygons across it; a text or GDS label on
        the same layer next to a marker names the port.
    wall_bumps : tuple of str
        Obstacle families that may cross the outline and so join the side wall (a post
        bridged to the wall). Any other obstacle crossing the outline is refused.
    """

    outline: object = "CHANNEL"
    obstacles: dict = field(default_factory=dict)
    inlets: object = "INLET"
    outlets: object = "OUTLET"
    wall_bumps: tuple = ()

    def __post_init__(self):
        if not isinstance(self.obstacles, dict):
            raise ParameterError("layers.obstacles", self.obstacles, "a table family -> layer")
        object.__setattr__(self, "outline", _spec("outline", self.outline))
        object.__setattr__(
            self,
            "obstacles",
            {str(f): _spec(f"obstacles.{f}", v) for f, v in self.obstacles.items()},
        )
        object.__setattr__(self, "inlets", _spec("inlets", self.inlets))
        object.__setattr__(self, "outlets", _spec("outlets", self.outlets))
        bumps = (self.wall_bumps,) if isinstance(self.wall_bumps, str) else self.wall_bumps
        object.__setattr__(self, "wall_bumps", tuple(str(b) for b in bumps))
        unknown = sorted(set(self.wall_bumps) - set(self.obstacles))
        if unknown:
            raise ParameterError("layers.wall_bumps", unknown, f"families of {sorted(self)}")
        seen: dict = {}
        for role, spec in self.roles():
            if spec in seen and seen[spec] != role:
                raise ParameterError(
                    f"layers.{role}",
                    spelled(spec),
                    f"a layer no other role uses (it is also {seen[spec]})",
                )
            seen[spec] = role

    def __iter__(self):  # the obstacle families
        return iter(self.obstacles)

    def roles(self):
        """``(role, spec)`` for every layer; roles ``outline``, ``obstacle <family>``,
        ``inlet``, ``outlet``."""
        yield from (("outline", s) for s in self.outline)
        for fam, specs in self.obstacles.items():
            yield from ((f"obstacle {fam}", s) for s in specs)
        yield from (("inlet", s) for s in self.inlets)
        yield from (("outlet", s) for s in self.outlets)

    def role_of(self, key: str) -> str | None:
        """The role of a drawing layer, or None when the map does not use it."""
        return next((role for role, spec in self.roles() if matches(spec, key)), None)

    @property
    def is_gds(self) -> bool:
        """True when every layer is a GDS number (a map for GDS / OASIS files)."""
        return all(not isinstance(spec, str) for _, spec in self.roles())

    def describe(self) -> dict:
        return {
            "outline": [spelled(s) for s in self.outline],
            "obstacles": {f: [spelled(s) for s in v] for f, v in self.obstacles.items()},
            "inlets": [spelled(s) for s in self.inlets],
            "outlets": [spelled(s) for s in self.outlets],
            "wall_bumps": list(self.wall_bumps),
        }

    @classmethod
    def for_layout(cls, layout, *, gds: bool = False) -> LayerMap:
        """A map for writing ``layout``: DXF names CHANNEL, <FAMILY>, INLET, OUTLET, or GDS
        layers 1 (outline), 2, 3, ... (families in order), 10 (inlets), 11 (outlets); the
        families that cross the outline are wall bumps."""
        from .planar import crossing_families

        fams = layout.families
        if gds:
            obst = {f: f"{2 + i}/0" for i, f in enumerate(fams)}
            return cls("1/0", obst, "10/0", "11/0", crossing_families(layout))
        return cls(
            "CHANNEL", {f: f.upper() for f in fams}, "INLET", "OUTLET", crossing_families(layout)
        )
