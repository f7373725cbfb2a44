"""The flow chart's duct error measure (benchmarks/charts/wp_flow.py) shows the P2 order.

Two coarse meshes of the chart's 60 x 40 x 20 um duct (4e3 and 1.1e4 DOFs, about a second
each). P2 velocity theory gives L2 error ~ h^3; the chart measured slope 2.9 over 7 meshes.
Here the error must fall at least by (h1 / h2)^2 (order >= 2, a margin of one order below the
theory for the pre-asymptotic coarse meshes), and the AMG solve at rtol 1e-8 must agree with the
direct one to far below the discretisation error.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.charts import wp_flow  # noqa: E402
from flowfem.geometry import UM, straight_channel  # noqa: E402
from flowfem.mesh import MeshSizes, build_mesh  # noqa: E402


def test_duct_error_falls_with_p2_order():
    L, W, H = wp_flow.DUCT
    h_eff, l2, mx = [], [], []
    for h in (8.0, 5.0):
        dm = build_mesh(straight_channel(L, W, H), MeshSizes(h_max=h * UM))
        sol = wp_flow._solve(dm, "amg", 1e-8)
        e = wp_flow.duct_errors(sol)
        h_eff.append((L * W * H / dm.quality.n_elements) ** (1 / 3))
        l2.append(e["l2"])
        mx.append(e["max"])
        if h == 5.0:
            direct = wp_flow.duct_errors(wp_flow._solve(dm, "direct", 1e-8))
            assert abs(direct["l2"] - e["l2"]) < 1e-3 * e["l2"]
    ratio_h = h_eff[0] / h_eff[1]
    assert ratio_h > 1.3  # the two meshes differ enough for the test to mean something
    assert l2[0] / l2[1] >= ratio_h**2
    assert mx[0] / mx[1] >= ratio_h  # pointwise: at least first order
    assert np.all(np.isfinite(l2)) and l2[1] < 1e-2
