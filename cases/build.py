"""A case's layout, mesh and Stokes field, with the field cached by content hash.

The mesh is cached by :func:`flowfem.mesh.build_mesh`; the solved field is cached here under
``$BACTOSIM_CACHE/fields/<key>.npz``, the key hashing the mesh key, the flow rate, the
viscosity and the solver tolerance. A rerun loads both (``CaseField.from_cache``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

from flowfem.errors import ParameterError
from flowfem.field import FlowField
from flowfem.geometry import UM, post_array, sieve_trap, straight_channel
from flowfem.mesh import MeshSizes, build_mesh, default_cache_dir
from flowfem.stokes import solve_stokes

log = logging.getLogger(__name__)


def _from_file(**kwargs):
    from flowfem.cad.files import layout_from_file

    return layout_from_file(**kwargs)


BUILDERS = {
    "sieve_trap": sieve_trap,
    "post_array": post_array,
    "straight_channel": straight_channel,
    "file": _from_file,
}
UL_MIN = 1e-9 / 60  # m^3/s per uL/min


def _si(key: str, value):
    """``chamber_radius_um = 80`` -> ``("chamber_radius", 8e-5)``; ``_deg`` -> radians."""
    for suffix, scale in (("_um", UM), ("_deg", math.pi / 180)):
        if key.endswith(suffix):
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


def mesh_sizes(case: dict) -> MeshSizes:
    m = case.get("mesh", {})
    um = lambda k: m[k] * UM if k in m else None  # noqa: E731
    return MeshSizes(
        h_max=um("h_max_um"), h_obstacle=um("h_obstacle_um"), grading=m.get("grading", 0.4)
    )


@dataclass
class CaseField:
    """The solved field of a case and how it was obtained."""

    layout: object
    field: FlowField
    key: str
    from_cache: bool
    info: dict

    def __repr__(self):
        src = "cached" if self.from_cache else f"solved in {self.info.get('solve_s', 0):.1f} s"
        n = self.field.n_elements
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
    t0 = time.perf_counter()
    dm = build_mesh(layout, mesh_sizes(case), cache_dir=cache_dir, force=force)
    t_mesh = time.perf_counter() - t0
    key = field_key(dm.key, case)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = folder / "fields" / f"{key[:20]}.npz"
    info_path = path.with_suffix(".json")
    if path.exists() and not force:
        field = FlowField.load(path)
        log.info("field %s loaded from cache %s", layout.name, path)
        info = json.loads(info_path.read_text()) if info_path.exists() else {}
        info |= {"mesh_s": t_mesh, "path": str(path), "mesh_from_cache": dm.from_cache}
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
    path.parent.mkdir(parents=True, exist_ok=True)
    field.save(path)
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
    saved = dict(info)
    info["mesh_from_cache"] = dm.from_cache
    tmp = info_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(saved))
    tmp.replace(info_path)
    log.info("solved %s: %d DOFs in %.1f s", layout.name, d.n_dofs, info["solve_s"])
    return CaseField(layout, field, key, False, info)
