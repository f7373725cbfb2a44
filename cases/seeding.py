"""Initial positions and orientations of a case's cells.

``inlet_flux``: positions on the inlet cross-section, ``inset_um`` downstream of the port,
drawn with probability proportional to the local normal velocity (flux-weighted, so that the
seeded cells are those a uniform suspension would carry in), keeping the cell's semi-minor
axis clear of every wall. At a concentration ``c`` and flow rate ``Q`` the ``N`` cells of a
group are the feed of ``N / (c Q)`` seconds; they are all released at t = 0 (one-way
coupling: free cells do not see each other, only cells deposited before them).

``line``: ``count`` cells evenly spaced along ``y_um = [y0, y1]`` at ``x_um`` and height
``z_um`` (the Fig. 4 motion streams and the sorting ensembles).

Orientation ``flow`` (along the local velocity, the paper's choice at the sieve's inlet),
``random`` (uniform on the sphere) or a vector.
"""

from __future__ import annotations

import numpy as np

from flowfem.errors import ParameterError
from flowfem.geometry import UM
from flowfem.inlet import port_normal


def _orientations(spec, field, x, rng):
    n = len(x)
    if spec is None or spec == "flow":
        u = field.velocity(x)
        if not np.all(np.isfinite(u)) or np.any(np.linalg.norm(u, axis=1) == 0):
            raise ParameterError("[seeding].orientation", "flow", "seed points with a flow")
        return u
    if spec == "random":
        v = rng.normal(size=(n, 3))
        return v / np.linalg.norm(v, axis=1)[:, None]
    if isinstance(spec, list) and len(spec) == 3:
        return np.tile(np.asarray(spec, float), (n, 1))
    raise ParameterError("[seeding].orientation", spec, "'flow', 'random' or [x, y, z]")


def _z_range(seeding, height, clear):
    z = seeding.get("z_um")
    if z is None:
        return clear, height - clear
    if isinstance(z, list):
        if len(z) != 2 or not z[0] <= z[1]:
            raise ParameterError("[seeding].z_um", z, "[z0, z1] with z0 <= z1, or one height")
        lo, hi = z[0] * UM, z[1] * UM
    else:
        lo = hi = z * UM
    if lo < clear or hi > height - clear:
        raise ParameterError(
            "[seeding].z_um", z, f"within [{clear / UM:g}, {(height - clear) / UM:g}] um"
        )
    return lo, hi


def inlet_flux(field, layout, count, a, seeding, rng, *, port=None):
    """``count`` flux-weighted points on the inlet cross-section (m), ``a`` from the walls."""
    port = port or layout.inlets[0]
    n = port_normal(port, layout)
    p0, p1 = np.asarray(port.p0), np.asarray(port.p1)
    inset = seeding.get("inset_um", 2.0) * UM
    zlo, zhi = _z_range(seeding, layout.height, a)
    out, tries = [], 0
    while sum(len(o) for o in out) < count:
        tries += 1
        if tries > 200:
            raise ParameterError(
                "[seeding]", "inlet_flux", "an inlet wide enough for cells clear of its walls"
            )
        m = max(64, 4 * count)
        s = rng.uniform(0, 1, m)
        xy = p0 + s[:, None] * (p1 - p0) + inset * n[:2]
        pts = np.column_stack([xy, rng.uniform(zlo, zhi, m)])
        un = field.velocity(pts) @ n
        ok = np.isfinite(un) & (un > 0)
        d, _, _ = field.wall_distance(pts, signed=False)
        ok &= d > a
        if not ok.any():
            continue
        umax = un[ok].max()
        keep = ok & (rng.uniform(0, 1, m) * umax < np.where(ok, un, 0))
        out.append(pts[keep])
    return np.concatenate(out)[:count]


def line(layout, count, seeding, a):
    y = seeding.get("y_um")
    if y is None or len(y) != 2:
        raise ParameterError("[seeding].y_um", y, "[y0, y1] (um) for mode 'line'")
    if "x_um" not in seeding:
        raise ParameterError("[seeding].x_um", None, "the streamwise start position (um)")
    zlo, zhi = _z_range(seeding, layout.height, a)
    ys = np.linspace(y[0], y[1], count) * UM if count > 1 else np.array([0.5 * (y[0] + y[1]) * UM])
    zs = np.full(count, 0.5 * (zlo + zhi))
    return np.column_stack([np.full(count, seeding["x_um"] * UM), ys, zs])


def seed_group(field, layout, seeding, a, rng):
    """Positions (N, 3) and orientations (N, 3) of one cell group."""
    count = seeding["count"]
    if seeding["mode"] == "inlet_flux":
        x = inlet_flux(field, layout, count, a, seeding, rng)
    else:
        x = line(layout, count, seeding, a)
    return x, _orientations(seeding.get("orientation", "flow"), field, x, rng)


def cell_seeds(seed: int, group: int, n: int) -> np.ndarray:
    """Per-cell seeds of a group: cell ``i``'s is child ``i`` of ``SeedSequence([seed,
    group])``, so it depends on nothing else (not ``n``, the chunking or the scheduler):
    :meth:`cases.Case.run` and :func:`cases.ensemble.run_ensemble` give a cell the same
    random stream."""
    ss = (np.random.SeedSequence([int(seed), int(group)], spawn_key=(i,)) for i in range(n))
    return np.array([s.generate_state(1)[0] for s in ss], dtype=np.int64)
