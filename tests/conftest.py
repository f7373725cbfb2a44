import logging
import os

import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
logging.getLogger("skfem").setLevel(logging.WARNING)


@pytest.fixture(autouse=True, scope="session")
def _cache_in_tmp(tmp_path_factory):
    """Keep every cached mesh and output of the test run inside a temporary directory."""
    old = os.environ.get("BACTOSIM_CACHE")
    os.environ["BACTOSIM_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("BACTOSIM_CACHE", None)
    else:
        os.environ["BACTOSIM_CACHE"] = old
