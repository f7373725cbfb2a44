"""Deposition of Brownian cells: ``Deposition.contact_gap`` (tracker.contacts.Deposition).

A Brownian rod pressed by the flow into a constriction narrower than itself stays there, but
the kicks lift it off contact (a contact tolerance of 1e-4 a against kicks of nanometres)
on most steps, so a window in contact without a break never completes: the rule never holds
it. Counting the cell as in contact within ``contact_gap`` of a wall holds it; a free cell
started next to a wall in still fluid diffuses out of the gap and is never held.
"""

import numpy as np
import pytest

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, Deposition, Physics, simulate
from tracker.flows import Quiescent, Uniform
from tracker.shape_projection import REACH
from tracker.walls import CircularPost, PlaneWall, Walls

UM = 1e-6
U = 1e-3  # m/s
ROD = CellShape(a=0.5 * UM, beta=2.0)
GAP = 0.9 * REACH * ROD.a  # as paper_figures.trapping's HELD_GAP


def _constriction():
    R = 4 * UM
    return Walls(CircularPost((0, -R - 0.3 * UM), R), CircularPost((0, R + 0.3 * UM), R))


def _pressed(deposition, n=4):
    cells = Cells(np.tile([-8 * UM, 0.0, 5 * UM], (n, 1)), np.tile([1.0, 0, 0], (n, 1)), ROD)
    return simulate(
        Uniform((U, 0, 0)),
        cells,
        0.1,
        brownian=True,
        seed=3,
        dt=1e-5,
        physics=Physics.none(),
        walls=_constriction(),
        deposition=deposition,
    )


def test_a_brownian_cell_held_in_a_constriction_is_deposited_only_with_a_contact_gap():
    """Held: net displacement below 1 um over 20 ms (free diffusion along the posts: ~0.2 um
    rms in that time, so the speed test passes; the contact test decides)."""
    strict = _pressed(Deposition(speed=5e-5, duration=0.02))
    assert set(strict.status_names) == {"done"}  # never held, though it stays
    assert np.all(strict.final_position[:, 0] < 0)  # upstream of the constriction
    near = _pressed(Deposition(speed=5e-5, duration=0.02, contact_gap=GAP))
    assert set(near.status_names) == {"deposited"}
    # held where the strict rule's cells stay: upstream of the gap, after the ~8 ms approach
    # and one 20 ms window
    assert np.all(near.final_position[:, 0] < 0) and np.all(near.t_final < 0.05)


def test_a_free_cell_next_to_a_wall_diffuses_out_of_the_contact_gap():
    """Still fluid, 8 rods started 20 nm above a floor: escaping a layer of width L by
    diffusion takes ~ 4 L^2 / (pi^2 D_perp) ~ 7 ms here, so staying 0.2 s has a probability
    ~ exp(-30): none is held."""
    n = 8
    x = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, ROD.a + 0.02 * UM)])
    res = simulate(
        Quiescent(),
        Cells(x, np.tile([1.0, 0, 0], (n, 1)), ROD),
        0.5,
        brownian=True,
        seed=4,
        dt=1e-5,
        physics=Physics.none(),
        walls=Walls(PlaneWall((0, 0, 0), (0, 0, 1))),
        deposition=Deposition(speed=5e-6, duration=0.2, contact_gap=GAP),
    )
    assert set(res.status_names) == {"done"}


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(wall_shape="beads"), "wall_shape='beads'"),
        (dict(gap=REACH * ROD.a), "in \\[0,"),
    ],
)
def test_a_contact_gap_the_walls_cannot_measure_is_refused(kw, match):
    gap = kw.pop("gap", GAP)
    with pytest.raises(ParameterError, match="deposition.contact_gap") as e:
        simulate(
            Uniform((U, 0, 0)),
            Cells.single((-8 * UM, 0.0, 5 * UM), (1, 0, 0), ROD),
            0.01,
            dt=1e-5,
            integrator="euler",
            walls=_constriction(),
            deposition=Deposition(speed=1e-5, duration=0.02, contact_gap=gap),
            **kw,
        )
    assert e.match(match)


def test_a_negative_contact_gap_is_refused():
    with pytest.raises(ParameterError, match="contact_gap"):
        Deposition(contact_gap=-1e-9)
