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
    """Keep every cached mesh and output of the test run inside a temporary directory."""
    old = os.environ.get("BACTOSIM_CACHE")
    os.environ["BACTOSIM_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("BACTOSIM_CACHE", None)
    else:
        os.environ["BACTOSIM_CACHE"] = old
