"""Rigid ellipsoidal cells (rod-shaped bacteria) in precomputed Stokes flows.

Entry point :func:`simulate`; cells are described by :class:`Cells` and :class:`CellShape`,
the fluid by :class:`Fluid`, the physics switches by :class:`Physics`; analytic flows for
validation live in :mod:`tracker.flows`.

Modules, by concern:

- cell model: ``shape`` (geometry, mass), ``resistance`` (exact drag and torque coefficients),
  ``params`` (Physics switches, the model vector), ``dynamics`` (equations of motion),
  ``state`` (state layout), ``cells`` (initial states), ``quaternion``, ``near_wall``
  (near-wall resistance factors).
- flows: ``flow_protocol`` (what a flow implements to run compiled), ``flows`` (analytic
  flows; registers the FEM and depth-averaged records).
- integration: ``simulate`` (the entry point), ``driver`` (compiled loop and post-step
  behaviours), ``methods`` (the integrator table), ``steppers``, ``tableaus``, ``control``
  (step size), ``scipy_backend`` (scipy references), ``stability``, ``selection`` and
  ``inertia_estimate`` (which model and terms a scene needs).
- walls and contacts: ``wall_protocol`` (what a wall set implements), ``walls`` (analytic
  walls), ``fem_walls`` (a FEM field's wall triangles), ``lattice_walls`` (a lattice's
  designed posts in closed form, ``walls="design"``), ``shape_projection`` (the wall rule the
  simulator runs by default: the walls see the true spheroid, overlaps removed by a
  mobility-weighted projection), ``spheroid_geometry``, ``spheroid_walls`` and
  ``spheroid_triangles`` (its exact gaps to planes, posts and FEM wall triangles),
  ``complementarity`` (the least-norm problem of the projections), ``wall_projection`` (the
  same projection on the 32-bead envelope, ``wall_shape="beads"``), ``paper_contact`` (the
  paper's eq. 18-22, inertial model, for comparison), ``step_guard`` (the no-tunnelling
  limit of fixed steps), ``beads`` (the 32-bead model, eq. 7 springs), ``contacts`` (contact
  records, deposition, contacts with deposited cells), ``spheroid_plane`` (exact
  spheroid-plane gap and the paper's eq. 17: an analysis module, not used by the simulator).
- results and I/O: ``result`` (Result, Status), ``post`` (raw states to a Result),
  ``trajectory_io``.
- tests: ``testing`` (flows made to fail, for the failure statuses).
"""

from .cells import Cells
from .contacts import Deposition
from .params import Physics
from .result import Result
from .shape import CellShape, Fluid
from .simulate import simulate

__all__ = ["CellShape", "Cells", "Deposition", "Fluid", "Physics", "Result", "simulate"]
