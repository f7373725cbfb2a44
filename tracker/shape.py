"""The suspending fluid and the rigid spheroidal cell: mass, inertia, drag and diffusivities.

Body-frame conventions are those of :mod:`tracker.resistance`: the symmetry axis is body x2
(semi-axis ``b = beta * a``), the equal axes are x1 and x3 (semi-axis ``a``). Every
per-axis quantity below is returned as a length-3 array ordered (x1, x2, x3). SI units
throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.constants import Boltzmann

from flowfem.errors import check_positive
from tracker import resistance

__all__ = ["CellShape", "Fluid"]


@dataclass(frozen=True)
class Fluid:
    """A Newtonian suspending fluid.

    Parameters
    ----------
    viscosity : float
        Dynamic viscosity mu in Pa s. The default 8.88e-4 Pa s is water near 25 C. The paper
        prints 8.88e-3 kg/(m s), but its own stiffness figure, ``du/dt = -1.54e7 u`` for a
        sphere of ``a = 0.5 um`` (density 1040 kg/m^3), equals ``6 pi a mu / m_p`` only with
        ``mu = 8.88e-4`` Pa s (with 8.88e-3 it would be -1.54e8): the printed value is a
        misprint.
    density : float
        Density rho_f in kg/m^3 (paper: 997.5).
    temperature : float
        Absolute temperature T in K (default 298.15 K).
    """

    viscosity: float = 8.88e-4
    density: float = 997.5
    temperature: float = 298.15

    def __post_init__(self):
        for name, unit in (("viscosity", "Pa s"), ("density", "kg/m^3"), ("temperature", "K")):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), unit=unit))

    @property
    def thermal_energy(self) -> float:
        """``k_B T`` in J."""
        return Boltzmann * self.temperature


@dataclass(frozen=True)
class CellShape:
    """A rigid spheroidal cell (the paper's model of a bacterium).

    Parameters
    ----------
    a : float
        Equatorial semi-axis in m (the two equal axes x1, x3). Default 0.5 um (E. coli).
    beta : float
        Aspect ratio ``b / a``; ``> 1`` prolate (rod), ``1`` sphere, ``< 1`` oblate. Default 4,
        i.e. ``b = 2 um``: the paper's 1 um x 4 um E. coli.
    density : float
        Cell density rho_p in kg/m^3 (paper: 1040).
    """

    a: float = 0.5e-6
    beta: float = 4.0
    density: float = 1040.0

    def __post_init__(self):
        object.__setattr__(self, "a", check_positive("a", self.a, unit="m"))
        object.__setattr__(self, "beta", check_positive("beta", self.beta))
        object.__setattr__(self, "density", check_positive("density", self.density, unit="kg/m^3"))

    @classmethod
    def ecoli(cls) -> CellShape:
        """The paper's E. coli: ``a = 0.5 um``, ``b = 2 um``, density 1040 kg/m^3 (Fig. 1C)."""
        return cls(a=0.5e-6, beta=4.0, density=1040.0)

    # --- geometry and inertia ---------------------------------------------------------------
    @property
    def b(self) -> float:
        """Semi-axis along the symmetry axis x2, ``beta * a``, in m."""
        return self.beta * self.a

    @property
    def volume(self) -> float:
        """Volume ``4/3 pi a^3 beta`` in m^3."""
        return 4.0 / 3.0 * math.pi * self.a**3 * self.beta

    @property
    def mass(self) -> float:
        """Cell mass ``m_p = 4/3 pi a^3 beta rho_p`` in kg (eq. 1)."""
        return self.density * self.volume

    def displaced_fluid_mass(self, fluid: Fluid | None = None) -> float:
        """Mass of the displaced fluid ``m_f = 4/3 pi a^3 beta rho_f`` in kg (eq. 1, 6)."""
        return (fluid or Fluid()).density * self.volume

    @property
    def inertia(self) -> np.ndarray:
        """Principal moments ``(I11, I22, I33)`` in kg m^2 (eq. 11).

        ``I11 = I33 = 0.2 (1 + beta^2) a^2 m_p`` and ``I22 = 0.4 a^2 m_p``.
        """
        m, a2 = self.mass, self.a**2
        i11 = 0.2 * (1.0 + self.beta**2) * a2 * m
        return np.array([i11, 0.4 * a2 * m, i11])

    # --- dimensionless coefficients ---------------------------------------------------------
    @property
    def drag_coefficients(self) -> np.ndarray:
        """``(K11, K22, K33)`` of eq. 5 (dimensionless, units of ``pi mu a``)."""
        k11, k22 = resistance.translational_coefficients(self.beta)
        return np.array([k11, k22, k11])

    @property
    def torque_coefficients(self) -> tuple[float, float, float]:
        """``(alpha0, beta0, gamma0)`` of eq. 14 (dimensionless, sum 2)."""
        return resistance.torque_coefficients(self.beta)

    # --- resistances ------------------------------------------------------------------------
    def translational_resistance(self, fluid: Fluid | None = None) -> np.ndarray:
        """``pi a mu K_ii`` for the three body axes in N s/m (eq. 1, 5)."""
        fluid = fluid or Fluid()
        return math.pi * self.a * fluid.viscosity * self.drag_coefficients

    def rotational_resistance(self, fluid: Fluid | None = None) -> np.ndarray:
        """``(C_perp, C_par, C_perp)``: torque per relative angular velocity in N m s (eq. 12).

        ``C_perp`` (about x1 and x3) is ``(beta^2 + 1) P1``, ``C_par`` (about x2) is ``P2``;
        see :func:`tracker.resistance.rotational_resistance`.
        """
        fluid = fluid or Fluid()
        c_perp, c_par = resistance.rotational_resistance(self.a, self.beta, fluid.viscosity)
        return np.array([c_perp, c_par, c_perp])

    def torque_prefactors(self, fluid: Fluid | None = None) -> np.ndarray:
        """The eq. 12 prefactors ``(P1, P2, P3)`` in N m s."""
        fluid = fluid or Fluid()
        return np.array(resistance.torque_prefactors(self.a, self.beta, fluid.viscosity))

    # --- Brownian motion --------------------------------------------------------------------
    def diffusivities(self, fluid: Fluid | None = None) -> np.ndarray:
        """Translational diffusivities ``D_i = k_B T / (K_ii pi a mu)`` in m^2/s (eq. 8)."""
        fluid = fluid or Fluid()
        return fluid.thermal_energy / self.translational_resistance(fluid)

    def rotational_diffusivities(self, fluid: Fluid | None = None) -> np.ndarray:
        """Rotational diffusivities ``D_r,i = k_B T / C_i`` about the body axes in 1/s."""
        fluid = fluid or Fluid()
        return fluid.thermal_energy / self.rotational_resistance(fluid)

    # --- time scales ------------------------------------------------------------------------
    def translational_relaxation_times(self, fluid: Fluid | None = None) -> np.ndarray:
        """Momentum relaxation times ``m_p / (pi a mu K_ii)`` in s (the stiffness of eq. 1)."""
        return self.mass / self.translational_resistance(fluid)

    def rotational_relaxation_times(self, fluid: Fluid | None = None) -> np.ndarray:
        """Angular-momentum relaxation times ``I_ii / C_i`` in s (the stiffness of eq. 10)."""
        return self.inertia / self.rotational_resistance(fluid)
