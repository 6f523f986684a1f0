"""The packed values of a compiled case addressed by option names (issue 21, item 5).

``run_batch(values={"conditions.torque_limit": ...})`` and ``CompiledCase.with_values({...})`` name each
block of ``cfg`` by the option it holds (:data:`VALUE_NAMES`), and a user block's parameters by their
namespace ``<block>.<parameter>`` (docs/blocks.md).  Every value is in the packed form the loop reads: the
units and shapes of :class:`~nonholo.loop.structure.Layout` (e.g. ``conditions.disturbance.sine_omega`` is
ω in rad/s, ``gains.adaptation_inverse`` is Γ⁻¹).  The old two-letter codes (``TL``, ``FV``, …) are still
accepted for one release, with a :class:`DeprecationWarning` naming the option name to use.

Every prefix is one of :data:`nonholo.blocks.RESERVED_NAMES`, so no block's namespace can clash with them.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from ..errors import InputError

__all__ = ["VALUE_NAMES", "CODE_NAMES", "MOVED_CODES", "value_code", "named_values", "resolve_values", "with_values"]

#: Option name → the code of its block in ``Layout.cfg`` (what the kernels read).
VALUE_NAMES = {
    "plant.kernel_parameters": "PP",
    "plant.beta": "BT",
    "plant.stabilization": "STAB",
    "plant.force_sensor": "FS",
    "controller.model_parameters": "CP",
    "controller.transform_parameters": "TP",
    "controller.force_feedforward": "FF",
    "controller.baseline_gains": "kanayama.gains",  # the baselines' law is a block (loop/kanayama.py)
    "controller.composite_bandwidth": "composite.bandwidth",  # composite adaptation is a block (loop/composite.py)
    "controller.composite_weight": "composite.weight",
    "controller.block_realtime_initial": "SINIT",  # the blocks' real-time states at the start (loop/block_states.py)
    "controller.current_nominal": "EN",
    "controller.current_gain": "EK",
    "controller.current_adaptation_inverse": "EGI",
    "controller.current_adaptation": "EG",
    "controller.current_filter_time_constant": "ETF",
    "controller.voltage_limit": "EVL",
    "reference.parameters": "RP",
    "reference.transform_parameters": "RTP",
    "reference.force": "FR",
    "gains.k1": "K1",
    "gains.K": "K",
    "gains.P": "P",
    "gains.damping": "KE",
    "gains.adaptation_inverse": "GI",
    "gains.adaptation": "G",
    "gains.force_gain": "KL",
    "gains.interconnection": "IC",
    "conditions.torque_limit": "torque_limits.limit",  # the limits are a block (loop/torque_limits.py)
    "conditions.torque_rate_limit": "torque_limits.rate_limit",
    "conditions.friction_viscous": "wheel_friction.viscous",  # the friction is a block (loop/wheel_friction.py)
    "conditions.friction_coulomb": "wheel_friction.coulomb",
    "conditions.friction_velocity": "wheel_friction.velocity",
    "controller.friction_velocity": "FAW",
    "conditions.disturbance.constant": "input_disturbance.constant",  # the disturbance is a block (loop/disturbance.py)
    "conditions.disturbance.sine_amplitude": "input_disturbance.sine_amplitude",
    "conditions.disturbance.sine_omega": "input_disturbance.sine_omega",
    "conditions.disturbance.sine_phase": "input_disturbance.sine_phase",
    "conditions.disturbance.noise_amplitude": "input_disturbance.noise_amplitude",
    "conditions.disturbance.noise_omega": "input_disturbance.noise_omega",
    "conditions.disturbance.noise_phases": "input_disturbance.noise_phases",
    "conditions.payload.time": "payload.time",  # the payload is a block (loop/payload.py)
    "conditions.payload.plant_parameters": "payload.plant_parameters",
    "conditions.payload.beta": "payload.beta",
    "conditions.noise_q_std": "measurement_noise.q_std",  # the noise is a block (loop/measurement_noise.py)
    "conditions.noise_dq_std": "measurement_noise.dq_std",
    "conditions.seed": "measurement_noise.seed",
    "conditions.control_period": "torque_limits.first_period",
    "safeguards.projection_lower": "SGL",
    "safeguards.projection_upper": "SGU",
    "safeguards.leakage": "SGS",
    "safeguards.leakage_centre": "SGB",
    "safeguards.saturation_aware": "SGA",
    "drive.motors": "EM",
}

#: The old codes of values that moved into a block: code → option name.
MOVED_CODES = {
    "DC": "conditions.disturbance.constant",
    "DA": "conditions.disturbance.sine_amplitude",
    "DW": "conditions.disturbance.sine_omega",
    "DPH": "conditions.disturbance.sine_phase",
    "DNA": "conditions.disturbance.noise_amplitude",
    "DNW": "conditions.disturbance.noise_omega",
    "DNP": "conditions.disturbance.noise_phases",
    "TL": "conditions.torque_limit",
    "RL": "conditions.torque_rate_limit",
    "DT0": "conditions.control_period",
    "NQS": "conditions.noise_q_std",
    "NDS": "conditions.noise_dq_std",
    "SEED": "conditions.seed",
    "FV": "conditions.friction_viscous",
    "FCU": "conditions.friction_coulomb",
    "FW": "conditions.friction_velocity",
    "TPAY": "conditions.payload.time",
    "PP2": "conditions.payload.plant_parameters",
    "BT2": "conditions.payload.beta",
    "CAF": "controller.composite_bandwidth",
    "CAR": "controller.composite_weight",
    "BG": "controller.baseline_gains",
}

#: Code (old or current) → option name (the inverse of :data:`VALUE_NAMES`, and :data:`MOVED_CODES`).
CODE_NAMES = {**{key: name for name, key in VALUE_NAMES.items() if "." not in key}, **MOVED_CODES}


def value_code(name: str, layout: Mapping, where: str = "values", stacklevel: int = 3) -> str:
    """The ``Layout.cfg`` key of ``name``: an option name, a block's ``<block>.<parameter>``, or (deprecated) a code.

    Raises
    ------
    InputError
        A name that is none of them (with the valid option names).
    """
    key = VALUE_NAMES.get(name, name if "." in name else None)
    if key is None and name in CODE_NAMES:
        key = VALUE_NAMES[CODE_NAMES[name]]
        warnings.warn(
            f"{where}: the packed code {name!r} is deprecated and will be removed in the next release; name it "
            f"{CODE_NAMES[name]!r} instead",
            DeprecationWarning,
            stacklevel=stacklevel,
        )
    if key is not None and key in layout:
        return key
    if (key is not None and name in VALUE_NAMES) or name in CODE_NAMES:
        raise InputError(
            f"{where}: {name!r} is not a value of this case: its loop has no {key} (the condition is off in the case: turn it on, e.g. a torque limit never reached, or an input disturbance)"
        )
    blocks = sorted(k for k in layout if "." in k)
    extra = f"; the case's blocks: {', '.join(blocks)}" if blocks else ""
    raise InputError(
        f"{where}: {name!r} is an unknown packed block (not an option name); valid option names: {', '.join(VALUE_NAMES)}{extra}"
    )


def resolve_values(values: Mapping | None, layout: Mapping, where: str = "values", stacklevel: int = 4) -> dict:
    """``values`` keyed by ``Layout.cfg`` keys (each name resolved by :func:`value_code`; two names of one block refused)."""
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise InputError(f"{where} must be a dict of option name to value, got {type(values).__name__}")
    out: dict = {}
    given: dict = {}
    for name, v in values.items():
        code = value_code(name, layout, where, stacklevel)
        if code in out:
            raise InputError(f"{where}: {given[code]!r} and {name!r} name the same value; give it once")
        out[code], given[code] = v, name
    return out


def named_values(blocks: Mapping) -> dict:
    """Packed blocks keyed by code (or a block's ``<block>.<parameter>``, kept) keyed by option name instead."""
    return {CODE_NAMES.get(code, code): v for code, v in blocks.items()}


def with_values(cfg: np.ndarray, layout: Mapping, values: Mapping | None, codes: Mapping) -> np.ndarray:
    """A copy of ``cfg`` with ``values`` (option names) and ``codes`` (old codes, deprecated) replaced
    (:meth:`nonholo.compiled.CompiledCase.with_values`)."""
    given = resolve_values(values, layout, "with_values", stacklevel=5)
    for name, v in codes.items():
        code = value_code(name, layout, "with_values", stacklevel=4)
        if code in given:
            raise InputError(f"with_values: {name!r} names a value already given; give it once")
        given[code] = v
    if ("PP" in given) != ("BT" in given):
        raise InputError(
            "with_values: plant.kernel_parameters (PP) and plant.beta (BT, its β for V) describe one plant; "
            "give both, from plant.kernel_parameters() and plant.parameter_vector()"
        )
    out = np.array(cfg, dtype=float, copy=True)
    for name, v in given.items():
        o, size = layout[name]
        v = np.asarray(v, dtype=float).ravel()
        if v.size != size:
            raise InputError(f"packed block {CODE_NAMES.get(name, name)} ({name}) needs {size} numbers, got {v.size}")
        out[o : o + size] = v
    return out
