"""The tracker's regression set (tests/regression): every scenario reproduces the trajectories
frozen on the commit named in the set's provenance, bit for bit, on the machine the set was
frozen on (:func:`regression.scenarios.frozen_set` picks this machine's set).

A change that must alter floating-point order (and says why in its commit) may relax a
scenario to 1e-12 relative, listed in ``RELAXED`` with its reason; none is today."""

import numpy as np
import pytest
from regression import scenarios as S

SET, PROVENANCE = S.frozen_set()
FROZEN = np.load(SET)
SCENARIOS = S.scenarios()
RELAXED: dict[str, str] = {}


def _compare(prefix, arrays):
    keys = {k for k in FROZEN.files if k.startswith(prefix + "/")}
    assert keys == {f"{prefix}/{k}" for k in arrays}, "the stored arrays changed"
    for k, v in arrays.items():
        ref = FROZEN[f"{prefix}/{k}"]
        if prefix in RELAXED and v.dtype.kind == "f":
            np.testing.assert_allclose(v, ref, rtol=1e-12, atol=0.0, err_msg=k)
        else:
            np.testing.assert_array_equal(v, ref, err_msg=f"{prefix}/{k}")


def test_the_set_is_frozen_on_a_clean_commit():
    prov = PROVENANCE
    assert prov["tracker_flowfem_cases_clean"] and len(prov["commit"]) == 40
    assert set(prov["scenarios"]) == set(SCENARIOS)
    assert {k.split("/")[0] for k in FROZEN.files} == set(SCENARIOS) | {"ensemble", "case_run"}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_scenario_is_bit_identical(name):
    _compare(name, S.result_arrays(SCENARIOS[name]()))


def test_dask_ensemble_and_case_run_are_bit_identical(tmp_path):
    ens, runs = S.ensemble(tmp_path)
    assert "2 workers" in ens.scheduler
    _compare("ensemble", S.ensemble_arrays(ens))
    for label, g in runs.items():
        _compare(f"case_run/{label}", S.result_arrays(g.result))
