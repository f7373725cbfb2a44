"""A compile-time fix for numba's compiler flags: hashed and compared without rebuilding them.

Why
---
Typing a call to an ``@overload`` function (``numba.core.typing.templates``,
``_OverloadFunctionTemplate._get_impl``) looks its implementation up in a dictionary keyed
by ``(typing context, argument types, keywords, the compiler flags in force)``. The flags
are a ``numba.core.targetconfig.TargetConfig``, and both its ``__hash__`` and its ``__eq__``
call ``values()``: a new dict of every option (about 60, each read through a property).
A lookup hashes the key once and compares it at least once, three ``values()`` dicts or
more. The tracker's kernels type many overload calls (the flow and wall protocols, numpy's
own functions), so in a cold first ``case.run()`` of a small case, profiled with cProfile,
``values()`` under ``_get_impl``'s hash and comparisons took 9 % of the profiled time, the
largest single cost on numba's typing side after the inliner's copies
(:mod:`flowfem.numba_inliner`).

The fix
-------
The same hash and the same equality, without the dicts:

* ``__hash__``: numba's is ``hash(tuple(sorted(self.values())))``; sorting a dict sorts its
  *keys*, so that is the hash of the sorted option names, the same number for every instance
  of a class. It is computed once per class.
* ``__eq__``: the same object is equal; two instances of one class whose explicitly set
  values (``_values``) are equal are equal (every option reads as its set value or its
  default, so their ``values()`` are equal); any other pair is compared by numba's own
  ``__eq__``.

Nothing else changes: the cache finds the same entries, so the same implementations are
compiled and the compiled code is the same (the tracker's regression set,
``tests/test_regression.py``, compares trajectories bit for bit with the fix on).
``tests/test_numba_flags.py`` checks both methods against numba's on set, unset and
defaulted options.

Applied when :mod:`flowfem` is imported, if the installed numba's ``TargetConfig.__hash__``
and ``__eq__`` are still the ones above (checked on their source: another numba version is
left as it is, and :func:`applied` says so). Switched off by ``BACTOSIM_NUMBA_FLAGS=0`` in
the environment (to measure it: ``python
benchmarks/bench_cold_start.py --baseline-env BACTOSIM_NUMBA_FLAGS=0``).
"""

from __future__ import annotations

import inspect

from numba.core import targetconfig as _tc

from .numba_patch import GuardedPatch

ENV = "BACTOSIM_NUMBA_FLAGS"
# the statements of numba's TargetConfig.__hash__ and __eq__ that the fix stands for
_HASH = "return hash(tuple(sorted(self.values())))"
_EQ = "return self.values() == other.values()"

_ORIGINAL_HASH = _tc.TargetConfig.__hash__
_ORIGINAL_EQ = _tc.TargetConfig.__eq__
_CLASS_HASH: dict[type, int] = {}


def _hash(self) -> int:
    cls = type(self)
    h = _CLASS_HASH.get(cls)
    if h is None:  # numba's value: the hash of the sorted option names
        h = _CLASS_HASH[cls] = hash(tuple(sorted(cls.options)))
    return h


def _eq(self, other):
    if self is other:
        return True
    if type(other) is type(self) and self._values == other._values:
        return True
    return _ORIGINAL_EQ(self, other)


def _is_the_known_source() -> bool:
    try:
        src_hash = inspect.getsource(_ORIGINAL_HASH)
        src_eq = inspect.getsource(_ORIGINAL_EQ)
    except (OSError, TypeError):
        return False
    return _HASH in src_hash and _EQ in src_eq


def _install() -> None:
    _tc.TargetConfig.__hash__ = _hash
    _tc.TargetConfig.__eq__ = _eq


_PATCH = GuardedPatch(
    ENV, _is_the_known_source, _install, "this numba's TargetConfig hashes or compares otherwise"
)
apply, applied, status = _PATCH.apply, _PATCH.applied, _PATCH.status


def original_hash(config) -> int:
    """numba's own hash of ``config`` (for the tests)."""
    return _ORIGINAL_HASH(config)


def original_eq(a, b):
    """numba's own comparison of ``a`` and ``b`` (for the tests)."""
    return _ORIGINAL_EQ(a, b)
