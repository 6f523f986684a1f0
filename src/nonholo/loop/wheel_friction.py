"""The wheel friction of :class:`~nonholo.Conditions`, a built-in condition written as a block.

Viscous plus smooth Coulomb friction τ_f = f_v ω + f_c tanh(ω/ω_s) on the input speeds ω = Bᵀ(q) q̇ (the speeds
power-conjugate to τ).  It uses the public block protocol (:mod:`nonholo.blocks`, docs/blocks.md) and nothing
else: one kernel at the ``actuate`` hook, its values as the block's parameters (``wheel_friction.viscous``,
``wheel_friction.coulomb``, ``wheel_friction.velocity``, under the option names ``conditions.friction_*`` of
:data:`nonholo.compiled.values.VALUE_NAMES`), no flag, constant or layout entry of its own.  A case with
conditions on gets it (:func:`nonholo.loop.condition_blocks.condition_blocks`) as the first block at the actuate
hook: ``extra = 0 − τ_f`` is written first and the input disturbance adds d(t) after it, the very numbers of the
loop before the move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import expand_numbers
from .blocks import Block, Sizes

__all__ = ["WheelFrictionBlock", "friction_actuate", "true_friction"]


def friction_actuate(k, t, q, dq, Bp, cfg, extra):
    """extra −= τ_f(ω) per input: ω = Bᵀ(q) q̇ with the true B, τ_f = f_v ω + f_c tanh(ω/ω_s), N·m."""
    for j in range(k.R):
        w = 0.0
        for i in range(k.N):
            w += Bp[i, j] * dq[i]
        f = cfg[k.O_viscous + j] * w + cfg[k.O_coulomb + j] * math.tanh(w / cfg[k.O_velocity])
        extra[j] -= f


def true_friction(conditions, r: int) -> tuple[np.ndarray, np.ndarray]:
    """(f_v, f_c) of ``conditions`` per input (r,): the true friction β of a friction-adaptive controller's V."""
    values = WheelFrictionBlock.of(conditions).parameters(Sizes(0, 0, r, 0))
    return values["viscous"], values["coulomb"]


@dataclass(frozen=True)
class WheelFrictionBlock(Block):
    """The friction of a case's conditions (the fields of :class:`~nonholo.Conditions`, already validated there).

    Attributes
    ----------
    viscous : tuple of float
        f_v, N·m·s/rad (one for every input or one per input).
    coulomb : tuple of float
        f_c, N·m (likewise).
    velocity : float
        ω_s of the smooth Coulomb model, rad/s.
    """

    viscous: tuple = (0.0,)
    coulomb: tuple = (0.0,)
    velocity: float = 0.01

    name: ClassVar[str] = "wheel_friction"
    kernels: ClassVar[dict] = {"actuate": friction_actuate}

    @classmethod
    def of(cls, conditions) -> WheelFrictionBlock:
        """The block of ``conditions``' friction."""
        return cls(conditions.friction_viscous, conditions.friction_coulomb, float(conditions.friction_velocity))

    def parameters(self, sizes: Sizes) -> dict:
        """viscous (N·m·s/rad per input), coulomb (N·m per input), velocity (ω_s, rad/s)."""
        c, r = "Conditions", sizes.r
        return {
            "viscous": expand_numbers(c, "friction_viscous", self.viscous, r, "inputs"),
            "coulomb": expand_numbers(c, "friction_coulomb", self.coulomb, r, "inputs"),
            "velocity": np.array([self.velocity]),
        }
