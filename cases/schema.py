"""The case file (TOML): schema, units, validation and presets.

A case file has these tables; every length key ends in its unit (``_um``), every other
dimensional key names its unit too (``flow_rate_ul_min``, ``t_end_s``):

``[case]``        name, description, figure (free text)
``[layout]``      ``builder`` (``sieve_trap``, ``post_array``, ``straight_channel``,
                  ``dld_lattice``) and that builder's parameters in um (angles in degrees);
                  ``dld_lattice`` (:mod:`cases.lattice_case`): ``post_array``'s post and
                  lattice keys and ``rows``, the rows to track; ``builder = "file"``
                  reads a DXF / GDS / OASIS drawing: ``path`` (relative to the case file),
                  ``height_um``, the layer map ``outline``, ``obstacles = {family = layer}``,
                  ``inlets``, ``outlets``, ``wall_bumps``, and ``units``, ``merge_tol_um``,
                  ``chord_tol_um``, ``fit_curves``, ``cell`` (see :mod:`flowfem.cad`)
``[mesh]``        ``h_max_um``, ``h_obstacle_um``, ``grading``, ``refine`` (divides every
                  size, defaulted ones and the layout's refinement zones included: 2 is the
                  2x finer mesh of a mesh check, :mod:`paper_figures.mesh_check`)
``[flow]``        ``flow_rate_ul_min`` (every builder but ``dld_lattice``), ``viscosity_pa_s``,
                  ``solver_rtol``; for ``dld_lattice`` instead ``mean_velocity_um_s`` (the
                  superficial mean speed, required) and ``direction_deg`` (the mean flow's
                  angle from the array axis x, default 0)
``[[cells]]``     one table per cell group: ``label``, ``a_um``, ``beta``, ``density_kg_m3``
``[seeding]``     ``mode`` (``inlet_flux`` or ``line``), ``count`` per group, ``orientation``
                  (``flow``, ``random`` or a vector), ``inset_um``, ``z_um``, ``y_um``/``x_um``
                  line ranges, ``concentration_cfu_ml``, ``seed``
``[track]``       ``model``, ``integrator``, ``rtol``, ``dt_s``, ``t_end_s``, ``save_every_s``,
                  ``brownian``, ``walls`` (``field``: the mesh's walls; ``design``: a
                  ``dld_lattice``'s designed posts, :mod:`tracker.lattice_walls`; ``none``),
                  ``contact``, ``max_steps``
``[physics]``     ``pressure_gradient``, ``gravity``, ``near_wall``, ``overdamped_inertia``
``[deposition]``  ``speed_um_s``, ``duration_s``, ``region`` (``aperture`` or none),
                  ``region_half_um``, ``contact_gap_um`` (``tracker.Deposition.contact_gap``)
``[preset.<name>]`` tables of the same shape, merged over the case when that preset is chosen
                  (``default`` is applied when no preset is named).

Errors name the key (``[table].key``), the value and what is allowed; an unknown key gets
a suggestion (closest known key).
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path

from flowfem.errors import ParameterError
from tracker.params import OVERDAMPED_INERTIA

NUM = (int, float)
# key -> (types, (lo, hi) or None, required)
SCHEMA: dict[str, dict[str, tuple]] = {
    "case": {
        "name": (str, None, True),
        "description": (str, None, False),
        "figure": (str, None, False),
    },
    "layout": {"builder": (str, None, True)},  # builder parameters: checked by the builder
    "mesh": {
        "h_max_um": (NUM, (0.05, 100.0), False),
        "h_obstacle_um": (NUM, (0.02, 100.0), False),
        "grading": (NUM, (0.01, 2.0), False),
        "refine": (NUM, (1.0, 8.0), False),
    },
    "flow": {
        # required for every builder but dld_lattice, refused there (validate)
        "flow_rate_ul_min": (NUM, (1e-6, 1e3), False),
        "mean_velocity_um_s": (NUM, (1e-3, 1e6), False),  # dld_lattice only
        "direction_deg": (NUM, (-45.0, 45.0), False),  # dld_lattice only
        "viscosity_pa_s": (NUM, (1e-5, 10.0), False),
        "solver_rtol": (NUM, (1e-12, 1e-3), False),
    },
    "cells": {
        "label": (str, None, False),
        "a_um": (NUM, (0.05, 20.0), True),
        "beta": (NUM, (0.05, 20.0), True),
        "density_kg_m3": (NUM, (500.0, 3000.0), False),
    },
    "seeding": {
        "mode": (str, None, True),
        "count": (int, (1, 10_000_000), True),
        "orientation": ((str, list), None, False),
        "inset_um": (NUM, (0.0, 1000.0), False),
        "z_um": ((list, *NUM), None, False),
        "y_um": (list, None, False),
        "x_um": (NUM, None, False),
        "concentration_cfu_ml": (NUM, (1.0, 1e12), False),
        "seed": (int, (0, 2**63 - 1), False),
    },
    "track": {
        "model": (str, None, False),
        "integrator": (str, None, False),
        "rtol": (NUM, (1e-13, 0.5), False),
        "dt_s": (NUM, (1e-12, 1.0), False),
        "t_end_s": (NUM, (1e-9, 1e4), True),
        "save_every_s": (NUM, (1e-12, 1e4), False),
        "brownian": ((bool, str), None, False),
        "walls": (str, None, False),
        "contact": (str, None, False),
        "wall_shape": (str, None, False),
        "max_steps": (int, (1, 10**10), False),
    },
    "physics": {
        "pressure_gradient": (bool, None, False),
        "gravity": (bool, None, False),
        "near_wall": (bool, None, False),
        "overdamped_inertia": (str, None, False),
    },
    "deposition": {
        "speed_um_s": (NUM, (1e-6, 1e6), False),
        "duration_s": (NUM, (1e-9, 1e3), False),
        "region": (str, None, False),
        "region_half_um": (NUM, (0.1, 1000.0), False),
        "contact_gap_um": (NUM, (0.0, 10.0), False),
    },
}
CHOICES = {
    ("layout", "builder"): ("sieve_trap", "post_array", "straight_channel", "file", "dld_lattice"),
    ("seeding", "mode"): ("inlet_flux", "line"),
    ("track", "model"): ("overdamped", "inertial"),
    ("track", "walls"): ("field", "design", "none"),
    ("track", "contact"): ("projection", "paper"),
    ("track", "wall_shape"): ("spheroid", "beads"),
    ("deposition", "region"): ("aperture", "none"),
    ("physics", "overdamped_inertia"): OVERDAMPED_INERTIA,
}
REQUIRED_TABLES = ("case", "layout", "flow", "cells", "seeding", "track")
LATTICE_FLOW = ("mean_velocity_um_s", "direction_deg")
"""``[flow]`` keys of the ``dld_lattice`` builder only (an infinite lattice has no
cross-section, so no flow rate: its flow is set by the mean velocity)."""


def _suggest(key, known):
    near = difflib.get_close_matches(key, list(known), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _check_table(table: str, d: dict, where: str) -> None:
    spec = SCHEMA[table]
    if not isinstance(d, dict):
        raise ParameterError(f"[{table}]", type(d).__name__, "a table")
    for key, value in d.items():
        if table == "layout" and key != "builder":
            continue
        if key not in spec:
            raise ParameterError(
                f"[{table}].{key}",
                value,
                f"one of the keys {sorted(spec)}" + _suggest(key, spec),
                hint=f"in {where}",
            )
        types, rng, _ = spec[key]
        types = types if isinstance(types, tuple) else (types,)
        if isinstance(value, bool) and bool not in types:
            raise ParameterError(f"[{table}].{key}", value, f"a value of type {types}")
        if not isinstance(value, types):
            names = "/".join(t.__name__ for t in types)
            raise ParameterError(f"[{table}].{key}", value, f"a {names}", hint=f"in {where}")
        if rng is not None and isinstance(value, NUM) and not isinstance(value, bool):
            if not rng[0] <= value <= rng[1]:
                raise ParameterError(
                    f"[{table}].{key}", value, f"in [{rng[0]:g}, {rng[1]:g}]", hint=f"in {where}"
                )
        choice = CHOICES.get((table, key))
        if choice is not None and value not in choice:
            raise ParameterError(
                f"[{table}].{key}",
                value,
                f"one of {list(choice)}" + _suggest(str(value), choice),
                hint=f"in {where}",
            )


def validate(raw: dict, where: str = "case") -> dict:
    """Check ``raw`` (a parsed case, presets already merged) against :data:`SCHEMA`."""
    for table in raw:
        if table not in SCHEMA and table != "preset":
            raise ParameterError(
                f"[{table}]", "unknown table", f"one of {sorted(SCHEMA)}" + _suggest(table, SCHEMA)
            )
    for table in REQUIRED_TABLES:
        if table not in raw:
            raise ParameterError(f"[{table}]", "missing", "a table in the case file", hint=where)
    groups = raw["cells"]
    if not isinstance(groups, list) or not groups:
        raise ParameterError("[[cells]]", groups, "one or more [[cells]] tables")
    for table, d in raw.items():
        if table == "preset":
            continue
        for sub in d if table == "cells" else [d]:
            _check_table(table, sub, where)
            for key, (_, _, required) in SCHEMA[table].items():
                if required and key not in sub:
                    raise ParameterError(
                        f"[{table}].{key}", "missing", "a required key", hint=where
                    )
    _check_flow(raw["layout"].get("builder"), raw["flow"], where)
    builder = raw["layout"].get("builder")
    if raw["track"].get("walls") == "design" and builder != "dld_lattice":
        raise ParameterError(
            "[track].walls",
            "design",
            f"'field' or 'none' for builder {builder!r} ('design', the designed posts in closed "
            "form, is for a dld_lattice case: tracker.lattice_walls)",
            hint=f"in {where}",
        )
    return raw


def _check_flow(builder, flow: dict, where: str) -> None:
    """The flow keys of the builder: ``mean_velocity_um_s`` (and ``direction_deg``) for
    ``dld_lattice``, ``flow_rate_ul_min`` for every other builder."""
    if builder == "dld_lattice":
        if "flow_rate_ul_min" in flow:
            raise ParameterError(
                "[flow].flow_rate_ul_min",
                flow["flow_rate_ul_min"],
                "absent for a dld_lattice case (an infinite lattice has no cross-section: "
                "give [flow].mean_velocity_um_s, the superficial mean speed in um/s)",
                hint=f"in {where}",
            )
        if "mean_velocity_um_s" not in flow:
            raise ParameterError(
                "[flow].mean_velocity_um_s",
                "missing",
                "a required key of a dld_lattice case (the superficial mean speed, um/s)",
                hint=where,
            )
        return
    for key in LATTICE_FLOW:
        if key in flow:
            raise ParameterError(
                f"[flow].{key}",
                flow[key],
                f"absent for builder {builder!r} (a key of builder 'dld_lattice' only; "
                "give [flow].flow_rate_ul_min)",
                hint=f"in {where}",
            )
    if "flow_rate_ul_min" not in flow:
        raise ParameterError("[flow].flow_rate_ul_min", "missing", "a required key", hint=where)


def merge(base: dict, over: dict) -> dict:
    """Deep merge of ``over`` into a copy of ``base`` (tables merge, other values replace)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def read_case(path, preset: str | None = None, overrides: dict | None = None) -> dict:
    """Parse, apply ``preset`` (default: ``default`` if the file has it) and ``overrides``,
    and validate a case file; returns the merged dict."""
    path = Path(path)
    if path.is_dir():
        path = path / "case.toml"
    if not path.exists():
        raise ParameterError("case", str(path), "an existing case.toml (or a folder holding one)")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ParameterError("case", str(path), f"valid TOML ({e})") from None
    presets = raw.pop("preset", {})
    name = preset or ("default" if "default" in presets else None)
    if name is not None:
        if name not in presets:
            raise ParameterError("preset", name, f"one of {sorted(presets)} (in {path})")
        raw = merge(raw, presets[name])
    if overrides:
        raw = merge(raw, overrides)
    validate(raw, where=str(path))
    raw["_source"] = {"path": str(path), "preset": name, "presets": sorted(presets)}
    return raw
