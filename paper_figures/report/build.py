"""The whole report: :func:`build` reads the JSON files of a run, writes the sections it has
data for in their order (trapping, sorting, tilt sweep, critical diameter, the lattice
sections of :mod:`paper_figures.lattice_report`, the mesh check of
:mod:`paper_figures.mesh_check`, the error budgets of :mod:`paper_figures.trapping_budget`,
:mod:`paper_figures.error_budget` and :mod:`paper_figures.dc_budget`, the outcomes of
:mod:`paper_figures.model_outcomes`, the figures) into ``report.md``, and
:func:`main` is the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .figures import figures_section
from .sorting import sorting_section
from .sweeps import critical_section, tilt_section
from .trapping import trapping_section


def _lattice_parts(sources, data):
    from .. import lattice_report as lr

    parts = []
    if "lattice_sorting" in sources:
        parts += lr.critical_section(sources["lattice_sorting"], data)
        if "lattice_sorting_beads" in sources:
            parts += lr.rules_section(sources["lattice_sorting"], sources["lattice_sorting_beads"])
    if "lattice_designs" in sources:
        parts += lr.designs_section(sources["lattice_designs"], data)
    if "lattice_tilt" in sources:
        parts += lr.tilt_section(sources["lattice_tilt"], data)
    return parts


def _trust_parts(sources):
    """The mesh check, the error budgets and the inertial-against-overdamped outcomes, where
    run."""
    from .. import dc_budget, error_budget, mesh_check, model_outcomes, trapping_budget

    parts = []
    if "mesh_check" in sources:
        parts += mesh_check.section(sources["mesh_check"])
    for name, mod in (
        ("trapping_budget", trapping_budget),
        ("error_budget", error_budget),
        ("dc_budget", dc_budget),
    ):
        if name in sources:
            parts += mod.section(sources[name]).splitlines() + [""]
    if "dc_budget_grid" in sources:
        parts += dc_budget.grid_section(sources["dc_budget_grid"]).splitlines() + [""]
    if "model_outcomes" in sources:
        parts += model_outcomes.section(sources["model_outcomes"]).splitlines() + [""]
    return parts


def build(data: Path, figs: Path | None = None) -> Path:
    """Write ``data/report.md`` from the JSON files in ``data`` (and the figure scripts'
    data in ``figs``); return its path. FileNotFoundError when ``data`` holds none."""
    parts = ["# Report: the paper's cases, reproduced and extended", ""]
    sources = {}
    names = ("trapping", "sorting_designs", "sorting_tilt", "sorting_critical")
    names += ("lattice_sorting", "lattice_sorting_beads", "lattice_designs", "lattice_tilt")
    names += ("trapping_budget", "error_budget", "dc_budget", "dc_budget_grid")
    names += ("model_outcomes", "mesh_check")
    for name in names:
        p = data / f"{name}.json"
        if p.exists():
            sources[name] = json.loads(p.read_text())
    if not sources:
        raise FileNotFoundError(f"no report data in {data}: run paper_figures.trapping/sorting")
    pre = {s.get("preset") or "default" for s in sources.values()}
    wall = {k: v.get("wall_s", float("nan")) for k, v in sources.items()}
    parts += [
        f"Preset: {', '.join(sorted(pre))}. Compute time per part (s): "
        + ", ".join(f"{k} {v:.0f}" for k, v in wall.items()),
        "",
    ]
    if "trapping" in sources:
        parts += trapping_section(sources["trapping"])
    if "sorting_designs" in sources:
        parts += sorting_section(sources["sorting_designs"])
    if "sorting_tilt" in sources:
        parts += tilt_section(sources["sorting_tilt"], data)
    if "sorting_critical" in sources:
        parts += critical_section(sources["sorting_critical"], data)
    parts += _lattice_parts(sources, data)
    parts += _trust_parts(sources)
    if figs is not None and figs.exists():
        parts += figures_section(figs)
    out = data / "report.md"
    out.write_text("\n".join(parts))
    return out


def main(argv=None):
    from . import __doc__ as report_doc  # the package's: the rules and the usage

    ap = argparse.ArgumentParser(description=report_doc)
    ap.add_argument("--data", default="outputs/report")
    ap.add_argument("--figures", default="outputs/figures", help="the figure scripts' output")
    a = ap.parse_args(argv)
    print(f"wrote {build(Path(a.data), Path(a.figures))}")
