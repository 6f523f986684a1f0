"""The input disturbance d(t) of :class:`~nonholo.InputDisturbance`, a built-in condition written as a block.

It uses the public block protocol (:mod:`nonholo.blocks`, docs/blocks.md) and nothing else: one kernel at the
``actuate`` hook, its values as the block's parameters (``input_disturbance.constant``, …, under the option
names ``conditions.disturbance.*`` of :data:`nonholo.compiled.values.VALUE_NAMES`), no flag, constant or
layout entry of its own.  A case's ``conditions.disturbance`` becomes this block
(:func:`nonholo.loop.condition_blocks.condition_blocks`), ahead of the case's own blocks and after the wheel
friction's (``extra = 0 − τ_f`` first, then d(t) is added: the same number, bit for bit, as the ``d − τ_f`` of
the loop before the move).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..conditions import DISTURBANCE_COMPONENTS, InputDisturbance, disturbance_phases
from ..errors import expand_numbers
from .blocks import Block, Sizes

__all__ = ["InputDisturbanceBlock", "disturbance_actuate"]


def disturbance_actuate(k, t, q, dq, Bp, cfg, extra):
    """extra += d(t) per input: the constant, sinusoidal and band-limited (K sinusoids) parts, N·m."""
    nd = k.L_noise_phases // k.R
    for j in range(k.R):
        d = cfg[k.O_constant + j]
        if cfg[k.O_sine_amplitude + j] != 0.0:
            d += cfg[k.O_sine_amplitude + j] * math.sin(cfg[k.O_sine_omega] * t + cfg[k.O_sine_phase])
        a = cfg[k.O_noise_amplitude + j]
        if a != 0.0:
            s = 0.0
            for i in range(nd):
                s += math.sin((i + 1) * cfg[k.O_noise_omega] * t + cfg[k.O_noise_phases + j * nd + i])
            d += a * s
        extra[j] += d


@dataclass(frozen=True)
class InputDisturbanceBlock(Block):
    """The block of an :class:`~nonholo.InputDisturbance` (its phases drawn from the conditions' ``seed``)."""

    disturbance: InputDisturbance
    seed: int = 0

    name: ClassVar[str] = "input_disturbance"
    kernels: ClassVar[dict] = {"actuate": disturbance_actuate}

    def parameters(self, sizes: Sizes) -> dict:
        """constant, sine_amplitude (N·m per input), sine_omega (rad/s), sine_phase (rad), noise_amplitude (N·m per
        input and component), noise_omega (rad/s), noise_phases (rad, K per input)."""
        r, d, K = sizes.r, self.disturbance, DISTURBANCE_COMPONENTS
        out = {
            "constant": np.zeros(r),
            "sine_amplitude": np.zeros(r),
            "sine_omega": np.zeros(1),
            "sine_phase": np.zeros(1),
            "noise_amplitude": np.zeros(r),
            "noise_omega": np.zeros(1),
            "noise_phases": np.zeros(r * K),
        }
        amp = expand_numbers("InputDisturbance", "amplitude", d.amplitude, r, "inputs")
        if d.kind == "constant":
            out["constant"] = amp
        elif d.kind == "sinusoid":
            out.update(sine_amplitude=amp, sine_omega=np.array([2 * math.pi * d.frequency]), sine_phase=np.array([d.phase]))
        else:  # K sinusoids of amplitude a: variance K a²/2 = std²
            out.update(
                noise_amplitude=amp * math.sqrt(2.0 / K),
                noise_omega=np.array([2 * math.pi * d.bandwidth / K]),
                noise_phases=disturbance_phases(self.seed, r * K),
            )
        return out
