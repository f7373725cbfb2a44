"""Mask drawings as layouts: DXF and GDSII/OASIS import, healing, checks and export.

A researcher's device usually exists as a mask drawing. :func:`read_layout` turns one into a
:class:`~flowfem.geometry.Layout` that meshes and solves like the built-in ones, and
:func:`write_layout` writes any layout back to DXF, GDS or SVG with the same layer mapping.

>>> from flowfem.cad import LayerMap, read_layout, write_layout    # doctest: +SKIP
>>> layers = LayerMap(outline="CHANNEL", obstacles={"post": "POSTS"},
...                   inlets="INLET", outlets="OUTLET")            # doctest: +SKIP
>>> layout = read_layout("device.dxf", layers, height=10e-6)        # doctest: +SKIP
>>> write_layout(layout, "device.gds", layers)                      # doctest: +SKIP

The pieces, one concern each:

===================== =====================================================================
:mod:`.layers`        :class:`LayerMap`: which layer is the outline, the obstacles (by
                      family), the inlets and outlets; the import tolerances
:mod:`.drawing`       the reader's records (:class:`Contour`, :class:`Label`,
                      :class:`Drawing`) and :class:`CadError`, which names the entity
:mod:`.dxf`, :mod:`.gds` readers and writers (ezdxf, gdstk), units scaled to metres
:mod:`.heal`          vertex merging, chaining open pieces into loops, slivers, circle and
                      ellipse recognition, self-intersection
:mod:`.assemble`      contours -> outline, obstacles, ports, with the checks of the rules
:mod:`.measure`       minimum gap and feature size, and the mesh size defaults they set
:mod:`.svg`           a quick-look SVG
===================== =====================================================================

The readers and writers need the optional extra ``pip install bactosim[cad]`` (ezdxf,
gdstk, shapely); ``make test`` installs it.
"""

from .drawing import CadError
from .files import read_drawing, read_layout, write_layout
from .layers import LayerMap

__all__ = ["CadError", "LayerMap", "read_drawing", "read_layout", "write_layout"]
