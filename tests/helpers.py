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


def capture_figures(monkeypatch):
    """Record ``(figure, path, dpi)`` of every matplotlib figure saved while the test runs,
    so that a test can check what a figure function drew (its artists' data) and compare
    the PNG's pixels with it."""
    import matplotlib.figure

    saved = []
    original = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        original(self, fname, *args, **kwargs)
        saved.append((self, str(fname), kwargs.get("dpi", self.dpi)))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return saved


def saved_figure(saved, name):
    """The one figure of ``capture_figures`` saved to a path ending in ``name``, and its
    PNG (``imread``: rows, columns, RGBA in [0, 1]), checked to be the figure's size in
    pixels (figsize x dpi: a figure saved without ``bbox_inches``)."""
    import matplotlib.image

    (fig, path, dpi), *rest = [s for s in saved if s[1].endswith(name)]
    assert not rest, f"{name} saved more than once"
    img = matplotlib.image.imread(path)
    w, h = fig.get_size_inches() * dpi
    assert img.shape[:2] == (round(h), round(w)), (img.shape, w, h)
    return fig, img


def pixel_at(fig, img, ax, x, y):
    """RGB of the PNG ``img`` of ``fig`` at the data point ``(x, y)`` of ``ax``."""
    X, Y = ax.transData.transform((x, y))  # display pixels at fig.dpi
    s = img.shape[1] / (fig.get_figwidth() * fig.dpi)
    return img[int(img.shape[0] - Y * s), int(X * s), :3]


def patch_status_with_env_off(module: str, env: str) -> str:
    """``"<applied()> | <status()>"`` of ``flowfem.<module>`` (a numba fix) imported in a fresh
    interpreter with ``env=0``."""
    import os
    import subprocess
    import sys

    code = f"from flowfem import {module} as n; print(n.applied(), '|', n.status())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        env=dict(os.environ, **{env: "0"}),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return out.strip()
