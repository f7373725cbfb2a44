"""Ensembles of many cells in a case, serially or as tasks on a Dask cluster.

>>> ens = run_ensemble(load_case("posts_circular"), n_cells=10_000)   # doctest: +SKIP
>>> print(ens.summary())                                             # doctest: +SKIP

Cells are seeded by the case's ``[seeding]`` (flux-weighted over the inlet for
``inlet_flux``) with ``count = n_cells``, split into chunks and tracked chunk by chunk. Every
cell's random stream is seeded from (seed, group index, cell index) only, and every chunk
gets the flow scales of its whole group (:attr:`tracker.Cells.flow_scale`), so a cell's
trajectory is bit-identical whatever the chunking and wherever its chunk runs.

The field is sent once per worker: its arrays are scattered with ``broadcast=True`` (so a
remote scheduler needs no shared cache folder) and each worker process builds its
:class:`~flowfem.field.FlowField` (point locator, wall index, clearance grid) once per field
key and keeps it (``_FIELDS``); tasks carry only their cells.

With ``[deposition]``, deposited cells are obstacles to the cells tracked after them in the
same call, so a group is then one task (in cell order): pass ``deposition=None`` for
independent cells that run in parallel.
"""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from flowfem.errors import ParameterError
from tracker import Cells, simulate
from tracker.result import STATUS_NAMES

from .analysis import displacement_per_row, mean_interval, wilson_interval
from .checkpoint import Checkpoint, _manifest
from .seeding import cell_seeds, seed_group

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
    disp_per_row_mean: tuple  # the same of analysis.displacement_per_row (post arrays)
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


def _field_of(key, data):
    if not isinstance(data, dict):
        return data  # serial: the case's own FlowField
    if key not in _FIELDS:
        from flowfem.field import FlowField

        if len(_FIELDS) >= 4:  # a sweep over meshes: keep the last few
            _FIELDS.pop(next(iter(_FIELDS)))
        _FIELDS[key] = FlowField(**data)
    return _FIELDS[key]


def _task(job, lo, hi) -> dict:
    """What one task needs: the group's settings and its own cells only."""
    small = {k: job[k] for k in ("key", "shape", "scale", "t_end", "kw", "rows")}
    return small | {k: job[k][lo:hi] for k in ("x", "p", "seeds")} | {"lo": lo, "hi": hi}


def _track(data, job):
    """Track the cells of one task (:func:`_task`); their final states."""
    fld = _field_of(job["key"], data)
    lo, hi = job["lo"], job["hi"]
    cells = Cells(job["x"], job["p"], job["shape"], flow_scale=job["scale"])
    t0 = time.perf_counter()
    res = simulate(fld, cells, job["t_end"], seed=job["seeds"], **job["kw"])
    disp = np.full(res.n_cells, np.nan)
    if job["rows"] is not None:
        disp = displacement_per_row(res, job["rows"])
    out = {k: getattr(res, k) for k in ("final_position", "status", "t_final")}
    steps = {k: int(res.stats.get(k, 0)) for k in ("accepted", "rejected")}
    out |= dict(lo=lo, hi=hi, exit_port=list(res.exit_port or [None] * res.n_cells))
    return out | steps | dict(disp_per_row=disp, compute_s=time.perf_counter() - t0)


def _jobs(case, n_cells, seed, groups, chunk, overrides):
    """Seed every group; one job (with its chunk bounds) per group."""
    cf = case.field()
    layout, fld = cf.layout, cf.field
    seeding = dict(case.spec["seeding"], count=int(n_cells))
    seed = int(seeding.get("seed", 0) if seed is None else seed)
    over = dict(overrides)
    t_end = over.pop("t_end", case.spec["track"]["t_end_s"])
    kw = case.track_kwargs(layout) | over
    shapes = case.shapes()
    known = [lab for lab, _ in shapes]
    for lab in groups or []:
        if lab not in known:
            raise ParameterError("groups", lab, f"one of {known}")
    out = layout.outlets[0]
    o0, o1 = np.asarray(out.p0), np.asarray(out.p1)
    rows = SimpleNamespace(params=layout.params) if "row_shift" in layout.params else None
    jobs = []
    for gi, (label, shape) in enumerate(shapes):
        if groups is not None and label not in groups:
            continue
        x, p = seed_group(fld, layout, seeding, shape.a, np.random.default_rng([seed, gi]))
        n = len(x)
        seeds = cell_seeds(seed, gi, n)  # whatever n and the chunks
        size = chunk
        if kw.get("deposition") is not None:
            log.warning("%s / %s: deposition couples the cells: one task", case.name, label)
            size = n
        bounds = [(lo, min(n, lo + size)) for lo in range(0, n, size)]
        scale = Cells(x, p, shape).flow_scales(fld)  # the whole group's: chunks run alike
        port = (o0, (o1 - o0) / out.length, out.name, out.length)
        jobs.append(dict(key=cf.key, label=label, shape=shape, x=x, p=p, seeds=seeds, t_end=t_end))
        jobs[-1] |= dict(scale=scale, kw=kw, rows=rows, port=port, bounds=bounds)
    return cf, seed, t_end, jobs


def _stats(job, parts) -> GroupStats:
    """Assemble a group's chunks, check the cell accounting, compute the statistics."""
    n = len(job["x"])
    parts = sorted(parts, key=lambda r: r["lo"])
    cover = [(r["lo"], r["hi"]) for r in parts]
    if cover != job["bounds"]:
        raise RuntimeError(f"{job['label']}: chunks {cover} do not cover cells 0..{n - 1} once")
    cat = lambda k: np.concatenate([r[k] for r in parts])  # noqa: E731
    status, xf = cat("status"), cat("final_position")
    names = np.array([STATUS_NAMES[int(s)] for s in status])
    counts = {v: int(np.sum(names == v)) for v in STATUS_NAMES.values()}
    if sum(counts.values()) != n or len(status) != n:
        raise RuntimeError(f"{job['label']}: seeded {n} cells, statuses {counts}")
    o0, d, oname, olen = job["port"]
    ports = sum((r["exit_port"] for r in parts), [])
    out = np.array([p == oname for p in ports], dtype=bool)
    s_out = (xf[out, :2] - o0) @ d
    lateral = (xf[:, :2] - job["x"][:, :2]) @ d
    fin = lateral[np.isfinite(lateral)]
    lat_h, lat_e = np.histogram(fin, bins=40) if len(fin) else (np.zeros(0, int), np.zeros(1))
    out_h, out_e = np.histogram(s_out, bins=20, range=(0.0, olen))
    k = counts["deposited"]
    disp = cat("disp_per_row")
    head = (job["label"], n, counts, k / n, wilson_interval(k, n), out_h, out_e, lat_h, lat_e)
    cells = (job["x"], xf, status, cat("t_final"), ports, lateral, disp)
    steps = {k: sum(r[k] for r in parts) for k in ("accepted", "rejected")}
    means = (mean_interval(lateral), mean_interval(disp))
    return GroupStats(*head, *means, *cells, steps, sum(r["compute_s"] for r in parts))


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


def _run(
    variants, n_cells, seed, groups, scheduler, n_workers, chunk, progress, overrides,
    checkpoint=None,
):  # fmt: skip
    if int(chunk) < 1:
        raise ParameterError("chunk", chunk, "an integer >= 1 (cells per task)")
    if int(n_cells) < 1:
        raise ParameterError("n_cells", n_cells, "an integer >= 1 (cells per group)")
    t0 = time.perf_counter()
    plans = [(v, *_jobs(c, n_cells, seed, groups, int(chunk), overrides)) for v, c in variants]
    flat = [(i, j, job) for i, pl in enumerate(plans) for j, job in enumerate(pl[4])]
    tasks = [(i, j, lo, hi) for i, j, job in flat for lo, hi in job["bounds"]]
    parts = {}
    ckpt = None
    if checkpoint is not None:
        ckpt = Checkpoint(checkpoint, _manifest(variants, plans, n_cells, chunk, overrides))
        for i, j, lo, hi in tasks:
            part = ckpt.load(i, j, lo, hi)
            if part is not None:
                parts.setdefault((i, j), []).append(part)
        done = {(i, j, r["lo"], r["hi"]) for (i, j), rs in parts.items() for r in rs}
        tasks = [t for t in tasks if t not in done]
        if done:
            log.info("resumed %d chunks from %s; %d to run", len(done), ckpt.path, len(tasks))

    def finished(i, j, part):
        if ckpt is not None:
            ckpt.save(i, j, part)
        parts.setdefault((i, j), []).append(part)

    from flowfem.progress import bar

    pb = bar(len(tasks), "ensemble", "chunk", enabled=progress)
    if scheduler == "serial":
        what, setup = "serial", time.perf_counter() - t0
        for n_done, (i, j, lo, hi) in enumerate(tasks, 1):
            job = _task(plans[i][4][j], lo, hi)
            finished(i, j, _track(plans[i][1].field, job))
            pb.update()
            if progress:
                log.info("serial: %d of %d chunks", n_done, len(tasks))
    else:
        from distributed import as_completed

        client, closers, what = _client(scheduler, n_workers)
        try:
            data = {}
            for _, cf, *_ in plans:
                if cf.key not in data:
                    arrays = dict(cf.field.arrays(), metadata=cf.field.metadata)
                    [data[cf.key]] = client.scatter([arrays], broadcast=True)
            setup = time.perf_counter() - t0
            futs = {}  # every (variant, group, chunk) task at once: one graph
            for i, j, lo, hi in tasks:
                job = _task(plans[i][4][j], lo, hi)
                futs[client.submit(_track, data[plans[i][1].key], job, pure=False)] = (i, j)
            for n_done, fut in enumerate(as_completed(futs), 1):
                finished(*futs[fut], fut.result())
                pb.update()
                if progress:
                    log.info("%s: %d of %d chunks", what, n_done, len(tasks))
        finally:
            for c in closers:
                c.close()
    pb.close()
    wall = time.perf_counter() - t0 - setup
    out = []
    for i, (params, _, s, t_end, jobs) in enumerate(plans):
        case = variants[i][1]
        grp = {job["label"]: _stats(job, parts.get((i, j), [])) for j, job in enumerate(jobs)}
        head = (case.name, case.digest(), params, s, int(n_cells), t_end, what, int(chunk))
        out.append(EnsembleResult(*head, grp, wall, setup))
    if ckpt is not None:
        n_resumed = sum(len(rs) for rs in parts.values()) - (len(tasks))
        for r in out:
            r.resumed_chunks = n_resumed
    return out


def run_ensemble(
    case,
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
) -> EnsembleResult:
    """Seed ``n_cells`` cells per group of ``case`` and track them in chunks.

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
        ``None``/``"local"``: a LocalCluster of ``n_workers`` processes x 1 thread, closed
        at the end; ``"serial"``: this process; a scheduler address, or a Client (left open).
    n_workers : int
        Workers of the LocalCluster.
    chunk : int
        Cells per task (results do not depend on it).
    progress : bool
        Log each finished chunk (``logging.INFO``).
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
    opts = (n_cells, seed, groups, scheduler, n_workers, chunk, progress, track_overrides)
    return _run([({}, case)], *opts, checkpoint=checkpoint)[0]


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
    :meth:`Case.with_overrides`. Returns one result per variant, its values in ``params``.
    ``checkpoint`` (a folder) saves every finished chunk of every variant, and resumes.
    """
    keys = list(param_grid)
    for k in keys:
        if k.count(".") != 1:
            raise ParameterError("param_grid", k, "keys 'table.key' of the case file")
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
    opts = (n_cells, seed, groups, scheduler, n_workers, chunk, progress, track_overrides)
    return _run(variants, *opts, checkpoint=checkpoint)
