"""Shared output of the chart scripts: machine information, JSON + CSV data, plot style.

Every chart's data file records the machine and the software it was measured with, so that a
chart read later says where its timings come from. Files are written atomically.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import platform
import time
from pathlib import Path

from flowfem.provenance import atomic_write_text

CHART_DIR = Path(__file__).resolve().parents[2] / "docs" / "charts"


def machine_info() -> dict:
    """Machine, Python, package versions, thread settings, git hash and time of the run."""
    import numba
    import numpy
    import scipy

    from flowfem.provenance import git_hash, package_version

    try:
        import skfem

        skv = skfem.__version__
    except Exception:  # noqa: BLE001
        skv = "unknown"
    return {
        "node": platform.node(),
        "machine": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "scikit-fem": skv,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
        "bactosim": package_version(),
        "git": git_hash(),
        "time": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def save_rows(name: str, rows: list[dict], meta: dict | None = None, out_dir=None) -> Path:
    """Write ``<name>.json`` (machine info, ``meta``, rows) and ``<name>.csv`` (rows).

    Returns the JSON path. Rows are flat dicts; the CSV header is the union of their keys.
    """
    out = Path(out_dir) if out_dir is not None else CHART_DIR
    doc = {"machine": machine_info(), "meta": meta or {}, "rows": rows}
    jpath = out / f"{name}.json"
    atomic_write_text(jpath, json.dumps(doc, indent=1, default=float))
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_text(out / f"{name}.csv", buf.getvalue())
    return jpath


def load_rows(path) -> dict:
    """Read a chart's JSON data file (``machine``, ``meta``, ``rows``)."""
    return json.loads(Path(path).read_text())


def figure_path(name: str, out_dir=None) -> Path:
    out = Path(out_dir) if out_dir is not None else CHART_DIR
    out.mkdir(parents=True, exist_ok=True)
    return out / f"{name}.png"


def stamp(ax, machine: dict) -> None:
    """Small footer naming the machine the timings come from."""
    ax.annotate(
        f"{machine.get('processor', '?')}, {machine.get('cores', '?')} cores, "
        f"git {str(machine.get('git', '?'))[:10]}, {machine.get('time', '')}",
        xy=(0.0, -0.16),
        xycoords="axes fraction",
        fontsize=6,
        color="0.4",
    )


def chart_main(doc, name, measure, plot, argv=None, *, quick_help=None, after=None):
    """The command line every chart script shares: ``--quick``, ``--plot-only``, ``--out``.

    ``measure(quick)`` returns ``(rows, meta)``, saved by :func:`save_rows`; ``plot(json_path,
    png_path)`` draws the chart from the saved file; ``after(json_path, png_path)``, if given,
    writes anything else from it (e.g. a Markdown table).
    """
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help=quick_help or "fewer settings")
    ap.add_argument("--plot-only", action="store_true", help="replot from the saved data")
    ap.add_argument("--out", default=None, help="output folder (default docs/charts)")
    a = ap.parse_args(argv)
    png = figure_path(name, a.out)
    if not a.plot_only:
        rows, meta = measure(a.quick)
        save_rows(name, rows, meta, a.out)
    jpath = png.with_suffix(".json")
    if after is not None:
        after(jpath, png)
    print("chart:", plot(jpath, png))
