"""Blocks that own states (issue 21 item 1): states in z, real-time states, record columns and workspaces.

A user block outside the package, a first-order filter ẋ = −a x + u₀ of two constant inputs, owns two states in
z; its closed form x(t) = u₀/a + (x(0) − u₀/a) e^{−a t} checks it in the scipy backend (both executions), the
compiled backend and the batch engine, and its record column (x − u₀/a) appears with its units.  A counter block
owns a real-time state, updated at each control call and copied into z by the sampled hook.  Composite adaptation
is such a block (nonholo.loop.composite): it adds no structure of its own and the loop has no special case left.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo.blocks import Block, Record, Sizes, State, declare_blocks
from nonholo.compiled import CompiledRealTimeController, codegen, run_batch
from nonholo.errors import BlockError
from nonholo.loop.assemble import loop_structure
from nonholo.loop.binding import PythonBinding
from nonholo.results.result_columns import result_series
from nonholo.sensors import ForceSensor

RATE, INPUT, X0 = 2.0, (0.3, -0.1), (1.0, 0.5)
T_FINAL = 3.0
SIZES = Sizes(3, 1, 2, 2)


def filter_derive(k, t, z, tau, cfg, ws, dz):
    """ẋ = −a x + u₀ for each of the block's states."""
    for i in range(k.L_x):
        dz[k.Z_x + i] = -cfg[k.O_rate] * z[k.Z_x + i] + cfg[k.O_input + i]


def filter_record(k, t, z, cfg, row):
    """The gap to the steady state, x − u₀/a."""
    for i in range(k.L_x):
        row[k.W_gap + i] = z[k.Z_x + i] - cfg[k.O_input + i] / cfg[k.O_rate]


@dataclass(frozen=True)
class FirstOrderFilter(Block):
    rate: float = RATE
    inputs: tuple = INPUT
    initial: tuple = X0

    name: ClassVar[str] = "lowpass"
    kernels: ClassVar[dict] = {"derive": filter_derive, "record": filter_record}
    units: ClassVar[dict] = {"rate": "1/s"}

    def parameters(self, sizes):
        return {"rate": np.array([self.rate]), "input": np.asarray(self.inputs, float)}

    def states(self, sizes):
        return {"x": State(initial=self.initial, unit="N·m", labels=("x1", "x2"))}

    def records(self, sizes):
        return {"gap": Record(size=2, unit=("N·m", "N·m"))}


def counter_update(k, t, q, dq, tau, cfg, state):
    state[k.S_calls] += 1.0


def counter_sampled(k, state, z):
    z[k.Z_seen] = state[k.S_calls]


@dataclass(frozen=True)
class Counter(Block):
    start: float = 5.0

    name: ClassVar[str] = "counter"
    kernels: ClassVar[dict] = {"update": counter_update, "sampled": counter_sampled}

    def states(self, sizes):
        return {"seen": State(initial=[-1.0])}

    def realtime_states(self, sizes):
        return {"calls": State(initial=[self.start])}


def exact(t, x0=X0):
    steady = np.asarray(INPUT) / RATE
    return steady + (np.asarray(x0) - steady) * np.exp(-RATE * np.asarray(t)[:, None])


def quiet(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


@pytest.fixture(scope="module")
def case():
    return quiet(blocks=[FirstOrderFilter()])


@pytest.mark.parametrize(("backend", "execution"), [("scipy", "python"), ("scipy", "auto"), ("compiled", "auto")])
def test_a_state_in_z_follows_its_closed_form(case, backend, execution):
    t_final = 1.0 if execution == "python" else T_FINAL
    r = nonholo.simulate(case, t_final, backend=backend, execution=execution)
    x = r.block_series["lowpass.x"]
    assert x.shape == (r.t.size, 2)
    assert_allclose(x, exact(r.t), rtol=0, atol=1e-9)  # measured 3e-11 (the solver's tolerance)
    assert_allclose(r.block_series["lowpass.gap"], x - np.asarray(INPUT) / RATE, rtol=0, atol=1e-15)
    assert np.abs(x[-1] - x[0]).min() > 0.1  # it moved: a block ignored would keep x(0)


def test_a_state_in_z_in_the_batch_engine(case):
    b = run_batch(case, n_runs=2, t_final=T_FINAL)
    assert_allclose(b.final_state[:, -2:], np.tile(exact([T_FINAL]), (2, 1)), rtol=0, atol=1e-9)


def test_the_record_columns_and_states_appear_with_their_units(case):
    r = nonholo.simulate(case, 0.5, backend="compiled")
    info = r.names["blocks"]
    assert info["lowpass.x"] == {"kind": "state", "units": ["N·m", "N·m"], "labels": ["x1", "x2"]}
    assert info["lowpass.gap"] == {"kind": "record", "units": ["N·m", "N·m"], "labels": ["gap[0]", "gap[1]"]}
    cols = {name: unit for name, _, unit, _ in result_series(r)}
    assert {k: cols[k] for k in ("lowpass.x1", "lowpass.x2", "lowpass.gap[0]", "lowpass.gap[1]")} == dict.fromkeys(
        ("lowpass.x1", "lowpass.x2", "lowpass.gap[0]", "lowpass.gap[1]"), "N·m"
    )
    assert "blocks" not in nonholo.simulate(quiet(), 0.2, backend="compiled").names  # a case without block states: none


@pytest.mark.parametrize("backend", ["scipy", "compiled"])
def test_a_real_time_state_counts_the_control_calls(backend):
    """The sampled loop starts the block's real-time state at its initial value (5) and calls ``update`` once per
    sample; the ``sampled`` hook shows it in the recorded z: 5 + i + 1 at sample i."""
    case = quiet(blocks=[Counter()])
    r = nonholo.simulate(case, 0.2, backend=backend, sampling=nonholo.ZeroOrderHold(rate=100.0))
    seen = r.block_series["counter.seen"][:, 0]
    assert_allclose(seen, 5.0 + 1.0 + np.round(r.t * 100.0), rtol=0, atol=0)
    rt = CompiledRealTimeController(case)
    st, k = rt._state, rt._k
    assert st[k.counter__S_calls] == 5.0
    for i in range(3):
        rt.update(0.01 * i, case.initial.q, case.initial.dq)
    assert rt._state[k.counter__S_calls] == 8.0


def test_the_offsets_follow_from_the_blocks(case):
    """NZ, NSTATE, the states' and records' offsets are the loop's own plus the blocks', in their order."""
    plain = PythonBinding.of(loop_structure(case.plant, case.controller, ForceSensor()))
    st = loop_structure(case.plant, case.controller, ForceSensor(), None, (FirstOrderFilter(), Counter()))
    k = PythonBinding.of(st)
    assert (k.NZ, k.NSTATE) == (plain.NZ + 2 + 1, plain.NSTATE + 1)
    assert (k.lowpass__Z_x, k.lowpass__L_x, k.counter__Z_seen) == (plain.NZ, 2, plain.NZ + 2)
    assert k.counter__S_calls == plain.NSTATE and k.lowpass__W_gap == st.layout.row["lowpass.gap"][0] == plain.NOUT


def test_a_declaration_change_changes_the_cache_key(case):
    base = loop_structure(case.plant, case.controller, ForceSensor(), None, (FirstOrderFilter(),))

    @dataclass(frozen=True)
    class Wider(FirstOrderFilter):
        def records(self, sizes):
            return {"gap": Record(size=2), "extra": Record(size=1)}

    wider = loop_structure(case.plant, case.controller, ForceSensor(), None, (Wider(),))
    same = loop_structure(case.plant, case.controller, ForceSensor(), None, (FirstOrderFilter(rate=7.0, initial=(0.0, 0.0)),))
    assert codegen.structure_key(same)[0] == codegen.structure_key(base)[0]  # values and initial values: no recompile
    assert codegen.structure_key(wider)[0] != codegen.structure_key(base)[0]


def _with(**methods):
    cls = dataclasses.make_dataclass("Bad", [], bases=(FirstOrderFilter,), frozen=True)
    for name, fn in methods.items():
        setattr(cls, name, fn)
    return cls()


@pytest.mark.parametrize(
    ("block", "message"),
    [
        (
            _with(states=lambda self, s: {"x": State(initial=None)}),
            r"block 'lowpass': state 'x' has no valid initial values .*State\(initial=\.\.\.\)",
        ),
        (_with(states=lambda self, s: {"x": [1.0, 2.0]}), r"block 'lowpass': state 'x' is list, not a nonholo.blocks.State: declare it"),
        (_with(records=lambda self, s: {"x": Record(size=1)}), r"block 'lowpass': the record 'x' has the name of another .* rename one"),
        (_with(states=lambda self, s: {"rate": State([0.0])}), r"block 'lowpass': the state 'rate' has the name of another"),
        (_with(records=lambda self, s: {"gap": Record(size=0)}), r"block 'lowpass': record 'gap' must be a nonholo.blocks.Record\(size=…"),
        (_with(states=lambda self, s: {"x": State([1.0, 2.0], unit=("N·m",))}), r"unit=\('N·m',\) must be a string or 2 strings"),
        (_with(workspace=lambda self, s: {"w": -1}), r"workspace 'w' must be named by an identifier with a size ≥ 1"),
    ],
)
def test_a_bad_declaration_is_one_error_before_any_run(block, message):
    with pytest.raises(BlockError, match=message):
        declare_blocks([block], SIZES)
    with pytest.raises(BlockError, match=message):
        quiet(blocks=[block])  # when the case is built


def test_composite_adaptation_is_a_block_with_two_structures():
    """Composite on and off: two structures, not one per value; no flag, constant or layout entry of its own."""
    keys = set()
    for composite in (None, True, nonholo.controllers.composite.CompositeAdaptation(bandwidth=2.0, weight=(3.0, 4.0))):
        c = quiet(reference="exciting", composite=composite)
        st = loop_structure(c.plant, c.controller, ForceSensor())
        keys.add(codegen.structure_key(st)[0])
        k = PythonBinding.of(st)
        assert not {"CA", "Z_CW", "Z_CT", "S_CZ", "S_CR", "S_CU", "O_CAF", "O_CAR", "NCZ"} & set(vars(k))
        assert not {"CAF", "CAR"} & set(st.layout.cfg)
        if composite is not None:
            assert [b.name for b in st.blocks] == ["composite"] and k.composite__L_filter == 2 * k.P + 2
    assert len(keys) == 2
    loop_dir = Path(nonholo.__file__).parent / "loop"
    for path in loop_dir.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "k.CA" not in text and "st.composite" not in text, path.name


def test_composite_initial_state_is_the_blocks_initial_hook():
    """z_W(0) = −a Ψp(0) ≠ 0 for a robot started moving (on its constraints: q̇ = S(q) (v, ω))."""
    base = quiet(reference="exciting", composite=True)
    dq0 = base.plant.null_space(np.asarray(base.initial.q)) @ np.array([0.3, 0.2])
    c = quiet(reference="exciting", composite=True, dq0=tuple(dq0))
    r = nonholo.simulate(c, 0.2, backend="scipy", execution="python")
    assert_allclose(r.block_series["composite.filter"][0], c.controller.composite_initial_state(c.initial.q, c.initial.dq), rtol=0, atol=0)
    assert np.abs(r.block_series["composite.filter"][0]).max() > 0.0
