"""What a reader hands on: closed or open contours and text labels by layer, in metres, each
remembering which entity of which file it came from (so that every error can name it).

Layer keys are strings: a DXF layer's name, or ``"L/D"`` (layer / datatype) for GDS and OASIS.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GeometryError, ParameterError


def um(xy) -> str:
    """``(x, y)`` metres as ``"(x, y) um"`` for messages."""
    x, y = np.asarray(xy, float).reshape(2) * 1e6
    return f"({x:.4g}, {y:.4g}) um"


class CadError(GeometryError):
    """A drawing breaks an import rule. The message names the file, the entity (type and DXF
    handle, or GDS element index and cell), its layer, where it is (um) and the rule.

    Attributes: ``file``, ``entity``, ``layer``, ``where`` (``(x, y)`` in metres or None) and
    ``rule`` (what is allowed), besides ParameterError's ``name``, ``value``, ``allowed``.
    """

    def __init__(self, file, entity: str, rule: str, *, layer=None, where=None, hint: str = ""):
        self.file, self.entity, self.layer, self.where, self.rule = file, entity, layer, where, rule
        self.name = f"{file}: {entity}" + (f" on layer {layer!r}" if layer is not None else "")
        self.value = um(where) if where is not None else None
        self.allowed = rule
        msg = self.name + (f" at {self.value}" if where is not None else "") + f": must be {rule}"
        if hint:
            msg += f" ({hint})"
        ValueError.__init__(self, msg)


def require(module: str):
    """Import an optional CAD dependency or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ParameterError(
            "CAD support",
            f"{module} not installed",
            "installed with the optional extra: pip install 'bactosim[cad]'",
        ) from None


@dataclass
class Contour:
    """A piece of a drawing: a closed contour (a region) or an open one (a line, or a piece of
    a loop still to be chained).

    ``points`` (N, 2) in metres, the first point not repeated at the end of a closed contour;
    ``shape`` is the exact primitive when the file says so (a DXF CIRCLE or ELLIPSE), or when
    healing recognises one; a GDS path is open (its spine) with its ``width`` and, when that
    is not zero, its ``outline`` polygon (what it covers on a geometry layer).
    """

    layer: str
    entity: str
    points: np.ndarray
    closed: bool
    shape: object = None
    width: float | None = None
    outline: np.ndarray | None = None


@dataclass(frozen=True)
class Label:
    """A text (DXF TEXT / MTEXT, GDS label) at ``xy`` (metres); names a port marker."""

    layer: str
    text: str
    xy: tuple[float, float]
    entity: str


@dataclass
class Drawing:
    """Everything a reader found: contours and labels by layer, what it could not read
    (``unsupported``: layer -> entity descriptions), the unit (metres per drawing unit), the
    file's SHA-256, the reader's warnings and how many polygons carried an exact shape."""

    path: str
    kind: str
    unit: float
    sha256: str
    contours: list[Contour] = field(default_factory=list)
    labels: list[Label] = field(default_factory=list)
    unsupported: dict[str, list[str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    exact: int = 0  # GDS polygons read as the exact primitive they are annotated with

    @property
    def layers(self) -> list[str]:
        found = {c.layer for c in self.contours} | {lab.layer for lab in self.labels}
        return sorted(found | set(self.unsupported))

    def on(self, layer: str) -> list[Contour]:
        return [c for c in self.contours if c.layer == layer]

    def error(self, entity, rule, **kw) -> CadError:
        return CadError(self.path, entity, rule, **kw)

    def layers_for(self, specs, role: str) -> list[str]:
        """The drawing's layers that the specs of a role select (each spec must select one)."""
        from .layers import matches, spelled

        found = self.layers
        keys = []
        for spec in specs:
            hit = [k for k in found if matches(spec, k)]
            if not hit:
                raise self.error(
                    f"layer {spelled(spec)!r} (the {role})", f"a layer of the file; it has {found}"
                )
            keys += hit
        return keys

    def refuse_unsupported(self, key: str, allowed: str) -> None:
        """Refuse the first entity of layer ``key`` that the reader could not read."""
        bad = self.unsupported.get(key)
        if bad:
            raise self.error(
                bad[0], allowed, layer=key, hint=f"{len(bad)} such entities on this layer"
            )
