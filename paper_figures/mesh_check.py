"""Mesh check: do cells follow the same paths on a case's mesh and on the 2x finer one?

A field error of 1 % can move a cell to the other side of a dividing streamline, so the mesh
the statistics use is checked on trajectories, in the run itself (issue 17, item 2):

* the case's field and the field on the mesh with every size halved (``[mesh].refine = 2``,
  :func:`flowfem.mesh.refined`: the defaulted sizes and the layout's refinement zones
  included) are solved (or loaded from the cache);
* a subset of the case's cells, seeded as the case seeds them, is tracked deterministically
  from the same starts on both (the case's own ``[track]`` settings; a Brownian case's probes
  use adaptive Dormand-Prince at ``rtol`` 1e-6, whose error is far below the target);
* per probe, the **path distance**: the symmetric Hausdorff distance between the two
  polylines of saved positions (each saved point's distance to the other path's segments),
  so a timing error along the same path does not count; the arrival time's relative change
  and the two end statuses are recorded beside it. The probes save every ``CHORD_UM / U_max``
  (``U_max`` the field's largest node speed): a chord c of a path curving at radius R
  departs from it by c^2 / (8 R), 0.008 um at c = 0.25 um and R = 1 um, where the case's own
  save interval (a quarter row, 2 ms in the sieve) would let chords of several um, and
  their sagitta, pass for path differences.

**Rule:** the mesh *passes* when every probe's path distance is at most ``target_um``
(0.1 um) and every probe ends with the same status on both meshes.

**Why a mesh fails**, measured beside the rule: where each probe's path first parts from the
finer mesh's by more than the target (``parting_um``, a saved position of the case mesh's
path), and the path distance made by starting the probe ``SHIFT_NM`` (1 nm) to the side of
the flow on the case's own mesh (``start_shift_um``). A 1 nm shift is far below any mesh's
path error, so a shift distance above the target means the path amplifies start errors
beyond what any mesh settles (chaos), and one far below it means the difference between the
meshes is the coarse mesh's field error, carried (and amplified by the shift's ratio) along
the path.

Rod paths among posts are chaotic (``docs/dld_lattices.md``; in issue 16's check run a
1e-18 m change of the start grew to 0.38 um within 30 rows): no mesh makes them pointwise
reproducible, so a lattice's
probes are its spheres (``groups``), and the mesh's effect on rod statistics is the error
budget's paired mesh term (:mod:`paper_figures.error_budget`).

Usage: ``python -m paper_figures.mesh_check --out outputs/report [--case sieve_trap
--count 4] [--case lattice_circular --groups "beta = 1" --rows 30]``
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cases import load_case
from cases.plan import plan_run
from flowfem.geometry import UM
from flowfem.provenance import atomic_write_text, git_hash

log = logging.getLogger("paper_figures.mesh_check")
TARGET_UM = 0.1
FACTOR = 2.0
CHORD_UM = 0.25  # the probes' largest distance between saves
SHIFT_NM = 1.0  # the start shift of the sensitivity probe (see the module docstring)
# deterministic probes of a Brownian case: adaptive, error far below the target
PROBE_TRACK = {"integrator": "dopri5", "dt": None, "rtol": 1e-6, "brownian": False}


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of the points ``q`` to the segments ``[a, b]`` (row by row)."""
    ab = b - a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    s = np.clip(np.einsum("ij,ij->i", q - a, ab) / ab2, 0.0, 1.0)
    return np.linalg.norm(q - (a + s[:, None] * ab), axis=1)


def point_segment_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The distance of each of ``points`` (P, 3) to the polyline ``path`` (M, 3), M >= 1.

    Exact, by a k-d tree of the path's vertices: a segment of length ``l`` whose nearest
    point lies at ``D`` from ``p`` has an end within ``D + l / 2`` of ``p``, and ``D`` is at
    most the distance ``d0`` to the nearest vertex; so the segments at the vertices within
    ``d0 + l_max / 2`` hold the nearest point."""
    from scipy.spatial import cKDTree

    tree = cKDTree(path)
    d0, _ = tree.query(points)
    if len(path) == 1:
        return d0
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    near = tree.query_ball_point(points, d0 + 0.5 * seg.max())
    out = d0.copy()
    last = len(path) - 2
    for k, verts in enumerate(near):
        v = np.asarray(verts)
        segs = np.unique(np.concatenate([v[v <= last], v[v > 0] - 1]))
        q = np.broadcast_to(points[k], (len(segs), 3))
        out[k] = min(out[k], _segment_distance(q, path[segs], path[segs + 1]).min())
    return out


def path_distance(x: np.ndarray, y: np.ndarray) -> float:
    """Symmetric Hausdorff distance (m) between two saved paths (T, 3), NaN saves dropped."""
    x = x[np.isfinite(x).all(axis=1)]
    y = y[np.isfinite(y).all(axis=1)]
    if len(x) == 0 or len(y) == 0:
        return float("nan")
    return float(max(point_segment_distance(x, y).max(), point_segment_distance(y, x).max()))


def _field_record(cf) -> dict:
    keep = ("dofs", "tets", "solve_s", "mesh_s")
    return {k: cf.info[k] for k in keep if k in cf.info} | {"cached": cf.from_cache}


def _path(res, c: int) -> np.ndarray:
    """Cell ``c``'s saved positions and its final one: a cell that left is saved as NaN
    after its last save inside, and its final position (the last point inside, at the port)
    closes the path, so two paths that leave through the same port end together rather than
    at their last saves, a timing error apart."""
    end = res.final_position[c] if res.final_position is not None else res.position[c, -1]
    return np.vstack([res.position[c], end[None]])


def parting_point(x: np.ndarray, y: np.ndarray, target: float):
    """The first point of path ``x`` (T, 3) farther than ``target`` (m) from path ``y``, in
    um, or ``None`` when none is (NaN saves dropped)."""
    x = x[np.isfinite(x).all(axis=1)]
    y = y[np.isfinite(y).all(axis=1)]
    if len(x) == 0 or len(y) == 0:
        return None
    far = np.flatnonzero(point_segment_distance(x, y) > target)
    return None if len(far) == 0 else [float(v) for v in x[far[0]] / UM]


def compare(base, fine, target_um: float = TARGET_UM) -> list[dict]:
    """Per probe: path distance (um), where the paths part (um, the case mesh's path; see
    :func:`parting_point`), arrival-time change and both statuses; ``base`` and ``fine`` are
    the two :class:`tracker.Result` of the same cells."""
    rows = []
    names_b, names_f = base.status_names, fine.status_names
    for c in range(base.n_cells):
        xb, xf = _path(base, c), _path(fine, c)
        d = path_distance(xb, xf) / UM
        tb, tf = float(base.t_final[c]), float(fine.t_final[c])
        rows.append(
            {
                "path_distance_um": d,
                "start_distance_um": float(
                    np.linalg.norm(base.position[c, 0] - fine.position[c, 0]) / UM
                ),
                "t_final_rel_change": (tf - tb) / tb if tb > 0 else float("nan"),
                "parting_um": parting_point(xb, xf, target_um * UM),
                "status": [names_b[c], names_f[c]],
                "passed": bool(d <= target_um and names_b[c] == names_f[c]),
            }
        )
    return rows


def side_shift(field, x: np.ndarray, shift: float) -> np.ndarray:
    """Starts ``x`` (N, 3) moved by ``shift`` (m) to the side of the flow: across the
    in-plane velocity of ``field`` at each start (along y where it has none)."""
    u = np.asarray(field.velocity(x), dtype=float)
    n = np.column_stack([-u[:, 1], u[:, 0], np.zeros(len(x))])
    norm = np.linalg.norm(n, axis=1)
    ok = np.isfinite(norm) & (norm > 0)
    n[ok] /= norm[ok, None]
    n[~ok] = (0.0, 1.0, 0.0)
    return x + shift * n


def start_shift_distances(run, field, base) -> list[float]:
    """Per cell of ``run``: the path distance (um) between ``base`` (its result in ``field``)
    and the same cells started ``SHIFT_NM`` to the side (:func:`side_shift`), in ``field``."""
    moved = replace(run, x=side_shift(field, run.x, SHIFT_NM * 1e-9))
    shifted = moved.simulate(field)
    return [path_distance(_path(base, c), _path(shifted, c)) / UM for c in range(base.n_cells)]


def probe_save_interval(case) -> float:
    """The probes' save interval (s): at most ``CHORD_UM`` of travel at the field's largest
    speed, and at most the case's own interval."""
    from tracker.step_guard import device_speeds

    own = case.spec["track"].get("save_every_s") or np.inf
    field = case.field().field
    speeds = device_speeds(getattr(field, "cell_field", field))
    if speeds is None:
        raise ValueError(f"{case.name}: the field has no node velocities to bound the chords")
    return float(min(own, CHORD_UM * UM / speeds[0]))


def field_numbers(case, base, fine) -> dict:
    """Headline numbers of the field itself on both meshes, ``name -> [case mesh, finer]``:
    a sieve's aperture flux share (:func:`cases.sieve.aperture_flux_fraction`), a lattice's
    pure-gradient flow angle (deg)."""
    builder = case.spec["layout"]["builder"]
    if builder == "sieve_trap":
        from cases.sieve import aperture_flux_fraction

        share = [aperture_flux_fraction(cf.field, cf.layout) for cf in (base, fine)]
        return {"aperture_flux_fraction": share}
    if builder == "dld_lattice":
        return {
            "pure_gradient_angle_deg": [cf.info["pure_gradient_angle_deg"] for cf in (base, fine)]
        }
    return {}


def _is_lattice(name, preset) -> bool:
    """True for a ``dld_lattice`` case: the only kind whose probes take rows and groups."""
    return load_case(name, preset).spec["layout"]["builder"] == "dld_lattice"


def cases_of(name, preset=None, rows=None, factor=FACTOR, overrides=None):
    """The case :func:`check_case` checks and its finer version: ``(case, finer)``."""
    over = dict(overrides or {})
    if rows is not None:
        over["layout"] = over.get("layout", {}) | {"rows": int(rows)}
    case = load_case(name, preset, over)
    return case, case.with_overrides({"mesh": {"refine": float(factor)}})


def check_case(
    name: str,
    *,
    preset=None,
    count: int = 4,
    groups=None,
    rows: int | None = None,
    factor: float = FACTOR,
    target_um: float = TARGET_UM,
    overrides: dict | None = None,
) -> dict:
    """The mesh check of case ``name`` (a bundled name or a path; see the module docstring):
    ``count`` probes per group in ``groups`` (default all), a lattice tracked for ``rows`` rows
    (default the case's), ``overrides`` merged over the case."""
    t0 = time.perf_counter()
    case, finer = cases_of(name, preset, rows, factor, overrides)
    track = case.spec["track"]
    probe_kw = PROBE_TRACK if track.get("brownian", False) else {}
    save = probe_save_interval(case)
    plan = plan_run(case, count=count, groups=groups, overrides=probe_kw | {"save_every": save})
    fine_cf = finer.field()
    out = {
        "case": case.name,
        "preset": case.preset,
        "factor": factor,
        "target_um": target_um,
        "rule": "passed when every probe's path distance is <= target_um and its status agrees",
        "start_shift_nm": SHIFT_NM,
        "track": {k: v for k, v in probe_kw.items() if v is not None} or "the case's [track]",
        "save_every_s": save,
        "rows": case.spec["layout"].get("rows"),
        "base_field": _field_record(plan.field),
        "fine_field": _field_record(fine_cf),
        "groups": {},
    }
    for g in plan.groups:
        probes = []
        for chunk in g.chunks:
            run = plan.chunk_run(g, chunk)
            base = run.simulate(plan.field.field)
            rows = compare(base, run.simulate(fine_cf.field), target_um)
            for r, d in zip(rows, start_shift_distances(run, plan.field.field, base), strict=True):
                r["start_shift_um"] = d
            probes += rows
        out["groups"][g.label] = probes
        worst = max(p["path_distance_um"] for p in probes)
        log.info(
            "%s / %s: %d probes, largest path distance %.3g um", name, g.label, len(probes), worst
        )
    out["field_numbers"] = field_numbers(case, plan.field, fine_cf)
    every = _probes(out)
    out["max_path_distance_um"] = max(p["path_distance_um"] for p in every)
    out["passed"] = all(p["passed"] for p in every)
    out["wall_s"] = time.perf_counter() - t0
    return out


def section(data: dict) -> list[str]:
    """The report's mesh-check section, every number and verdict from ``data``."""
    checks = data["checks"]
    target = {c["target_um"] for c in checks}
    lines = [
        "## Mesh check: the paths on each case's mesh against the 2x finer mesh",
        "",
        f"Data: `mesh_check.json` (commit {data['commit']}). Probes are seeded as the case "
        "seeds its cells and tracked deterministically on both meshes; the path distance is "
        "the symmetric Hausdorff distance of the two saved paths. Rule: a mesh passes when "
        f"every probe's path distance is at most {', '.join(f'{t:g}' for t in sorted(target))} "
        "um and every probe ends with the same status on both." + _shift_sentence(checks),
        "",
        "| case | groups | probes | DOFs (case / finer) | largest path distance (um) | "
        "largest, case mesh, start shifted to the side (um) | statuses differ | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        probes = _probes(c)
        differ = sum(p["status"][0] != p["status"][1] for p in probes)
        dofs = f"{c['base_field'].get('dofs', '?')} / {c['fine_field'].get('dofs', '?')}"
        verdict = "passes" if c["passed"] else "fails"
        shift = _largest_shift(c)
        lines.append(
            f"| `{c['case']}` | {', '.join(c['groups'])} | {len(probes)} | {dofs} | "
            f"{c['max_path_distance_um']:.3g} | {'-' if shift is None else f'{shift:.3g}'} | "
            f"{differ} | {verdict} |"
        )
    numbers = [(c["case"], k, v) for c in checks for k, v in c.get("field_numbers", {}).items()]
    if numbers:
        lines += [
            "",
            "| case | field number | case mesh | finer mesh | change on refining (of the finer) |",
        ]
        lines += ["|---|---|---|---|---|"]
        for case, k, (a, b) in numbers:
            name = k.replace("_", " ")
            lines.append(f"| `{case}` | {name} | {a:.4g} | {b:.4g} | {(b - a) / b:+.2%} |")
    failed = [c for c in checks if not c["passed"]]
    lines += [""]
    if failed:
        lines += [
            "Failing: "
            + ", ".join(f"`{c['case']}` ({c['max_path_distance_um']:.3g} um)" for c in failed)
            + ". Their statistics come from a mesh on which a probe's path moved by more than "
            "the target when the mesh was refined, or ended otherwise: an error the "
            "statistical intervals above do not include.",
            "",
        ]
        lines += [why for c in failed if (why := _why_failed(c))]
        lines += [""] if lines[-1] else []
    else:
        lines += ["Every checked mesh passes.", ""]
    return lines


def _shift_sentence(checks) -> str:
    """The report's sentence on the start-shift column (``""`` for data without it)."""
    shifts = {c["start_shift_nm"] for c in checks if "start_shift_nm" in c}
    if len(shifts) != 1:
        return ""
    return (
        f" Beside it, the probes started {shifts.pop():g} nm to the side of the flow on the "
        "case mesh: how much their paths amplify a start error."
    )


def _probes(check: dict) -> list[dict]:
    """Every probe of a check, all its groups together."""
    return [p for ps in check["groups"].values() for p in ps]


def _largest_shift(check: dict):
    """The largest start-shift path distance (um) of a check, ``None`` in data without it."""
    d = [p["start_shift_um"] for p in _probes(check) if "start_shift_um" in p]
    return max(d) if d else None


def _why_failed(check: dict) -> str:
    """The report's sentence on why a check failed, by the rule of the module docstring:
    where the worst probe's paths part, and whether a 1 nm start shift moves paths by more
    than the target (``""`` for data without the sensitivity probe)."""
    shift = _largest_shift(check)
    if shift is None:
        return ""
    worst = max(_probes(check), key=lambda p: p["path_distance_um"])
    target = check["target_um"]
    nm = check.get("start_shift_nm", SHIFT_NM)
    where = worst.get("parting_um")
    text = f"`{check['case']}`: "
    if where is not None:
        text += (
            f"the worst probe's path first parts from the finer mesh's by more than {target:g} "
            f"um at ({', '.join(f'{v:.1f}' for v in where)}) um. "
        )
    if shift > target:
        text += (
            f"A {nm:g} nm start shift moves a path by up to {shift:.3g} um on the case's own "
            f"mesh, more than the target: these paths amplify any start or field error "
            "beyond what a finer mesh settles, and a pointwise path check cannot pass."
        )
    else:
        text += (
            f"A {nm:g} nm start shift moves a path by at most {shift:.3g} um on the case's own "
            f"mesh, below the target: the paths are not chaotic (a start error grows up to "
            f"{shift / (nm * 1e-3):.3g}x along them), and the difference is the case mesh's "
            "field error carried along the path."
        )
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", default="outputs/report")
    ap.add_argument("--case", action="append", help="a case to check (repeatable)")
    ap.add_argument(
        "--groups", action="append", help="the probes' groups in the dld_lattice cases only"
    )
    ap.add_argument("--preset", default=None)
    ap.add_argument("--count", type=int, default=4, help="probes per group")
    ap.add_argument(
        "--rows", type=int, default=None, help="rows tracked, in the dld_lattice cases only"
    )
    ap.add_argument(
        "--fields-only",
        action="store_true",
        help="only solve (or find in the cache) the finer fields, tracking nothing: make "
        "reproduce does this for the lattices while the tracker compiles on the other core",
    )
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")
    logging.getLogger("skfem").setLevel(logging.WARNING)
    if a.fields_only:
        for name in a.case or ["sieve_trap"]:
            _, finer = cases_of(name, a.preset, a.rows if _is_lattice(name, a.preset) else None)
            log.info("finer field of %s: %r", name, finer.field())
        return
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    checks = []
    for name in a.case or ["sieve_trap"]:
        lattice = _is_lattice(name, a.preset)
        checks.append(
            check_case(
                name,
                preset=a.preset,
                count=a.count,
                groups=a.groups if lattice else None,
                rows=a.rows if lattice else None,
            )
        )
        # written after every case: a failure later does not lose the checks done
        data = {"commit": git_hash(), "preset": a.preset, "checks": checks}
        data["wall_s"] = sum(c["wall_s"] for c in checks)
        atomic_write_text(out / "mesh_check.json", json.dumps(data, indent=1))
    for c in checks:
        print(f"{c['case']}: largest path distance {c['max_path_distance_um']:.3g} um, "
              f"{'passes' if c['passed'] else 'fails'}")  # fmt: skip


if __name__ == "__main__":
    main()
