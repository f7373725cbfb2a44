"""The plan of a case's run: which cells, seeded how, tracked in which chunks, with which
:func:`tracker.simulate` arguments. :meth:`cases.Case.run`, :func:`cases.ensemble.run_ensemble`
and :func:`cases.ensemble.run_sweep` all run a :class:`RunPlan` from :func:`plan_run`, so a
cell's trajectory is the same whichever of them tracks it.

The rules, in one place:

* **Seeding.** Group ``g`` (its position in ``[[cells]]``) is seeded by the case's
  ``[seeding]`` from ``numpy.random.default_rng([seed, g])``, with ``count`` replacing
  ``[seeding].count`` where given.
* **Per-cell random streams.** Cell ``i`` of group ``g`` gets the seed
  :func:`cases.seeding.cell_seeds` ``(seed, g, n)[i]``: it depends on nothing else.
* **Flow scales.** Every chunk of a group gets the flow scales of the whole group
  (:attr:`tracker.Cells.flow_scale`), so the step-size control, and with it a cell's
  trajectory, does not depend on the chunk it runs in.
* **Chunks.** ``chunk`` cells per :func:`tracker.simulate` call (:data:`CHUNK` for
  ``Case.run``); with a ``deposition``, deposited cells are obstacles to the cells tracked
  after them in the same call, so a group is then one chunk (in cell order).
* **Tracking time and arguments.** ``t_end`` is ``[track].t_end_s`` unless overridden;
  the :func:`tracker.simulate` keywords are :meth:`cases.Case.track_kwargs` with the
  overrides on top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flowfem.errors import ParameterError
from tracker import Cells, CellShape, Result, simulate

from .build import CaseField
from .seeding import cell_seeds, seed_group

CHUNK = 64  # cells per simulate call of Case.run (fixed: results do not depend on progress)


@dataclass(frozen=True)
class Chunk:
    """Cells ``lo`` to ``hi - 1`` of a group: one :func:`tracker.simulate` call."""

    lo: int
    hi: int

    @property
    def cells(self) -> slice:
        return slice(self.lo, self.hi)


@dataclass(frozen=True)
class ChunkRun:
    """Everything one :func:`tracker.simulate` call needs but the field: a chunk's cells
    (positions ``x`` and orientations ``p``, m; per-cell ``seeds``), their shape and the
    group's ``flow_scale``, the tracking time ``t_end`` (s) and the simulate keywords.

    Small enough to be sent to a worker (:mod:`cases.ensemble`)."""

    chunk: Chunk
    shape: CellShape
    flow_scale: tuple[float, float]
    x: np.ndarray
    p: np.ndarray
    seeds: np.ndarray
    t_end: float
    simulate_kw: dict

    def simulate(self, field) -> Result:
        """Track the chunk's cells in ``field``."""
        cells = Cells(self.x, self.p, self.shape, flow_scale=self.flow_scale)
        return simulate(field, cells, self.t_end, seed=self.seeds, **self.simulate_kw)


@dataclass(frozen=True)
class GroupPlan:
    """One cell group's seeded cells and chunks.

    Attributes
    ----------
    index : int
        The group's position in the case's ``[[cells]]`` (its random streams' key).
    label : str
        The group's label.
    shape : tracker.CellShape
        Its cells' shape.
    x, p : numpy.ndarray
        Initial positions (N, 3) in m and orientations (N, 3).
    seeds : numpy.ndarray
        Per-cell seeds (N,) of the Brownian streams.
    flow_scale : (float, float)
        The whole group's flow speed (m/s) and velocity-gradient (1/s) scales.
    chunks : tuple of Chunk
        The cells of each :func:`tracker.simulate` call, in order, covering ``0..N-1`` once.
    coupled : bool
        Whether the group is one chunk because deposition couples its cells.
    """

    index: int
    label: str
    shape: CellShape
    x: np.ndarray
    p: np.ndarray
    seeds: np.ndarray
    flow_scale: tuple[float, float]
    chunks: tuple[Chunk, ...]
    coupled: bool

    @property
    def n(self) -> int:
        """Number of cells."""
        return len(self.x)


@dataclass(frozen=True)
class RunPlan:
    """A planned run of a case (see the module docstring).

    Attributes
    ----------
    field : cases.build.CaseField
        The case's layout and solved field.
    seed : int
        The run's seed.
    t_end : float
        Tracking time (s).
    simulate_kw : dict
        The :func:`tracker.simulate` keywords (all but the field, cells, ``t_end``, ``seed``).
    groups : tuple of GroupPlan
        The groups to run, in the case's order.
    """

    field: CaseField
    seed: int
    t_end: float
    simulate_kw: dict
    groups: tuple[GroupPlan, ...]

    def chunk_run(self, group: GroupPlan, chunk: Chunk) -> ChunkRun:
        """The :func:`tracker.simulate` call of one chunk of ``group``."""
        sl = chunk.cells
        return ChunkRun(
            chunk=chunk,
            shape=group.shape,
            flow_scale=group.flow_scale,
            x=group.x[sl],
            p=group.p[sl],
            seeds=group.seeds[sl],
            t_end=self.t_end,
            simulate_kw=self.simulate_kw,
        )


def selected_shapes(case, groups=None) -> list[tuple[int, str, CellShape]]:
    """``(index, label, shape)`` of the case's groups whose labels are in ``groups`` (all
    if None); an unknown label is refused."""
    shapes = case.shapes()
    known = [lab for lab, _ in shapes]
    for lab in groups or []:
        if lab not in known:
            raise ParameterError("groups", lab, f"one of {known}")
    return [(i, lab, s) for i, (lab, s) in enumerate(shapes) if groups is None or lab in groups]


def chunks_of(n: int, size: int) -> tuple[Chunk, ...]:
    """Consecutive chunks of ``size`` cells (the last one shorter) over ``n`` cells."""
    return tuple(Chunk(lo, min(n, lo + size)) for lo in range(0, n, size))


def plan_group(
    field,
    layout,
    seeding: dict,
    seed: int,
    index: int,
    label: str,
    shape,
    *,
    chunk: int,
    coupled: bool,
) -> GroupPlan:
    """Seed group ``index`` of a case (``seeding``: its ``[seeding]`` with the count) and
    split it into chunks of ``chunk`` cells, or one chunk if ``coupled``."""
    x, p = seed_group(field, layout, seeding, shape.a, np.random.default_rng([seed, index]))
    n = len(x)
    return GroupPlan(
        index=index,
        label=label,
        shape=shape,
        x=x,
        p=p,
        seeds=cell_seeds(seed, index, n),
        flow_scale=Cells(x, p, shape).flow_scales(field),
        chunks=chunks_of(n, n if coupled else chunk),
        coupled=coupled,
    )


def plan_run(
    case, *, count=None, seed=None, groups=None, chunk: int = CHUNK, overrides=None
) -> RunPlan:
    """Plan a run of ``case`` (its field is meshed and solved, or loaded, here).

    Parameters
    ----------
    case : cases.Case
        The case.
    count : int, optional
        Cells per group (default ``[seeding].count``).
    seed : int, optional
        The run's seed (default ``[seeding].seed``, else 0).
    groups : list of str, optional
        Labels of the groups to run (default all).
    chunk : int
        Cells per :func:`tracker.simulate` call (without deposition).
    overrides : dict, optional
        ``t_end`` (s) and :func:`tracker.simulate` keywords replacing those of ``[track]``.

    Returns
    -------
    RunPlan
    """
    cf = case.field()
    seeding = dict(case.spec["seeding"])
    if count is not None:
        seeding["count"] = int(count)
    seed = int(seeding.get("seed", 0) if seed is None else seed)
    over = dict(overrides or {})
    t_end = over.pop("t_end", case.spec["track"]["t_end_s"])
    kw = case.track_kwargs(cf.layout) | over
    coupled = kw.get("deposition") is not None
    plans = tuple(
        plan_group(
            cf.field, cf.layout, seeding, seed, i, label, shape, chunk=chunk, coupled=coupled
        )
        for i, label, shape in selected_shapes(case, groups)
    )
    return RunPlan(field=cf, seed=seed, t_end=t_end, simulate_kw=kw, groups=plans)
