"""The mesh check (paper_figures.mesh_check): the 2x finer mesh, the path distance, the rule
and the report text."""

import copy

import numpy as np
import pytest
from helpers import small_sieve

from flowfem.errors import ParameterError
from flowfem.geometry import UM
from flowfem.mesh import MeshSizes, mesh_key, refined
from paper_figures import mesh_check as mc


def test_refined_halves_every_size_the_zones_and_defaults_included():
    """The sieve's aperture zone (its own size) and the defaulted obstacle size are halved
    with h_max: halving h_max alone would leave the aperture's mesh as it was."""
    lay = small_sieve()
    assert lay.refine, "the sieve has an aperture refinement zone"
    base = MeshSizes(h_max=3 * UM).resolve(lay)
    finer_lay, finer = refined(lay, MeshSizes(h_max=3 * UM), 2.0)
    r = finer.resolve(finer_lay)
    assert r.h_max == pytest.approx(base.h_max / 2, rel=1e-15)
    assert r.h_obstacle == pytest.approx(base.h_obstacle / 2, rel=1e-15)
    assert r.h_min == pytest.approx(base.h_min / 2, rel=1e-15)
    for z, z2 in zip(lay.refine, finer_lay.refine, strict=True):
        assert z2.size == pytest.approx(z.size / 2, rel=1e-15)
        assert (z2.x, z2.y, z2.radius) == (z.x, z.y, z.radius)
    # the geometry is the same; only the mesh key changes
    assert (finer_lay.outline, finer_lay.obstacles) == (lay.outline, lay.obstacles)
    assert mesh_key(finer_lay, finer) != mesh_key(lay, MeshSizes(h_max=3 * UM))
    same_lay, same = refined(lay, MeshSizes(h_max=3 * UM), 1.0)
    assert same_lay is lay and same == MeshSizes(h_max=3 * UM)


@pytest.mark.parametrize("factor", [0.5, 9.0, float("nan")])
def test_refined_refuses_a_factor_outside_its_range(factor):
    with pytest.raises(ParameterError, match="refine"):
        refined(small_sieve(), MeshSizes(), factor)


def test_case_schema_refuses_a_bad_refine():
    from cases import load_case

    with pytest.raises(ParameterError, match="refine"):
        load_case("sieve_trap", overrides={"mesh": {"refine": 0.5}})


def test_path_distance_is_the_hausdorff_distance_of_the_polylines():
    t = np.linspace(0.0, 1.0, 11)
    line = np.column_stack([t, 0 * t, 0 * t])
    # the same path sampled at other times (a timing error) is at distance 0
    resampled = np.column_stack([t**2, 0 * t, 0 * t])
    assert mc.path_distance(line, resampled) == pytest.approx(0.0, abs=1e-15)
    # a parallel path 0.3 away, shifted along: 0.3 (point to segment, not point to point)
    shifted = line + [0.05, 0.3, 0.0]
    assert mc.path_distance(line, shifted) == pytest.approx(np.hypot(0.05, 0.3), rel=1e-12)
    inner = line[1:-1] + [0.0, 0.3, 0.0]
    assert mc.path_distance(line[1:-1], inner) == pytest.approx(0.3, rel=1e-12)
    # a path that stops early: its missing end counts from the longer one (symmetric)
    half = line[:6]
    assert mc.path_distance(line, half) == pytest.approx(0.5, rel=1e-12)
    assert mc.path_distance(half, line) == pytest.approx(0.5, rel=1e-12)
    # NaN saves (after a cell left) are dropped; a bump of 0.2 in the middle is found
    bumped = line.copy()
    bumped[5, 2] = 0.2
    withnan = np.vstack([bumped, np.full((3, 3), np.nan)])
    assert mc.path_distance(line, withnan) == pytest.approx(0.2, rel=1e-12)


def test_point_segment_distance_equals_the_brute_force_over_every_segment():
    rng = np.random.default_rng(7)
    for n in (1, 2, 40):
        path = np.cumsum(rng.normal(size=(n, 3)) * [1.0, 0.3, 0.1], axis=0)
        pts = path[0] + rng.normal(size=(200, 3)) * 3.0
        if n == 1:
            brute = np.linalg.norm(pts - path[0], axis=1)
        else:
            a, b = path[:-1], path[1:]
            s = np.clip(
                np.einsum("pmj,mj->pm", pts[:, None] - a, b - a)
                / np.einsum("ij,ij->i", b - a, b - a),
                0.0,
                1.0,
            )
            brute = np.linalg.norm(pts[:, None] - (a + s[..., None] * (b - a)), axis=2).min(1)
        np.testing.assert_allclose(mc.point_segment_distance(pts, path), brute, rtol=1e-12)


def test_parting_point_is_the_first_save_beyond_the_target():
    t = np.linspace(0.0, 1.0, 11)
    line = np.column_stack([t, 0 * t, 0 * t])
    # a path that leaves the line after x = 0.5, by 0.1 per 0.1 along it
    away = line.copy()
    away[:, 1] = np.maximum(t - 0.5, 0.0)
    # from x = 0.8 on it is more than 0.25 away (0.3 at 0.8): the first such save, in um
    assert mc.parting_point(away, line, 0.25) == pytest.approx([0.8 / UM, 0.3 / UM, 0.0])
    assert mc.parting_point(away, line, 0.6) is None  # never 0.6 away
    assert mc.parting_point(np.full((3, 3), np.nan), line, 0.1) is None


def test_side_shift_moves_each_start_across_the_flow_by_the_shift():
    class Swirl:  # u = (-y, x, 0): across it, a start moves radially
        def velocity(self, x):
            return np.column_stack([-x[:, 1], x[:, 0], 0 * x[:, 0]])

    x = np.array([[1.0, 0.0, 0.3], [0.0, 2.0, 0.0], [0.0, 0.0, 0.5]])
    moved = mc.side_shift(Swirl(), x, 1e-3)
    np.testing.assert_allclose(moved[0], [1.0 - 1e-3, 0.0, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(moved[1], [0.0, 2.0 - 1e-3, 0.0], rtol=0, atol=1e-15)
    # no in-plane velocity (the axis): along y
    np.testing.assert_allclose(moved[2], [0.0, 1e-3, 0.5], rtol=0, atol=1e-15)


def _probe(d, status=("exited", "exited"), shift=None, parting=None):
    out = {"path_distance_um": d, "t_final_rel_change": 0.0, "status": list(status),
           "passed": d <= 0.1 and status[0] == status[1]}  # fmt: skip
    if shift is not None:
        out |= {"start_shift_um": shift, "parting_um": parting}
    return out


def _data(groups):
    return {
        "commit": "abc",
        "checks": [
            {
                "case": "sieve_trap",
                "target_um": 0.1,
                "groups": groups,
                "base_field": {"dofs": 10},
                "fine_field": {"dofs": 80},
                "field_numbers": {"aperture_flux_fraction": [2.62e-4, 2.70e-4]},
                "max_path_distance_um": max(p["path_distance_um"] for p in groups["g"]),
                "passed": all(p["passed"] for p in groups["g"]),
            }
            | ({"start_shift_nm": 1.0} if "start_shift_um" in groups["g"][0] else {})
        ],
    }


def test_the_report_verdict_follows_the_data():
    ok = "\n".join(mc.section(_data({"g": [_probe(0.02), _probe(0.07)]})))
    assert "| 0.07 | - | 0 | passes |" in ok and "Every checked mesh passes." in ok
    assert "Beside it" not in ok  # data without the start-shift probe
    # the field's own headline number on both meshes, the change relative to the finer
    assert "| `sieve_trap` | aperture flux fraction | 0.000262 | 0.00027 | +2.96% |" in ok
    far = "\n".join(mc.section(_data({"g": [_probe(0.02), _probe(0.31)]})))
    assert "| 0.31 | - | 0 | fails |" in far and "Failing: `sieve_trap` (0.31 um)." in far
    flip = "\n".join(mc.section(_data({"g": [_probe(0.02, ("deposited", "exited"))]})))
    assert "| 0.02 | - | 1 | fails |" in flip and "Failing: `sieve_trap` (0.02 um)." in flip


def test_the_reason_for_a_failing_mesh_follows_the_start_shift():
    """The sensitivity probe's sentence: a 1 nm start shift below the target names the mesh's
    field error (with the amplification the data give), above it the paths' chaos; where
    the worst probe parts comes from its data."""
    where = [0.4, 73.7, 16.4]
    mesh = "\n".join(
        mc.section(
            _data({"g": [_probe(0.05, shift=0.003), _probe(1.7, shift=0.016, parting=where)]})
        )
    )
    assert "| 1.7 | 0.016 | 0 | fails |" in mesh and "Beside it, the probes started 1 nm" in mesh
    assert "parts from the finer mesh's by more than 0.1 um at (0.4, 73.7, 16.4) um" in mesh
    assert "below the target: the paths are not chaotic (a start error grows up to 16x" in mesh
    chaos = "\n".join(mc.section(_data({"g": [_probe(0.4, shift=0.38, parting=where)]})))
    assert "more than the target: these paths amplify" in chaos and "not chaotic" not in chaos
    # a passing mesh gets no reason; data without the probe, none either
    ok = "\n".join(mc.section(_data({"g": [_probe(0.05, shift=0.2)]})))
    assert "| 0.05 | 0.2 | 0 | passes |" in ok and "start shift moves" not in ok
    assert mc._why_failed(_data({"g": [_probe(0.4)]})["checks"][0]) == ""


COARSE = {"mesh": {"h_max_um": 2.5, "h_obstacle_um": 1.25}}  # as paper_figures.warmup's


def test_check_case_tracks_the_same_starts_on_the_finer_mesh():
    """Two sphere probes through 5 rows of a coarse design-A lattice cell (a Brownian case:
    the probes are deterministic): the finer field has several times the DOFs, both runs
    start from the same seeds, and the verdict is the stated rule applied to what was
    measured."""
    out = mc.check_case(
        "lattice_circular", count=2, groups=["beta = 1"], rows=5, overrides=copy.deepcopy(COARSE)
    )
    assert out["track"] == {"integrator": "dopri5", "rtol": 1e-6, "brownian": False}
    base, fine = out["base_field"], out["fine_field"]
    # every size halved: ~8x the elements where the mesh is uniform, less where graded
    assert fine["dofs"] > 3 * base["dofs"], (base, fine)
    (probes,) = out["groups"].values()
    assert len(probes) == 2
    for p in probes:
        assert p["start_distance_um"] == 0.0  # the same start, not a reseeding
        assert np.isfinite(p["path_distance_um"]) and p["path_distance_um"] > 0.0
        assert p["status"] == ["exited", "exited"], p  # through the 5 rows on both
        assert p["passed"] == (p["path_distance_um"] <= 0.1 and p["status"][0] == p["status"][1])
        # the sensitivity probe ran (1 nm to the side: a finite, non-zero path change) and
        # the parting point exists only where the paths are more than the target apart
        assert np.isfinite(p["start_shift_um"]) and p["start_shift_um"] > 0.0, p
        if p["path_distance_um"] <= 0.1:
            assert p["parting_um"] is None, p
        if p["parting_um"] is not None:
            assert len(p["parting_um"]) == 3 and p["path_distance_um"] > 0.1, p
    assert out["start_shift_nm"] == 1.0
    assert out["passed"] == all(p["passed"] for p in probes)
    (angle,) = out["field_numbers"].values()
    assert len(angle) == 2 and angle[0] != angle[1] and abs(angle[0] - angle[1]) < 1.0, angle
    assert out["max_path_distance_um"] == max(p["path_distance_um"] for p in probes)


def _worst_channel_flux_error(layout=None):
    """The largest relative flux error over the inlet channel's cross-sections from 1.5 to
    35 mouth sizes (1 um) inside its mouth, on the sieve case's mesh (``layout`` overrides),
    and its tolerance. Solved to ``rtol`` 1e-6, not the case's 1e-8: the residual left moves
    the flux by far less than the tolerance, and the solve takes half the iterations."""
    from cases import load_case
    from cases.sieve import channel_flux
    from flowfem.geometry import SieveTrapParams

    over = {"flow": {"solver_rtol": 1e-6}} | ({"layout": layout} if layout else {})
    case = load_case("sieve_trap", overrides=over)
    cf = case.field()
    p = cf.layout.params_of(SieveTrapParams)
    q = case.spec["flow"]["flow_rate_ul_min"] * 1e-9 / 60
    port = cf.layout.inlets[0]
    dist = np.array([1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 15.0, 25.0, 35.0]) * UM
    err = [abs(channel_flux(cf.field, port, p.mouth_y + d, p.height, 160) / q - 1) for d in dist]
    return max(err), mc.TARGET_UM * UM / (2 * p.chamber_radius)


def test_the_sieve_mesh_carries_the_inlet_flux_to_the_chamber():
    """On the sieve case's own mesh the inlet channel's flux is the flow rate at every
    cross-section to ``target / (2 R)``: a streamline's share of the flux sets its place
    across the chamber (diameter 2 R), so a larger flux error alone moves paths by more than
    the mesh check's target. Taylor-Hood's divergence error sits at the mouth's re-entrant
    corners: the earlier mesh, without ``mouth_size`` and ``stream_size``, misses the
    tolerance (1.2 % when measured). Sections closer than 1.5 mouth sizes cut the corners'
    own elements, where the singular flow leaves 0.15 %; they are left out."""
    err, tol = _worst_channel_flux_error()
    assert err <= tol, err
    unzoned, _ = _worst_channel_flux_error({"mouth_size_um": None, "stream_size_um": None})
    assert unzoned > tol, unzoned
