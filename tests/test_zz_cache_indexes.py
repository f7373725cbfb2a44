"""Runs last (file order): every numba cache index the suite wrote under the package loads in
a fresh process that cannot import the tests.

numba's on-disk cache keeps one index per compiled function, a pickle of every signature it
was compiled for; a record class defined in a test module (a flow, a method's tableau) would
make the whole index, and so every cached specialisation of a driver function, fail to load
in any later process (a CLI run, a benchmark): ``ModuleNotFoundError`` out of numba. Test
record classes therefore live in the package (:mod:`tracker.testing`) or are compiled with
cache writes off (``tests/test_methods.py``).

Under pytest-xdist (``make test``) the workers' file order is not the suite's, so
``tests/conftest.py`` runs the same check at the session's end, after every worker."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHECK = """
import pickle, sys
from pathlib import Path
bad = []
for f in sorted(Path(sys.argv[1]).rglob("*.nbi")):
    with open(f, "rb") as fh:
        pickle.load(fh)  # numba's version
        data = fh.read()
    try:
        pickle.loads(data)
    except Exception as e:  # noqa: BLE001 - report every unloadable index
        bad.append(f"{f.name}: {type(e).__name__}: {e}")
print("\\n".join(bad))
sys.exit(1 if bad else 0)
"""


def index_dirs() -> list[Path]:
    """The folders numba caches the project's kernels in."""
    dirs = [ROOT / "tracker", ROOT / "flowfem"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    return dirs


def unloadable_indexes(tmp_path) -> str:
    """Every numba cache index under the package (and ``$NUMBA_CACHE_DIR``) loaded in a fresh
    interpreter in ``tmp_path``, with only the project importable: the failures' report, or
    ``""`` when every index loads. Raises ``AssertionError`` when no index exists."""
    dirs = index_dirs()
    assert any(any(d.rglob("*.nbi")) for d in dirs), "the suite cached no kernel"
    report = []
    for d in dirs:
        # a fresh interpreter in an empty directory: only the project importable
        env_path = str(ROOT)
        res = subprocess.run(
            [sys.executable, "-c", CHECK, str(d)],
            cwd=tmp_path,
            env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"},
            capture_output=True,
            text=True,
            timeout=300,
        )
        if res.returncode != 0:
            report.append(res.stdout + res.stderr)
    return "\n".join(report)


@pytest.mark.skipif(
    bool(os.environ.get("PYTEST_XDIST_WORKER")),
    reason="under pytest-xdist the file order does not put this last: conftest's "
    "pytest_sessionfinish runs the check once every worker has finished",
)
def test_every_cache_index_loads_outside_the_test_suite(tmp_path):
    report = unloadable_indexes(tmp_path)
    assert not report, report
