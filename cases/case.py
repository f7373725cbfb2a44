"""A case study: its file, field, cells and run.

>>> case = load_case("sieve_trap")                 # doctest: +SKIP
>>> runs = case.run()                              # doctest: +SKIP
>>> runs["E. coli"].result.status_names            # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flowfem.errors import ParameterError
from flowfem.geometry import UM, SieveTrapParams
from tracker import CellShape, Deposition, Physics, Result

from .build import CaseField, case_field, make_layout
from .plan import plan_run
from .schema import merge, read_case

log = logging.getLogger(__name__)
HERE = Path(__file__).parent


def case_path(name_or_path) -> Path:
    """A case folder or file, or the name of a bundled case (``cases/<name>/case.toml``)."""
    p = Path(name_or_path)
    if p.exists():
        return p / "case.toml" if p.is_dir() else p
    bundled = HERE / str(name_or_path) / "case.toml"
    if bundled.exists():
        return bundled
    known = sorted(d.name for d in HERE.iterdir() if (d / "case.toml").exists())
    raise ParameterError("case", str(name_or_path), f"a case file, folder or one of {known}")


def load_case(name_or_path, preset: str | None = None, overrides: dict | None = None) -> Case:
    """Read and validate a case (see :mod:`cases.schema`); ``overrides`` is merged last."""
    path = case_path(name_or_path)
    case = Case(read_case(path, preset, overrides), path)
    case.layout()  # the builder checks its parameters now, not at the first solve
    return case


@dataclass
class GroupRun:
    """The run of one cell group: its shape, seeding and :class:`tracker.Result`."""

    label: str
    shape: CellShape
    result: Result
    seeds: np.ndarray
    wall_s: float


@dataclass
class Case:
    spec: dict
    path: Path
    _field: CaseField | None = field(default=None, repr=False)
    _layout: object = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.spec["case"]["name"]

    @property
    def preset(self):
        return self.spec["_source"]["preset"]

    def digest(self) -> str:
        """Content hash of the merged case (what makes two runs comparable)."""
        body = {k: v for k, v in self.spec.items() if k != "_source"}
        if self.spec["layout"].get("builder") == "file":  # the drawing's bytes, not its name
            from flowfem.cad.files import DrawingParams

            body["_drawing_sha256"] = self.layout().params_of(DrawingParams).sha256
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]

    def with_overrides(self, overrides: dict) -> Case:
        from .schema import validate

        spec = merge({k: v for k, v in self.spec.items() if k != "_source"}, overrides)
        validate(spec, where=f"{self.path} + overrides")
        spec["_source"] = self.spec["_source"]
        return Case(spec, self.path)

    def layout(self):
        if self._layout is None:  # a drawing is read (and its warnings logged) once
            self._layout = make_layout(self.spec)
        return self._layout

    def field(self, *, force: bool = False) -> CaseField:
        if self._field is None or force:
            self._field = case_field(self.spec, force=force, layout=self.layout())
        return self._field

    # ---------------------------------------------------------------- cells and physics
    def shapes(self) -> list[tuple[str, CellShape]]:
        out = []
        for _i, g in enumerate(self.spec["cells"]):
            label = g.get("label", f"beta = {g['beta']:g}")
            kw = {"density": g["density_kg_m3"]} if "density_kg_m3" in g else {}
            out.append((label, CellShape(a=g["a_um"] * UM, beta=float(g["beta"]), **kw)))
        labels = [lab for lab, _ in out]
        if len(set(labels)) != len(labels):
            raise ParameterError("[[cells]].label", labels, "distinct labels")
        return out

    def physics(self) -> Physics:
        p = self.spec.get("physics", {})
        return Physics(
            pressure_gradient=p.get("pressure_gradient", True),
            gravity=p.get("gravity", True),
            near_wall=p.get("near_wall", False),
            overdamped_inertia=p.get("overdamped_inertia", "consistent"),
        )

    def deposition(self, layout) -> Deposition | None:
        d = self.spec.get("deposition")
        if d is None:
            return None
        region = None
        if d.get("region", "none") == "aperture":
            sieve = layout.spec
            if not isinstance(sieve, SieveTrapParams):
                raise ParameterError("[deposition].region", "aperture", "a sieve_trap layout")
            xa, ya = sieve.aperture_x, sieve.sieve_center[1]
            h = d.get("region_half_um", 3.0) * UM
            region = ((xa - h, ya - h, 0.0), (xa + h, ya + h, layout.height))
        return Deposition(
            speed=d.get("speed_um_s", 1.0) * UM,
            duration=d.get("duration_s", 1e-3),
            region=region,
            contact_gap=d.get("contact_gap_um", 0.0) * UM,
        )

    def track_kwargs(self, layout) -> dict:
        t = self.spec["track"]
        kw = dict(
            model=t.get("model", "overdamped"),
            integrator=t.get("integrator"),
            rtol=t.get("rtol", 1e-6),
            dt=t.get("dt_s"),
            brownian=t.get("brownian", False),
            save_every=t.get("save_every_s"),
            physics=self.physics(),
            walls=None if t.get("walls", "field") == "none" else t.get("walls", "field"),
            contact=t.get("contact", "projection"),
            wall_shape=t.get("wall_shape"),
            max_steps=t.get("max_steps", 2_000_000),
            deposition=self.deposition(layout),
        )
        return kw

    # ---------------------------------------------------------------- run
    def run(self, *, groups=None, count=None, progress=True, **overrides) -> dict[str, GroupRun]:
        """Seed and track every cell group (or the labels in ``groups``).

        ``count`` replaces ``[seeding].count``; other keywords replace the
        :func:`tracker.simulate` arguments built from ``[track]`` (e.g. ``model``). The cells
        are planned by :func:`cases.plan.plan_run` and tracked in chunks of
        :data:`cases.plan.CHUNK` cells: a cell's trajectory equals
        :func:`cases.ensemble.run_ensemble`'s for the same seed.
        """
        plan = plan_run(self, count=count, groups=groups, overrides=overrides)
        fld = plan.field.field
        out = {}
        for g in plan.groups:
            t0 = time.perf_counter()
            parts = []
            for chunk in g.chunks:
                parts.append(plan.chunk_run(g, chunk).simulate(fld))
                if progress:
                    log.info("%s / %s: %d of %d cells", self.name, g.label, chunk.hi, g.n)
            res = parts[0] if len(parts) == 1 else concat_results(parts)
            wall = time.perf_counter() - t0
            out[g.label] = GroupRun(g.label, shape=g.shape, result=res, seeds=g.x, wall_s=wall)
        return out


def concat_results(parts: list[Result]) -> Result:
    """Join the Results of consecutive chunks of cells (same save times)."""
    first = parts[0]
    cat = lambda name: np.concatenate([getattr(r, name) for r in parts])  # noqa: E731
    stats = {}
    for k, v in first.stats.items():
        if isinstance(v, np.ndarray):
            stats[k] = np.concatenate([r.stats[k] for r in parts])
        elif isinstance(v, (int, float)):
            stats[k] = sum(r.stats[k] for r in parts)
        else:
            stats[k] = v
    return Result(
        t=first.t,
        position=cat("position"),
        velocity=cat("velocity"),
        orientation=cat("orientation"),
        quaternion=cat("quaternion"),
        angular_velocity=cat("angular_velocity"),
        status=cat("status"),
        t_final=cat("t_final"),
        stats=stats,
        settings=first.settings,
        final_position=cat("final_position"),
        final_orientation=cat("final_orientation"),
        contact=None if first.contact is None else cat("contact"),
        exit_port=None if first.exit_port is None else sum((r.exit_port for r in parts), []),
    )
