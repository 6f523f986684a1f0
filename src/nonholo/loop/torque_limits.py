"""The torque limit and the torque rate limit of :class:`~nonholo.Conditions`, a built-in condition written as a block.

The output stage of the actuators: the command slews by at most ρ h per input from the input held before
(the rate limit; h the time since that command, or the control period for the first command, from rest),
then it is clipped to ±τ_max (the torque limit).  The block uses the public block protocol
(:mod:`nonholo.blocks`, docs/blocks.md) and nothing else: one kernel at the ``limit`` hook, its values as the
block's parameters (``torque_limits.limit``, ``torque_limits.rate_limit``, ``torque_limits.first_period``, under
the option names ``conditions.torque_limit``, ``conditions.torque_rate_limit`` and ``conditions.control_period``
of :data:`nonholo.compiled.values.VALUE_NAMES`), no flag, constant or layout entry of its own.  The hook's
``at`` output says which inputs it left at their torque limit: the saturation-aware adaptation freezes on it
(:func:`nonholo.loop.conditions.saturation_freeze`) without reading the block's values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import expand_numbers
from .blocks import Block, Sizes

__all__ = ["TorqueLimitsBlock", "limits_apply"]


def limits_apply(k, t, dt, prev, cfg, tau, at):
    """Slew τ from ``prev`` by at most ρ h (h = dt, or the first period when dt = 0), clip it to ±τ_max, in place;
    at[j] = 1.0 where |τ_j| is at its torque limit."""
    h = dt if dt > 0.0 else cfg[k.O_first_period]
    for j in range(k.R):
        step = cfg[k.O_rate_limit + j] * h
        d = tau[j] - prev[j]
        if d > step:
            tau[j] = prev[j] + step
        elif d < -step:
            tau[j] = prev[j] - step
    for j in range(k.R):
        lim = cfg[k.O_limit + j]
        if tau[j] > lim:
            tau[j] = lim
        elif tau[j] < -lim:
            tau[j] = -lim
        if abs(tau[j]) >= lim:
            at[j] = 1.0


@dataclass(frozen=True)
class TorqueLimitsBlock(Block):
    """The limits of a case's conditions (the fields of :class:`~nonholo.Conditions`, already validated there).

    Attributes
    ----------
    limit : tuple of float
        τ_max, N·m (one for every input or one per input; inf: none).
    rate_limit : tuple of float
        ρ, N·m/s (likewise).
    control_rate : float or None
        Hz: the first command slews over one period 1/control_rate (None, continuous control: no first slew).
    """

    limit: tuple = (math.inf,)
    rate_limit: tuple = (math.inf,)
    control_rate: float | None = None

    name: ClassVar[str] = "torque_limits"
    kernels: ClassVar[dict] = {"limit": limits_apply}

    @classmethod
    def of(cls, conditions) -> TorqueLimitsBlock:
        """The block of ``conditions``' limits."""
        return cls(conditions.torque_limit, conditions.torque_rate_limit, conditions.control_rate)

    def parameters(self, sizes: Sizes) -> dict:
        """limit (N·m per input), rate_limit (N·m/s per input), first_period (s; inf in continuous control)."""
        c, r = "Conditions", sizes.r
        return {
            "limit": expand_numbers(c, "torque_limit", self.limit, r, "inputs"),
            "rate_limit": expand_numbers(c, "torque_rate_limit", self.rate_limit, r, "inputs"),
            "first_period": np.array([1.0 / self.control_rate if self.control_rate is not None else math.inf]),
        }
