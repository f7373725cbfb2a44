"""flowfem.numba_flags: numba's compiler flags hash and compare as numba's own methods do."""

from helpers import patch_status_with_env_off
from numba.core import targetconfig as tc
from numba.core.compiler import Flags

from flowfem import numba_flags


def _flags(**set_values):
    f = Flags()
    for k, v in set_values.items():
        setattr(f, k, v)
    return f


def test_the_fix_is_applied_on_the_installed_numba():
    assert numba_flags.applied(), numba_flags.status()
    assert tc.TargetConfig.__hash__ is numba_flags._hash
    assert Flags.__eq__ is numba_flags._eq


def test_hash_is_numbas_own():
    for f in (_flags(), _flags(nrt=True), _flags(nrt=True, fastmath=True, boundscheck=False)):
        assert hash(f) == numba_flags.original_hash(f)


def test_equality_is_numbas_own_on_set_unset_and_defaulted_options():
    default = Flags.options["boundscheck"].default
    cases = [
        (_flags(), _flags()),
        (_flags(nrt=True), _flags(nrt=True)),
        (_flags(nrt=True), _flags(nrt=False)),
        (_flags(nrt=True), _flags()),
        # one sets an option to its default, the other leaves it unset: equal by numba's rule
        (_flags(boundscheck=default), _flags()),
        (_flags(boundscheck=not default), _flags()),
    ]
    for a, b in cases:
        assert (a == b) == numba_flags.original_eq(a, b), (a, b)
        assert (b == a) == numba_flags.original_eq(b, a), (a, b)
    a = _flags(nrt=True)
    assert a == a and (a == 1) is False
    # the unset-vs-default pair is equal, the differing pair is not (not all True or False)
    assert _flags(boundscheck=default) == _flags()
    assert _flags(nrt=True) != _flags(nrt=False)


def test_a_dict_keyed_by_flags_finds_the_same_entries():
    table = {("k", _flags(nrt=True)): 1, ("k", _flags()): 2}
    assert table[("k", _flags(nrt=True))] == 1
    assert table[("k", _flags())] == 2
    assert ("k", _flags(nrt=True, fastmath=True)) not in table


def test_switched_off_by_the_environment():
    out = patch_status_with_env_off("numba_flags", numba_flags.ENV)
    assert out == f"False | switched off by {numba_flags.ENV}=0"
