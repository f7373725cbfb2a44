"""Command line: ``bactosim <command> CASE [options]`` (also ``python -m bactosim``).

Commands take a case by name (a folder under ``cases/``) or by the path of a ``case.toml``;
``--set table.key=value`` changes one value of the case (TOML syntax for the value), and
``--preset`` picks one of its presets, exactly as :func:`cases.load_case` does.

=========  ======================================================================
validate   check a case file against the schema and print its content hash
mesh       mesh the case's layout (cached by content hash; ``--force`` rebuilds)
solve      mesh and solve the Stokes field (cached; ``--vtu`` writes it for ParaView)
track      seed and track the case's cells; trajectories to VTP and a table
ensemble   many cells over the inlet, serial or on Dask; statistics to JSON
sweep      an ensemble per value of one or more parameters, as one task graph
report     print a Markdown table of an ensemble's or a sweep's JSON
export     write the case's layout as a mask drawing (DXF, GDS, OASIS) or an SVG
=========  ======================================================================

Errors in the input exit with status 2 and one line naming the parameter and what is allowed.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tomllib
from pathlib import Path

log = logging.getLogger("bactosim")


def _value(text: str):
    """A ``--set`` value in TOML syntax (``3``, ``2.5``, ``true``, ``[1, 2]``, ``"a"``), or
    the bare text as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _overrides(sets: list[str]) -> dict:
    from flowfem.errors import ParameterError

    out: dict = {}
    for s in sets or []:
        key, eq, val = s.partition("=")
        parts = key.strip().split(".")
        if not eq or len(parts) != 2 or not all(parts):
            raise ParameterError("--set", s, "table.key=value, e.g. layout.gap_um=5.0")
        out.setdefault(parts[0], {})[parts[1]] = _value(val.strip())
    return out


def _case(a):
    from cases import load_case

    return load_case(a.case, preset=a.preset, overrides=_overrides(a.set) or None)


def _write_json(path, doc) -> Path:
    from flowfem.provenance import atomic_write_text

    return atomic_write_text(path, json.dumps(doc, indent=1, default=_plain))


def _plain(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def cmd_validate(a):
    case = _case(a)
    print(f"{case.name}: valid ({case.path}), preset {case.preset!r}, digest {case.digest()}")
    if case.spec["layout"].get("builder") == "file":  # a drawing: what the import found and healed
        from flowfem.cad.files import DrawingParams

        rep = case.layout().params_of(DrawingParams).report
        print(
            f"  drawing: smallest gap {rep['min_gap_um']:.4g} um at "
            f"({rep['min_gap_at_um'][0]:.4g}, {rep['min_gap_at_um'][1]:.4g}) um, smallest "
            f"feature {rep['min_feature_um']:.4g} um; mesh size next to obstacles "
            f"{rep['obstacle_size_um']:.3g} um, {rep['refine_zones']} refine zone(s); "
            f"{rep['merged_vertices']} vertices merged, {rep['chained']} loops chained, "
            f"{rep['curves_recognised']} curves recognised"
        )
        for w in rep["warnings"]:
            print(f"  warning: {w}")


def cmd_mesh(a):
    from cases.build import mesh_sizes
    from flowfem.mesh import build_mesh

    case = _case(a)
    dm = build_mesh(case.layout(), mesh_sizes(case.spec), force=a.force)
    src = "cached" if dm.from_cache else "built"
    print(f"{case.name}: mesh {src}, {dm.quality.n_elements} tets, key {dm.key[:20]}")
    if a.vtu:
        print("wrote", dm.to_vtu(a.vtu))


def cmd_solve(a):
    case = _case(a)
    cf = case.field(force=a.force)
    info = cf.info
    src = "from the cache" if cf.from_cache else f"solved in {info.get('solve_s', 0):.1f} s"
    mesh = "cached" if info.get("mesh_from_cache") else "built"
    print(
        f"{case.name}: field {src} (mesh {mesh}), {info.get('dofs', '?')} DOFs, key {cf.key[:20]}"
    )
    if a.vtu:
        meta = {"case": case.name, "case_hash": case.digest(), "field_key": cf.key}
        print("wrote", cf.field.to_vtu(a.vtu, metadata=meta))


def cmd_track(a):
    from tracker.trajectory_io import write_table, write_vtp

    case = _case(a)
    runs = case.run(count=a.count, groups=a.group, progress=not a.quiet)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for label, run in runs.items():
        stem = "".join(c if c.isalnum() else "_" for c in label).strip("_")
        meta = {"case": case.name, "case_hash": case.digest(), "group": label}
        meta["seed"] = case.spec["seeding"].get("seed", 0)
        write_vtp(run.result, out / f"{stem}.vtp", metadata=meta)
        write_table(run.result, out / f"{stem}.npz")
        names = run.result.status_names
        summary[label] = {s: int(sum(n == s for n in names)) for s in sorted(set(names))}
        print(f"{label}: {len(names)} cells, {summary[label]} -> {out / stem}.vtp")
    _write_json(out / "summary.json", {"case": case.name, "digest": case.digest(), **summary})


def _ensemble_kwargs(a) -> dict:
    kw = dict(seed=a.seed, scheduler=a.scheduler, n_workers=a.workers, progress=not a.quiet)
    kw |= dict(chunk=a.chunk, checkpoint=a.checkpoint)
    if a.t_end is not None:
        kw["t_end"] = a.t_end
    if a.no_deposition:
        kw["deposition"] = None
    return kw


def cmd_ensemble(a):
    from cases.ensemble import run_ensemble

    case = _case(a)
    res = run_ensemble(case, n_cells=a.cells, groups=a.group, **_ensemble_kwargs(a))
    path = _write_json(a.out, {"kind": "ensemble", **res.to_dict()})
    print(res.summary())
    print("wrote", path)


def cmd_sweep(a):
    from cases.ensemble import run_sweep

    case = _case(a)
    grid = {}
    for p in a.param:
        key, eq, vals = p.partition("=")
        if not eq or "." not in key:
            from flowfem.errors import ParameterError

            raise ParameterError("--param", p, "table.key=v1,v2,... e.g. layout.gap_um=4,5")
        grid[key] = [_value(v) for v in vals.split(",")]
    res = run_sweep(case, grid, n_cells=a.cells, groups=a.group, **_ensemble_kwargs(a))
    doc = {"kind": "sweep", "case": case.name, "grid": grid, "results": [r.to_dict() for r in res]}
    path = _write_json(a.out, doc)
    for r in res:
        print(r.summary())
    print("wrote", path)


def cmd_report(a):
    from flowfem.errors import ParameterError

    p = Path(a.result)
    if not p.is_file():
        raise ParameterError("result", str(p), "an existing JSON file written by ensemble/sweep")
    doc = json.loads(p.read_text())
    runs = doc["results"] if doc.get("kind") == "sweep" else [doc]
    print(f"# {doc.get('kind', 'result')}: {doc.get('case', '?')}\n")
    print("| parameters | group | seeded | statuses | trapped (95 % CI) | lateral (um, 95 % CI) |")
    print("|---|---|---|---|---|---|")
    for r in runs:
        for label, g in r["groups"].items():
            st = ", ".join(f"{k} {v}" for k, v in g["counts"].items() if v)
            lo, hi = g["trapped_ci95"]
            m, mlo, mhi, _ = g["lateral_mean_m"]
            print(
                f"| {r.get('params') or '-'} | {label} | {g['n_seeded']} | {st} | "
                f"{g['trapped_fraction']:.4f} [{lo:.4f}, {hi:.4f}] | "
                f"{m * 1e6:.3f} [{mlo * 1e6:.3f}, {mhi * 1e6:.3f}] |"
            )


def cmd_export(a):
    from flowfem.cad import write_layout
    from flowfem.cad.files import EXTENSIONS, default_layers

    case = _case(a)
    layout = case.layout()
    gds = EXTENSIONS.get(Path(a.out).suffix.lower()) in ("gds", "oas")
    layers = default_layers(layout, gds=gds)
    path = write_layout(layout, a.out, layers, units=a.units, exact_labels=not a.no_exact_labels)
    d = layers.describe()
    print(
        f"{case.name}: wrote {path}; layers: outline {d['outline'][0]}, "
        + ", ".join(f"{f} {v[0]}" for f, v in d["obstacles"].items())
        + f", inlets {d['inlets'][0]}, outlets {d['outlets'][0]}"
        + (f", wall bumps {d['wall_bumps']}" if d["wall_bumps"] else "")
    )


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="bactosim", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    ap.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    ap.add_argument("--cache", default=None, help="cache folder (default $BACTOSIM_CACHE)")
    sub = ap.add_subparsers(dest="command", required=True, metavar="command")

    def add(name, fn, help_):
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("case", help="case name (cases/<name>) or path to a case.toml")
        p.add_argument("--preset", default=None, help="a [preset.<name>] of the case")
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="TABLE.KEY=VALUE",
            help="override one case value (TOML syntax), repeatable",
        )
        p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS)
        p.set_defaults(fn=fn)
        return p

    add("validate", cmd_validate, "check a case file against the schema")
    for name, fn, h in (("mesh", cmd_mesh, "mesh the layout"), ("solve", cmd_solve, "solve")):
        p = add(name, fn, f"{h} (cached by content hash)")
        p.add_argument("--force", action="store_true", help="rebuild even if cached")
        p.add_argument("--vtu", default=None, help="also write a .vtu for ParaView")
    p = add("track", cmd_track, "seed and track the case's cells")
    p.add_argument("--count", type=int, default=None, help="cells per group")
    p.add_argument("--group", action="append", default=None, help="only this group label")
    p.add_argument("--out", default="outputs/track", help="folder for VTP, tables, summary")
    for name, fn, h in (
        ("ensemble", cmd_ensemble, "an ensemble over the inlet, serial or on Dask"),
        ("sweep", cmd_sweep, "an ensemble per parameter value"),
    ):
        p = add(name, fn, h)
        p.add_argument("--cells", type=int, default=1000, help="cells per group")
        p.add_argument("--seed", type=int, default=0, help="one seed for every cell")
        p.add_argument(
            "--scheduler",
            default="local",
            help="'serial', 'local' (a LocalCluster) or a scheduler address",
        )
        p.add_argument("--workers", type=int, default=2, help="workers of the local cluster")
        p.add_argument("--t-end", type=float, default=None, help="tracking time (s)")
        p.add_argument("--chunk", type=int, default=128, help="cells per task")
        p.add_argument(
            "--checkpoint", default=None, help="folder for finished chunks: a rerun with it resumes"
        )
        p.add_argument(
            "--no-deposition",
            action="store_true",
            help="independent cells (deposited cells are not obstacles)",
        )
        p.add_argument("--group", action="append", default=None, help="only this group label")
        p.add_argument("--out", default=f"outputs/{name}.json", help="JSON result")
        if name == "sweep":
            p.add_argument(
                "--param",
                action="append",
                required=True,
                metavar="T.K=V1,V2",
                help="a parameter and its values, repeatable (a grid)",
            )
    p = add("export", cmd_export, "write the layout as a mask drawing (.dxf .gds .oas) or .svg")
    p.add_argument("out", help="output file; its extension picks the format")
    p.add_argument("--units", default="um", help="DXF drawing unit (um, mm, ...)")
    p.add_argument(
        "--no-exact-labels",
        action="store_true",
        help="GDS/OASIS: leave out the documentation layer 255/255 of exact shapes",
    )
    p = sub.add_parser("report", help="print an ensemble's or sweep's JSON as Markdown")
    p.add_argument("result", help="JSON file written by ensemble or sweep")
    p.set_defaults(fn=cmd_report)
    return ap


def main(argv=None) -> int:
    from flowfem.errors import ParameterError

    a = parser().parse_args(argv)
    level = logging.WARNING if a.quiet else (logging.DEBUG if a.verbose else logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if a.cache:
        os.environ["BACTOSIM_CACHE"] = a.cache
    if a.quiet:
        os.environ["BACTOSIM_QUIET"] = "1"  # no progress bars
    try:
        a.fn(a)
    except ParameterError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
