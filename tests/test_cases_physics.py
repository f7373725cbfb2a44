"""Reduced versions of the paper's cases (coarse meshes, few cells) with physical outcomes:
the sieve holds a cell at its aperture and passes the share of the flow a finer mesh gives;
in the circular-post array a sphere well above the critical diameter bumps and spheres below
it zigzag."""

import numpy as np
import pytest

from cases import concat_results, load_case
from cases.analysis import bump_fraction, davis_dc, displacement_per_row, inglis_dc
from cases.sieve import aperture, aperture_flux_fraction, capture_seeds
from flowfem.geometry import UM
from paper_figures.model_outcomes import REDUCED_SIEVE
from paper_figures.sorting import period_starts, track
from tracker import Cells, CellShape, simulate

# the reduced sieve of paper_figures.model_outcomes: one mesh key, cached once per run
SMALL_SIEVE = REDUCED_SIEVE


# The aperture's share of the flow in SMALL_SIEVE on a finer mesh at the aperture:
# h_obstacle 0.1 um (the test's mesh: the default size_for_gap(0.8 um) = 0.138 um), h_max
# 3 um, everything else as SMALL_SIEVE; aperture_flux_fraction(field, layout) with its default
# n = 40 (n = 80 changes it by 3e-4 relative). Computed at b73f7b1 (flowfem, cases as on this
# branch) with gmsh 4.15.2 and scikit-fem 12.0.2, by load_case("sieve_trap",
# overrides=SMALL_SIEVE with "mesh": {"h_max_um": 3.0, "h_obstacle_um": 0.1}).field() (455 s
# on one core, too slow for the suite). Values of that series: 0.0032096 (the test's mesh),
# 0.0032326 (h_obstacle 0.1 um), 0.0032036 (h_max 2.2 um, h_obstacle 0.138 um): the share is
# set by the slit's resolution.
FLUX_SHARE_REF = 0.0032326
# Tolerance: the test mesh's discretisation error. Refining the aperture by r = 0.1 / 0.138
# changed the share by d = 0.72 %; for an error falling at least linearly with h (the slit's
# corners lower P2's order) the coarse mesh's error is at most d / (1 - r) = 2.6 %; the h_max
# part (0.19 %) and the quadrature's (0.03 %) are below the rounding up to 3 %. A mesh of the
# same sizes from another gmsh may differ by that much; any larger change is a regression
# (the share goes as the slit width cubed: 0.8 -> 0.82 um alone is +7 %).
FLUX_SHARE_TOL = 0.03


@pytest.fixture(scope="module")
def small_sieve():
    case = load_case("sieve_trap", overrides=SMALL_SIEVE)
    return case, case.field()


def test_sieve_holds_a_cell_at_its_aperture(small_sieve):
    case, cf = small_sieve
    lay, fld = cf.layout, cf.field
    ap = aperture(lay)
    # the 0.8 um slit's share of the flow against that of a finer mesh at the aperture
    assert aperture_flux_fraction(fld, lay) == pytest.approx(FLUX_SHARE_REF, rel=FLUX_SHARE_TOL)
    x = capture_seeds(fld, lay, 3, np.random.default_rng(0))
    assert np.allclose(x[:, 0], ap["x"], atol=2 * UM)  # the capture tube is on the axis
    shape = case.shapes()[0][1]
    # each cell meets the empty sieve (released together, they would arrive together)
    kw = case.track_kwargs(lay)
    p = np.array([0, -1.0, 0])
    res = concat_results(
        [simulate(fld, Cells(x[i : i + 1], p[None], shape), 20.0, **kw) for i in range(3)]
    )
    held = res.status_names == np.array("deposited")
    assert held.sum() >= 2, res.status_names
    xf = res.final_position[held]
    # held at the mouth: centred on the slit, upstream of the bar by less than a half-length
    assert np.all(np.abs(xf[:, 0] - ap["x"]) < ap["width"])
    gap = xf[:, 1] - ap["y_mouth"]
    assert np.all((gap > 0) & (gap < shape.b + shape.a)), gap / UM
    # the cell (what the walls see: its true spheroid) inside no wall at the end
    from tracker.shape_projection import spheroid_gaps

    q = np.array(
        [res.quaternion[i][np.isfinite(res.quaternion[i, :, 0])][-1] for i in np.nonzero(held)[0]]
    )
    assert np.nanmin(spheroid_gaps(xf, q, fld, shape)) > -1e-3 * shape.a


@pytest.fixture(scope="module")
def small_posts():
    case = load_case(
        "posts_circular",
        overrides={
            "layout": {
                "n_rows": 12,
                "n_posts": 4,
                "inlet_length_um": 12.0,
                "outlet_length_um": 10.0,
            },
            "mesh": {"h_max_um": 3.3, "h_obstacle_um": 2.0},
            "flow": {"flow_rate_ul_min": 0.05},
        },
    )
    return case, case.field()


def test_spheres_bump_above_and_zigzag_below_the_critical_diameter(small_posts):
    case, cf = small_posts
    lay, fld = cf.layout, cf.field
    G, eps = lay.params["gap"], lay.params["row_shift"]
    dc_lo, dc_hi = inglis_dc(G, eps), davis_dc(G, eps)  # 1.57 um and 1.86 um
    # Below: 0.8 um (half of Inglis's dc) and 1.4 um (0.9 of it, as close as a zigzag is
    # certain: between Inglis's and Davis's values the outcome is open). Above: 3 um only.
    # On this coarse mesh (h_obstacle = G / 2: two elements across the gap, for the suite's
    # time) the transition is shifted up: measured between 2.7 and 2.8 um (1.5 Davis's dc;
    # spheres of 2.0-2.7 um zigzag here), so a sphere closer above dc would test the mesh's
    # error, not the device; that needs the gap resolved (h_obstacle <= G / 4), whose mesh
    # and solve take minutes.
    fractions = {}
    for D in (0.8 * UM, 1.4 * UM, 3.0 * UM):
        shape = CellShape(a=D / 2, beta=1.0)
        res = track(case, fld, lay, shape, period_starts(lay, 4))
        assert set(res.status_names) == {"exited"}, res.status_names
        f = bump_fraction(displacement_per_row(res, lay), lay)
        fractions[D] = f
    assert 3.0 * UM > 1.5 * dc_hi and 1.4 * UM < 0.9 * dc_lo
    big = fractions[3.0 * UM]
    # bumping: eps * lambda every row once locked to the posts (a start high in the period
    # takes a row or two to lock: up to 2 of the 10 rows measured); zigzag: nothing net over
    # a shift period
    assert np.all((big > 0.75) & (big < 1.1)), big
    for D in (0.8 * UM, 1.4 * UM):
        assert np.all(np.abs(fractions[D]) < 0.15), (D, fractions[D])
