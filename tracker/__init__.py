"""Rigid ellipsoidal cells (rod-shaped bacteria) in precomputed Stokes flows.

Entry point :func:`simulate`; cells are described by :class:`Cells` and :class:`CellShape`,
the fluid by :class:`Fluid`, the physics switches by :class:`Physics`; analytic flows for
validation live in :mod:`tracker.flows`.
"""

from .cells import Cells
from .contacts import Deposition
from .params import Physics
from .result import Result
from .shape import CellShape, Fluid
from .simulate import simulate

__all__ = ["CellShape", "Cells", "Deposition", "Fluid", "Physics", "Result", "simulate"]
