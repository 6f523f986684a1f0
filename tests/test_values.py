"""Packed values addressed by option names (issue 21, item 5): ``run_batch(values=)`` and ``CompiledCase.with_values``.

Every code of the loop's layout has an option name (so no value is reachable only by its code), the names are
unique and live under a reserved prefix (no block namespace can clash); a batch given a torque limit by option
name runs exactly as the one given it by the old code (which warns) and as the case built with that limit, and
differs from the case's own limit (so the value cannot have been ignored).
"""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

import nonholo
from nonholo.blocks import RESERVED_NAMES
from nonholo.compiled import compile_case, run_batch
from nonholo.compiled.values import CODE_NAMES, VALUE_NAMES, named_values
from nonholo.conditions import Conditions
from nonholo.errors import InputError

T_FINAL = 2.0
KW = {"t_final": T_FINAL, "n_runs": 2}


def _case(limit: float):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return dataclasses.replace(nonholo.paper_case(), conditions=Conditions(torque_limit=limit), t_final=T_FINAL)


@pytest.fixture(scope="module")
def limited():
    return _case(1.0)


def test_every_code_has_one_option_name(limited):
    layout = compile_case(limited, warm=()).layout
    codes = [k for k in layout.cfg if "." not in k]
    assert codes and set(codes) <= set(CODE_NAMES), sorted(set(codes) - set(CODE_NAMES))
    assert len(set(VALUE_NAMES.values())) == len(VALUE_NAMES)  # one name per code
    assert {name.split(".")[0] for name in VALUE_NAMES} <= set(RESERVED_NAMES)  # no block may take these namespaces
    assert named_values({"TL": 1.0, "torque_bias.bias": 2.0}) == {"conditions.torque_limit": 1.0, "torque_bias.bias": 2.0}


def test_torque_limit_by_option_name(limited):
    by_name = run_batch(limited, values={"conditions.torque_limit": [0.3, 0.3]}, **KW)
    with pytest.warns(DeprecationWarning, match="'conditions.torque_limit'"):
        by_code = run_batch(limited, values={"TL": [[0.3, 0.3], [0.3, 0.3]]}, **KW)
    with pytest.warns(DeprecationWarning, match=r"run_batch\(blocks=\) is deprecated"):
        by_old = run_batch(limited, blocks={"TL": [[0.3, 0.3], [0.3, 0.3]]}, **KW)
    built = run_batch(_case(0.3), **KW)
    own = run_batch(limited, **KW)
    inferred = run_batch(limited, values={"conditions.torque_limit": [0.3, 0.3]}, t_final=T_FINAL)  # N from the values
    for other in (by_code, by_old, inferred):
        np.testing.assert_array_equal(by_name.final_state, other.final_state)
    np.testing.assert_allclose(by_name.final_state, built.final_state, rtol=0, atol=1e-12)
    assert np.max(np.abs(by_name.final_state - own.final_state)) > 1e-4  # 0.3 N·m binds, 1 N·m does not: the value acts
    assert np.all(by_name.metrics["peak_torque"] <= 0.3 + 1e-12) and np.all(own.metrics["peak_torque"] > 0.3)


def test_with_values_by_option_name(limited):
    cc = compile_case(limited, warm=())
    cfg = cc.with_values({"conditions.torque_limit": [0.3, 0.4], "gains.k1": 0.7})
    o, _ = cc.layout.cfg["torque_limits.limit"]
    k, _ = cc.layout.cfg["K1"]
    assert cfg[o : o + 2].tolist() == [0.3, 0.4] and cfg[k] == 0.7
    with pytest.warns(DeprecationWarning, match="'gains.k1' instead"):
        assert cc.with_values(K1=0.7)[k] == 0.7


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"conditions.torque_limt": [1.0, 1.0]}, "unknown packed block"),
        ({"conditions.seed": [1.0, 2.0]}, "set by seeds="),
        ({"conditions.torque_limit": [[1.0, 1.0, 1.0]] * 2}, "must have shape (2, 2) or (2,)"),
        ({"conditions.torque_limit": [np.nan, 1.0]}, "NaN entries in run(s) [0]"),
    ],
)
def test_bad_values_are_refused(limited, values, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        run_batch(limited, values=values, **KW)
