"""The block protocol (nonholo.blocks) and the blocks of examples/custom_block.py (issue 21, items 1, 3, 4 and 7).

``bias_case(0.05)`` (a user's TorqueBias at the actuator hook) must give the run of the built-in constant input
disturbance of 0.05 N·m, and ``my_kanayama_case()`` (a user's controller block) the run of the built-in
``kanayama-ct`` baseline, in both backends and in the batch engine; each is also checked to differ from the
undisturbed paper case, so the comparison cannot pass with the blocks ignored.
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
from nonholo.blocks import Block, Sizes, declare_blocks
from nonholo.compiled import cachekey, codegen, run_batch
from nonholo.conditions import Conditions, InputDisturbance, Payload
from nonholo.controllers.baselines import baseline_case
from nonholo.errors import BlockError, ShapeError
from nonholo.loop.assemble import loop_structure
from nonholo.sensors import ForceSensor

T_FINAL = 4.0
TOL = 1e-9  # issue 21 item 4: the same run, to 1e-9
SIZES = Sizes(3, 1, 2, 2)


@pytest.fixture(scope="module")
def cases(example, paper):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        disturbed = dataclasses.replace(paper, conditions=Conditions(disturbance=InputDisturbance(kind="constant", amplitude=0.05)))
        return {
            "bias": example.bias_case(0.05),
            "disturbed": disturbed,
            "mine": example.my_kanayama_case(),
            "kanayama": baseline_case(paper, "kanayama-ct"),
            "paper": paper,
        }


def _run(case, backend, execution="auto"):
    return nonholo.simulate(case, backend=backend, execution=execution, t_final=T_FINAL)


def _same_run(a, b):
    for field in ("q", "dq", "beta_hat", "tau", "lam"):
        assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=TOL, err_msg=field)
    assert a.status == b.status == nonholo.RunStatus.SUCCESS


@pytest.mark.parametrize(("mine", "builtin"), [("bias", "disturbed"), ("mine", "kanayama")])
@pytest.mark.parametrize(("backend", "execution"), [("scipy", "python"), ("scipy", "compiled"), ("compiled", "auto")])
def test_user_blocks_give_the_builtin_runs(cases, mine, builtin, backend, execution):
    a = _run(cases[mine], backend, execution)
    b = _run(cases[builtin], backend, execution)
    assert len(a.t) == len(b.t) and len(a.t) > 10
    _same_run(a, b)
    # and the feature acts: the undisturbed paper case is another run
    c = _run(cases["paper"], backend, execution)
    assert np.abs(a.q[-1] - c.q[-1]).max() > 1e-4


@pytest.mark.parametrize(("mine", "builtin"), [("bias", "disturbed"), ("mine", "kanayama")])
def test_user_blocks_in_the_batch_engine(cases, mine, builtin):
    kw = dict(n_runs=3, t_final=T_FINAL, q0=np.array([[3.0, 0.0, 0.5], [3.1, -0.1, 0.4], [2.9, 0.2, 0.6]]))
    a, b = run_batch(cases[mine], **kw), run_batch(cases[builtin], **kw)
    assert (a.status == 0).all() and (b.status == 0).all()
    assert_allclose(a.final_state, b.final_state, rtol=0, atol=TOL)
    c = run_batch(cases["paper"], **kw)
    assert np.abs(a.final_state[:, :3] - c.final_state[:, :3]).max() > 1e-4


def test_a_blocks_values_by_name_per_run(cases):
    """``run_batch(values={"torque_bias.bias": ...})``: the block's namespaced values per run, without recompiling."""
    kw = dict(n_runs=2, t_final=T_FINAL)
    a = run_batch(cases["bias"], values={"torque_bias.bias": [[0.05, 0.05], [0.0, 0.0]]}, **kw)
    assert_allclose(a.final_state[0], run_batch(cases["disturbed"], **kw).final_state[0], rtol=0, atol=TOL)
    assert_allclose(a.final_state[1], run_batch(cases["paper"], **kw).final_state[0], rtol=0, atol=TOL)


def test_an_inactive_block_is_left_out_of_the_structure(example, paper):
    plain = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions)
    off = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [example.TorqueBias(0.0)])
    on = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [example.TorqueBias(0.05)])
    assert off.blocks == () and codegen.structure_key(off) == codegen.structure_key(plain)
    assert [b.name for b in on.blocks] == ["torque_bias"] and on.layout.cfg["torque_bias.bias"][1] == 2
    # other values of an active block do not recompile; another size of its parameters does
    again = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [example.TorqueBias((0.1, -0.2))])
    assert codegen.structure_key(again) == codegen.structure_key(on) != codegen.structure_key(plain)


def test_the_block_declaration_is_in_the_cache_key(example, paper, monkeypatch):
    on = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [example.TorqueBias(0.05)])
    key = codegen.structure_key(on)[0]
    real = cachekey.module_digest
    monkeypatch.setattr(cachekey, "module_digest", lambda m: "edited" if m == "custom_block" else real(m))
    assert codegen.structure_key(on)[0] != key  # an edit of the block's module (its class or its kernels)
    monkeypatch.setattr(cachekey, "module_digest", real)

    @dataclass(frozen=True)
    class Renamed(example.TorqueBias):
        name: ClassVar[str] = "other_bias"

    other = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [Renamed(0.05)])
    assert codegen.structure_key(other)[0] != key


def test_blocks_reach_the_generated_module(example, paper):
    st = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [example.TorqueBias(0.05)])
    src = codegen.generate_source(st, "test", True)
    assert "torque_bias__O_bias" in src and "H_ACTUATE = True" in src and "H_CONTROL = False" in src
    assert "def hk_actuate" not in src  # the dispatcher is inlined where the loop calls it


# ---------------------------------------------------------------- bad blocks
def _kernel(k, t, q, dq, Bp, cfg, extra):
    for j in range(k.R):
        extra[j] += cfg[k.O_bias + j]


def _short_kernel(k, t, q, extra):
    pass


def _uncompilable(k, t, q, dq, Bp, cfg, extra):
    extra[0] += cfg.tolist()[0]  # a Python list: numba refuses


@dataclass(frozen=True)
class Good(Block):
    name: ClassVar[str] = "good"
    kernels: ClassVar[dict] = {"actuate": _kernel}

    def parameters(self, sizes):
        return {"bias": np.zeros(sizes.r)}


@dataclass
class Mutable(Block):
    name: ClassVar[str] = "mutable"


@dataclass(frozen=True)
class BadName(Block):
    name: ClassVar[str] = "Bad-Name"


@dataclass(frozen=True)
class Reserved(Block):
    name: ClassVar[str] = "conditions"


@dataclass(frozen=True)
class UnknownHook(Block):
    name: ClassVar[str] = "unknown_hook"
    kernels: ClassVar[dict] = {"steer": _kernel}


@dataclass(frozen=True)
class WrongSignature(Block):
    name: ClassVar[str] = "wrong_signature"
    kernels: ClassVar[dict] = {"actuate": _short_kernel}


@dataclass(frozen=True)
class BadParameter(Block):
    name: ClassVar[str] = "bad_parameter"

    def parameters(self, sizes):
        return {"gain": np.full((2, 2), np.nan)}


@dataclass(frozen=True)
class BadUnits(Block):
    name: ClassVar[str] = "bad_units"
    units: ClassVar[dict] = {"missing": "m"}


@dataclass(frozen=True)
class Uncompilable(Good):
    name: ClassVar[str] = "uncompilable"
    kernels: ClassVar[dict] = {"actuate": _uncompilable}


@pytest.mark.parametrize(
    ("block", "message"),
    [
        (Mutable(), r"block Mutable: a block must be a @dataclass\(frozen=True\)"),
        (BadName(), r"name='Bad-Name' must be a lowercase identifier"),
        (Reserved(), r"not one of .*conditions"),
        (
            UnknownHook(),
            r"block 'unknown_hook' \(UnknownHook\): kernel at hook 'steer': no such hook; the hooks are actuate, limit, measure, plant_parameters, control",
        ),
        (
            WrongSignature(),
            r"_short_kernel\('k', 't', 'q', 'extra'\) does not have the hook's signature; expected \(k, t, q, dq, Bp, cfg, extra\)",
        ),
        (BadParameter(), r"block 'bad_parameter': parameter 'gain' must be a non-empty 1-D vector of numbers without NaN"),
        (BadUnits(), r"block 'bad_units': units names 'missing', which is not an option field"),
        ("not a block", r"blocks must be a list or tuple"),
    ],
)
def test_a_block_that_breaks_the_protocol_is_named(block, message):
    with pytest.raises(BlockError, match=message):
        declare_blocks([block] if block != "not a block" else block, SIZES)


def test_clashing_blocks_are_refused(example):
    with pytest.raises(BlockError, match="two blocks are named 'good'"):
        declare_blocks([Good(), Good()], SIZES)
    with pytest.raises(BlockError, match=r"blocks \['my_kanayama', 'second'\] all have a kernel at hook 'control'"):

        @dataclass(frozen=True)
        class Second(example.MyKanayama):
            name: ClassVar[str] = "second"

        declare_blocks([example.MyKanayama(), Second()], SIZES)


def test_a_case_refuses_a_bad_block_when_it_is_built(paper):
    with pytest.raises(BlockError, match="wrong_signature"):
        dataclasses.replace(paper, blocks=(WrongSignature(),))


def test_a_kernel_numba_cannot_compile_is_named(paper):
    st = loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [Uncompilable()])
    with pytest.raises(
        BlockError, match=r"block 'uncompilable': kernel _uncompilable at hook 'actuate' cannot be compiled by numba"
    ) as err:
        codegen.check_block_kernels(st)
    assert "tolist" in str(err.value) and "\x1b" not in str(err.value)  # numba's reason, without terminal colours
    # a good kernel passes the same check, and the Python path runs the bad one (it is valid Python)
    codegen.check_block_kernels(loop_structure(paper.plant, paper.controller, ForceSensor(), paper.conditions, [Good()]))


# ------------------------------------------------------------------ the input disturbance, a built-in block (item 2)
def _old_input_offset(cond, r, t, Bp, dq):
    """The loop's d(t) − τ_f(ω) as it was written before the disturbance became a block (the reference, in floats)."""
    import math

    from nonholo.conditions import DISTURBANCE_COMPONENTS as K
    from nonholo.conditions import disturbance_phases

    d_ = cond.disturbance
    amp = np.broadcast_to(np.asarray(d_.amplitude, dtype=float), (r,))
    dc, da, dna = (amp if d_.kind == kind else np.zeros(r) for kind in ("constant", "sinusoid", "noise"))
    dw, dph = (2 * math.pi * d_.frequency, d_.phase) if d_.kind == "sinusoid" else (0.0, 0.0)
    dna = dna * math.sqrt(2.0 / K)
    dnw = 2 * math.pi * d_.bandwidth / K if d_.kind == "noise" else 0.0
    dnp = disturbance_phases(cond.seed, r * K) if d_.kind == "noise" else np.zeros(r * K)
    fv = np.broadcast_to(np.asarray(cond.friction_viscous, dtype=float), (r,))
    fc = np.broadcast_to(np.asarray(cond.friction_coulomb, dtype=float), (r,))
    out = np.zeros(r)
    for j in range(r):
        w = 0.0
        for i in range(len(dq)):
            w += Bp[i, j] * dq[i]
        f = fv[j] * w + fc[j] * math.tanh(w / cond.friction_velocity)
        d = dc[j]
        if da[j] != 0.0:
            d += da[j] * math.sin(dw * t + dph)
        if dna[j] != 0.0:
            s = 0.0
            for i in range(K):
                s += math.sin((i + 1) * dnw * t + dnp[j * K + i])
            d += dna[j] * s
        out[j] = d - f
    return out


@pytest.mark.parametrize(
    "disturbance",
    [
        InputDisturbance(kind="constant", amplitude=(0.05, -0.02)),
        InputDisturbance(kind="sinusoid", amplitude=0.05, frequency=0.7, phase=0.3),
        InputDisturbance(kind="noise", amplitude=0.01, bandwidth=2.0),
    ],
)
def test_the_disturbance_block_is_the_old_loop_bit_for_bit(paper, disturbance):
    """What the plant receives on top of τ, through the block at the actuate hook, is the old ``d − τ_f`` exactly."""
    from nonholo.loop.hooks import plant_input_offset
    from nonholo.simulation.executor import PythonExecutor

    cond = Conditions(disturbance=disturbance, friction_viscous=1e-3, friction_coulomb=(0.002, 0.004), seed=7)
    case = dataclasses.replace(paper, conditions=cond)
    ex = PythonExecutor(case, ForceSensor())
    assert [b.name for b in ex.structure.blocks] == ["wheel_friction", "torque_limits", "measurement_noise", "payload", "input_disturbance"]
    assert not any("DC" == k for k in ex.structure.layout.cfg)
    rng = np.random.default_rng(3)
    for _ in range(20):
        t, q, dq, Bp = rng.uniform(0, 20), rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal((3, 2))
        extra = np.full(2, np.nan)
        plant_input_offset(ex.k, t, q, dq, Bp, ex.cfg, extra)
        np.testing.assert_array_equal(extra, _old_input_offset(cond, 2, t, Bp, dq))
    plain = PythonExecutor(dataclasses.replace(paper, conditions=Conditions(friction_viscous=1e-3)), ForceSensor())
    extra = np.zeros(2)
    plant_input_offset(plain.k, 1.0, q, dq, Bp, plain.cfg, extra)
    assert [b.name for b in plain.structure.blocks] == ["wheel_friction", "torque_limits", "measurement_noise", "payload"] and np.max(
        np.abs(extra - _old_input_offset(cond, 2, 1.0, Bp, dq))
    ) > 1e-4


# ------------------------------------------------------------------ the other built-in conditions, blocks (item 2)
#: The Layout entries (and binding offsets) of the conditions that became blocks: none may be left.
MOVED_CODES = ("FV", "FCU", "FW", "TL", "RL", "DT0", "NQS", "NDS", "SEED", "TPAY", "PP2", "BT2")
#: Every condition on (the continuous ones: the loop's structure holds them all the same).
EVERY_CONDITION = dict(
    control_rate=100.0,
    torque_limit=0.4,
    torque_rate_limit=30.0,
    noise_q_std=0.001,
    friction_viscous=2e-4,
    friction_coulomb=0.002,
    disturbance=InputDisturbance("constant", 0.01),
    payload=Payload(time=1.0, add={"m": 0.3}),
)


def test_the_conditions_that_are_blocks_have_no_special_case_left(paper):
    """No Layout entry, binding offset, packed value or loop-kernel read of theirs; their blocks take their place."""
    from nonholo.loop.binding import PythonBinding

    cond = Conditions(**EVERY_CONDITION)
    st = loop_structure(paper.plant, paper.controller, ForceSensor(), cond)
    assert not set(MOVED_CODES) & set(st.layout.cfg)
    assert not any(hasattr(PythonBinding.of(st), f"O_{c}") for c in MOVED_CODES)
    assert not hasattr(cond, "packed") and not hasattr(PythonBinding.of(st), "CD")  # nothing packs or flags them
    assert {"wheel_friction.viscous", "wheel_friction.coulomb", "wheel_friction.velocity"} <= set(st.layout.cfg)
    assert {"torque_limits.limit", "torque_limits.rate_limit", "torque_limits.first_period"} <= set(st.layout.cfg)
    assert {"measurement_noise.q_std", "measurement_noise.dq_std", "measurement_noise.seed"} <= set(st.layout.cfg)
    assert {"payload.time", "payload.plant_parameters", "payload.beta"} <= set(st.layout.cfg)
    loop_dir = Path(nonholo.__file__).parent / "loop"
    for path in loop_dir.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not [c for c in MOVED_CODES if f"k.O_{c} " in text or f"k.O_{c}]" in text], path.name
        assert "k.CD" not in text, path.name
    ideal = loop_structure(paper.plant, paper.controller, ForceSensor(), Conditions())
    assert not ideal.blocks and not any(k.startswith("wheel_friction.") for k in ideal.layout.cfg)  # the ideal loop: none


def _flipped_friction(k, t, q, dq, Bp, cfg, extra):
    """The wheel friction with its sign flipped (a wrong block: it pushes the wheels)."""
    for j in range(k.R):
        w = 0.0
        for i in range(k.N):
            w += Bp[i, j] * dq[i]
        extra[j] += cfg[k.O_viscous + j] * w + cfg[k.O_coulomb + j] * np.tanh(w / cfg[k.O_velocity])


def _friction_blocks():
    from nonholo.loop.wheel_friction import WheelFrictionBlock

    @dataclass(frozen=True)
    class Flipped(WheelFrictionBlock):
        name: ClassVar[str] = "flipped_friction"
        kernels: ClassVar[dict] = {"actuate": _flipped_friction}

    kw = dict(viscous=(1e-3,), coulomb=(0.002, 0.004), velocity=0.05)
    return WheelFrictionBlock(**kw), Flipped(**kw)


def test_the_friction_block_alone_is_the_friction_condition(paper):
    """WheelFrictionBlock given as a case's block (no conditions) is the conditions' friction: the same plant input
    at every state and the same run, exactly; the block with its sign flipped is not."""
    from nonholo.loop.hooks import plant_input_offset
    from nonholo.simulation.executor import PythonExecutor

    block, flipped = _friction_blocks()
    by_cond = dataclasses.replace(
        paper, conditions=Conditions(friction_viscous=1e-3, friction_coulomb=(0.002, 0.004), friction_velocity=0.05)
    )
    by_block, wrong = (dataclasses.replace(paper, blocks=(b,)) for b in (block, flipped))
    ex = {name: PythonExecutor(c, ForceSensor()) for name, c in (("cond", by_cond), ("block", by_block), ("wrong", wrong))}
    rng = np.random.default_rng(5)
    for _ in range(20):
        t, q, dq, Bp = rng.uniform(0, 20), rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal((3, 2))
        out = {}
        for name, e in ex.items():
            out[name] = np.full(2, np.nan)
            plant_input_offset(e.k, t, q, dq, Bp, e.cfg, out[name])
        np.testing.assert_array_equal(out["block"], out["cond"])
        assert np.max(np.abs(out["wrong"] - out["cond"])) > 1e-3
    a, b, w = (nonholo.simulate(c, 0.2, execution="python") for c in (by_cond, by_block, wrong))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert np.max(np.abs(w.dq - a.dq)) > 1e-5


def _old_limits(tau, prev, h, rate, lim):
    """The loop's slew then saturate and at_limit as they were written before the limits became a block."""
    tau = np.array(tau, dtype=float)
    for j in range(tau.size):
        step = rate[j] * h
        d = tau[j] - prev[j]
        tau[j] = prev[j] + step if d > step else (prev[j] - step if d < -step else tau[j])
    tau = np.where(tau > lim, lim, np.where(tau < -lim, -lim, tau))
    return tau, bool(np.any(np.abs(tau) >= lim))


def _loose_limit(k, t, dt, prev, cfg, tau, at):
    """A wrong limit block: it clips to twice the limit."""
    for j in range(k.R):
        lim = 2.0 * cfg[k.O_limit + j]
        tau[j] = min(max(tau[j], -lim), lim)


def test_the_torque_limits_block_is_the_old_output_stage_and_alone_the_limit_condition(paper):
    """Through the limit hook: the old slew-then-clip and at-limit test exactly (first command and later ones); the
    block given alone as a case's block runs as Conditions(torque_limit=...), a wrong block does not."""
    from nonholo.loop.torque_limits import TorqueLimitsBlock
    from nonholo.simulation.executor import PythonExecutor

    cond = Conditions(control_rate=100.0, torque_limit=(0.3, 0.2), torque_rate_limit=(20.0, 40.0))
    k = PythonExecutor(dataclasses.replace(paper, conditions=cond), ForceSensor()).k
    cfg = PythonExecutor(dataclasses.replace(paper, conditions=cond), ForceSensor()).cfg
    rng = np.random.default_rng(8)
    for i in range(40):
        tau, prev = rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.3, 0.3, 2)
        dt = 0.0 if i % 4 == 0 else rng.uniform(1e-3, 2e-2)
        out, at = tau.copy(), np.zeros(2)
        k.hk_limit(0.1 * i, dt, prev, cfg, out, at)
        want, at_want = _old_limits(tau, prev, dt if dt > 0 else 0.01, (20.0, 40.0), np.array([0.3, 0.2]))
        np.testing.assert_array_equal(out, want)
        assert bool(at.any()) == at_want and set(np.flatnonzero(at)) == set(np.flatnonzero(np.abs(want) >= [0.3, 0.2]))

    @dataclass(frozen=True)
    class Loose(TorqueLimitsBlock):
        name: ClassVar[str] = "loose_limits"
        kernels: ClassVar[dict] = {"limit": _loose_limit}

    by_cond = dataclasses.replace(paper, conditions=Conditions(torque_limit=0.05))
    by_block, wrong = (dataclasses.replace(paper, blocks=(b((0.05,)),)) for b in (TorqueLimitsBlock, Loose))
    a, b, w = (nonholo.simulate(c, 0.2, execution="python") for c in (by_cond, by_block, wrong))
    assert np.abs(a.tau).max() == 0.05  # the limit binds
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert np.abs(w.tau).max() > 0.06


def _old_measurement_noise(cfg_seed, q_std, dq_std, sample, q, dq):
    """The loop's measurement_noise as it was written before the noise became a block (q + σ g, Box–Muller)."""
    from nonholo.loop.measurement_noise import unit_uniform

    qm, dqm = np.empty(q.size), np.empty(q.size)
    for i in range(q.size):
        for which in range(2):
            ch = 2 * (2 * i + which)
            u1, u2 = unit_uniform(None, cfg_seed, sample, ch), unit_uniform(None, cfg_seed, sample, ch + 1)
            g = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
            if which == 0:
                qm[i] = q[i] + q_std[i] * g
            else:
                dqm[i] = dq[i] + dq_std[i] * g
    return qm, dqm


def _loud_noise(k, sample, q, dq, cfg, qm, dqm):
    """A wrong noise block: it adds the noise twice."""
    for i in range(k.N):
        qm[i] += 2.0 * (qm[i] - q[i])


def test_the_noise_block_is_the_old_noise_and_alone_the_noise_condition(paper):
    """Through the measure hook: the old q + σ g exactly; the block given alone as a case's block runs as
    Conditions(noise_q_std=..., noise_dq_std=...) in the sampled loop, a wrong block does not."""
    from nonholo.loop.measurement_noise import MeasurementNoiseBlock
    from nonholo.simulation.executor import PythonExecutor

    q_std, dq_std = (1e-3, 2e-3, 5e-4), (0.01,)
    cond = Conditions(control_rate=50.0, noise_q_std=q_std, noise_dq_std=dq_std, seed=9)
    ex = PythonExecutor(dataclasses.replace(paper, conditions=cond), ForceSensor())
    rng = np.random.default_rng(2)
    for sample in (0, 1, 7, 2**40 + 3):
        q, dq = rng.standard_normal(3), rng.standard_normal(3)
        qm, dqm = q.copy(), dq.copy()
        ex.k.hk_measure(sample, q, dq, ex.cfg, qm, dqm)
        want = _old_measurement_noise(9.0, np.array(q_std), np.full(3, 0.01), sample, q, dq)
        np.testing.assert_array_equal(qm, want[0])
        np.testing.assert_array_equal(dqm, want[1])

    @dataclass(frozen=True)
    class Sensors(MeasurementNoiseBlock):  # a digital case has the built-in block (zero noise): this one adds the noise
        name: ClassVar[str] = "sensors"

    @dataclass(frozen=True)
    class Loud(MeasurementNoiseBlock):
        name: ClassVar[str] = "loud_noise"
        kernels: ClassVar[dict] = {"measure": _loud_noise}

    digital = dataclasses.replace(paper, conditions=Conditions(control_rate=50.0))
    by_cond = dataclasses.replace(paper, conditions=cond)
    by_block = dataclasses.replace(digital, blocks=(Sensors(q_std, dq_std, 9),))
    a, b = (nonholo.simulate(c, 0.3, execution="python") for c in (by_cond, by_block))
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    loud = dataclasses.replace(digital, blocks=(Sensors(q_std, dq_std, 9), Loud(q_std, dq_std, 9)))
    w = nonholo.simulate(loud, 0.3, execution="python")
    assert np.max(np.abs(w.tau - a.tau)) > 1e-4


PAYLOAD = Payload(time=0.1005, add={"m": 0.3, "I0": 0.05})


def test_the_payload_block_is_the_old_step_and_alone_the_payload_condition(paper):
    """Through the plant_parameters hook: the case's plant before the payload time, the plant after it (kernel
    parameters and β) from then on, exactly; the block given alone as a case's block runs as
    Conditions(payload=...) (V too: it reads the true β after the step), a block of a wrong payload does not."""
    from nonholo.loop.hooks import true_plant
    from nonholo.loop.payload import PayloadBlock
    from nonholo.simulation.executor import PythonExecutor

    by_cond = dataclasses.replace(paper, conditions=Conditions(payload=PAYLOAD))
    ex = PythonExecutor(by_cond, ForceSensor())
    after = paper.plant.replace(m=paper.plant.params.m + 0.3, I0=paper.plant.params.I0 + 0.05)
    for t, plant in ((0.0, paper.plant), (0.1, paper.plant), (0.1005, after), (7.0, after)):
        pp, bt = np.array(paper.plant.kernel_parameters(), dtype=float), np.full(2, np.nan)
        true_plant(ex.k, t, ex.cfg, pp, bt)
        np.testing.assert_array_equal(pp, plant.kernel_parameters())
        np.testing.assert_array_equal(bt, plant.parameter_vector())
    by_block = dataclasses.replace(paper, blocks=(PayloadBlock.of(Conditions(payload=PAYLOAD), paper.plant),))
    wrong_pay = Payload(time=0.1005, add={"m": 0.6, "I0": 0.05})
    wrong = dataclasses.replace(paper, blocks=(PayloadBlock.of(Conditions(payload=wrong_pay), paper.plant),))
    a, b, w = (nonholo.simulate(c, 0.2, execution="python") for c in (by_cond, by_block, wrong))
    for field in ("q", "dq", "tau", "V"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert np.max(np.abs(w.dq - a.dq)) > 1e-5 and np.max(np.abs(w.V - a.V)) > 1e-3
    with pytest.raises(ShapeError, match="p = 2"):
        PayloadBlock(1.0, (0.8,), (0.8, 0.5, 0.1)).parameters(SIZES)


def test_every_hook_is_in_the_docs_table_with_its_arguments_and_takes_at_most_8_parameters():
    """docs/blocks.md's hook table lists each hook of HOOKS with its arguments, and a hook's kernel takes at most 8
    parameters with k (issue 21 item 5); the control hook is the exception the issue's item 5 has still to split."""
    from nonholo.blocks import HOOKS

    text = (Path(__file__).resolve().parents[1] / "docs" / "blocks.md").read_text(encoding="utf-8")
    for hook, args in HOOKS.items():
        row = f"| `{hook}` | `{', '.join(name for name, _ in args)}` |"
        assert row in text, f"docs/blocks.md has no row {row}"
        assert hook == "control" or 1 + len(args) <= 8, hook
