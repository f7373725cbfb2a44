"""Reading and writing by file name: the format is chosen by the extension and checked
against the file's first bytes, so a file of the wrong type is refused by name."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
from pathlib import Path

from ..errors import ParameterError, check_positive
from ..geometry.layout import BuilderParams
from .assemble import assemble
from .drawing import CadError, Drawing
from .layers import LayerMap

EXTENSIONS = {
    ".dxf": "dxf",
    ".gds": "gds",
    ".gds2": "gds",
    ".gdsii": "gds",
    ".oas": "oas",
    ".oasis": "oas",
}
WRITERS = (*EXTENSIONS, ".svg")
DEFAULTS = {"merge_tol": 1e-9, "chord_tol": 5e-8}


@dataclasses.dataclass(frozen=True)
class DrawingParams(BuilderParams):
    """The parameters of a layout read from a mask drawing (:func:`read_layout`), its
    :attr:`~flowfem.geometry.Layout.spec`.

    Attributes
    ----------
    source, sha256, format : str
        The file's name, the SHA-256 of its bytes and its format (``dxf``, ``gds``, ``oas``).
    unit_m : float
        The drawing unit (m).
    layers : dict
        The layer map (:meth:`LayerMap.describe`).
    merge_tol, chord_tol : float
        The import tolerances (m).
    fit_curves : bool
        Whether polygons were read as circles and ellipses where they fit.
    report : dict
        The import report (``params["import"]``): healing counts, warnings, the smallest gap
        and feature and the mesh defaults they set.
    """

    builder = "file"
    source: str
    sha256: str
    format: str
    unit_m: float
    layers: dict
    merge_tol: float
    chord_tol: float
    fit_curves: bool
    report: dict

    def as_dict(self) -> dict:
        """The record as ``layout.params`` (the report under ``"import"``)."""
        d = super().as_dict()
        d["import"] = d.pop("report")
        return d

    @classmethod
    def from_params(cls, params: dict) -> DrawingParams:
        """The record of an imported layout's ``params`` (:func:`assemble`'s)."""
        kw = {f.name: params[f.name] for f in dataclasses.fields(cls) if f.name != "report"}
        return cls(**kw, report=params["import"])


def _sniff(head: bytes) -> str | None:
    if head.startswith(b"\x00\x06\x00\x02"):
        return "gds"
    if head.startswith(b"%SEMI-OASIS"):
        return "oas"
    if head.startswith(b"AutoCAD Binary DXF"):
        return "dxf"
    text = head.lstrip()
    if text.startswith((b"0\r\nSECTION", b"0\nSECTION", b"999")):
        return "dxf"
    return None


def kind_of(path) -> str:
    """The drawing format of ``path``: its extension, checked against its content."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXTENSIONS:
        raise CadError(
            path,
            "file name",
            f"a drawing with one of the extensions {sorted(EXTENSIONS)}",
            hint=f"got {ext or 'no extension'!r}",
        )
    if not path.is_file():
        raise CadError(path, "file", "an existing file")
    with path.open("rb") as f:
        head = f.read(64)
    if not head.strip():
        raise CadError(path, "file", "a drawing with content (the file is empty)")
    found = _sniff(head)
    want = EXTENSIONS[ext]
    if found != want:
        names = {"dxf": "DXF", "gds": "GDSII", "oas": "OASIS"}
        holds = names.get(found, "no drawing format this reader knows")
        raise CadError(
            path, "file", f"{names[want]} data, as its extension says", hint=f"it holds {holds}"
        )
    return want


def read_drawing(
    path,
    *,
    units: str | None = None,
    chord_tol: float = DEFAULTS["chord_tol"],
    cell: str | None = None,
) -> Drawing:
    """Read the contours and labels of a DXF, GDSII or OASIS file (metres)."""
    kind = kind_of(path)
    sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    if kind == "dxf":
        if cell is not None:
            raise ParameterError("cell", cell, "None for DXF files (cells are GDS/OASIS)")
        from .dxf import read_dxf

        d = read_dxf(path, units=units, chord_tol=chord_tol, sha256=sha)
    else:
        if units is not None:
            raise ParameterError(
                "units", units, "None for GDS/OASIS files (their library sets the units)"
            )
        from .gds import read_gds

        d = read_gds(path, kind=kind, cell=cell, sha256=sha)
    if not d.contours and not d.labels and not d.unsupported:
        raise CadError(path, "drawing", "a drawing with entities (it has none)")
    return d


def read_layout(
    path,
    layers: LayerMap,
    *,
    height: float,
    units: str | None = None,
    merge_tol: float = DEFAULTS["merge_tol"],
    chord_tol: float = DEFAULTS["chord_tol"],
    fit_curves: bool = True,
    cell: str | None = None,
    name: str | None = None,
):
    """A :class:`~flowfem.geometry.Layout` from a mask drawing.

    Parameters
    ----------
    path : str or Path
        ``.dxf``, ``.gds`` (``.gds2``, ``.gdsii``) or ``.oas`` (``.oasis``).
    layers : LayerMap
        Which layer is the outline, the obstacles by family, the inlets and outlets.
    height : float
        Extrusion height H (m): a drawing is planar.
    units : str, optional
        DXF only: the drawing unit (``"um"``, ``"mm"``, ...) when ``$INSUNITS`` is missing or
        wrong.
    merge_tol : float
        Vertices and piece ends closer than this are one point; contours thinner than this
        are slivers, dropped (m, default 1 nm).
    chord_tol : float
        Arcs, bulges and splines are flattened with chord error <= this; polygons within it of
        a circle or ellipse are read as that curve (m, default 50 nm: below what soft
        lithography resolves, and coarse enough that gmsh meshes arcs without slivers).
    fit_curves : bool
        Recognise circles and ellipses drawn as polygons (GDS has no curves).
    cell : str, optional
        GDS/OASIS only: the cell to read when the file has several top cells.
    name : str, optional
        The layout's name (default: the file's stem).

    The layout's :class:`DrawingParams` (``layout.spec``, and ``layout.params`` as a dict)
    record the file name, its SHA-256 (so the mesh cache key covers the file's bytes), the
    layer map, the tolerances and the import report: healing counts, warnings, the smallest
    gap and feature (``min_gap_um``, ``min_feature_um``) and the mesh defaults they set.
    """
    if not isinstance(layers, LayerMap):
        raise ParameterError("layers", type(layers).__name__, "a flowfem.cad.LayerMap")
    height = check_positive("height", height, unit="m")
    merge_tol = check_positive("merge_tol", merge_tol, unit="m")
    chord_tol = check_positive("chord_tol", chord_tol, unit="m")
    drawing = read_drawing(path, units=units, chord_tol=chord_tol, cell=cell)
    layout = assemble(
        drawing,
        layers,
        height=height,
        merge_tol=merge_tol,
        chord_tol=chord_tol,
        fit_curves=bool(fit_curves),
        name=name or Path(path).stem,
    )
    return dataclasses.replace(layout, spec=DrawingParams.from_params(layout.params))


def default_layers(layout, *, gds: bool) -> LayerMap:
    """The layer map :func:`write_layout` uses when none is given: an imported drawing's own
    map if its layers suit the format (names for DXF, numbers for GDS/OASIS), else
    :meth:`LayerMap.for_layout`."""
    own = layout.spec.layers if isinstance(layout.spec, DrawingParams) else None
    if own is not None:
        lm = LayerMap(**own)
        if lm.is_gds == gds:
            return lm
    return LayerMap.for_layout(layout, gds=gds)


def write_layout(
    layout,
    path,
    layers: LayerMap | None = None,
    *,
    units: str = "um",
    chord_tol: float = 1e-9,
    exact_labels: bool = True,
) -> Path:
    """Write ``layout`` to ``path`` (``.dxf``, ``.gds``, ``.oas`` or ``.svg``) on the layers of
    ``layers`` (default :func:`default_layers`); curves go to GDS/OASIS/SVG as polygons
    with chord error <= ``chord_tol`` (m). ``exact_labels`` (GDS/OASIS): also write each
    polygon's exact primitive on a documentation layer (:mod:`flowfem.cad.exact`), so that
    reading the file back gives the layout to the last bit; DXF stores doubles and needs
    none. Returns the path."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in WRITERS:
        raise ParameterError("path", str(path), f"a file name ending in one of {list(WRITERS)}")
    chord_tol = check_positive("chord_tol", chord_tol, unit="m")
    kind = EXTENSIONS.get(ext, "svg")
    if not exact_labels and kind not in ("gds", "oas"):
        raise ParameterError(
            "exact_labels",
            exact_labels,
            "True for a DXF or SVG file (only GDS and OASIS carry the labels)",
        )
    if layers is None:
        layers = default_layers(layout, gds=kind in ("gds", "oas"))
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "dxf":
        from .dxf import write_dxf

        write_dxf(layout, path, layers, units=units, chord_tol=chord_tol)
    elif kind == "svg":
        from .svg import write_svg

        write_svg(layout, path, chord_tol=max(chord_tol, 1e-8))
    else:
        from .gds import write_gds

        write_gds(layout, path, layers, chord_tol=chord_tol, with_exact=exact_labels)
    return path


def layout_from_file(
    *,
    path,
    height: float,
    outline="CHANNEL",
    obstacles: dict | None = None,
    inlets="INLET",
    outlets="OUTLET",
    wall_bumps=(),
    **options,
):
    """:func:`read_layout` with the layer map given as keywords: the ``builder = "file"`` of a
    case file (``[layout]`` ``path``, ``outline``, ``obstacles = {family = layer}``,
    ``inlets``, ``outlets``, ``wall_bumps``, ``height_um``, and the options of
    :func:`read_layout`: ``units``, ``merge_tol_um``, ``chord_tol_um``, ``fit_curves``,
    ``cell``)."""
    layers = LayerMap(outline, dict(obstacles or {}), inlets, outlets, wall_bumps)
    return read_layout(path, layers, height=height, **options)


#: The ``[layout]`` keys of a ``builder = "file"`` case (SI names, before the ``_um`` suffix).
FILE_KEYS = tuple(
    [p for p in inspect.signature(layout_from_file).parameters if p != "options"]
    + [
        p
        for p in inspect.signature(read_layout).parameters
        if p not in ("path", "layers", "height", "name")
    ]
)
