"""A case's layout, mesh and Stokes field, with the field cached by content hash.

The mesh is cached by :func:`flowfem.mesh.build_mesh`; the solved field is cached here under
``$BACTOSIM_CACHE/fields/<key>.npz``, the key hashing the mesh key, the flow rate, the
viscosity and the solver tolerance. A rerun loads both (``CaseField.from_cache``).

A ``dld_lattice`` case (:mod:`cases.lattice_case`) meshes its unit cell
(:func:`flowfem.lattice_mesh.build_lattice_mesh`, cached the same way), solves the periodic
Stokes problem (:func:`flowfem.periodic_stokes.solve_lattice`, AMG-preconditioned GMRES) and
caches the cell's :class:`~flowfem.field.FlowField`, keyed by the cell mesh's key, the mean
velocity and its direction, the viscosity and the tolerance; its
:attr:`CaseField.field` is the :class:`~flowfem.lattice_field.LatticeField` tracked for the
case's rows (rebuilt from the cell field with :func:`~flowfem.lattice_field.from_cell_field`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from flowfem.errors import ParameterError, check_range
from flowfem.field import FlowField
from flowfem.geometry import UM, post_array, sieve_trap, straight_channel
from flowfem.mesh import MeshSizes, build_mesh, default_cache_dir, refined
from flowfem.provenance import atomic_write_text
from flowfem.stokes import solve_stokes

from .lattice_case import LatticeLayout, dld_lattice

log = logging.getLogger(__name__)


def _from_file(**kwargs):
    from flowfem.cad.files import layout_from_file

    return layout_from_file(**kwargs)


BUILDERS = {
    "sieve_trap": sieve_trap,
    "post_array": post_array,
    "straight_channel": straight_channel,
    "file": _from_file,
    "dld_lattice": dld_lattice,
}
UL_MIN = 1e-9 / 60  # m^3/s per uL/min


def _si(key: str, value):
    """``chamber_radius_um = 80`` -> ``("chamber_radius", 8e-5)``; ``_deg`` -> radians;
    ``None`` (an override's "not set": TOML has no null) stays ``None``."""
    for suffix, scale in (("_um", UM), ("_deg", math.pi / 180)):
        if key.endswith(suffix):
            if value is None:
                return key[: -len(suffix)], None
            if isinstance(value, list):
                return key[: -len(suffix)], tuple(float(v) * scale for v in value)
            return key[: -len(suffix)], float(value) * scale
    return key, tuple(value) if isinstance(value, list) else value


def make_layout(case: dict):
    """The :class:`~flowfem.geometry.Layout` of ``case['layout']``."""
    import inspect

    from .schema import _suggest

    spec = dict(case["layout"])
    builder = BUILDERS[spec.pop("builder")]
    if builder is _from_file:
        from flowfem.cad.files import FILE_KEYS

        known = list(FILE_KEYS)
    else:
        known = [p for p in inspect.signature(builder).parameters if p != "name"]
    for key, value in spec.items():
        if _si(key, value)[0] not in known:
            # the file writes lengths with _um and angles with _deg
            spelled = {k: k for k in known} | {f"{k}_um": k for k in known}
            spelled |= {f"{k}_deg": k for k in known}
            raise ParameterError(
                f"[layout].{key}",
                value,
                f"a parameter of {builder.__name__}: {known} (lengths as <name>_um, angles "
                f"as <name>_deg)" + _suggest(key, spelled),
            )
    kwargs = dict(_si(k, v) for k, v in spec.items())
    kwargs.setdefault("name", case["case"]["name"])
    if builder is _from_file:
        kwargs["path"] = drawing_path(case)
    if builder is post_array and "post_axes" in kwargs:
        kwargs.setdefault("post_diameter", None)  # ellipses replace the default circle
    try:
        return builder(**kwargs)
    except ParameterError as e:  # name the key as the file writes it
        file_key = next((k for k, v in spec.items() if _si(k, v)[0] == e.name), None)
        if file_key is None:
            raise
        raise ParameterError(
            f"[layout].{file_key}",
            spec[file_key],
            e.allowed + (" (after conversion from um)" if file_key.endswith("_um") else ""),
        ) from None


def drawing_path(case: dict) -> Path:
    """The drawing of a ``builder = "file"`` case: ``[layout].path``, relative to the case
    file's folder."""
    p = case["layout"].get("path")
    if not isinstance(p, str) or not p:
        raise ParameterError("[layout].path", p, "the drawing's file name (relative to the case)")
    source = case.get("_source", {}).get("path")
    base = Path(source).parent if source else Path.cwd()
    return (base / p).resolve()


def _mesh_um(case: dict):
    """``(mesh table, um)``: ``um(key)`` is the table's ``key`` in metres, None if absent."""
    m = case.get("mesh", {})
    return m, (lambda k: m[k] * UM if k in m else None)


def _field_paths(cache_dir, key: str) -> tuple[Path, Path]:
    """The cached field ``fields/<key>.npz`` and its info ``.json``."""
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / "fields" / f"{key[:20]}.npz"
    return path, path.with_suffix(".json")


def clearance_path(field_path: Path) -> Path:
    """Where a cached field's clearance voxels are kept (:meth:`CaseField.store_clearance`)."""
    return field_path.with_name(field_path.stem + ".clearance.npz")


def _cached_info(path: Path, info_path: Path, t_mesh: float, mesh_from_cache: bool) -> dict:
    """The stored info of a cached field, with this load's mesh time and source."""
    info = json.loads(info_path.read_text()) if info_path.exists() else {}
    return info | {"mesh_s": t_mesh, "path": str(path), "mesh_from_cache": mesh_from_cache}


def _store(field, path: Path, info_path: Path, info: dict, mesh_from_cache: bool) -> dict:
    """Save a solved field and its info (atomically); the info with ``mesh_from_cache``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    field.save(path)
    atomic_write_text(info_path, json.dumps(info))
    return info | {"mesh_from_cache": mesh_from_cache}


def mesh_sizes(case: dict) -> MeshSizes:
    m, um = _mesh_um(case)
    return MeshSizes(
        h_max=um("h_max_um"), h_obstacle=um("h_obstacle_um"), grading=m.get("grading", 0.4)
    )


@dataclass
class CaseField:
    """The solved field of a case and how it was obtained."""

    layout: object
    field: FlowField  # a LatticeField for a dld_lattice case
    key: str
    from_cache: bool
    info: dict

    def store_clearance(self) -> bool:
        """Build the field's wall-clearance voxels (one wall query per voxel) and keep them
        next to the cached field, so that every later load has them; True when written. A
        lattice field builds its own small grid and is left alone (False)."""
        if isinstance(self.field, FlowField) and self.field.has_walls and "path" in self.info:
            target = clearance_path(Path(self.info["path"]))
            if not target.exists():
                self.field.save_clearance(target)
            return True
        return False

    def __repr__(self):
        src = "cached" if self.from_cache else f"solved in {self.info.get('solve_s', 0):.1f} s"
        n = getattr(self.field, "cell_field", self.field).n_elements
        return f"CaseField({self.layout.name!r}, {n} tets, {src}, key={self.key[:12]})"


def field_key(mesh_key: str, case: dict) -> str:
    f = case["flow"]
    spec = {
        "mesh": mesh_key,
        "flow_rate_ul_min": f["flow_rate_ul_min"],
        "viscosity_pa_s": f.get("viscosity_pa_s", 8.88e-4),
        "solver_rtol": f.get("solver_rtol", 1e-9),
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def case_field(case: dict, *, cache_dir=None, force: bool = False, layout=None) -> CaseField:
    """Mesh and solve ``case`` (or load both from the cache); ``layout``: its layout if
    already built."""
    layout = make_layout(case) if layout is None else layout
    if isinstance(layout, LatticeLayout):
        return lattice_case_field(case, layout, cache_dir=cache_dir, force=force)
    t0 = time.perf_counter()
    m, _ = _mesh_um(case)
    mesh_layout, sizes = refined(layout, mesh_sizes(case), m.get("refine", 1.0))
    dm = build_mesh(mesh_layout, sizes, cache_dir=cache_dir, force=force)
    t_mesh = time.perf_counter() - t0
    key = field_key(dm.key, case)
    path, info_path = _field_paths(cache_dir, key)
    if path.exists() and not force:
        field = FlowField.load(path)
        field.load_clearance(clearance_path(path))
        log.info("field %s loaded from cache %s", layout.name, path)
        info = _cached_info(path, info_path, t_mesh, dm.from_cache)
        return CaseField(layout, field, key, True, info)
    f = case["flow"]
    t1 = time.perf_counter()
    sol = solve_stokes(
        dm,
        flow_rate=f["flow_rate_ul_min"] * UL_MIN,
        viscosity=f.get("viscosity_pa_s", 8.88e-4),
        rtol=f.get("solver_rtol", 1e-9),
    )
    field = sol.field()
    d = sol.diagnostics
    info = {
        "mesh_s": t_mesh,
        "solve_s": time.perf_counter() - t1,
        "dofs": d.n_dofs,
        "iterations": d.iterations,
        "mass_balance": d.mass_balance,
        "tets": dm.quality.n_elements,
        "path": str(path),
    }
    info = _store(field, path, info_path, info, dm.from_cache)
    log.info("solved %s: %d DOFs in %.1f s", layout.name, d.n_dofs, info["solve_s"])
    return CaseField(layout, field, key, False, info)


# GMRES + AMG: about 1 s on a 24k-DOF cell, several times faster than the direct solve
LATTICE_SOLVER = "amg"


def lattice_field_key(mesh_key: str, case: dict) -> str:
    """Content hash of a lattice cell's field: the cell mesh, the mean velocity and its
    direction, the viscosity, the tolerance and the solver (not the rows tracked)."""
    f = case["flow"]
    spec = {
        "builder": "dld_lattice",
        "lattice_mesh": mesh_key,
        "mean_velocity_um_s": f["mean_velocity_um_s"],
        "direction_deg": f.get("direction_deg", 0.0),
        "viscosity_pa_s": f.get("viscosity_pa_s", 8.88e-4),
        "solver_rtol": f.get("solver_rtol", 1e-9),
        "solver": LATTICE_SOLVER,
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()


def lattice_case_field(
    case: dict, layout: LatticeLayout, *, cache_dir=None, force: bool = False
) -> CaseField:
    """:func:`case_field` of a ``dld_lattice`` case (see the module docstring).

    ``CaseField.key`` hashes the cell field's key and the rows (the field tracked for other
    rows is another field to the ensemble's workers); ``info``: ``permeability_m2`` K (2x2),
    ``pure_gradient_angle_deg`` (the flow angle of a pressure gradient along x),
    ``forcing_pa_m``, ``direction_error_deg``, ``dofs``, ``iterations``, ``solve_s``,
    ``mesh_s``, ``tets``, ``section_flux_imbalance_rms`` (plane integrals: the mesh's
    weak-divergence error), ``conservative_flux_imbalance`` (the conservative fluxes through
    the gaps and faces: the solver's residual; :mod:`flowfem.lattice_flux`)."""
    from flowfem.lattice_field import from_cell_field
    from flowfem.lattice_mesh import build_lattice_mesh, resolve_sizes
    from flowfem.periodic_stokes import solve_lattice

    m, um = _mesh_um(case)
    t0 = time.perf_counter()
    # [mesh].refine divides the resolved sizes (refine = 1: the same sizes, the same key)
    factor = check_range("[mesh].refine", m.get("refine", 1.0), 1.0, 8.0)
    sizes = resolve_sizes(
        layout.lattice, um("h_max_um"), um("h_obstacle_um"), m.get("grading", 0.4)
    )
    lm = build_lattice_mesh(
        layout.lattice,
        h_max=sizes.h_max / factor,
        h_post=sizes.h_post / factor,
        grading=sizes.grading,
        cache_dir=cache_dir,
        use_cache=not force,
    )
    t_mesh = time.perf_counter() - t0
    cell_key = lattice_field_key(lm.key, case)
    rows = layout.spec.n_rows
    key = hashlib.sha256(f"{cell_key}:rows={rows}".encode()).hexdigest()
    path, info_path = _field_paths(cache_dir, cell_key)
    if path.exists() and not force:
        field = from_cell_field(FlowField.load(path), rows=rows)
        log.info("lattice field %s loaded from cache %s", layout.name, path)
        info = _cached_info(path, info_path, t_mesh, lm.from_cache)
        return CaseField(layout, field, key, True, info)
    f = case["flow"]
    angle = math.radians(f.get("direction_deg", 0.0))
    t1 = time.perf_counter()
    sol = solve_lattice(
        lm,
        viscosity=f.get("viscosity_pa_s", 8.88e-4),
        mean_velocity=f["mean_velocity_um_s"] * UM,
        direction=(math.cos(angle), math.sin(angle)),
        solver=LATTICE_SOLVER,
        rtol=f.get("solver_rtol", 1e-9),
    )
    cell_field = sol.field()
    t_solve = time.perf_counter() - t1
    d = sol.diagnostics
    info = {
        "mesh_s": t_mesh,
        "solve_s": t_solve,
        "dofs": d["n_dofs"],
        "iterations": d["iterations"],
        "tets": lm.quality.n_elements,
        "permeability_m2": sol.permeability.tolist(),
        "pure_gradient_angle_deg": math.degrees(sol.pure_gradient_angle),
        "forcing_pa_m": sol.forcing.tolist(),
        "direction_error_deg": math.degrees(sol.direction_error),
        "section_flux_imbalance_rms": d.get("section_flux_imbalance_rms"),
        "conservative_flux_imbalance": d["conservative_flux_imbalance"],
        "path": str(path),
    }
    info = _store(cell_field, path, info_path, info, lm.from_cache)
    log.info("solved lattice %s: %d DOFs in %.1f s", layout.name, d["n_dofs"], t_solve)
    return CaseField(layout, from_cell_field(cell_field, rows=rows), key, False, info)
