"""The sieve trap's aperture: its flux and the inlet region whose streamlines end in it.

A cell is trapped only if the flow carries it to the aperture. For point tracers the trapped
fraction of a flux-weighted feed is the aperture's share of the flow rate,
:func:`aperture_flux_fraction`; :func:`capture_seeds` back-traces streamlines from the
aperture's mouth to the inlet, giving start points whose cells the flow delivers to it
(the paper's "trapping motions" of Fig. 3).
"""

from __future__ import annotations

import numpy as np

from flowfem.errors import ParameterError
from flowfem.geometry import UM, SieveTrapParams


def aperture(layout) -> dict:
    """Centre x, the y of the bar's upstream face (the aperture's mouth), width, thickness."""
    sieve = layout.params_of(SieveTrapParams)
    yc, t = sieve.sieve_center[1], sieve.wall_thickness
    return {
        "x": sieve.aperture_x,
        "y_mouth": yc + t / 2,
        "y_exit": yc - t / 2,
        "width": sieve.aperture_width,
        "thickness": t,
    }


def aperture_flux_fraction(field, layout, n: int = 40) -> float:
    """Share of the device's flow rate through the aperture (midpoint rule over the
    aperture's mid cross-section, ``n x 4n`` points)."""
    ap = aperture(layout)
    H = layout.height
    g = ap["width"]
    xs = ap["x"] + (np.arange(n) + 0.5) / n * g - g / 2
    zs = (np.arange(4 * n) + 0.5) / (4 * n) * H
    X, Z = np.meshgrid(xs, zs)
    y = 0.5 * (ap["y_mouth"] + ap["y_exit"])
    pts = np.column_stack([X.ravel(), np.full(X.size, y), Z.ravel()])
    uy = np.nan_to_num(field.velocity(pts)[:, 1])
    q_ap = -uy.sum() * (g / n) * (H / (4 * n))  # flow is along -y
    port = layout.inlets[0]
    return float(q_ap / channel_flux(field, port, port.p0[1] - 2 * UM, H, 4 * n))


def channel_flux(field, port, y: float, height: float, m: int) -> float:
    """The flux (m^3/s, along -y) through the plane ``y`` across the channel of the
    horizontal ``port``: midpoint rule over ``m x m`` points of its width and height."""
    w = port.length
    xi = np.linspace(port.p0[0], port.p1[0], m + 1)
    xi = 0.5 * (xi[1:] + xi[:-1])
    zs = (np.arange(m) + 0.5) / m * height
    Xi, Zi = np.meshgrid(xi, zs)
    pi = np.column_stack([Xi.ravel(), np.full(Xi.size, y), Zi.ravel()])
    return -np.nan_to_num(field.velocity(pi)[:, 1]).sum() * (w / m) * (height / m)


def back_trace(field, points, y_stop, ds=0.25 * UM, max_steps=20000):
    """Follow streamlines upstream (midpoint rule in arc length ``ds``) from ``points`` until
    ``y >= y_stop``; returns the end points (NaN where a streamline did not get there)."""
    x = np.array(points, float, ndmin=2)
    active = np.ones(len(x), bool)
    for _ in range(max_steps):
        idx = np.nonzero(active)[0]
        if not len(idx):
            break
        u = field.velocity(x[idx])
        s = np.linalg.norm(u, axis=1)
        bad = ~np.isfinite(s) | (s == 0)
        xm = x[idx] - 0.5 * ds * np.nan_to_num(u) / np.where(bad, 1, s)[:, None]
        um = field.velocity(xm)  # a point that left the flow: no NaN coordinates, a NaN u
        sm = np.linalg.norm(um, axis=1)
        bad |= ~np.isfinite(sm) | (sm == 0)
        x[idx] -= ds * um / np.where(bad, 1, sm)[:, None]
        x[idx[bad]] = np.nan
        active[idx[bad]] = False
        active[idx[x[idx, 1] >= y_stop]] = False
    x[active] = np.nan
    return x


def capture_seeds(field, layout, n: int, rng, *, inset=5 * UM, clear=0.5 * UM):
    """``n`` inlet start points (m) whose streamlines reach the aperture's mouth.

    Streamlines are traced back from random points of the mouth (0.3 um upstream of the
    bar, within the middle 80 % of the aperture's width, ``clear`` from floor and ceiling)
    to ``inset`` inside the inlet port."""
    ap = aperture(layout)
    H = layout.height
    m = 4 * n
    start = np.column_stack(
        [
            ap["x"] + rng.uniform(-0.4, 0.4, m) * ap["width"],
            np.full(m, ap["y_mouth"] + 0.3 * UM),
            rng.uniform(clear, H - clear, m),
        ]
    )
    y_stop = layout.inlets[0].p0[1] - inset
    end = back_trace(field, start, y_stop)
    end = end[np.all(np.isfinite(end), axis=1)]
    if len(end) < n:
        raise ParameterError("capture_seeds n", n, f"<= {len(end)} traced streamlines")
    return end[:n]
