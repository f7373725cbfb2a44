"""The numbers quoted in docs/speed_accuracy.md (and the README's, at the end) are the numbers
in the charts' stored data or computed by the code.

``NUMBERS`` maps each quoted number to the JSON it comes from: (a short phrase of the doc's
sentence that contains the number, the number as printed, how it is computed from
``docs/charts/<name>.json``). The test reads the doc with its line breaks folded to spaces,
finds the phrase exactly once, and checks that the JSON-derived value, rounded to the printed
precision, is the printed number: significant digits for ``2e-6``-style and whole numbers
(``1100`` has 2), decimals otherwise (``0.0099`` has 4). A number changed in the doc or in the
data without the other fails it.

The data must come from committed code: every chart JSON the doc's table names records a git
hash without ``-dirty``.
"""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "speed_accuracy.md"
CHARTS = ROOT / "docs" / "charts"


@cache
def chart(name: str) -> dict:
    return json.loads((CHARTS / f"{name}.json").read_text())


def rows(name: str, **match) -> list[dict]:
    return [r for r in chart(name)["rows"] if all(r.get(k) == v for k, v in match.items())]


def row(name: str, **match) -> dict:
    (r,) = rows(name, **match)
    return r


# -- wp_tracker -------------------------------------------------------------------------------


def tr(scene, model, method, value=None, **kw):
    m = dict(scene=scene, model=model, method=method, **kw)
    if value is not None:
        m["value"] = value
    return row("wp_tracker", **m)


def tr_meta(key):
    return chart("wp_tracker")["meta"]["jeffery"][key]


def _walls(model, methods, rtols, key="err_um"):
    return [tr("fem_walls", model, m, r)[key] for m in methods for r in rtols]


ROS = ("rodas4", "ros_nr")
LOOSE = (1e-2, 1e-3, 1e-4, 1e-6)


def _dopri5_inertial_rhs():
    return [tr("jeffery", "inertial", "dopri5", r)["rhs"] for r in (1e-2, 1e-4, 1e-6)]


def _dopri5_over_rodas4():
    return [
        tr("jeffery", "inertial", "dopri5", r)["rhs"]
        / tr("jeffery", "inertial", "rodas4", r)["rhs"]
        for r in (1e-2, 1e-4, 1e-6)
    ]


def _ros_extra_steps():
    return [
        100 * (r["steps"] / tr("jeffery", "inertial", "rodas4", r["value"])["steps"] - 1)
        for r in rows("wp_tracker", scene="jeffery", model="inertial", method="ros_nr")
    ]


def _rk4_inertial(key):
    tau = tr_meta("tau_min_s")
    return [
        r[key]
        for r in rows("wp_tracker", scene="jeffery", model="inertial", method="rk4")
        if r["value"] <= 2.71 * tau
    ]


def _scipy_us_per_rhs():
    return [
        1e6 * r["wall_s"] / r["rhs"]
        for r in chart("wp_tracker")["rows"]
        if r["method"] in ("radau", "lsoda") and r["status"] == "done"
    ]


def _euler_finest():
    rs = rows("wp_tracker", scene="jeffery", model="overdamped", method="euler")
    return min(rs, key=lambda r: r["value"])


def _wall_refused_dt():
    r = tr("fem_walls", "overdamped", "rk4", 2e-4)
    return float(re.search(r"must be <= ([0-9.e+-]+) s", r["status"]).group(1))


# -- model_selection --------------------------------------------------------------------------


def ms(case, group):
    return row("model_selection", case=case, group=group)


def ms_all(f):
    return [f(r) for r in chart("model_selection")["rows"]]


def _position_ratios():
    """Measured over first-order predicted position difference, per group."""
    return ms_all(lambda r: r["diff_um_before_contact"] / r["predicted_um"])


def _sieve_choice(pattern):
    text = ms("sieve_trap", "E. coli")["choice"]
    return float(re.search(pattern, text).group(1))


def _drift_warned():
    out = {}
    for r in chart("model_selection")["rows"]:
        m = re.search(r"warning: the inertial orbit drift estimate ([0-9.]+) deg", r["choice"])
        if m:
            out[(r["case"], r["group"])] = float(m.group(1))
    return out


def _exceeded():
    return {(r["case"], r["group"]) for r in chart("model_selection")["rows"] if not r["within"]}


# -- flow_error -------------------------------------------------------------------------------


def fe(part, setting, **kw):
    return row("flow_error", part=part, setting=setting, **kw)


def fe_summary():
    return chart("flow_error")["meta"]["summary"]


def _duct(setting):
    return rows("flow_error", part="duct", setting=setting)


def _duct_pair(f):
    """``f(amg rtol 1e-4 row, amg rtol 1e-8 row)`` on every duct mesh."""
    fine = {r["h_max_um"]: r for r in _duct("amg rtol 1e-08")}
    return [f(r, fine[r["h_max_um"]]) for r in _duct("amg rtol 0.0001")]


def _direct_over_amg():
    amg = {r["h_max_um"]: r for r in _duct("amg rtol 0.0001")}
    return [
        r["time_s"] / amg[r["h_max_um"]]["time_s"]
        for r in _duct("direct")
        if 1.4e4 < r["dofs"] < 3e4
    ]


def _traj(mesh):
    h, o = (float(x) for x in mesh.split("/"))
    return rows("flow_error", part="trajectory", h_max_um=h, h_obstacle_um=o)


def _traj_rows(mesh):
    """Deviation in the rows: before the split for a cell that went round a post."""
    return [r["dy_before_split_um"] if r["n_split"] else r["dy_rows_um"] for r in _traj(mesh)]


def _posts(mesh):
    h, o = (float(x) for x in mesh.split("/"))
    return row("flow_error", part="posts", h_max_um=h, h_obstacle_um=o)


# -- depth_averaged ---------------------------------------------------------------------------

POSTS, SIEVE = "posts_circular", "sieve_trap"


def da(case, label, kind="setting"):
    return row("depth_averaged", kind=kind, case=case, label=label)


def _near_wall(case, label):
    """Local L2 errors in the distance bins within H/2 of a side wall."""
    return [
        r["l2_local"]
        for r in rows("depth_averaged", kind="distance", case=case, label=label)
        if r["d_hi_H"] <= 0.5
    ]


def _da_traj(**kw):
    return rows("depth_averaged", kind="trajectory", case=POSTS, model="brinkman", **kw)


def _solve_ratio(case):
    return da(case, "3D reference")["solve_s"] / da(case, "brinkman x1")["solve_s"]


# -- stability_maps ---------------------------------------------------------------------------


def sm(map_, **kw):
    return rows("stability_maps", map=map_, **kw)


def _explicit_edge(method):
    """The largest stable dt/tau_min and the smallest unstable one of the 2000-step map."""
    rs = sm("explicit", method=method)
    ok = [r["ratio"] for r in rs if r["status"] == "done"]
    bad = [r["ratio"] for r in rs if r["status"] != "done"]
    return max(ok), min(bad)


def _threshold(method, key="ratio"):
    (v,) = {r[key] for r in sm("threshold", method=method)}
    return v


def _threshold_rel(method):
    return max(abs(r["ratio"] / r["theory"] - 1) for r in sm("threshold", method=method))


def _contact(method, value):
    return row("stability_maps", map="contact", method=method, value=value)["lateral_err_um"]


def _contact_ends(value):
    """h_wall fraction nearest ``value`` of the fixed-step contact runs."""
    vs = {r["value"] for r in sm("contact", setting="dt_over_h_wall")}
    return min(vs, key=lambda v: abs(v - value))


def _adaptive_contact():
    return [r["lateral_err_um"] for r in sm("contact", setting="rtol")]


def _weak(key):
    return [r[key] for r in sorted(sm("weak"), key=lambda r: -r["dr_dt"])]


def _weak_slope():
    """Least-squares bias per unit D_r dt (a line through 0)."""
    x, y = _weak("dr_dt"), _weak("p1_bias")
    return sum(a * b for a, b in zip(x, y, strict=True)) / sum(a * a for a in x)


def _weak_unbiased_from():
    """The largest D_r dt from which every smaller step's bias is inside its interval."""
    out = None
    for r in sorted(sm("weak"), key=lambda r: r["dr_dt"]):
        if abs(r["p1_bias"]) >= r["p1_ci"]:
            break
        out = r["dr_dt"]
    return out


def _limit_ratio():
    return max(
        abs(r[k] / r[f"{k}_limit"] - 1)
        for r in sm("resistance")
        if r["beta"] in (1e-3, 1e3)
        for k in ("k11", "k22")
    )


def _sphere_slope(key):
    r = min(sm("sphere"), key=lambda r: abs(r["beta"] - 1))
    return r[key] / (r["beta"] - 1)


def _jeffery_steps(beta):
    return row("stability_maps", map="jeffery", model="overdamped", beta=beta)["steps"]


def _refused(i):
    s = sm("contact_refused")[0]["status"]
    return float(re.findall(r"[0-9.]+(?:e[-+]?\d+)?", s)[i])


# (phrase in the doc containing the number, the number as printed, value from the JSON)
NUMBERS = [
    # 1. Integrators
    (
        "agrees with that reference to 8e-8 deg",
        "8e-8",
        lambda: tr_meta("inertial_ref_vs_radau_deg"),
    ),
    ("moves the orbit 0.0099 deg off", "0.0099", lambda: tr_meta("inertial_ref_vs_jeffery_deg")),
    (
        "reaches 2e-6 deg in 1.4 ms",
        "2e-6",
        lambda: tr("jeffery", "overdamped", "dopri5", 1e-10)["err_deg"],
    ),
    (
        "reaches 2e-6 deg in 1.4 ms",
        "1.4",
        lambda: 1e3 * tr("jeffery", "overdamped", "dopri5", 1e-10)["wall_s"],
    ),
    (
        "14x less time than RODAS4",
        "14",
        lambda: (
            tr("jeffery", "overdamped", "rodas4", 1e-10)["wall_s"]
            / tr("jeffery", "overdamped", "dopri5", 1e-10)["wall_s"]
        ),
    ),
    (
        "at that rtol (20 ms,",
        "20",
        lambda: 1e3 * tr("jeffery", "overdamped", "rodas4", 1e-10)["wall_s"],
    ),
    (
        "(20 ms, for 5e-7 deg)",
        "5e-7",
        lambda: tr("jeffery", "overdamped", "rodas4", 1e-10)["err_deg"],
    ),
    ("tau_min = 2.7e-8 s", "2.7e-8", lambda: tr_meta("tau_min_s")),
    ("whatever the tolerance: 9.4e6-1.06e7", "9.4e6", lambda: min(_dopri5_inertial_rhs())),
    ("9.4e6-1.06e7 right-hand sides", "1.06e7", lambda: max(_dopri5_inertial_rhs())),
    ("1100-4500x RODAS4's", "1100", lambda: min(_dopri5_over_rodas4())),
    ("1100-4500x RODAS4's", "4500", lambda: max(_dopri5_over_rodas4())),
    (
        "the result is wrong: 48 deg at",
        "48",
        lambda: tr("jeffery", "inertial", "dopri5", 1e-2)["err_deg"],
    ),
    ("after 9.4e6 evaluations", "9.4e6", lambda: tr("jeffery", "inertial", "dopri5", 1e-2)["rhs"]),
    (
        "and 8.6 deg at rtol 1e-4",
        "8.6",
        lambda: tr("jeffery", "inertial", "dopri5", 1e-4)["err_deg"],
    ),
    ("(4678 against", "4678", lambda: tr("jeffery", "inertial", "rodas4", 1e-10)["steps"]),
    ("against 4514 at rtol", "4514", lambda: tr("jeffery", "overdamped", "rodas4", 1e-10)["steps"]),
    (
        "reaches 5e-7 deg at rtol 1e-10 in 0.03 s",
        "5e-7",
        lambda: tr("jeffery", "inertial", "rodas4", 1e-10)["err_deg"],
    ),
    (
        "at rtol 1e-10 in 0.03 s",
        "0.03",
        lambda: tr("jeffery", "inertial", "rodas4", 1e-10)["wall_s"],
    ),
    ("it takes 3-76 % more steps", "3", lambda: min(_ros_extra_steps())),
    ("it takes 3-76 % more steps", "76", lambda: max(_ros_extra_steps())),
    (
        "it takes 1.9x longer",
        "1.9",
        lambda: (
            tr("jeffery", "inertial", "ros_nr", 1e-12)["wall_s"]
            / tr("jeffery", "inertial", "rodas4", 1e-12)["wall_s"]
        ),
    ),
    (
        "it is 1e-6 um (overdamped)",
        "1e-6",
        lambda: tr("fem", "overdamped", "ros_nr", 1e-10)["err_um"],
    ),
    ("and 6e-6 um (inertial)", "6e-6", lambda: tr("fem", "inertial", "ros_nr", 1e-10)["err_um"]),
    ("0.4 deg after 6400 steps", "0.4", lambda: _euler_finest()["err_deg"]),
    ("after 6400 steps per cell", "6400", lambda: _euler_finest()["steps"] / 4),
    (
        "The run at 3 tau_min ends",
        "3",
        lambda: next(
            r["value"] / tr_meta("tau_min_s")
            for r in rows("wp_tracker", scene="jeffery", model="inertial", method="rk4")
            if r["status"].endswith("nonfinite")
        ),
    ),
    ("(1e-8 to 3e-8 deg", "1e-8", lambda: min(_rk4_inertial("err_deg"))),
    ("(1e-8 to 3e-8 deg", "3e-8", lambda: max(_rk4_inertial("err_deg"))),
    ("1.8e6-4.9e6 steps", "1.8e6", lambda: min(_rk4_inertial("steps"))),
    ("1.8e6-4.9e6 steps", "4.9e6", lambda: max(_rk4_inertial("steps"))),
    ("18-98 us per right-hand side", "18", lambda: min(_scipy_us_per_rhs())),
    ("18-98 us per right-hand side", "98", lambda: max(_scipy_us_per_rhs())),
    (
        "Radau takes 0.32 s for",
        "0.32",
        lambda: tr("jeffery", "overdamped", "radau", 1e-6)["wall_s"],
    ),
    ("0.32 s for 2e-4 deg", "2e-4", lambda: tr("jeffery", "overdamped", "radau", 1e-6)["err_deg"]),
    (
        "DOPRI5 1.0 ms (320x)",
        "1.0",
        lambda: 1e3 * tr("jeffery", "overdamped", "dopri5", 1e-8)["wall_s"],
    ),
    (
        "DOPRI5 1.0 ms (320x)",
        "320",
        lambda: (
            tr("jeffery", "overdamped", "radau", 1e-6)["wall_s"]
            / tr("jeffery", "overdamped", "dopri5", 1e-8)["wall_s"]
        ),
    ),
    ("Radau takes 12 s for", "12", lambda: tr("fem", "overdamped", "radau", 1e-8)["wall_s"]),
    ("12 s for 3e-7 um", "3e-7", lambda: tr("fem", "overdamped", "radau", 1e-8)["err_um"]),
    ("RODAS4 0.31 s for", "0.31", lambda: tr("fem", "overdamped", "rodas4", 1e-10)["wall_s"]),
    ("0.31 s for 2e-7 um", "2e-7", lambda: tr("fem", "overdamped", "rodas4", 1e-10)["err_um"]),
    (
        "for 2e-7 um (38x)",
        "38",
        lambda: (
            tr("fem", "overdamped", "radau", 1e-8)["wall_s"]
            / tr("fem", "overdamped", "rodas4", 1e-10)["wall_s"]
        ),
    ),
    (
        "errors stay at 0.04-0.39 um",
        "0.04",
        lambda: min(_walls("overdamped", ROS + ("dopri5",), LOOSE)),
    ),
    (
        "errors stay at 0.04-0.39 um",
        "0.39",
        lambda: max(_walls("overdamped", ROS + ("dopri5",), LOOSE)),
    ),
    ("Rosenbrock errors stay at 2.7-3.4 um", "2.7", lambda: min(_walls("inertial", ROS, LOOSE))),
    ("Rosenbrock errors stay at 2.7-3.4 um", "3.4", lambda: max(_walls("inertial", ROS, LOOSE))),
    (
        "is at 0.19-0.25 um at rtol",
        "0.19",
        lambda: min(_walls("inertial", ("dopri5",), (1e-3, 1e-4))),
    ),
    (
        "is at 0.19-0.25 um at rtol",
        "0.25",
        lambda: max(_walls("inertial", ("dopri5",), (1e-3, 1e-4))),
    ),
    (
        "overdamped errors are 0.003-0.005 um",
        "0.003",
        lambda: min(_walls("overdamped", ROS + ("dopri5",), (1e-10,))),
    ),
    (
        "overdamped errors are 0.003-0.005 um",
        "0.005",
        lambda: max(_walls("overdamped", ROS + ("dopri5",), (1e-10,))),
    ),
    (
        "`ros_nr` reaches 0.03 um at 1e-10",
        "0.03",
        lambda: tr("fem_walls", "inertial", "ros_nr", 1e-10)["err_um"],
    ),
    ("refused above dt = 2.86e-6 s", "2.86e-6", _wall_refused_dt),
    (
        "RK4 is\n    0.021 um",
        "0.021",
        lambda: tr("fem_walls", "overdamped", "rk4", 1.5625e-6)["err_um"],
    ),
    (
        "and Euler 1.35 um",
        "1.35",
        lambda: tr("fem_walls", "overdamped", "euler", 1.5625e-6)["err_um"],
    ),
    # 2. Stability maps
    ("= 2.0 and 2.1 (Euler)", "2.0", lambda: _explicit_edge("euler")[0]),
    ("= 2.0 and 2.1 (Euler)", "2.1", lambda: _explicit_edge("euler")[1]),
    ("between 2.7 and 2.8 (RK4)", "2.7", lambda: _explicit_edge("rk4")[0]),
    ("between 2.7 and 2.8 (RK4)", "2.8", lambda: _explicit_edge("rk4")[1]),
    ("gives 2.0007 and 2.7857", "2.0007", lambda: _threshold("euler")),
    ("gives 2.0007 and 2.7857", "2.7857", lambda: _threshold("rk4")),
    ("theory of 2 and 2.7853", "2.7853", lambda: _threshold("rk4", "theory")),
    ("within 3.4e-4 and 1.4e-4 for", "3.4e-4", lambda: _threshold_rel("euler")),
    ("within 3.4e-4 and 1.4e-4 for", "1.4e-4", lambda: _threshold_rel("rk4")),
    ("every beta from 0.5 to 8", "0.5", lambda: min(r["beta"] for r in sm("threshold"))),
    ("every beta from 0.5 to 8", "8", lambda: max(r["beta"] for r in sm("threshold"))),
    ("fail at dt > 2.785 tau_min (RK4)", "2.785", lambda: _threshold("rk4", "theory")),
    (
        "projection's tolerance, 1e-4 a,",
        "1e-4",
        lambda: -min(r["min_gap_a"] for r in sm("contact")),
    ),
    ("`dt = 0.0001425: must be", "0.0001425", lambda: _refused(0)),
    ("must be <= 7.13e-05 s with walls`", "7.13e-05", lambda: _refused(1)),
    ("the error is 0.072 um at", "0.072", lambda: _contact("euler", _contact_ends(1.0))),
    ("0.072 um at 0.94 h_wall", "0.94", lambda: _contact_ends(1.0)),
    ("and 0.0018 um at\n    0.02 h_wall", "0.0018", lambda: _contact("euler", _contact_ends(0.0))),
    ("and 0.0018 um at\n    0.02 h_wall", "0.02", lambda: _contact_ends(0.0)),
    ("sit at 0.07-0.08 um for", "0.07", lambda: min(_adaptive_contact())),
    ("sit at 0.07-0.08 um for", "0.08", lambda: max(_adaptive_contact())),
    ("exp(-2 D_r t)) is +0.111,", "0.111", lambda: _weak("p1_bias")[0]),
    ("+0.111, +0.049,", "0.049", lambda: _weak("p1_bias")[1]),
    ("+0.049, +0.022,", "0.022", lambda: _weak("p1_bias")[2]),
    ("+0.022, +0.007,", "0.007", lambda: _weak("p1_bias")[3]),
    ("+0.007, +0.005 and", "0.005", lambda: _weak("p1_bias")[4]),
    ("and -0.001 at D_r dt", "0.001", lambda: -_weak("p1_bias")[5]),
    ("The 95 % half-width is 0.0065", "0.0065", lambda: sum(_weak("p1_ci")) / len(_weak("p1_ci"))),
    ("with about 0.22 D_r dt of bias", "0.22", _weak_slope),
    ("sampling\n    error from D_r dt <= 0.05", "0.05", _weak_unbiased_from),
    ("K11 - 6 = 2.4 (beta - 1)", "2.4", lambda: _sphere_slope("dev11")),
    ("K22 - 6 = 1.2 (beta - 1)", "1.2", lambda: _sphere_slope("dev22")),
    ("down to |beta - 1| = 1e-12", "1e-12", lambda: min(abs(r["beta"] - 1) for r in sm("sphere"))),
    ("grows from 145 steps (beta = 1)", "145", lambda: _jeffery_steps(1.0)),
    (
        "tau_min falls to 2.3e-10 s",
        "2.3e-10",
        lambda: row("stability_maps", map="jeffery", model="overdamped", beta=0.01)["tau_min_s"],
    ),
    ("within 8.5e-4 of 1 at beta", "8.5e-4", _limit_ratio),
    ("to 507 at beta = 0.01", "507", lambda: _jeffery_steps(0.01)),
    ("and 484 at beta = 100", "484", lambda: _jeffery_steps(100.0)),
    (
        "at or below\n    2.4e-6 deg on the overdamped",
        "2.4e-6",
        lambda: max(r["err_deg"] for r in sm("jeffery", model="overdamped")),
    ),
    (
        "reaches 5.1e-5 deg (beta = 1)",
        "5.1e-5",
        lambda: max(r["err_deg"] for r in sm("jeffery", model="inertial")),
    ),
    (
        "would need 120x more steps",
        "120",
        lambda: (
            tr_meta("tau_min_s")
            / row("stability_maps", map="jeffery", model="overdamped", beta=0.01)["tau_min_s"]
        ),
    ),
    (
        "already at\n    1.5e4-2.8e4 DOFs",
        "1.5e4",
        lambda: min(r["dofs"] for r in _duct("direct") if 1.4e4 < r["dofs"] < 3e4),
    ),
    (
        "already at\n    1.5e4-2.8e4 DOFs",
        "2.8e4",
        lambda: max(r["dofs"] for r in _duct("direct") if 1.4e4 < r["dofs"] < 3e4),
    ),
    # 3. Model selection
    ("it says 0.0003 um", "0.0003", lambda: ms("posts_circular", "beta = 4")["bound_um"]),
    (
        "part by 0.0015 um before",
        "0.0015",
        lambda: ms("posts_circular", "beta = 4")["diff_um_before_contact"],
    ),
    (
        "the first contact, 5.0x more",
        "5.0",
        lambda: (
            ms("posts_circular", "beta = 4")["diff_um_before_contact"]
            / ms("posts_circular", "beta = 4")["bound_um"]
        ),
    ),
    (
        "0.19 deg for that rod",
        "0.19",
        lambda: ms("posts_circular", "beta = 4")["diff_deg_before_contact"],
    ),
    (
        "to 0.98-1.17x in position",
        "0.98",
        lambda: min(_position_ratios()),
    ),
    (
        "to 0.98-1.17x in position",
        "1.17",
        lambda: max(_position_ratios()),
    ),
    (
        "(0.98-1.17x, read from",
        "0.98",
        lambda: min(_position_ratios()),
    ),
    (
        "(0.98-1.17x, read from",
        "1.17",
        lambda: max(_position_ratios()),
    ),
    (
        "to 0.18-4.4x in angle",
        "0.18",
        lambda: min(ms_all(lambda r: r["diff_deg_before_contact"] / r["predicted_deg"])),
    ),
    (
        "to 0.18-4.4x in angle",
        "4.4",
        lambda: max(ms_all(lambda r: r["diff_deg_before_contact"] / r["predicted_deg"])),
    ),
    ("E. coli settles 0.039 um", "0.039", lambda: _sieve_choice(r"settling ~([0-9.e+-]+) um")),
    ("(0.002 of the height)", "0.002", lambda: _sieve_choice(r"\(([0-9.e+-]+) of the height\)")),
    ("is 21 um", "21", lambda: _sieve_choice(r"lag ([0-9.e+-]+) um")),
    (
        "(at\n  most 0.58 of it)",
        "0.58",
        lambda: max(ms_all(lambda r: r["diff_um_before_contact"] / r["estimate_um"])),
    ),
    ("exceeded in 4 of the 10 groups", "4", lambda: sum(ms_all(lambda r: not r["within"]))),
    ("exceeded in 4 of the 10 groups", "10", lambda: len(chart("model_selection")["rows"])),
    (
        "the sieve (0.71 against",
        "0.71",
        lambda: ms("sieve_trap", "E. coli")["diff_deg_before_contact"],
    ),
    ("(0.71 against 0.53 deg)", "0.53", lambda: ms("sieve_trap", "E. coli")["estimate_deg"]),
    (
        "beta = 4 (1.38 against",
        "1.38",
        lambda: ms("posts_oval_tilted", "beta = 4")["diff_deg_before_contact"],
    ),
    (
        "(1.38 against 0.75 deg)",
        "0.75",
        lambda: ms("posts_oval_tilted", "beta = 4")["estimate_deg"],
    ),
    (
        "beta = 2 (0.41 against",
        "0.41",
        lambda: ms("posts_oval_rotated", "beta = 2")["diff_deg_before_contact"],
    ),
    (
        "(0.41 against\n  0.21 deg)",
        "0.21",
        lambda: ms("posts_oval_rotated", "beta = 2")["estimate_deg"],
    ),
    (
        "beta = 4 (0.98 against",
        "0.98",
        lambda: ms("posts_oval_rotated", "beta = 4")["diff_deg_before_contact"],
    ),
    (
        "(0.98 against 0.45 deg)",
        "0.45",
        lambda: ms("posts_oval_rotated", "beta = 4")["estimate_deg"],
    ),
    ("The selection warns in 4 groups", "4", lambda: len(_drift_warned())),
    ("estimate (7.2-89 deg) exceeds", "7.2", lambda: min(_drift_warned().values())),
    ("estimate (7.2-89 deg) exceeds", "89", lambda: max(_drift_warned().values())),
    ("3 of the 4 exceeded groups", "3", lambda: len(_exceeded() & set(_drift_warned()))),
    ("3 of the 4 exceeded groups", "4", lambda: len(_exceeded())),
    ("inertial model is 2.6-4.4x", "2.6", lambda: min(ms_all(lambda r: r["speedup"]))),
    ("inertial model is 2.6-4.4x", "4.4", lambda: max(ms_all(lambda r: r["speedup"]))),
    ("end up to 80 um apart", "80", lambda: max(ms_all(lambda r: r["diff_um"]))),
    (
        "turn a 2e-3 um difference",
        "2e-3",
        lambda: ms("posts_oval_tilted", "beta = 4")["diff_um_before_contact"],
    ),
    (
        "(St = 1.6) selects",
        "1.6",
        lambda: chart("model_selection")["meta"]["inertial_scene"]["stokes"],
    ),
    # 4. Stokes flow
    (
        "converges as h^2.90 in L2",
        "2.90",
        lambda: fe_summary()["duct_slopes"]["amg rtol 1e-08"]["l2_vs_h"],
    ),
    (
        "and h^2.2 at worst",
        "2.2",
        lambda: fe_summary()["duct_slopes"]["amg rtol 1e-08"]["max_vs_h"],
    ),
    ("1.5e-2 at 4e3 DOFs", "1.5e-2", lambda: max(r["l2"] for r in _duct("amg rtol 1e-08"))),
    ("1.5e-2 at 4e3 DOFs", "4e3", lambda: min(r["dofs"] for r in _duct("amg rtol 1e-08"))),
    ("1.6e-4 at 3.3e5 DOFs", "1.6e-4", lambda: min(r["l2"] for r in _duct("amg rtol 1e-08"))),
    ("1.6e-4 at 3.3e5 DOFs", "3.3e5", lambda: max(r["dofs"] for r in _duct("amg rtol 1e-08"))),
    (
        "within 5.3 % of rtol 1e-8's",
        "5.3",
        lambda: max(_duct_pair(lambda a, b: 100 * abs(a["l2"] / b["l2"] - 1))),
    ),
    (
        "its solve is 1.8-14x faster",
        "1.8",
        lambda: min(_duct_pair(lambda a, b: b["solve_s"] / a["solve_s"])),
    ),
    (
        "its solve is 1.8-14x faster",
        "14",
        lambda: max(_duct_pair(lambda a, b: b["solve_s"] / a["solve_s"])),
    ),
    ("it is 6-14x faster than the direct", "6", lambda: min(_direct_over_amg())),
    ("it is 6-14x faster than the direct", "14", lambda: max(_direct_over_amg())),
    (
        "(1.2e-4 on the\n    finest mesh",
        "1.2e-4",
        lambda: min(_duct("amg rtol 0.0001"), key=lambda r: r["h_max_um"])["q_err"],
    ),
    (
        "against 1.5e-5 at rtol 1e-8)",
        "1.5e-5",
        lambda: min(_duct("amg rtol 1e-08"), key=lambda r: r["h_max_um"])["q_err"],
    ),
    ("0.4-1.5 % L2 error", "0.4", lambda: 100 * min(r["l2"] for r in _duct("amg rtol 0.01"))),
    ("0.4-1.5 % L2 error", "1.5", lambda: 100 * max(r["l2"] for r in _duct("amg rtol 0.01"))),
    (
        "against a 1.4e6-DOF mesh",
        "1.4e6",
        lambda: row("flow_error", part="posts", is_ref=True)["dofs"],
    ),
    ("error is 11 % at 5/3 um", "11", lambda: 100 * _posts("5.0/3.0")["l2"]),
    ("4.2 % at the case default", "4.2", lambda: 100 * _posts("3.3/2.0")["l2"]),
    ("0.9 % at the paper preset", "0.9", lambda: 100 * _posts("2.5/1.0")["l2"]),
    ("(5.7e5 DOFs, 20 s", "5.7e5", lambda: _posts("2.5/1.0")["dofs"]),
    ("(5.7e5 DOFs, 20 s", "20", lambda: _posts("2.5/1.0")["time_s"]),
    ("cells move 0.3-0.5 um in the rows", "0.3", lambda: min(_traj_rows("3.3/2.0"))),
    ("cells move 0.3-0.5 um in the rows", "0.5", lambda: max(_traj_rows("3.3/2.0"))),
    (
        "1.0-1.6 um at the\n    outlet",
        "1.0",
        lambda: min(r["dy_exit_um"] for r in _traj("3.3/2.0")),
    ),
    (
        "1.0-1.6 um at the\n    outlet",
        "1.6",
        lambda: max(r["dy_exit_um"] for r in _traj("3.3/2.0")),
    ),
    (
        "and 1 of 8 cells goes round",
        "1",
        lambda: fe_summary()["trajectory_by_mesh"]["3.3/2.0"]["n_split"],
    ),
    (
        "and 1 of 8 cells goes round",
        "8",
        lambda: fe_summary()["trajectory_by_mesh"]["3.3/2.0"]["cells"],
    ),
    ("a 9.0 um jump", "9.0", lambda: fe_summary()["trajectory_by_mesh"]["3.3/2.0"]["dy_max_um"]),
    ("stays below 0.1 um", "0.1", lambda: fe_summary()["tol_um"]),
    ("(0.02-0.05 um in\n    the rows", "0.02", lambda: min(_traj_rows("2.5/1.0"))),
    ("(0.02-0.05 um in\n    the rows", "0.05", lambda: max(_traj_rows("2.5/1.0"))),
    ("0.06 um at the outlet)", "0.06", lambda: max(r["dy_exit_um"] for r in _traj("2.5/1.0"))),
    (
        "2.5/1.4 moves a rod by 2.3 um",
        "2.3",
        lambda: fe_summary()["trajectory_by_mesh"]["2.5/1.4"]["dy_max_um"],
    ),
    # 5. Depth-averaged flow
    (
        "| posts | Brinkman x1 (34k DOFs) | 0.45 s |",
        "34",
        lambda: da(POSTS, "brinkman x1")["dofs"] / 1e3,
    ),
    (
        "| posts | Brinkman x1 (34k DOFs) | 0.45 s |",
        "0.45",
        lambda: da(POSTS, "brinkman x1")["solve_s"],
    ),
    ("0.45 s | 9.9 % | 0.8 % |", "9.9", lambda: 100 * da(POSTS, "brinkman x1")["l2_vol"]),
    ("0.45 s | 9.9 % | 0.8 % |", "0.8", lambda: 100 * da(POSTS, "brinkman x1")["l2_far"]),
    ("| posts | Hele-Shaw x1 | 0.21 s |", "0.21", lambda: da(POSTS, "hele-shaw x1")["solve_s"]),
    ("0.21 s | 43 % | 9 % |", "43", lambda: 100 * da(POSTS, "hele-shaw x1")["l2_vol"]),
    ("0.21 s | 43 % | 9 % |", "9", lambda: 100 * da(POSTS, "hele-shaw x1")["l2_far"]),
    ("| posts | 3D (370k DOFs) | 15 s |", "370", lambda: da(POSTS, "3D reference")["dofs"] / 1e3),
    ("| posts | 3D (370k DOFs) | 15 s |", "15", lambda: da(POSTS, "3D reference")["solve_s"]),
    (
        "| sieve | Brinkman x1 (16k DOFs) | 0.21 s |",
        "16",
        lambda: da(SIEVE, "brinkman x1")["dofs"] / 1e3,
    ),
    (
        "| sieve | Brinkman x1 (16k DOFs) | 0.21 s |",
        "0.21",
        lambda: da(SIEVE, "brinkman x1")["solve_s"],
    ),
    ("0.21 s | 3.5 % | 1.4 % |", "3.5", lambda: 100 * da(SIEVE, "brinkman x1")["l2_vol"]),
    ("0.21 s | 3.5 % | 1.4 % |", "1.4", lambda: 100 * da(SIEVE, "brinkman x1")["l2_far"]),
    ("aperture: 40 % |", "40", lambda: 100 * da(SIEVE, "brinkman x1")["l2_aperture"]),
    ("| sieve | Hele-Shaw x1 | 0.12 s |", "0.12", lambda: da(SIEVE, "hele-shaw x1")["solve_s"]),
    ("0.12 s | 39 % | 20 % |", "39", lambda: 100 * da(SIEVE, "hele-shaw x1")["l2_vol"]),
    ("0.12 s | 39 % | 20 % |", "20", lambda: 100 * da(SIEVE, "hele-shaw x1")["l2_far"]),
    (
        "takes 210x the 3D flow share",
        "210",
        lambda: (
            da(SIEVE, "hele-shaw x1")["aperture_flux_share"]
            / da(SIEVE, "3D reference")["aperture_flux_share"]
        ),
    ),
    ("| sieve | 3D (625k DOFs) | 19 s |", "625", lambda: da(SIEVE, "3D reference")["dofs"] / 1e3),
    ("| sieve | 3D (625k DOFs) | 19 s |", "19", lambda: da(SIEVE, "3D reference")["solve_s"]),
    (
        "past x1 (9.8-9.9 % in the posts)",
        "9.8",
        lambda: (
            100
            * min(
                r["l2_vol"]
                for r in rows("depth_averaged", kind="setting", case=POSTS, model="brinkman")
                if r["h_factor"] <= 1
            )
        ),
    ),
    (
        "past x1 (9.8-9.9 % in the posts)",
        "9.9",
        lambda: (
            100
            * max(
                r["l2_vol"]
                for r in rows("depth_averaged", kind="setting", case=POSTS, model="brinkman")
                if r["h_factor"] <= 1
            )
        ),
    ),
    (
        "is 9.4 % (posts) and 3.1 % (sieve) off",
        "9.4",
        lambda: 100 * da(POSTS, "3D depth average")["l2_vol"],
    ),
    (
        "is 9.4 % (posts) and 3.1 % (sieve) off",
        "3.1",
        lambda: 100 * da(SIEVE, "3D depth average")["l2_vol"],
    ),
    ("there, 4-25 % (posts)", "4", lambda: 100 * min(_near_wall(POSTS, "brinkman x1"))),
    ("there, 4-25 % (posts)", "25", lambda: 100 * max(_near_wall(POSTS, "brinkman x1"))),
    ("and 3-14 % (sieve), are close", "3", lambda: 100 * min(_near_wall(SIEVE, "brinkman x1"))),
    ("and 3-14 % (sieve), are close", "14", lambda: 100 * max(_near_wall(SIEVE, "brinkman x1"))),
    (
        "own depth average (5-14 % and",
        "5",
        lambda: 100 * min(_near_wall(POSTS, "3D depth average")),
    ),
    (
        "own depth average (5-14 % and",
        "14",
        lambda: 100 * max(_near_wall(POSTS, "3D depth average")),
    ),
    ("and\n  3-8 %): they", "3", lambda: 100 * min(_near_wall(SIEVE, "3D depth average"))),
    ("and\n  3-8 %): they", "8", lambda: 100 * max(_near_wall(SIEVE, "3D depth average"))),
    ("the local velocity is 40 % off", "40", lambda: 100 * da(SIEVE, "brinkman x1")["l2_aperture"]),
    (
        "(2.58e-4 against 2.62e-4 in 3D)",
        "2.58e-4",
        lambda: da(SIEVE, "brinkman x1")["aperture_flux_share"],
    ),
    (
        "(2.58e-4 against 2.62e-4 in 3D)",
        "2.62e-4",
        lambda: da(SIEVE, "3D reference")["aperture_flux_share"],
    ),
    (
        "is within 1.6 %.",
        "1.6",
        lambda: (
            100
            * abs(
                da(SIEVE, "brinkman x1")["aperture_flux_share"]
                / da(SIEVE, "3D reference")["aperture_flux_share"]
                - 1
            )
        ),
    ),
    (
        "moves a rod 0.07-0.44 um from",
        "0.07",
        lambda: min(r["dy_max_um"] for r in _da_traj(n_split=0)),
    ),
    (
        "moves a rod 0.07-0.44 um from",
        "0.44",
        lambda: max(r["dy_max_um"] for r in _da_traj(n_split=0)),
    ),
    ("1 of 4 rods, 2.2 um at the exit", "1", lambda: sum(r["n_split"] for r in _da_traj())),
    ("1 of 4 rods, 2.2 um at the exit", "4", lambda: len(_da_traj())),
    (
        "1 of 4 rods, 2.2 um at the exit",
        "2.2",
        lambda: max(r["dy_exit_um"] for r in _da_traj(n_split=1)),
    ),
    ("at 33-89x\n  less solve time", "33", lambda: min(_solve_ratio(c) for c in (POSTS, SIEVE))),
    ("at 33-89x\n  less solve time", "89", lambda: max(_solve_ratio(c) for c in (POSTS, SIEVE))),
]


def _fold(text: str) -> str:
    return " ".join(text.split())


def rounds_to(value: float, printed: str) -> bool:
    """``value`` rounded to the precision ``printed`` shows equals it."""
    want = float(printed)
    if "e" in printed or "." not in printed:
        mant = printed.split("e")[0]
        sig = len(mant.replace(".", "").lstrip("0").rstrip("0" if "." not in mant else "")) or 1
        return float(f"{value:.{sig - 1}e}") == want
    return round(float(f"{value:.{len(printed.split('.')[1])}f}"), 12) == want


def _id(entry):
    return f"{entry[1]}@{_fold(entry[0])[:40]}"


@pytest.mark.parametrize("phrase, printed, value", NUMBERS, ids=[_id(e) for e in NUMBERS])
def test_doc_number_is_the_data(phrase, printed, value):
    doc, phrase = _fold(DOC.read_text()), _fold(phrase)
    assert doc.count(phrase) == 1, f"phrase not found once in the doc: {phrase!r}"
    assert re.search(rf"(?<![\w.]){re.escape(printed)}(?!\d|\.\d|[A-Za-jl-wyz_])", phrase), (
        printed,
        phrase,
    )
    v = float(value())
    assert rounds_to(v, printed), f"doc prints {printed} in {phrase!r}; the data give {v:.6g}"


def test_rounding_rule():
    assert rounds_to(1.72e-6, "2e-6") and not rounds_to(2.6e-6, "2e-6")
    assert rounds_to(1071.6, "1100") and rounds_to(4460, "4500") and not rounds_to(1049, "1100")
    assert rounds_to(0.009939, "0.0099") and not rounds_to(0.0101, "0.0099")
    assert rounds_to(1.955, "2.0") and rounds_to(4678, "4678") and not rounds_to(4679, "4678")
    assert rounds_to(79.61, "80") and rounds_to(9.4e6 + 1, "9.4e6")


def doc_charts() -> list[str]:
    """The chart data files named in the doc's table (``name.{json,...}``)."""
    return re.findall(r"`(\w+)\.\{json", DOC.read_text())


def test_doc_table_names_charts():
    assert doc_charts() == [
        "wp_tracker",
        "stability_maps",
        "model_selection",
        "flow_error",
        "depth_averaged",
    ]


# Charts whose stored JSON was written by `make charts` after another chart in the same tree:
# the earlier chart's outputs (tracked files) made git_hash() report -dirty. strict: when they
# are regenerated clean this fails, and the entry must go.
DIRTY_KNOWN: dict[str, str] = {}  # chart name -> why its data record -dirty (none today)


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=DIRTY_KNOWN[n]))
        if n in DIRTY_KNOWN
        else n
        for n in doc_charts()
    ],
)
def test_chart_records_a_clean_commit(name):
    git = chart(name)["machine"]["git"]
    assert re.fullmatch(r"[0-9a-f]{40}", git), f"{name}.json records git {git!r}"


@pytest.mark.parametrize("name", doc_charts())
def test_chart_timings_come_from_the_2_core_machine(name):
    """The doc's "shared 2-core x86-64 machine" is the machine each chart records."""
    m = chart(name)["machine"]
    assert (m["cores"], m["processor"]) == (2, "x86_64")


def _ends_outside(scene, model, method):
    return sorted(
        r["value"]
        for r in rows("wp_tracker", scene=scene, model=model, method=method)
        if "outside" in r["status"]
    )


def test_doc_statuses_are_the_data():
    """The runs the doc names as ending ``outside`` or ``nonfinite``, and the clean extremes."""
    # scipy's methods step into a post at loose rtol (no walls)
    assert _ends_outside("fem", "overdamped", "radau") == [1e-3, 1e-2]
    assert _ends_outside("fem", "inertial", "radau") == [1e-2]
    assert _ends_outside("fem", "overdamped", "lsoda") == [1e-2]
    assert _ends_outside("fem", "inertial", "lsoda") == [1e-3, 1e-2]
    # the compiled methods never do without walls; with walls only inertial RODAS4 at 1e-10
    for m in ("rodas4", "ros_nr", "dopri5", "rk4", "euler"):
        for model in ("overdamped", "inertial"):
            assert _ends_outside("fem", model, m) == []
    walls = [
        (r["model"], r["method"], r["value"])
        for r in rows("wp_tracker", scene="fem_walls")
        if "outside" in r["status"]
    ]
    assert walls == [("inertial", "rodas4", 1e-10)]
    # the tolerance extremes end done for every compiled method
    for r in chart("wp_tracker")["rows"]:
        if r["method"] in ("rodas4", "ros_nr", "dopri5") and r["value"] in (1e-2, 1e-12):
            assert r["status"] == "done", r
    # RK4 past its limit ends nonfinite, below it done
    for r in rows("wp_tracker", scene="jeffery", model="inertial", method="rk4"):
        unstable = r["value"] / tr_meta("tau_min_s") > _threshold("rk4", "theory")
        assert r["status"].endswith("nonfinite") == unstable, r
    # the selection keeps the fluid-acceleration term off in every group, and its stated
    # estimate is twice the first-order prediction
    assert not any(ms_all(lambda r: r["pressure_gradient"]))
    rows_ = chart("model_selection")["rows"]
    for k in ("um", "deg"):
        ratios = [r[f"estimate_{k}"] / r[f"predicted_{k}"] for r in rows_]
        assert ratios == pytest.approx([2.0] * len(rows_))
    # the rotated ovals at beta = 2 exceed the angle estimate without a drift warning
    assert _exceeded() - set(_drift_warned()) == {("posts_oval_rotated", "beta = 2")}


# -- mesh check (make reproduce's, stored from a clean commit) ----------------------------------


def mesh_check(case: str, name: str = "mesh_check") -> dict:
    """A case's check in ``charts/<name>.json``: ``mesh_check`` (the case's mesh today) or
    ``mesh_check_unzoned`` (the sieve's earlier mesh, before ``mouth_size`` and
    ``stream_size``)."""
    (c,) = [c for c in chart(name)["checks"] if c["case"] == case]
    return c


def _probes(case, name="mesh_check"):
    return [p for ps in mesh_check(case, name)["groups"].values() for p in ps]


def _share_change_percent():
    base, fine = mesh_check("sieve_trap")["field_numbers"]["aperture_flux_fraction"]
    return 100 * abs(fine - base) / fine


OLD = "mesh_check_unzoned"
MESH_CHECK_NUMBERS = [
    ("At 714637 DOFs against 4194445", "714637",
     lambda: mesh_check("sieve_trap")["base_field"]["dofs"]),
    ("At 714637 DOFs against 4194445", "4194445",
     lambda: mesh_check("sieve_trap")["fine_field"]["dofs"]),
    ("its largest path distance is 0.091 um", "0.091",
     lambda: mesh_check("sieve_trap")["max_path_distance_um"]),
    ("and 4 of the 4 probes are within the target", "4",
     lambda: sum(p["passed"] for p in _probes("sieve_trap"))),
    ("and 4 of the 4 probes are within the target", "4", lambda: len(_probes("sieve_trap"))),
    ("to the side move by at most 0.019 um", "0.019", lambda: _sieve_shift_um()),
    ("changes by 0.06 % when the mesh is refined", "0.06", lambda: _share_change_percent()),
    ("tracks: 0.091 um (A)", "0.091",
     lambda: mesh_check("lattice_circular")["max_path_distance_um"]),
    ("0.020 um (B, on the finer", "0.020",
     lambda: mesh_check("lattice_oval_tilted")["max_path_distance_um"]),
    ("and 0.087 um (C)", "0.087",
     lambda: mesh_check("lattice_oval_rotated")["max_path_distance_um"]),
    ("at 625214 DOFs against 3637292 its", "625214",
     lambda: mesh_check("sieve_trap", OLD)["base_field"]["dofs"]),
    ("at 625214 DOFs against 3637292 its", "3637292",
     lambda: mesh_check("sieve_trap", OLD)["fine_field"]["dofs"]),
    ("largest path distance was 1.7 um", "1.7",
     lambda: mesh_check("sieve_trap", OLD)["max_path_distance_um"]),
    ("and 1 of the 4 probes was within the target", "1",
     lambda: sum(p["passed"] for p in _probes("sieve_trap", OLD))),
    ("and 1 of the 4 probes was within the target", "4",
     lambda: len(_probes("sieve_trap", OLD))),
    ("by more than 0.1 um at y = 73.7 um", "73.7",
     lambda: _worst_sieve_probe(OLD)["parting_um"][1]),
    ("(its inlet channel opens at y = 80 um)", "80",
     lambda: _sieve_layout("chamber_radius_um")),
    ("the probes moved by at most 0.016 um", "0.016", lambda: _sieve_shift_um(OLD)),
    ("carried and amplified (up to 16x)", "16",
     lambda: _sieve_shift_um(OLD) / (mesh_check("sieve_trap", OLD)["start_shift_nm"] * 1e-3)),
    ("spreads from the 20 um inlet channel", "20",
     lambda: _sieve_layout("channel_width_um")),
    ("`mouth_size` (1 um in the case)", "1", lambda: _sieve_layout("mouth_size_um")),
    ("`stream_size` (2.5 um)", "2.5", lambda: _sieve_layout("stream_size_um")),
]  # fmt: skip


def _sieve_layout(key):
    from cases import load_case

    return load_case("sieve_trap").spec["layout"][key]


def _sieve_shift_um(name="mesh_check"):
    return max(p["start_shift_um"] for p in _probes("sieve_trap", name))


def _worst_sieve_probe(name="mesh_check"):
    return max(_probes("sieve_trap", name), key=lambda p: p["path_distance_um"])


@pytest.mark.parametrize(
    "phrase, printed, value", MESH_CHECK_NUMBERS, ids=[_id(e) for e in MESH_CHECK_NUMBERS]
)
def test_doc_mesh_check_number_is_the_data(phrase, printed, value):
    test_doc_number_is_the_data(phrase, printed, value)


def test_mesh_check_data_come_from_a_clean_commit_and_pass_as_the_doc_says():
    assert re.fullmatch(r"[0-9a-f]{40}", chart("mesh_check")["commit"])
    verdicts = {c["case"]: c["passed"] for c in chart("mesh_check")["checks"]}
    assert verdicts == {
        "sieve_trap": True,
        "lattice_circular": True,
        "lattice_oval_tilted": True,
        "lattice_oval_rotated": True,
    }
    # the sieve's earlier mesh, the one the docs say failed, from a clean commit too
    assert re.fullmatch(r"[0-9a-f]{40}", chart("mesh_check_unzoned")["commit"])
    assert not mesh_check("sieve_trap", "mesh_check_unzoned")["passed"]
    # each lattice probe crossed the rows tracked and left through the outlet, on both meshes
    for case in ("lattice_circular", "lattice_oval_tilted", "lattice_oval_rotated"):
        assert all(p["status"] == ["exited", "exited"] for p in _probes(case))


# -- README -----------------------------------------------------------------------------------
README = ROOT / "README.md"


def _spin_relaxation():
    from tracker import CellShape
    from tracker.stability import fastest_relaxation

    return fastest_relaxation(CellShape(a=0.5e-6, beta=4.0))


def _stokes(f):
    return f(r["stokes"] for r in chart("model_selection")["rows"])


def _sphere_stiffness():
    """6 pi a mu / m_p (1/s) of the paper's a = 0.5 um sphere at the default viscosity."""
    import math

    from tracker import CellShape, Fluid

    shape = CellShape(a=0.5e-6, beta=1.0)
    m_p = 4 / 3 * math.pi * shape.a**3 * shape.density
    return 6 * math.pi * shape.a * Fluid().viscosity / m_p


README_NUMBERS = [
    ("du/dt = -1.54e7 u for a sphere", "1.54e7", _sphere_stiffness),
    ("Stokes numbers of the bundled cases are 3.1e-4..1.8e-3", "3.1e-4", lambda: _stokes(min)),
    ("Stokes numbers of the bundled cases are 3.1e-4..1.8e-3", "1.8e-3", lambda: _stokes(max)),
    ("symmetry axis, relaxes in ~3e-8 s", "3e-8", _spin_relaxation),
]


@pytest.mark.parametrize(
    "phrase, printed, value", README_NUMBERS, ids=[_id(e) for e in README_NUMBERS]
)
def test_readme_number_is_the_data(phrase, printed, value):
    """The README's quoted numbers, by the rule of :func:`test_doc_number_is_the_data`."""
    _check_quoted(README, phrase, printed, value)


def _check_quoted(path: Path, phrase: str, printed: str, value) -> None:
    """``phrase`` is in the doc at ``path`` exactly once and ``printed`` is ``value()``
    rounded by :func:`rounds_to`."""
    doc, phrase = _fold(path.read_text()), _fold(phrase)
    assert doc.count(phrase) == 1, f"phrase not found once in {path.name}: {phrase!r}"
    v = float(value())
    assert rounds_to(v, printed), f"{path.name} prints {printed} in {phrase!r}; data: {v:.6g}"


# -- docs/dld_lattices.md ---------------------------------------------------------------------
DLD_DOC = ROOT / "docs" / "dld_lattices.md"


def _finite(n_posts: int, key: str) -> float:
    (w,) = [w for w in chart("lattice_finite")["widths"] if w["n_posts"] == n_posts]
    return w[key]


def _pct(n_posts, key):
    return lambda: 100 * _finite(n_posts, key)


def _by_width(phrase, key, widths=(5, 9, 13)):
    """One entry per finite-array width for a phrase quoting ``key`` (percent) at each, the
    printed values read from the phrase in order."""
    printed = re.findall(r"\d+\.\d+(?= %)", phrase)
    assert len(printed) == len(widths), (phrase, printed)
    return [(phrase, v, _pct(n, key)) for v, n in zip(printed, widths, strict=True)]


def _ens(key, name="lattice_ensemble"):
    return lambda: chart(name)[key]


def _walls_row(walls):
    return row("lattice_walls", walls=walls)


def _ladder(h_um, name="lattice_mesh_design"):
    (r,) = [r for r in chart(name)["ladder"] if r["h_post_um"] == h_um]
    return r


def _steps(shape, setting):
    (r,) = [
        r for r in chart("lattice_steps")["rows_data"]
        if r["shape"] == shape and r["setting"] == setting
    ]  # fmt: skip
    return {"median": r["median_error_um"], "steps": r["steps"], "switched": r["switched"]}


def test_the_same_cells_switch_side_at_every_step():
    """docs/dld_lattices.md: "In every setting the same cells went round a post on the other
    side" (per-cell errors above 1 um in lattice_steps.json)."""
    assert "In every setting the same cells went round" in _fold(DLD_DOC.read_text())
    by_shape = {}
    for r in chart("lattice_steps")["rows_data"]:
        off = {i for i, e in enumerate(r["per_cell_error_um"]) if e > 1.0}
        by_shape.setdefault(r["shape"], []).append(off)
    for sets in by_shape.values():
        assert all(s == sets[0] for s in sets)


def _disp(name):
    """``(mean, lo, hi, n)`` of an ensemble's displacement per row (um; 95 % Student t)."""
    return chart(name)["disp_per_row_um"]


def _disp_diff(a, b):
    """Difference of two ensembles' mean displacement per row and the half-width of its 95 %
    interval (independent samples: standard errors from each Student-t interval)."""
    from scipy import stats

    def se(d):
        return (d[2] - d[1]) / 2 / stats.t.ppf(0.975, d[3] - 1)

    A, B = _disp(a), _disp(b)
    return A[0] - B[0], stats.norm.ppf(0.975) * float((se(A) ** 2 + se(B) ** 2) ** 0.5)


def _bump_um():
    from cases import load_case

    return 1e6 * load_case("lattice_circular").layout().spec.bump


def _rod_step_motion():
    from cases import load_case
    from tracker.contacts import step_motion

    case = load_case("lattice_circular")
    (shape,) = [s for label, s in case.shapes() if label == "beta = 4"]
    return step_motion(shape)


def test_the_ensemble_differences_the_doc_calls_unresolved_are():
    """docs/dld_lattices.md says both differences' 95 % intervals contain zero."""
    assert "Both intervals contain zero" in _fold(DLD_DOC.read_text())
    for a, b in (
        ("lattice_ensemble_design_dt", "lattice_ensemble"),
        ("lattice_ensemble_design", "lattice_ensemble_design_dt"),
    ):
        d, half = _disp_diff(a, b)
        assert abs(d) < half


DLD_NUMBERS = [
    *_by_width("the difference is 6.6 %, 2.8 % and 2.5 % rms", "finite_vs_lattice_rms"),
    *_by_width("the lattice differs by 1.31 %, 0.69 % and 0.70 %",
               "finite_vs_matched_lattice_rms"),
    ("are 0.58 % for the finite array", "0.58", _pct(5, "finite_h_vs_h2_rms")),
    *_by_width("the difference is 1.19 %, 0.55 % and 0.53 %",
               "finite_vs_matched_lattice_h2_rms"),
    ("the finite array's own mesh error of 0.58 %", "0.58", _pct(5, "finite_h_vs_h2_rms")),
    # the 5-post array's h/2 DOFs scaled by the 9-post array's DOFs at h
    ("at h/2 would need about 5.6e6 DOFs", "5.6e6",
     lambda: _finite(5, "finite_h2_dofs") * _finite(9, "finite_dofs") / _finite(5, "finite_dofs")),
    ("posts, 3099499 DOFs)", "3099499", lambda: _finite(5, "finite_h2_dofs")),
    ("and 0.61 % for the lattice", "0.61", _pct(5, "lattice_h_vs_h2_rms")),
    ("on the finer meshes it stays at 1.09 %", "1.09",
     _pct(5, "finite_h2_vs_matched_lattice_h2_rms")),
    ("took 1242 s of tracking", "1242", _ens("wall_s")),
    ("for 101388381 steps", "101388381", _ens("steps")),
    ("8.2e+04 cell-steps/s", "8.2e+04", _ens("cell_steps_per_s")),
    ("existed took 1636 s", "1636", _ens("wall_s", "lattice_ensemble_cold")),
    ("issue 15, took 293 s", "293", _ens("wall_s", "lattice_ensemble_beads")),
    ("from row 0: 18 us with the walls", "18", lambda: _walls_row("spheroid")["us_per_step"]),
    ("2.5x the bead envelope's", "2.5",
     lambda: _walls_row("spheroid")["us_per_step"] / _walls_row("beads")["us_per_step"]),
    ("and 14.0x a step without walls", "14.0", lambda: _walls_row("spheroid")["ratio"]),
    ("At h_post = 0.6 um (77355 DOFs", "77355", lambda: _ladder(0.6)["dofs"]),
    ("both forcings in 3.7 s)", "3.7", lambda: _ladder(0.6)["mesh_s"] + _ladder(0.6)["solve_s"]),
    ("are within 0.056 um of", "0.056", lambda: _ladder(0.6)["per_probe_max_um"]["sphere 1 um"]),
    ("3 um sphere's within 0.050 um", "0.050",
     lambda: _ladder(0.6)["per_probe_max_um"]["sphere 3 um"]),
    ("where the bead envelope\nleft 0.244 um", "0.244",
     lambda: _ladder(0.6, "lattice_mesh")["per_probe_max_um"]["sphere 3 um"]),
    ("rod's differ by 0.428 um", "0.428",
     lambda: _ladder(0.6)["per_probe_max_um"]["rod beta 2"]),
    ("off by a median 0.228 um", "0.228", lambda: _steps("beta = 1", "at the bound")["median"]),
    ("sized by motion by\n0.357 um", "0.357",
     lambda: _steps("beta = 1", "dt 2e-05 s")["median"]),
    ("(56336 steps against 33066)", "56336",
     lambda: _steps("beta = 1", "at the bound")["steps"]),
    ("(56336 steps against 33066)", "33066", lambda: _steps("beta = 1", "dt 2e-05 s")["steps"]),
    ("stay at 0.077 and 0.062 um", "0.077",
     lambda: _steps("sphere 3 um", "at the bound")["median"]),
    ("stay at 0.077 and 0.062 um", "0.062",
     lambda: _steps("sphere 3 um", "dt 2e-05 s")["median"]),
    ("rod's at 0.066 and 0.053 um", "0.066",
     lambda: _steps("beta = 2", "at the bound")["median"]),
    ("rod's at 0.066 and 0.053 um", "0.053", lambda: _steps("beta = 2", "dt 2e-05 s")["median"]),
    ("1 of 8 of the 1 um", "1", lambda: _steps("beta = 1", "at the bound")["switched"]),
    ("1 of 8 beta = 2 rods", "1", lambda: _steps("beta = 2", "at the bound")["switched"]),
    ("and 4 of 8 beta = 4 rods", "4", lambda: _steps("beta = 4", "at the bound")["switched"]),
    ("A rod's step then costs 3.82 us", "3.82", lambda: _walls_row("design")["us_per_step"]),
    ("3.0x a step without walls", "3.0", lambda: _walls_row("design")["ratio"]),
    ("took **95.4 s** of tracking", "95.4", _ens("wall_s", "lattice_ensemble_design")),
    ("at dt = 2e-5 s, for 36840164 steps", "36840164", _ens("steps", "lattice_ensemble_design")),
    ("2e-5 s, for", "2e-5", _ens("dt_s", "lattice_ensemble_design")),
    ("3.86e+05 cell-steps/s", "3.86e+05", _ens("cell_steps_per_s", "lattice_ensemble_design")),
    ("at dt = 4e-6 s took 214.7 s", "214.7", _ens("wall_s", "lattice_ensemble_design_dt")),
    ("walls at dt = 4e-6 s took", "4e-6", _ens("dt_s", "lattice_ensemble_design_dt")),
    ("0.0625 um for these", "0.0625", lambda: 1e6 * _rod_step_motion()),
    ("mesh walls, dt = 4e-6 s: 0.9599 um", "0.9599", lambda: _disp("lattice_ensemble")[0]),
    ("0.9599 um [0.9437, 0.9761]", "0.9437", lambda: _disp("lattice_ensemble")[1]),
    ("0.9599 um [0.9437, 0.9761]", "0.9761", lambda: _disp("lattice_ensemble")[2]),
    ("designed walls, dt = 4e-6 s: 0.9652 um", "0.9652",
     lambda: _disp("lattice_ensemble_design_dt")[0]),
    ("0.9652 um [0.9493, 0.9812]", "0.9493", lambda: _disp("lattice_ensemble_design_dt")[1]),
    ("0.9652 um [0.9493, 0.9812]", "0.9812", lambda: _disp("lattice_ensemble_design_dt")[2]),
    ("sized by motion: 0.9513 um", "0.9513", lambda: _disp("lattice_ensemble_design")[0]),
    ("0.9513 um [0.9348, 0.9678]", "0.9348", lambda: _disp("lattice_ensemble_design")[1]),
    ("0.9513 um [0.9348, 0.9678]", "0.9678", lambda: _disp("lattice_ensemble_design")[2]),
    ("both at dt = 4e-6 s) is +0.0054 um", "0.0054",
     lambda: _disp_diff("lattice_ensemble_design_dt", "lattice_ensemble")[0]),
    ("interval of +-0.0227 um", "0.0227",
     lambda: _disp_diff("lattice_ensemble_design_dt", "lattice_ensemble")[1]),
    ("both designed) is -0.0140 um", "-0.0140",
     lambda: _disp_diff("lattice_ensemble_design", "lattice_ensemble_design_dt")[0]),
    ("-0.0140 um, +-0.0229 um", "0.0229",
     lambda: _disp_diff("lattice_ensemble_design", "lattice_ensemble_design_dt")[1]),
    ("about 2 % of the bump", "2",
     lambda: 100 * max(_disp_diff("lattice_ensemble_design_dt", "lattice_ensemble")[1],
                       _disp_diff("lattice_ensemble_design", "lattice_ensemble_design_dt")[1])
     / _bump_um()),
    ("the bump of 1.2 um per row", "1.2", lambda: _bump_um()),
    ("makes about 1000 steps per row", "1000",
     lambda: chart("lattice_ensemble")["steps"] / (chart("lattice_ensemble")["cells"]
                                                   * chart("lattice_ensemble")["rows"])),
]  # fmt: skip


@pytest.mark.parametrize("phrase, printed, value", DLD_NUMBERS, ids=[_id(e) for e in DLD_NUMBERS])
def test_dld_doc_number_is_the_data(phrase, printed, value):
    """docs/dld_lattices.md's quoted numbers, by the rule of
    :func:`test_doc_number_is_the_data`."""
    _check_quoted(DLD_DOC, phrase, printed, value)


@pytest.mark.parametrize(
    "name",
    [
        "lattice_finite", "lattice_ensemble", "lattice_ensemble_cold", "lattice_walls",
        "lattice_ensemble_design", "lattice_ensemble_design_dt", "lattice_mesh_design",
        "lattice_steps",
    ],
)  # fmt: skip
def test_dld_doc_data_come_from_a_clean_commit(name):
    assert re.fullmatch(r"[0-9a-f]{40}", chart(name)["commit"])


def test_dld_doc_verdict_on_the_finite_array_is_the_data():
    """ "From 9 posts on, that is below the finite array's own mesh error" (issue 16,
    acceptance 1): the interior cell against the lattice with the lattice's own mesh error
    taken out is within the finite array's mesh error at 9 and 13 posts, and not at 5,
    where the side walls still shape the interior."""
    own = _finite(5, "finite_h_vs_h2_rms")
    below = {n: _finite(n, "finite_vs_matched_lattice_h2_rms") <= own for n in (5, 9, 13)}
    assert below == {5: False, 9: True, 13: True}, below


# -- docs/error_budgets.md --------------------------------------------------------------------
BUDGET_DOC = ROOT / "docs" / "error_budgets.md"


@cache
def _dc_point():
    from paper_figures.dc_budget import budget_of

    return budget_of(chart("dc_budget"))


@cache
def _grid_budgets():
    from paper_figures.dc_budget import budget_of

    return [(p, budget_of(p)) for p in chart("dc_budget_grid")["points"]]


def _grid_ratios(key):
    return [b["dc_um"] / p[key] for p, b in _grid_budgets()]


def _grid_not_numerical():
    from paper_figures.dc_budget import total_bound

    return sum(abs(b["dc_um"] - p["dc_davis_um"]) > total_bound(b) for p, b in _grid_budgets())


def _grid_dc(gap, eps, height):
    (g,) = [
        g
        for g in chart("lattice_sorting")["grid"]
        if (g["gap_um"], g["eps"], g["height_um"]) == (gap, eps, height)
    ]
    return g["locked"]["dc_sim_um"]


BUDGET_NUMBERS = [
    ("the bisected Dc is 1.400 um", "1.400", lambda: _dc_point()["dc_um"]),
    ("the grid's interpolation gave 1.332 um", "1.332", lambda: _grid_dc(4.0, 0.1, 10.0)),
    ("raises Dc by 0.049 um", "0.049", lambda: _dc_point()["terms"]["brownian"]["diff"]),
    ("the mesh moves it by 0.003 um", "0.003", lambda: _dc_point()["terms"]["mesh"]["diff"]),
    ("`rtol / 10` by 0.006 um", "0.006", lambda: _dc_point()["terms"]["tolerance"]["diff"]),
    ("Dc is 0.721-0.823 of Davis's", "0.721", lambda: min(_grid_ratios("dc_davis_um"))),
    ("Dc is 0.721-0.823 of Davis's", "0.823", lambda: max(_grid_ratios("dc_davis_um"))),
    ("0.853-0.942 of Inglis's", "0.853", lambda: min(_grid_ratios("dc_inglis_um"))),
    ("0.853-0.942 of Inglis's", "0.942", lambda: max(_grid_ratios("dc_inglis_um"))),
    ("bounds at 7 of 7 points", "7", _grid_not_numerical),
    ("bounds at 7 of 7 points", "7", lambda: len(chart("dc_budget_grid")["points"])),
]


def test_budget_doc_verdict_within_15_percent_of_inglis_is_the_data():
    """The doc says the simulated Dc lies within 15 % of Inglis at every grid point."""
    assert "lies within 15 % of Inglis's model" in _fold(BUDGET_DOC.read_text())
    assert all(abs(r - 1) <= 0.15 for r in _grid_ratios("dc_inglis_um"))


def _tb():
    return chart("trapping_budget")


def _held(mode, run="base"):
    d = _tb()
    rec = d["base"] if run == "base" else d["terms"][run]
    return sum(rec[mode]["held"])


def _tb_row(mode, term):
    from paper_figures.trapping_budget import budget_of

    return budget_of(_tb())[mode]["held_fraction"]["terms"][term]


def _us_per_step(mode, run):
    rec = _tb()["base"] if run == "base" else _tb()["terms"][run]
    return 1e6 * rec[mode]["wall_s"] / rec[mode]["steps"]


def _trust_hours():
    """The stored runs of make trust: each budget's base and variants, and model_outcomes."""
    total = chart("dc_budget_grid")["wall_s"] + chart("model_outcomes")["wall_s"]
    for name in ("trapping_budget", "error_budget", "dc_budget"):
        d = chart(name)
        total += d["base"]["wall_s"] + sum(t["wall_s"] for t in d["terms"].values())
    return total / 3600


def _sieve_check():
    """The mesh check of the sieve's earlier mesh, the one the stored trapping budget ran on
    (the same DOFs: the budget's ``"dofs"`` row)."""
    c = mesh_check("sieve_trap", "mesh_check_unzoned")
    assert not c["passed"]  # the doc's "against a 0.1 um target" reports a failed check
    assert c["base_field"]["dofs"] == _tb()["field"]["dofs"]
    return c


def _flux_change(term):
    f = _tb()["flux_fraction"]
    return 100 * (f[term] - f["base"]) / f["base"]


def _tbz(mode, run="base", key=None):
    """The trapping budget rerun on the case's mesh today (``trapping_budget_zoned``): the
    held count of ``mode`` in ``run``, or its mesh row's ``key``."""
    from paper_figures.trapping_budget import budget_of

    d = chart("trapping_budget_zoned")
    if key is not None:
        return budget_of(d)[mode]["held_fraction"]["terms"][run][key]
    return sum((d["base"] if run == "base" else d["terms"][run])[mode]["held"])


TRAPPING_ZONED_NUMBERS = [
    ("deterministically 12 of 12 cells are held", "12", lambda: _tbz("deterministic")),
    ("deterministically 12 of 12 cells are held", "12",
     lambda: chart("trapping_budget_zoned")["count"]),
    ("11 of 12 on the 2x finer one (1 lost", "11", lambda: _tbz("deterministic", "mesh")),
    ("11 of 12 on the 2x finer one (1 lost", "1",
     lambda: _tbz("deterministic", "mesh", "lost")),
    ("a change of -0.08 [-0.40, +0.28]", "-0.08", lambda: _tbz("deterministic", "mesh", "diff")),
    ("a change of -0.08 [-0.40, +0.28]", "-0.40", lambda: _tbz("deterministic", "mesh", "lo")),
    ("a change of -0.08 [-0.40, +0.28]", "0.28", lambda: _tbz("deterministic", "mesh", "hi")),
    ("With Brownian motion 5 of 12 are held on both", "5", lambda: _tbz("brownian")),
    ("With Brownian motion 5 of 12 are held on both", "12",
     lambda: chart("trapping_budget_zoned")["count"]),
    ("1 of 12 with `dt / 10`: the step", "1", lambda: _tbz("brownian", "tolerance")),
]  # fmt: skip


def test_budget_doc_zoned_trapping_words_are_the_data():
    """The rerun's words: from a clean commit on the case's mesh (the mesh check's), none
    gained on the finer mesh, the Brownian count the same on both meshes, the step the
    dominant term of the Brownian held count."""
    from paper_figures.trapping_budget import budget_of

    d = chart("trapping_budget_zoned")
    assert re.fullmatch(r"[0-9a-f]{40}", d["commit"])
    assert d["field"]["dofs"] == mesh_check("sieve_trap")["base_field"]["dofs"]
    assert _tbz("deterministic", "mesh", "gained") == 0
    assert _tbz("brownian", "mesh") == _tbz("brownian")
    assert budget_of(d)["brownian"]["held_fraction"]["dominant"] == "tolerance"


TRAPPING_NUMBERS = [
    ("On the case's mesh 11 of 12 cells", "11", lambda: _held("deterministic")),
    ("On the case's mesh 11 of 12 cells", "12", lambda: _tb()["count"]),
    ("The 12 capture cells of", "12", lambda: _tb()["count"]),
    ("each tracked 12 s on its own", "12", lambda: _tb()["t_end_s"]),
    ("finer mesh 5 of 12 are (6 lost", "5", lambda: _held("deterministic", "mesh")),
    ("finer mesh 5 of 12 are (6 lost", "6", lambda: _tb_row("deterministic", "mesh")["lost"]),
    ("The change, -0.50 [-0.77, +0.07]", "-0.50",
     lambda: _tb_row("deterministic", "mesh")["diff"]),
    ("The change, -0.50 [-0.77, +0.07]", "-0.77", lambda: _tb_row("deterministic", "mesh")["lo"]),
    ("The change, -0.50 [-0.77, +0.07]", "0.07", lambda: _tb_row("deterministic", "mesh")["hi"]),
    ("4 of 12 cells are held with the case's", "4", lambda: _held("brownian")),
    ("and 1 of 12 with `dt / 10` (3 lost)", "1", lambda: _held("brownian", "tolerance")),
    ("and 1 of 12 with `dt / 10` (3 lost)", "3", lambda: _tb_row("brownian", "tolerance")["lost"]),
    ("The aperture's share of the flow**, 2.623e-4", "2.623e-4",
     lambda: _tb()["flux_fraction"]["base"]),
    ("changes by -0.039 % with twice", "-0.039", lambda: _flux_change("quadrature")),
    ("and by -0.017 % on the finer mesh", "-0.017", lambda: _flux_change("mesh")),
    ("the held rule's 0.09 um gap", "0.09", lambda: _tb()["held_gap_um"]),
    ("Brownian runs took 3300 s against 63 s", "3300",
     lambda: _tb()["terms"]["mesh"]["brownian"]["wall_s"]),
    ("Brownian runs took 3300 s against 63 s", "63", lambda: _tb()["base"]["brownian"]["wall_s"]),
    ("about 656 us per step against 17 us", "656", lambda: _us_per_step("brownian", "mesh")),
    ("about 656 us per step against 17 us", "17", lambda: _us_per_step("brownian", "base")),
    ("cost about 39x a step", "39",
     lambda: _us_per_step("brownian", "mesh") / _us_per_step("brownian", "base")),
    ("Brownian motion and 12x without", "12",
     lambda: _us_per_step("deterministic", "mesh") / _us_per_step("deterministic", "base")),
    ("1700 for the critical-diameter grid", "1700", lambda: chart("dc_budget_grid")["wall_s"]),
    ("used the sieve's earlier mesh (625214 DOFs)", "625214", lambda: _tb()["field"]["dofs"]),
    ("paths part by up to 1.70 um from", "1.70", lambda: _sieve_check()["max_path_distance_um"]),
    ("against a 0.1 um target", "0.1", lambda: _sieve_check()["target_um"]),
    ("the stored runs add up to 1.7 h", "1.7", lambda: _trust_hours()),
]  # fmt: skip


@pytest.mark.parametrize(
    "phrase, printed, value",
    BUDGET_NUMBERS + TRAPPING_NUMBERS + TRAPPING_ZONED_NUMBERS,
    ids=[_id(e) for e in BUDGET_NUMBERS + TRAPPING_NUMBERS + TRAPPING_ZONED_NUMBERS],
)
def test_budget_doc_number_is_the_data(phrase, printed, value):
    """docs/error_budgets.md's quoted numbers (critical diameters, trapping, cost), by the
    rule of :func:`test_doc_number_is_the_data`."""
    _check_quoted(BUDGET_DOC, phrase, printed, value)


def test_budget_doc_trapping_verdicts_are_the_data():
    """The doc's words: none gained on the finer mesh, the Brownian count kept there with one
    gained and one lost, rtol and contact_tol changing no outcome, and the mesh change not
    resolved; the left-out terms below the held gap."""
    doc = _fold(BUDGET_DOC.read_text())
    assert "(6 lost, none gained)" in doc and "(one gained, one lost)" in doc
    mesh = _tb_row("deterministic", "mesh")
    assert mesh["gained"] == 0 and not mesh["resolved"]
    br = _tb_row("brownian", "mesh")
    assert (br["gained"], br["lost"]) == (1, 1)
    for term in ("tolerance", "contact"):
        r = _tb_row("deterministic", term)
        assert r["gained"] == r["lost"] == 0
    assert all(v < _tb()["held_gap_um"] for v in _tb()["left_out"].values())
