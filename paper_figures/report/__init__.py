"""The generated report: trapping, sorting, the tilt sweep and the critical diameter, side by
side with the paper's claims; every number is read from the JSON files of this run or computed
here from them.

Inputs (``--data``): ``trapping.json`` (:mod:`paper_figures.trapping`),
``sorting_designs.json``, ``sorting_tilt.json``, ``sorting_critical.json``
(:mod:`paper_figures.sorting`), the lattice files of :mod:`paper_figures.lattice_sorting`,
``mesh_check.json`` (:mod:`paper_figures.mesh_check`), ``trapping_budget.json``,
``error_budget.json``, ``dc_budget.json``, ``dc_budget_grid.json`` (the error budgets of
:mod:`paper_figures.trapping_budget`, :mod:`paper_figures.error_budget`,
:mod:`paper_figures.dc_budget`) and ``model_outcomes.json``, each where present; with
``--figures``, the figure scripts' ``fig3_sieve.json`` / ``.npz`` and ``fig4_<case>.json`` /
``.npz``. Outputs: ``report.md`` and the charts ``tilt_sweep.png``, ``critical_diameter.png``
next to it.

Derived numbers: the diffusivity and relaxation time from the recorded cell and fluid
(:class:`tracker.CellShape`, :class:`tracker.Fluid`), the aperture from the recorded layout
(:func:`cases.sieve.aperture`), Davis's and Inglis's critical diameters from a layout's gap
and row shift (:func:`cases.analysis.davis_dc`, :func:`cases.analysis.inglis_dc`). Every
verdict follows a rule stated next to it in the text:

* the feed's trapped count is **what the aperture's share predicts** when it lies in the
  central 95 % range of a binomial of the feed's cells at that share;
* diffusion **can move a capture cell off its streamline** when its rms displacement
  ``sqrt(2 D t)`` over the time ``t`` the flow takes across the last band above the mouth
  exceeds the slit's half-width;
* a held cell has **a tip in the slit** when its centre is within half the aperture width
  of the slit's axis and less than its half-length ``b`` upstream of the bar's face;
* the paper's inertial deceleration is **not supported** when the two models' median speeds
  agree within ``REL_TOL`` in every band and their approach paths within ``PATH_TOL_UM``;
* Fig. 3: outlines are **spaced more widely away from the sieve** when the cells' median
  step between outlines outside the zoom exceeds that inside; cells **lie nearly parallel
  to the bar** when the median angle of their axes to it at their closest approach to the
  aperture is below ``PARALLEL_DEG``; the feed **traps cells** when any is deposited; the
  cells on the aperture's streamlines are **held as in the paper** when every one is, with
  **a tip in the slit** when its lower tip is below the bar's face within half the
  aperture width of the slit's axis;
* Fig. 4: the cells **stay in the mid-plane** when no centre leaves it by more than the
  cell's semi-minor axis ``a``; a stream is **displaced** when its mean bump fraction
  exceeds ``BUMP_HALF``; C's beta = 4 is **displaced further** when its mean bump fraction
  exceeds both others';
* sorting: the verdicts of :func:`claims` (95 % intervals; a correlation's t test);
* a case's mesh **passes** the mesh check when every probe's path on the 2x finer mesh is
  within ``target_um`` of its path on the case's mesh and ends with the same status.

Usage: ``python -m paper_figures.report [--data outputs/report]``
"""

from .build import build, main
from .common import BETAS, BUMP_HALF, DESIGN_NAMES, design_title
from .figures import PARALLEL_DEG, fig3_outlines, fig4_motion, figures_section, held_tips
from .figures import _status_code as _status_code
from .sorting import claims, sorting_section, standing_correlation, steric_lines
from .sweeps import critical_section, tilt_section
from .trapping import (
    PATH_TOL_UM,
    REL_TOL,
    cell_scales,
    feed_expectation,
    inertia_verdict,
    sieve_aperture,
    trapping_section,
)

__all__ = [
    "BETAS",
    "BUMP_HALF",
    "DESIGN_NAMES",
    "PARALLEL_DEG",
    "PATH_TOL_UM",
    "REL_TOL",
    "build",
    "cell_scales",
    "claims",
    "critical_section",
    "design_title",
    "feed_expectation",
    "fig3_outlines",
    "fig4_motion",
    "figures_section",
    "held_tips",
    "inertia_verdict",
    "main",
    "sieve_aperture",
    "sorting_section",
    "standing_correlation",
    "steric_lines",
    "tilt_section",
    "trapping_section",
]
