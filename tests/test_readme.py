"""The Python snippets of README.md and docs/*.md run as tests.

- Every ```python block of a file runs, in the file's order, in one namespace per file, as a
  reader would run them in one session (README's "A cell through that field" uses the field
  of the block before it). Each file starts from a fresh namespace, in a temporary working
  directory, with ``$BACTOSIM_CACHE`` in a temporary directory (tests/conftest.py).
- A block whose first line is ``# not run by tests: <reason>`` is left out; the reason must be
  given. Keep such blocks few: make a slow snippet cheaper instead (README's examples use the
  cases' default mesh sizes and 4 of a case's 20 post rows, so the README runs in about 25 s
  once the tracker's kernels are compiled; on a cold numba cache it compiles them first, for
  minutes).
- A file a snippet reads as the user's own (``device.dxf`` in docs/mask_drawings.md) is copied
  in from the repository first (``FILES``).
- Where a snippet's comments claim a result (an array's shape, a file written, the names of
  the cell groups), ``CLAIMS`` checks it after the file has run.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = "# not run by tests:"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)

# the README's list of statuses ("Statuses: `done`, `exited` ...")
STATUSES = {"done", "exited", "outside", "deposited", "max_steps", "step_underflow", "nonfinite"}


def snippets(path: Path) -> list[tuple[int, str]]:
    """``(first line number, code)`` of every ```python block of ``path``."""
    text = path.read_text()
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in BLOCK.finditer(text)]


def _readme(ns, cwd):
    assert ns["u"].shape == (1, 3)
    assert ns["G"].shape == (1, 3, 3)
    assert (cwd / "field.vtu").stat().st_size > 0
    res = ns["res"]
    n_cells, n_saves, three = res.position.shape
    assert (n_cells, three) == (1, 3) and n_saves > 1
    assert res.orientation.shape == res.position.shape
    runs = ns["runs"]
    assert {"beta = 1", "beta = 4"} <= set(runs)
    for run in runs.values():
        assert set(run.result.status_names) <= STATUSES
    assert set(res.status_names) <= STATUSES


def _mask_drawings(ns, cwd):
    assert "warnings" in ns["layout"].params["import"]
    assert (cwd / "device.gds").stat().st_size > 0
    assert (cwd / "device.svg").stat().st_size > 0


DOCS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]
FILES = {"docs/mask_drawings.md": {"device.dxf": "cases/drawn_posts/drawn_posts.dxf"}}
CLAIMS = {"README.md": _readme, "docs/mask_drawings.md": _mask_drawings}


def test_snippets_are_found():
    """The extraction sees the README's examples and every file with a claim has snippets."""
    assert len(snippets(ROOT / "README.md")) >= 3
    for name in CLAIMS:
        assert snippets(ROOT / name), name


@pytest.mark.parametrize("name", [d for d in DOCS if snippets(ROOT / d)])
def test_snippets_run(name, tmp_path, monkeypatch):
    for target, source in FILES.get(name, {}).items():
        shutil.copy(ROOT / source, tmp_path / target)
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__snippet__"}
    for line, code in snippets(ROOT / name):
        first = code.lstrip().splitlines()[0] if code.strip() else ""
        if first.startswith(SKIP):
            assert first[len(SKIP) :].strip(), f"{name}:{line}: give the reason after {SKIP!r}"
            continue
        # blank lines in front: a traceback names the line of the Markdown file
        exec(compile("\n" * (line - 1) + code, str(ROOT / name), "exec"), ns)
    if name in CLAIMS:
        CLAIMS[name](ns, tmp_path)


def test_the_readme_stokes_range_is_the_stored_data():
    """README quotes the bundled cases' Stokes numbers; they must be those of
    docs/charts/model_selection.json (to the two digits printed)."""
    import json

    text = (ROOT / "README.md").read_text()
    m = re.search(r"Stokes numbers of the bundled cases are ([0-9.e+-]+)\.\.([0-9.e+-]+)", text)
    assert m, "README no longer quotes the Stokes range"
    rows = json.loads((ROOT / "docs/charts/model_selection.json").read_text())["rows"]
    st = [r["stokes"] for r in rows]
    assert float(m.group(1)) == float(f"{min(st):.1e}")
    assert float(m.group(2)) == float(f"{max(st):.1e}")
