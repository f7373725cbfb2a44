"""flowfem.numba_inliner: numba's inliner copies a callee's IR with one scope copy per IR copy
(not one per block), and inlined code computes what the function does."""

from helpers import patch_status_with_env_off
from numba import njit
from numba.core import inline_closurecall as icc

from flowfem import numba_inliner


@njit(inline="always")
def _branchy(x):
    s = 0.0
    for i in range(4):
        if x > i:
            s += x * i
        else:
            s -= i
    return s


def test_the_fix_is_applied_on_the_installed_numba():
    assert numba_inliner.applied(), numba_inliner.status()
    assert icc.InlineWorker.inline_ir is numba_inliner._inline_ir


def test_an_inlined_copy_has_one_scope_and_shares_nothing_with_the_caller(monkeypatch):
    returned = []
    inline_ir = icc.InlineWorker.inline_ir

    def spy(self, *args, **kwargs):
        out = inline_ir(self, *args, **kwargs)
        returned.append(out)
        return out

    monkeypatch.setattr(icc.InlineWorker, "inline_ir", spy)

    @njit
    def caller(x):
        return _branchy(x) + _branchy(x + 1.5)

    assert caller(2.0) == _branchy.py_func(2.0) + _branchy.py_func(3.5)
    assert len(returned) == 2  # one inline per call site
    for original, inlined, _, _ in returned:
        assert len(original.blocks) > 3
        # the unmutated copy inline_ir returns: one scope for all its blocks (numba's own
        # block-by-block copy gives each block a scope of its own)
        assert len({id(b.scope) for b in original.blocks.values()}) == 1
        # ... and no block or statement shared with the blocks inlined into the caller
        assert not {id(b) for b in original.blocks.values()} & {id(b) for b in inlined.values()}
        stmts = {id(s) for b in inlined.values() for s in b.body}
        assert not stmts & {id(s) for b in original.blocks.values() for s in b.body}


def test_other_copies_keep_their_own_memo():
    x = [[1.0], [2.0]]
    y = icc.copy.deepcopy(x)
    assert y == x and y[0] is not x[0]


def test_switched_off_by_the_environment():
    out = patch_status_with_env_off("numba_inliner", numba_inliner.ENV)
    assert out == f"False | switched off by {numba_inliner.ENV}=0"
