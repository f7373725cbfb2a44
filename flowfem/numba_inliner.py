"""A compile-time fix for numba's inliner: each callee's IR copied in linear time.

Why
---
``inline="always"`` makes numba copy the callee's IR at every call site
(``numba.core.inline_closurecall.InlineWorker.inline_ir``, twice: a copy to mutate and a copy
to return). It deep-copies the IR one block at a time, each block with its own memo. Every
variable of a block refers to the function's scope, and the scope holds every variable of
the function, so each block's copy copies the whole scope again: ``O(blocks x variables)``
per call site, quadratic in the callee's size. The tracker's driver inlines large
functions into large functions (the stepper with its right-hand side, the true-shape contact
rule): in a cold first ``case.run()`` of a small case, profiled with cProfile, this copying
(``copy.deepcopy`` called from ``inline_ir``) was the largest cost on numba's Python side.

The fix
-------
While ``inline_ir`` runs, the blocks it copies share one memo per source scope: the scope and
its variables are copied once per copy of the IR, not once per block. The copied IR is the
same graph as before; what changes is only that its blocks share one copy of the scope, as
the blocks of the original IR share one scope (``inline_ir`` points every inlined block at
the caller's scope afterwards anyway). The two copies ``inline_ir`` makes come from two
different source scopes, so they share nothing. Nothing else in numba is touched: other
``deepcopy`` calls get their own memo as before.

Compiled code computes the same: the tracker's regression set (``tests/test_regression.py``)
compares trajectories bit for bit with the fix on. The machine code of a large function can
differ in register allocation and in the order of its reference-count calls (numba meets
the variables in another order), with the same instructions. ``tests/test_numba_inliner.py`` checks
that the blocks of an inlined copy share one scope and that inlined code computes what the
uninlined function does. The same quadratic copy is known upstream (numba issue 8989,
numba-cuda issue 688).

Applied when :mod:`flowfem` is imported (every compiled kernel of the project is compiled
after that), if the installed numba's ``inline_ir`` still copies block by block (checked on
its source: another numba version is left as it is, and :func:`applied` says so). Switched
off by ``BACTOSIM_NUMBA_INLINER=0`` in the environment (to measure it: ``python
benchmarks/bench_cold_start.py --inliner-off``).
"""

from __future__ import annotations

import copy as _copy
import inspect

from numba.core import inline_closurecall as _icc
from numba.core import ir as _ir

from .numba_patch import GuardedPatch

ENV = "BACTOSIM_NUMBA_INLINER"
# the statement of numba's inline_ir that copies one block with a memo of its own
_PER_BLOCK_COPY = "copy.deepcopy(the_ir.blocks[block_label])"


class _SharedMemoCopy:
    """Stands for the ``copy`` module inside ``numba.core.inline_closurecall``: within an
    ``inline_ir`` call (``memos`` not None) a block is copied with the memo of its scope;
    everything else is the ``copy`` module's own."""

    def __init__(self):
        self.memos = None  # {id(source scope): memo} of the inline_ir call running

    def deepcopy(self, x, memo=None):
        if memo is None and self.memos is not None and isinstance(x, _ir.Block):
            memo = self.memos.setdefault(id(x.scope), {})
        return _copy.deepcopy(x, memo)

    def __getattr__(self, name):
        return getattr(_copy, name)


_SHIM = _SharedMemoCopy()
_ORIGINAL = _icc.InlineWorker.inline_ir


def _inline_ir(self, *args, **kwargs):
    outer = _SHIM.memos
    _SHIM.memos = {}  # the memos hold the copied objects for this call only
    try:
        return _ORIGINAL(self, *args, **kwargs)
    finally:
        _SHIM.memos = outer


def _copies_block_by_block() -> bool:
    try:
        source = inspect.getsource(_ORIGINAL)
    except (OSError, TypeError):
        return False
    return _PER_BLOCK_COPY in source and getattr(_icc, "copy", None) is _copy


def _install() -> None:
    _icc.copy = _SHIM
    _icc.InlineWorker.inline_ir = _inline_ir


_PATCH = GuardedPatch(
    ENV, _copies_block_by_block, _install, "this numba's inline_ir does not copy block by block"
)
apply, applied, status = _PATCH.apply, _PATCH.applied, _PATCH.status
