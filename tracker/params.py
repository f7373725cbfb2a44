"""Physics switches and the compiled model's parameter vector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flowfem.errors import ParameterError

from . import dynamics as dyn
from .shape import CellShape, Fluid

G_EARTH = 9.80665
OVERDAMPED_INERTIA = ("consistent", "paper")


@dataclass(frozen=True)
class Physics:
    """Which terms of eq. 1 are on. Brownian motion is chosen in :func:`tracker.simulate`.

    Parameters
    ----------
    drag : bool
        Hydrodynamic drag F_H (inertial model; the overdamped model is defined by it).
    pressure_gradient : bool
        The fluid-acceleration terms: in the inertial model F_PG of eq. 6 (``m_f Du_f/Dt``);
        in the overdamped model the first-order inertial correction chosen by
        ``overdamped_inertia``. Zero in unidirectional flows.
    overdamped_inertia : {'consistent', 'paper'}
        How the overdamped model (``du_p/dt = 0`` in eq. 1) treats the fluid acceleration.
        ``'consistent'`` (default) is the first order in the relaxation time of eq. 1 itself
        (Maxey & Riley 1983): with ``du_p/dt ~ Du_f/Dt`` the force balance gives
        ``u_p = u_f + M (m_p - m_f)(g - Du_f/Dt)``, the inertial model's drift to
        ``O(St^2)``. ``'paper'`` keeps F_PG alone, ``u_p = u_f + M (m_f Du_f/Dt + (m_p - m_f)
        g)``: it drops the cell's own inertia ``m_p Du_f/Dt``, so the kept term has the
        wrong sign and ``m_f / (m_p - m_f)`` times the size (about 25 for E. coli). The
        inertial model solves eq. 1 and takes only ``'consistent'``.
    gravity : bool
        Buoyant weight ``(m_p - m_f) g``.
    g : (float, float, float)
        Gravity vector (m/s^2); default ``(0, 0, -9.80665)`` (the floor is z = 0).
    near_wall : bool
        Near-wall hydrodynamic corrections of drag and diffusion (:mod:`tracker.near_wall`);
        off by default, as in the paper (free-space drag). Needs ``walls`` in ``simulate``.
    """

    drag: bool = True
    pressure_gradient: bool = True
    gravity: bool = True
    g: tuple = (0.0, 0.0, -G_EARTH)
    near_wall: bool = False
    overdamped_inertia: str = "consistent"

    def __post_init__(self):
        if self.overdamped_inertia not in OVERDAMPED_INERTIA:
            raise ParameterError(
                "overdamped_inertia", self.overdamped_inertia, "'consistent' or 'paper'"
            )
        g = np.asarray(self.g, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ParameterError("g", self.g, "a finite 3-vector in m/s^2")

    @classmethod
    def none(cls) -> Physics:
        """Drag only: a neutrally buoyant cell in a steady flow."""
        return cls(pressure_gradient=False, gravity=False)


def model_vector(shape: CellShape, fluid: Fluid, physics: Physics) -> np.ndarray:
    """The parameter vector ``P`` of :mod:`tracker.dynamics`."""
    P = np.zeros(dyn.N_PARAMS)
    b2 = shape.beta**2
    K = shape.drag_coefficients
    I = shape.inertia
    P[dyn.A], P[dyn.BETA], P[dyn.MU] = shape.a, shape.beta, fluid.viscosity
    P[dyn.MP], P[dyn.MF] = shape.mass, shape.displaced_fluid_mass(fluid)
    P[dyn.I11], P[dyn.I22] = I[0], I[1]
    P[dyn.K11], P[dyn.K22] = K[0], K[1]
    P[dyn.P1], P[dyn.P2], P[dyn.P3] = shape.torque_prefactors(fluid)
    P[dyn.GX], P[dyn.GY], P[dyn.GZ] = physics.g
    P[dyn.SW_DRAG] = float(physics.drag)
    P[dyn.SW_PG] = float(physics.pressure_gradient)
    # the overdamped model's coefficient of Du_f/Dt (the inertial model's is m_f, eq. 6)
    paper = physics.overdamped_inertia == "paper"
    P[dyn.OD_PG] = P[dyn.MF] if paper else -(P[dyn.MP] - P[dyn.MF])
    P[dyn.SW_GRAV] = float(physics.gravity)
    P[dyn.LAM] = (b2 - 1.0) / (b2 + 1.0)
    P[dyn.SW_WALL] = float(physics.near_wall)
    return P
