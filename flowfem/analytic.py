"""Analytic Stokes flows used for validation.

Fully developed flow in a rectangular duct of width ``W`` (y in [0, W]) and height ``H``
(z in [0, H]) driven by the pressure gradient ``G = -dp/dx`` (Bruus, *Theoretical
Microfluidics*, eq. 4.46 and 4.48; the series converges like n^-3 for the velocity and like
n^-5 for the flow rate):

    u(y, z) = 4 H^2 G / (pi^3 mu) sum_{n odd} n^-3 [1 - cosh(n pi (y - W/2) / H)
                                                     / cosh(n pi W / (2 H))] sin(n pi z / H)
    Q = H^3 W G / (12 mu) [1 - sum_{n odd} 192 H / (n^5 pi^5 W) tanh(n pi W / (2 H))]
"""

from __future__ import annotations

import numpy as np

from .errors import check_positive


def _odd(n_terms: int) -> np.ndarray:
    return 2 * np.arange(n_terms) + 1.0


def duct_velocity(y, z, width, height, G, mu, n_terms: int = 200):
    """Axial velocity u(y, z) (m/s) of fully developed duct flow; arrays broadcast."""
    W, H = check_positive("width", width), check_positive("height", height)
    y, z = np.broadcast_arrays(np.asarray(y, float), np.asarray(z, float))
    n = _odd(n_terms).reshape((-1,) + (1,) * y.ndim)
    a = n * np.pi * (y - W / 2) / H
    b = n * np.pi * W / (2 * H)
    # cosh(a)/cosh(b) without overflow (|a| <= b inside the duct)
    ratio = np.exp(np.abs(a) - b) * (1 + np.exp(-2 * np.abs(a))) / (1 + np.exp(-2 * b))
    terms = (1 - ratio) * np.sin(n * np.pi * z / H) / n**3
    return 4 * H**2 * G / (np.pi**3 * mu) * terms.sum(axis=0)


def duct_velocity_gradient(y, z, width, height, G, mu, n_terms: int = 200):
    """(du/dy, du/dz) of :func:`duct_velocity`."""
    W, H = float(width), float(height)
    y, z = np.broadcast_arrays(np.asarray(y, float), np.asarray(z, float))
    n = _odd(n_terms).reshape((-1,) + (1,) * y.ndim)
    k = n * np.pi / H
    a = k * (y - W / 2)
    b = n * np.pi * W / (2 * H)
    sgn = np.sign(a)
    e = np.exp(np.abs(a) - b) / (1 + np.exp(-2 * b))
    cosh_r = e * (1 + np.exp(-2 * np.abs(a)))
    sinh_r = sgn * e * (1 - np.exp(-2 * np.abs(a)))
    pre = 4 * H**2 * G / (np.pi**3 * mu)
    dudy = pre * (-(k * sinh_r) * np.sin(k * z) / n**3).sum(axis=0)
    dudz = pre * ((1 - cosh_r) * k * np.cos(k * z) / n**3).sum(axis=0)
    return dudy, dudz


def duct_flow_rate(width, height, G, mu, n_terms: int = 200) -> float:
    """Volumetric flow rate Q (m^3/s) for the pressure gradient ``G`` (Pa/m)."""
    W, H = check_positive("width", width), check_positive("height", height)
    n = _odd(n_terms)
    s = np.sum(192 * H / (n**5 * np.pi**5 * W) * np.tanh(n * np.pi * W / (2 * H)))
    return H**3 * W * G / (12 * mu) * (1 - s)


def duct_pressure_gradient(flow_rate, width, height, mu) -> float:
    """The G = -dp/dx (Pa/m) that drives ``flow_rate`` through the duct."""
    return flow_rate / duct_flow_rate(width, height, 1.0, mu)
