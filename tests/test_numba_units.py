"""flowfem.numba_units: a unit computes what its function does, through a pointer, also in a
process that loads its caller from numba's disk cache; the caller links none of its code."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numba_units_case as case
import numpy as np
import pytest
from numba.core.errors import TypingError

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CHILD = """
import json, numpy as np, numba_units_case as case
out = {"caller": case.caller(np.arange(4.0), 2.0),
       "scales": case.scales(np.arange(3.0), 3.0), "closure": case.closure_caller(3.0)}
try:
    case.caller(np.arange(4.0), -1.0)
except ValueError as e:
    out["raised"] = str(e)
out["caller_hits"] = [sum(f.stats.cache_hits.values()) for f in (case.caller, case.closure_caller)]
units = [*case.weighted._dispatchers.values(), *case.shifted_square._dispatchers.values()]
out["unit_hits"] = [sum(d.stats.cache_hits.values()) for d in units]
print(json.dumps(out))
"""


def _child(code, cache_dir, **env):
    """Run ``code`` in a fresh interpreter on the numba cache ``cache_dir``; its last line
    of output, as JSON."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), **env)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT)])
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_unit_returns_what_its_function_does_and_raises_what_it_raises():
    assert case.caller(np.arange(4.0), 2.0) == 6.0 * 2.0 + 4
    with pytest.raises(ValueError, match="negative weighted sum"):
        case.caller(np.arange(4.0), -1.0)
    x = np.arange(3.0)
    assert case.scales(x, 3.0) == 0.0 * 3.0 + (x * 3.0).sum()


def test_the_caller_declares_the_unit_and_holds_none_of_its_code():
    case.caller(np.arange(4.0), 2.0)
    ir = next(iter(case.caller.inspect_llvm().values()))
    assert '@"bactosim.unit$numba_units_case.weighted$' in ir
    # the unit's own function is defined in its own library only
    own = next(iter(case.weighted._dispatchers.values()))
    name = next(iter(own.overloads.values())).fndesc.llvm_func_name
    assert "define " in ir and f"@{name}(" not in ir and f'@"{name}"(' not in ir
    assert name in next(iter(own.inspect_llvm().values()))


def test_a_unit_without_a_resolution_is_a_typing_error_and_python_calls_are_refused():
    with pytest.raises(TypingError, match="scale"):
        case.bad_call(1.0)
    with pytest.raises(TypeError, match="compiled code only"):
        case.weighted(np.arange(2.0), 1.0)


def test_a_cached_caller_loads_its_units_in_a_fresh_process(tmp_path, monkeypatch):
    monkeypatch.setenv("BACTOSIM_NUMBA_OFFLOAD", "0")  # compiled here: counted here
    cold = _child(CHILD, tmp_path)
    warm = _child(CHILD, tmp_path)
    for run in (cold, warm):
        assert run["caller"] == 16.0 and run["scales"] == 9.0 and run["closure"] == 10.0
        assert run["raised"] == "negative weighted sum"
    assert cold["caller_hits"] == [0, 0] and cold["unit_hits"] == [0, 0]
    # the callers come from the cache, and so do their units, the closure's too
    assert warm["caller_hits"] == [1, 1] and warm["unit_hits"] == [1, 1]


OFFLOADED = """
import json, numpy as np, numba_units_case as case
from flowfem import numba_offload
out = {"value": case.offload_caller(np.arange(5.0))}
d = next(iter(case.mean._dispatchers.values()))
out["hits"] = sum(d.stats.cache_hits.values())
out["misses"] = sum(d.stats.cache_misses.values())
out["worker"] = numba_offload._state["worker"] is not None
seen = []
defer = numba_offload.defer
numba_offload.defer = lambda u, a: seen.append(u.name) or defer(u, a)
out["deferred"] = case.deferred_caller(3.0)
out["deferred_units"] = seen
try:
    case.misdeclared_caller(np.arange(5.0))
except TypeError as e:
    out["misdeclared"] = str(e)
print(json.dumps(out))
"""


def test_a_cold_unit_with_a_declared_type_compiles_in_the_second_process(tmp_path):
    run = _child(OFFLOADED, tmp_path, BACTOSIM_NUMBA_OFFLOAD="1")
    assert run["value"] == 4.0 and run["worker"]
    # this process never compiled the unit: it loaded what the worker left in the cache
    assert run["hits"] == 1 and run["misses"] == 0
    assert "returns float64, declared int64" in run["misdeclared"]
    # a deferred unit: typed by its declared type, compiled when the compilation ended
    assert run["deferred"] == 2.5 and set(run["deferred_units"]) == {"deferred_half"}


def test_a_lazy_unit_compiles_when_prepared_and_an_unprepared_call_is_an_error():
    assert case.lazy_caller(3.0, False) == 3.0
    assert not case.lazy_double.compiled((case.types.float64,))  # its caller is compiled
    with pytest.raises(RuntimeError, match="unresolved symbol"):
        case.lazy_caller(3.0, True)
    case.lazy_double.prepare()
    assert case.lazy_double.compiled((case.types.float64,))
    assert case.lazy_caller(3.0, True) == 6.0
