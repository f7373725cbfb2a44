"""Model selection: which terms a scene needs, from its dimensionless numbers.

For a cell of a given shape in a device with speed scale ``U`` (m/s), feature length ``L``
(gap, post, aperture; m), height ``H`` (m) and transit time ``T`` (s; default ``L_path / U``):

* Stokes number ``St = tau_p U / L`` (``tau_p`` the longest translational relaxation time).
  To first order in ``tau_p`` the inertial cell (eq. 1) slips by ``M (m_p - m_f)(g - Du/Dt)``
  (Maxey & Riley 1983), which the overdamped model keeps in its consistent form
  (:class:`tracker.Physics`, ``overdamped_inertia='consistent'``): with the fluid
  acceleration term off (``pressure_gradient=False``) the cell trails by
  ``dx = -tau_d (u(x(t)) - u(x(0)))``, ``tau_d = tau_p (1 - m_f / m_p)``, hence
  ``|dx| <= 2 tau_d U`` (``fluid_acceleration_um``; the term is switched on when it exceeds
  the tolerance); with it on, the next order is left, ``tau_p tau_d D^2u/Dt^2``, so
  ``|dx| <= 2 tau_p tau_d U gamma`` (``inertia_um``). The axis trails by the rotational
  relaxation, at most ``2 tau_r gamma`` rad (``-tau_r d(omega)/dt`` integrates to ``tau_r``
  times the change of ``omega``), and eq. 10's gyroscopic torque turns it at
  ``tau_r |1 - I_22 / I_11| omega_s omega_perp`` (spin ``omega_s``, tumbling rate
  ``omega_perp``; :mod:`tracker.inertia_estimate`): a drift of the Jeffery orbit that
  accumulates over the transit, estimated as ``tau_r |1 - I_22 / I_11| gamma_t^2 T / 2`` rad
  (``orbit_drift_deg``) with the typical shear ``gamma_t = U / L`` (the largest gradient is
  met near walls only, and ``U`` is the fastest speed: an order of magnitude that overstates
  it). ``inertia_deg`` is the bounded lag; the drift is reported beside it and, above the
  angle tolerance, as a warning that names the path-based check
  (:func:`cases.model_check.check`; its prediction,
  :func:`tracker.inertia_estimate.inertia_shift`, integrates the gyroscopic term along the
  path). The inertial model is chosen
  when ``St >= st_max`` (1e-2) or when ``inertia_um`` or ``inertia_deg`` exceeds its
  tolerance. Contacts can amplify the difference (a cell that arrives 1e-3 um later may be
  held where the other slides off): the bounds are for paths between contacts.
* Translational Peclet number ``Pe_t = U L / D_t``; Brownian translation moves a cell by
  ``sqrt(2 (D_1 + D_2 + D_3) T)`` over the transit (the 3D RMS displacement, like the other
  estimates a norm): on when that exceeds the position tolerance.
* Rotational Peclet number ``Pe_r = gamma / D_r`` (``gamma = U / L``); Brownian rotation turns
  the axis by ``sqrt(2 (D_r1 + D_r3) T)`` rad (the axis' two rotational degrees of
  freedom): on when that exceeds the angle tolerance.
* Settling: ``v_s T`` against ``H`` (reported) and, with the lag it causes, against the
  tolerance: a cell that settles by ``v_s t`` through the height's shear ``gamma_H = 4 U / H``
  falls behind the unsettled one by ``gamma_H v_s t^2 / 2`` (a bound: ``gamma_H`` is the
  shear at the floor and ceiling; the sieve case's numbers are in
  ``docs/charts/model_selection.md``). Gravity is on when ``v_s T (1 + gamma_H T / 2)``
  exceeds the tolerance. ``v_s`` uses the smallest drag coefficient (the fastest-settling
  orientation).
* Particle Reynolds number ``Re_p = rho U 2a / mu``: above 0.1 the Stokes drag itself is
  doubtful (a warning, not a switch).
* A sphere would do when the drag anisotropy ``|K_11 / K_22 - 1|`` is below ``sphere_tol``.

Each decision carries its error estimate (um or degrees); ``str(choice)`` prints them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flowfem.errors import check_positive

from .shape import CellShape, Fluid

G_EARTH = 9.80665


@dataclass(frozen=True)
class ModelChoice:
    """The terms a scene needs. ``model``/``brownian`` are the :func:`tracker.simulate`
    settings, ``physics_gravity``/``physics_pressure_gradient`` the :class:`tracker.Physics`
    switches (the overdamped model in its consistent form); ``numbers`` the dimensionless
    numbers; ``errors`` the estimated effect of each term left out (``*_um`` in um, ``*_deg``
    in degrees)."""

    model: str
    brownian: bool | str
    physics_gravity: bool
    sphere_ok: bool
    physics_pressure_gradient: bool = False
    numbers: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    warnings: tuple = ()

    def __str__(self):
        n, e = self.numbers, self.errors
        lines = [
            f"model={self.model!r} brownian={self.brownian!r} gravity={self.physics_gravity} "
            f"sphere_ok={self.sphere_ok}",
            f"  St = {n['stokes']:.2g}: inertia shifts a path by <= {e['inertia_um']:.2g} um "
            f"and turns the axis by <= {e['inertia_deg']:.2g} deg (between contacts; orbit "
            f"drift ~{e['orbit_drift_deg']:.2g} deg); the "
            f"fluid acceleration term, when off, by <= {e['fluid_acceleration_um']:.2g} um "
            f"(pressure_gradient={self.physics_pressure_gradient})",
            f"  Pe_t = {n['peclet_t']:.2g}: Brownian translation ~{e['brownian_t_um']:.2g} um",
            f"  Pe_r = {n['peclet_r']:.2g}: Brownian rotation ~{e['brownian_r_deg']:.2g} deg",
            f"  settling ~{e['settling_um']:.2g} um over the transit "
            f"({n['settling_over_height']:.2g} of the height), lag {e['settling_lag_um']:.2g} um",
            f"  Re_p = {n['reynolds_p']:.2g}",
        ]
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def select_model(
    shape: CellShape,
    *,
    speed: float,
    length: float,
    height: float,
    shear_rate: float | None = None,
    transit_time: float | None = None,
    path_length: float | None = None,
    fluid: Fluid | None = None,
    tol_um: float = 0.1,
    tol_deg: float = 5.0,
    st_max: float = 1e-2,
    sphere_tol: float = 0.05,
) -> ModelChoice:
    """Choose the model for a scene (see the module docstring).

    Parameters
    ----------
    shape : CellShape
    speed, length, height : float
        Largest speed on the cells' paths (m/s), feature length (m), device height (m).
    shear_rate : float, optional
        Largest velocity-gradient magnitude (1/s); default ``4 speed / length`` (the wall
        shear of a parabolic profile across the feature).
    transit_time, path_length : float, optional
        Time a cell spends in the device (s), or the path length (m) giving it as
        ``path_length / speed``; default ``100 length / speed``.
    fluid : Fluid, optional
    tol_um, tol_deg : float
        Position (um) and orientation (degrees) errors a left-out term may cause.
    st_max : float
        Stokes number from which the inertial model is chosen regardless.
    sphere_tol : float
        Largest drag anisotropy for which a sphere would do.
    """
    fluid = fluid or Fluid()
    U = check_positive("speed", speed, unit="m/s")
    L = check_positive("length", length, unit="m")
    H = check_positive("height", height, unit="m")
    check_positive("tol_um", tol_um, unit="um")
    check_positive("tol_deg", tol_deg, unit="degrees")
    if transit_time is None:
        pl = 100 * L if path_length is None else check_positive("path_length", path_length)
        T = pl / U
    else:
        T = check_positive("transit_time", transit_time, unit="s")
    gamma = 4 * U / L if shear_rate is None else check_positive("shear_rate", shear_rate)
    tau = float(shape.translational_relaxation_times(fluid).max())
    tau_r = float(shape.rotational_relaxation_times(fluid).max())
    dm = shape.mass - shape.displaced_fluid_mass(fluid)
    tau_d = tau * abs(dm) / shape.mass
    i11, i22 = (float(v) for v in shape.inertia[:2])
    Dt = float(np.mean(shape.diffusivities(fluid)))
    Dt_sum = float(np.sum(shape.diffusivities(fluid)))
    Dr = float(np.max(shape.rotational_diffusivities(fluid)[[0, 2]]))
    Dr_sum = float(np.sum(shape.rotational_diffusivities(fluid)[[0, 2]]))
    K = shape.drag_coefficients
    drag = math.pi * shape.a * fluid.viscosity * float(np.min(K))
    v_s = abs(dm) * G_EARTH / drag
    drift_deg = math.degrees(tau_r * abs(1 - i22 / i11) * (U / L) ** 2 * T / 2)
    numbers = {
        "stokes": tau * U / L,
        "peclet_t": U * L / Dt,
        "peclet_r": (U / L) / Dr,
        "shear_rate_1_s": gamma,
        "settling_over_height": v_s * T / H,
        "reynolds_p": fluid.density * U * 2 * shape.a / fluid.viscosity,
        "transit_time_s": T,
        "relaxation_time_s": tau,
    }
    errors = {
        "inertia_um": 2 * tau * tau_d * U * gamma / 1e-6,
        "fluid_acceleration_um": 2 * tau_d * U / 1e-6,
        "inertia_deg": math.degrees(2 * tau_r * gamma),
        "orbit_drift_deg": drift_deg,
        "brownian_t_um": math.sqrt(2 * Dt_sum * T) / 1e-6,
        "brownian_r_deg": math.degrees(math.sqrt(2 * Dr_sum * T)),
        "settling_um": v_s * T / 1e-6,
        "settling_lag_um": v_s * (4 * U / H) * T**2 / 2 / 1e-6,
        "sphere_anisotropy": abs(K[0] / K[1] - 1),
    }
    inertial = (
        numbers["stokes"] >= st_max
        or errors["inertia_um"] > tol_um
        or errors["inertia_deg"] > tol_deg
    )
    bt = errors["brownian_t_um"] > tol_um
    br = errors["brownian_r_deg"] > tol_deg
    brownian = True if (bt and br) else ("translation" if bt else ("rotation" if br else False))
    warnings = []
    if numbers["reynolds_p"] > 0.1:
        warnings.append(f"Re_p = {numbers['reynolds_p']:.2g} > 0.1: Stokes drag is doubtful")
    if errors["orbit_drift_deg"] > tol_deg:
        warnings.append(
            f"the inertial orbit drift estimate {errors['orbit_drift_deg']:.2g} deg exceeds "
            "tol_deg (an order of magnitude): check the paths with cases.model_check"
        )
    if numbers["settling_over_height"] > 1:
        warnings.append("the cell settles more than the device height during the transit")
    return ModelChoice(
        model="inertial" if inertial else "overdamped",
        brownian=brownian,
        physics_gravity=errors["settling_um"] + errors["settling_lag_um"] > tol_um,
        physics_pressure_gradient=errors["fluid_acceleration_um"] > tol_um,
        sphere_ok=errors["sphere_anisotropy"] < sphere_tol,
        numbers=numbers,
        errors=errors,
        warnings=tuple(warnings),
    )
