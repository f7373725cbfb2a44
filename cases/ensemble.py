"""Ensembles of many cells in a case, serially or as tasks on a Dask cluster.

>>> ens = run_ensemble(load_case("posts_circular"), n_cells=10_000)   # doctest: +SKIP
>>> print(ens.summary())                                             # doctest: +SKIP

Cells are planned by :func:`cases.plan.plan_run`, as :meth:`cases.Case.run` plans them:
seeded by the case's ``[seeding]`` (flux-weighted over the inlet for ``inlet_flux``) with
``count = n_cells``, split into chunks of ``chunk`` cells and tracked chunk by chunk, each
chunk one task. Every cell's random stream is seeded from (seed, group index, cell index)
only, and every chunk gets the flow scales of its whole group
(:attr:`tracker.Cells.flow_scale`), so a cell's trajectory is bit-identical whatever the
chunking and wherever its chunk runs.

The field is sent once per worker: its arrays are scattered with ``broadcast=True`` (so a
remote scheduler needs no shared cache folder) and each worker process builds its
:class:`~flowfem.field.FlowField` (point locator, wall index, clearance grid) once per field
key and keeps it (``_FIELDS``); tasks carry only their cells. A lattice case's
:class:`~flowfem.lattice_field.LatticeField` travels as its cell field's arrays with the rows
tracked, and is rebuilt on the worker (:func:`~flowfem.lattice_field.from_cell_field`).

With ``[deposition]``, deposited cells are obstacles to the cells tracked after them in the
same call, so a group is then one task (in cell order): pass ``deposition=None`` for
independent cells that run in parallel.
"""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from flowfem.errors import ParameterError
from flowfem.geometry import PostArrayParams
from tracker.result import STATUS_NAMES

from .analysis import displacement_per_row, mean_interval, row_record, wilson_interval
from .checkpoint import Checkpoint, _manifest
from .lattice_case import DldLatticeParams
from .plan import Chunk, ChunkRun, GroupPlan, RunPlan, plan_run

if TYPE_CHECKING:
    from .case import Case

log = logging.getLogger(__name__)
THREAD_ENV = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
THREAD_ENV["NUMBA_NUM_THREADS"] = "1"
_FIELDS: dict = {}  # field key -> FlowField, per worker process


@dataclass
class GroupStats:
    """Statistics and per-cell final states of one cell group (SI units).

    ``counts`` has every status of :data:`tracker.result.STATUS_NAMES` (``deposited`` is
    trapped, ``done`` still in the device at ``t_end``); ``lateral`` is the final minus the
    initial position along the outlet port, ``outlet`` the exit position along it.
    """

    label: str
    n_seeded: int
    counts: dict
    trapped_fraction: float
    trapped_ci: tuple
    outlet_hist: np.ndarray
    outlet_edges: np.ndarray
    lateral_hist: np.ndarray
    lateral_edges: np.ndarray
    lateral_mean: tuple  # (mean, lo, hi, n): Student-t 95 %
    disp_per_row_mean: tuple  # the same of analysis.displacement_per_row (post rows)
    initial_position: np.ndarray = field(repr=False)
    final_position: np.ndarray = field(repr=False)
    status: np.ndarray = field(repr=False)
    t_final: np.ndarray = field(repr=False)
    exit_port: list = field(repr=False)
    lateral: np.ndarray = field(repr=False)
    disp_per_row: np.ndarray = field(repr=False)
    steps: dict = field(default_factory=dict)
    compute_s: float = 0.0


@dataclass
class EnsembleResult:
    """Per-group :class:`GroupStats` of one ensemble, with its wall times (s)."""

    case: str
    digest: str
    params: dict
    seed: int
    n_cells: int
    t_end: float
    scheduler: str
    chunk: int
    groups: dict
    wall_s: float
    setup_s: float = 0.0
    resumed_chunks: int = 0  # chunks read back from a checkpoint instead of tracked

    def same_cells(self, other: EnsembleResult) -> bool:
        """Whether every cell's final state is bit-identical to ``other``'s."""
        names = ("initial_position", "final_position", "status", "t_final", "lateral")
        if self.groups.keys() != other.groups.keys():
            return False
        pairs = [(g, other.groups[k]) for k, g in self.groups.items()]
        eq = lambda g, h, a: np.array_equal(getattr(g, a), getattr(h, a), equal_nan=True)  # noqa: E731
        return all(g.exit_port == h.exit_port and all(eq(g, h, a) for a in names) for g, h in pairs)

    def to_dict(self) -> dict:
        """The statistics as plain JSON types (SI units; per-cell arrays left out)."""
        groups = {}
        for g in self.groups.values():
            groups[g.label] = {
                "n_seeded": g.n_seeded,
                "counts": dict(g.counts),
                "trapped_fraction": g.trapped_fraction,
                "trapped_ci95": list(g.trapped_ci),
                "lateral_mean_m": list(g.lateral_mean),
                "disp_per_row_mean_m": list(g.disp_per_row_mean),
                "outlet_hist": g.outlet_hist.tolist(),
                "outlet_edges_m": g.outlet_edges.tolist(),
                "lateral_hist": g.lateral_hist.tolist(),
                "lateral_edges_m": g.lateral_edges.tolist(),
                "steps": dict(g.steps),
                "compute_s": g.compute_s,
            }
        head = ("case", "digest", "params", "seed", "n_cells", "t_end", "scheduler", "chunk")
        out = {k: getattr(self, k) for k in head}
        return out | {"wall_s": self.wall_s, "setup_s": self.setup_s,
                      "resumed_chunks": self.resumed_chunks, "groups": groups}  # fmt: skip

    def summary(self) -> str:
        lines = [
            f"{self.case} {self.params or ''}: {self.n_cells} cells per group, t_end "
            f"{self.t_end:g} s, {self.scheduler}, chunks of {self.chunk}: {self.wall_s:.1f} s "
            f"(+{self.setup_s:.1f} s set-up)"
        ]
        for g in self.groups.values():
            nz = " + ".join(f"{v} {k}" for k, v in g.counts.items() if v)
            lo, hi = g.trapped_ci
            m, mlo, mhi, n = g.lateral_mean
            lines.append(
                f"  {g.label}: seeded {g.n_seeded} = {nz}; trapped {g.trapped_fraction:.4f} "
                f"[{lo:.4f}, {hi:.4f}]; lateral {m * 1e6:.3f} um [{mlo * 1e6:.3f}, "
                f"{mhi * 1e6:.3f}] (n = {n}); {g.compute_s:.1f} s of tracking"
            )
        return "\n".join(lines)


LATTICE_ROWS = "lattice_rows"
"""Key of the scattered field data that marks a lattice (its value: the rows tracked)."""


def _field_data(fld) -> dict:
    """What a worker needs to rebuild ``fld`` (:func:`_field_of`): the constructor's arrays
    and metadata of a :class:`~flowfem.field.FlowField`, or of a lattice's cell field with
    the rows tracked."""
    cell = getattr(fld, "cell_field", None)
    if cell is not None:  # a LatticeField
        return dict(cell.arrays(), metadata=cell.metadata, **{LATTICE_ROWS: fld.rows})
    return dict(fld.arrays(), metadata=fld.metadata)


def _field_of(key, data):
    if not isinstance(data, dict):
        return data  # serial: the case's own FlowField (or LatticeField)
    if key not in _FIELDS:
        from flowfem.field import FlowField

        if len(_FIELDS) >= 4:  # a sweep over meshes: keep the last few
            _FIELDS.pop(next(iter(_FIELDS)))
        kw = {k: v for k, v in data.items() if k != LATTICE_ROWS}  # the scattered dict stays
        fld = FlowField(**kw)
        if LATTICE_ROWS in data:
            from flowfem.lattice_field import from_cell_field

            fld = from_cell_field(fld, rows=data[LATTICE_ROWS])
        _FIELDS[key] = fld
    return _FIELDS[key]


@dataclass(frozen=True)
class OutletAxis:
    """The first outlet port as an axis of the plane: its end ``origin`` (m), unit
    ``direction``, ``name`` and ``length`` (m)."""

    origin: np.ndarray
    direction: np.ndarray
    name: str
    length: float

    @classmethod
    def of(cls, layout) -> OutletAxis:
        out = layout.outlets[0]
        o0, o1 = np.asarray(out.p0), np.asarray(out.p1)
        return cls(origin=o0, direction=(o1 - o0) / out.length, name=out.name, length=out.length)


@dataclass(frozen=True)
class Variant:
    """One case of an ensemble or sweep: its sweep ``params``, the case, its
    :class:`~cases.plan.RunPlan`, the post rows (post arrays and lattices, else None) and the
    outlet."""

    params: dict
    case: Case
    plan: RunPlan
    rows: PostArrayParams | DldLatticeParams | None
    outlet: OutletAxis


class TaskRef(NamedTuple):
    """A task's place: variant index, group index (in the plan) and chunk."""

    variant: int
    group: int
    chunk: Chunk


@dataclass(frozen=True)
class ChunkTask:
    """What one task needs: the key of its field, its simulate call (its own cells only)
    and the post rows for :func:`cases.analysis.displacement_per_row`."""

    key: str
    run: ChunkRun
    rows: PostArrayParams | DldLatticeParams | None


def _task(variant: Variant, ref: TaskRef) -> ChunkTask:
    plan = variant.plan
    run = plan.chunk_run(plan.groups[ref.group], ref.chunk)
    return ChunkTask(key=plan.field.key, run=run, rows=variant.rows)


def _track(data, task: ChunkTask) -> dict:
    """Track the cells of one task; their final states (a checkpoint's chunk)."""
    fld = _field_of(task.key, data)
    t0 = time.perf_counter()
    res = task.run.simulate(fld)
    disp = np.full(res.n_cells, np.nan)
    if task.rows is not None:
        disp = displacement_per_row(res, task.rows)
    out = {k: getattr(res, k) for k in ("final_position", "status", "t_final")}
    steps = {k: int(res.stats.get(k, 0)) for k in ("accepted", "rejected")}
    lo, hi = task.run.chunk.lo, task.run.chunk.hi
    out |= dict(lo=lo, hi=hi, exit_port=list(res.exit_port or [None] * res.n_cells))
    return out | steps | dict(disp_per_row=disp, compute_s=time.perf_counter() - t0)


def _variant(params, case, n_cells, seed, groups, chunk, overrides) -> Variant:
    """Plan ``case`` (:func:`cases.plan.plan_run`) with ``n_cells`` cells per group."""
    plan = plan_run(
        case, count=int(n_cells), seed=seed, groups=groups, chunk=chunk, overrides=overrides
    )
    for g in plan.groups:
        if g.coupled:
            log.warning("%s / %s: deposition couples the cells: one task", case.name, g.label)
    layout = plan.field.layout
    rows = row_record(layout)
    return Variant(params=params, case=case, plan=plan, rows=rows, outlet=OutletAxis.of(layout))


def _cells(group: GroupPlan, parts: list) -> dict:
    """A group's chunks joined in cell order, checked to cover its cells once."""
    parts = sorted(parts, key=lambda r: r["lo"])
    cover = [(r["lo"], r["hi"]) for r in parts]
    if cover != [(c.lo, c.hi) for c in group.chunks]:
        n = group.n
        raise RuntimeError(f"{group.label}: chunks {cover} do not cover cells 0..{n - 1} once")
    cat = lambda k: np.concatenate([r[k] for r in parts])  # noqa: E731
    out = {k: cat(k) for k in ("status", "final_position", "t_final", "disp_per_row")}
    out["exit_port"] = sum((r["exit_port"] for r in parts), [])
    out["steps"] = {k: sum(r[k] for r in parts) for k in ("accepted", "rejected")}
    return out | {"compute_s": sum(r["compute_s"] for r in parts)}


def _stats(group: GroupPlan, outlet: OutletAxis, parts: list) -> GroupStats:
    """Assemble a group's chunks, check the cell accounting, compute the statistics."""
    n = group.n
    c = _cells(group, parts)
    status, xf = c["status"], c["final_position"]
    names = np.array([STATUS_NAMES[int(s)] for s in status])
    counts = {v: int(np.sum(names == v)) for v in STATUS_NAMES.values()}
    if sum(counts.values()) != n or len(status) != n:
        raise RuntimeError(f"{group.label}: seeded {n} cells, statuses {counts}")
    out = np.array([p == outlet.name for p in c["exit_port"]], dtype=bool)
    s_out = (xf[out, :2] - outlet.origin) @ outlet.direction
    lateral = (xf[:, :2] - group.x[:, :2]) @ outlet.direction
    fin = lateral[np.isfinite(lateral)]
    lat_h, lat_e = np.histogram(fin, bins=40) if len(fin) else (np.zeros(0, int), np.zeros(1))
    out_h, out_e = np.histogram(s_out, bins=20, range=(0.0, outlet.length))
    k = counts["deposited"]
    return GroupStats(
        label=group.label,
        n_seeded=n,
        counts=counts,
        trapped_fraction=k / n,
        trapped_ci=wilson_interval(k, n),
        outlet_hist=out_h,
        outlet_edges=out_e,
        lateral_hist=lat_h,
        lateral_edges=lat_e,
        lateral_mean=mean_interval(lateral),
        disp_per_row_mean=mean_interval(c["disp_per_row"]),
        initial_position=group.x,
        final_position=xf,
        status=status,
        t_final=c["t_final"],
        exit_port=c["exit_port"],
        lateral=lateral,
        disp_per_row=c["disp_per_row"],
        steps=c["steps"],
        compute_s=c["compute_s"],
    )


def _client(scheduler, n_workers):
    """A distributed Client and what closes it (a LocalCluster of processes, or a scheduler
    address, or a Client given by the caller: left open)."""
    from distributed import Client, LocalCluster

    if isinstance(scheduler, Client):
        return scheduler, [], f"dask client {scheduler.scheduler.address}"
    if scheduler in (None, "local"):
        # processes (the kernels hold the GIL), 1 thread each, BLAS/OpenMP threads 1; the
        # scratch space goes to dask's temporary-directory (default: the system's /tmp)
        kw = dict(threads_per_worker=1, processes=True, dashboard_address=None, env=THREAD_ENV)
        cluster = LocalCluster(n_workers=int(n_workers), **kw)
        client = Client(cluster)
        return client, [client, cluster], f"local dask cluster, {n_workers} workers x 1 thread"
    if not isinstance(scheduler, str) or ":" not in scheduler:
        raise ParameterError(
            "scheduler", scheduler, "None, 'local', 'serial', an address host:port or a Client"
        )
    client = Client(scheduler)
    return client, [client], f"dask scheduler {scheduler}"


def _resume(ckpt: Checkpoint, tasks: list[TaskRef], finished) -> list[TaskRef]:
    """Pass the chunks ``ckpt`` holds to ``finished``; the tasks still to run."""
    todo = []
    for t in tasks:
        part = ckpt.load(t.variant, t.group, t.chunk.lo, t.chunk.hi)
        if part is None:
            todo.append(t)
        else:
            finished(t, part, save=False)
    if len(todo) < len(tasks):
        n_done = len(tasks) - len(todo)
        log.info("resumed %d chunks from %s; %d to run", n_done, ckpt.path, len(todo))
    return todo


def _run_serial(variants, tasks, finished, pb, progress) -> None:
    for n_done, t in enumerate(tasks, 1):
        v = variants[t.variant]
        finished(t, _track(v.plan.field.field, _task(v, t)))
        pb.update()
        if progress:
            log.info("serial: %d of %d chunks", n_done, len(tasks))


def _run_dask(variants, tasks, finished, pb, progress, scheduler, n_workers, t0):
    """Every task on a Dask cluster at once (one graph); the scheduler's description and
    the set-up time (s: cluster start and field scatter)."""
    from distributed import as_completed

    client, closers, what = _client(scheduler, n_workers)
    try:
        data = {}
        for v in variants:
            cf = v.plan.field
            if cf.key not in data:
                [data[cf.key]] = client.scatter([_field_data(cf.field)], broadcast=True)
        setup = time.perf_counter() - t0
        futs = {}
        for t in tasks:
            v = variants[t.variant]
            futs[client.submit(_track, data[v.plan.field.key], _task(v, t), pure=False)] = t
        for n_done, fut in enumerate(as_completed(futs), 1):
            finished(futs[fut], fut.result())
            pb.update()
            if progress:
                log.info("%s: %d of %d chunks", what, n_done, len(tasks))
    finally:
        for c in closers:
            c.close()
    return what, setup


def _run(
    pairs, n_cells, seed, groups, scheduler, n_workers, chunk, progress, overrides,
    checkpoint=None,
):  # fmt: skip
    """Plan every ``(params, case)`` of ``pairs``, track all their chunks, and gather one
    :class:`EnsembleResult` per case."""
    if int(chunk) < 1:
        raise ParameterError("chunk", chunk, "an integer >= 1 (cells per task)")
    if int(n_cells) < 1:
        raise ParameterError("n_cells", n_cells, "an integer >= 1 (cells per group)")
    t0 = time.perf_counter()
    opts = (n_cells, seed, groups, int(chunk), overrides)
    variants = [_variant(params, c, *opts) for params, c in pairs]
    tasks = [
        TaskRef(i, j, ch)
        for i, v in enumerate(variants)
        for j, g in enumerate(v.plan.groups)
        for ch in g.chunks
    ]
    parts: dict = {}  # (variant, group) -> finished chunks
    ckpt = None

    def finished(t: TaskRef, part: dict, save: bool = True):
        if ckpt is not None and save:
            ckpt.save(t.variant, t.group, part)
        parts.setdefault((t.variant, t.group), []).append(part)

    n_resumed = 0
    if checkpoint is not None:
        ckpt = Checkpoint(checkpoint, _manifest(variants, n_cells, chunk, overrides))
        todo = _resume(ckpt, tasks, finished)
        n_resumed, tasks = len(tasks) - len(todo), todo

    from flowfem.progress import bar

    pb = bar(len(tasks), "ensemble", "chunk", enabled=progress)
    if scheduler == "serial":
        what, setup = "serial", time.perf_counter() - t0
        _run_serial(variants, tasks, finished, pb, progress)
    else:
        what, setup = _run_dask(variants, tasks, finished, pb, progress, scheduler, n_workers, t0)
    pb.close()
    wall = time.perf_counter() - t0 - setup
    return [
        EnsembleResult(
            case=v.case.name,
            digest=v.case.digest(),
            params=v.params,
            seed=v.plan.seed,
            n_cells=int(n_cells),
            t_end=v.plan.t_end,
            scheduler=what,
            chunk=int(chunk),
            groups={
                g.label: _stats(g, v.outlet, parts.get((i, j), []))
                for j, g in enumerate(v.plan.groups)
            },
            wall_s=wall,
            setup_s=setup,
            resumed_chunks=n_resumed,
        )
        for i, v in enumerate(variants)
    ]


def run_ensemble(case, *, n_cells, **options) -> EnsembleResult:
    """Seed ``n_cells`` cells per group of ``case`` and track them in chunks.

    The same as ``run_sweep(case, {}, n_cells=n_cells, **options)[0]``.

    Parameters
    ----------
    case : cases.Case
        The case (its field is meshed and solved, or loaded from the cache, here).
    n_cells : int
        Cells per group (replaces ``[seeding].count``).
    seed : int, optional
        Seed of positions, orientations and Brownian streams (default ``[seeding].seed``).
    groups : list of str, optional
        Labels of the groups to run (default all).
    scheduler : None, "local", "serial", str or distributed.Client
        ``None``/``"local"`` (default): a LocalCluster of ``n_workers`` processes x 1
        thread, closed at the end; ``"serial"``: this process; a scheduler address, or a
        Client (left open).
    n_workers : int
        Workers of the LocalCluster (default 2).
    chunk : int
        Cells per task (default 128; results do not depend on it).
    progress : bool
        Log each finished chunk (``logging.INFO``; default True).
    checkpoint : path, optional
        Folder where every finished chunk is saved (:mod:`cases.checkpoint`); a rerun with
        the same folder resumes, reading the finished chunks instead of tracking them.
    **track_overrides
        Replace :func:`tracker.simulate` arguments built from ``[track]`` (``t_end``,
        ``brownian``, ``dt``, ``deposition``, ...).

    Returns
    -------
    EnsembleResult
        Wall time of the tracking (``wall_s``; seeding, cluster start and field scatter are
        ``setup_s``).
    """
    return run_sweep(case, {}, n_cells=n_cells, **options)[0]


def run_sweep(
    case,
    param_grid: dict,
    *,
    n_cells,
    seed=None,
    groups=None,
    scheduler=None,
    n_workers=2,
    chunk=128,
    progress=True,
    checkpoint=None,
    **track_overrides,
) -> list[EnsembleResult]:
    """:func:`run_ensemble` over the product of ``param_grid``, all tasks submitted at once.

    ``param_grid`` maps ``"table.key"`` of the case file (e.g. ``"layout.row_shift"``,
    ``"track.t_end_s"``) to a list of values; variants are built with
    :meth:`Case.with_overrides`. Returns one result per variant, its values in ``params``
    (an empty grid: ``case`` itself, one result). The other parameters are
    :func:`run_ensemble`'s; ``checkpoint`` (a folder) saves every finished chunk of every
    variant, and resumes.
    """
    keys = list(param_grid)
    for k in keys:
        if k.count(".") != 1:
            raise ParameterError("param_grid", k, "keys 'table.key' of the case file")
    opts = (n_cells, seed, groups, scheduler, n_workers, chunk, progress, track_overrides)
    if not keys:  # run_ensemble: the case itself
        return _run([({}, case)], *opts, checkpoint=checkpoint)
    variants = []
    for vals in itertools.product(*(param_grid[k] for k in keys)):
        over = {}
        for k, v in zip(keys, vals, strict=True):
            table, key = k.split(".")
            over.setdefault(table, {})[key] = v
        var = case.with_overrides(over)
        if all(var.spec.get(t) == case.spec.get(t) for t in ("layout", "mesh", "flow")):
            var._field = case.field()  # same field: solve or load it once
        variants.append((dict(zip(keys, vals, strict=True)), var))
    return _run(variants, *opts, checkpoint=checkpoint)
