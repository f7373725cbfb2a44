"""Shared helpers for the flowfem tests."""

import numpy as np
import skfem

from flowfem.analytic import duct_pressure_gradient, duct_velocity


def duct_l2_error(sol, width, height, flow_rate, mu):
    """Relative L2 error of the FEM velocity against the duct series over the whole duct."""
    G = duct_pressure_gradient(flow_rate, width, height, mu)
    bq = skfem.Basis(sol.device.mesh, skfem.ElementTetP2(), intorder=4)
    u = [bq.interpolate(sol.velocity[c]) for c in range(3)]

    @skfem.Functional
    def err2(w):
        ue = duct_velocity(w.x[1], w.x[2], width, height, G, mu, n_terms=60)
        return (w["ux"] - ue) ** 2 + w["uy"] ** 2 + w["uz"] ** 2

    @skfem.Functional
    def norm2(w):
        return duct_velocity(w.x[1], w.x[2], width, height, G, mu, n_terms=60) ** 2

    e2 = err2.assemble(bq, ux=u[0], uy=u[1], uz=u[2])
    return float(np.sqrt(e2 / norm2.assemble(bq)))


def small_sieve():
    """A sieve trap small enough for the test suite (1 um aperture, 10 um high)."""
    from flowfem.geometry import UM, sieve_trap

    return sieve_trap(
        chamber_radius=25 * UM,
        height=10 * UM,
        channel_width=12 * UM,
        channel_length=10 * UM,
        sieve_width=16 * UM,
        sieve_depth=8 * UM,
        wall_thickness=2 * UM,
        aperture_width=1.0 * UM,
    )
