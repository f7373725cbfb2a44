import logging
import os
import tempfile

import pytest

# hypothesis keeps its files (example database, constants cache) in a temporary directory
os.environ.setdefault(
    "HYPOTHESIS_STORAGE_DIRECTORY", os.path.join(tempfile.gettempdir(), "bactosim-hypothesis")
)
from hypothesis import settings  # noqa: E402

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# no example database in the working tree: tests leave files only in temporary directories
settings.register_profile("bactosim", database=None)
settings.load_profile("bactosim")
logging.getLogger("skfem").setLevel(logging.WARNING)


@pytest.fixture(autouse=True, scope="session")
def _cache_in_tmp(tmp_path_factory):
    """Keep every cached mesh and output of the test run inside a temporary directory.

    Under pytest-xdist (``make test``) the workers share one: the run's base directory is
    the parent of each worker's, and the cache's files are written atomically
    (:func:`flowfem.provenance.atomic_savez`), so a mesh or field built by one worker is
    read by the other."""
    old = os.environ.get("BACTOSIM_CACHE")
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    cache = base / "cache"
    cache.mkdir(exist_ok=True)
    os.environ["BACTOSIM_CACHE"] = str(cache)
    yield
    if old is None:
        os.environ.pop("BACTOSIM_CACHE", None)
    else:
        os.environ["BACTOSIM_CACHE"] = old


def pytest_sessionfinish(session, exitstatus):
    """Under pytest-xdist, on the controller once every worker has finished: the check of
    ``tests/test_zz_cache_indexes.py`` (every numba cache index the suite wrote loads in a
    fresh process), which file order runs last only in a single process. A failure fails the
    run with the report."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    from test_zz_cache_indexes import index_dirs, unloadable_indexes

    if config.option.collectonly or not any(any(d.rglob("*.nbi")) for d in index_dirs()):
        return
    with tempfile.TemporaryDirectory() as tmp:
        report = unloadable_indexes(tmp)
    if report:
        config.get_terminal_writer().line(
            f"numba cache indexes that do not load:\n{report}", red=True
        )
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
