"""The measurement noise of :class:`~nonholo.Conditions`, a built-in condition written as a block.

The digital controller sees q + n_q and q̇ + n_q̇ with Gaussian n of standard deviation ``noise_q_std``,
``noise_dq_std`` per coordinate, drawn per control sample from a counter-based generator: a 32-bit integer hash
of (seed, sample, channel) turned into a Gaussian by Box–Muller, so that a sample's noise depends on nothing but
its indices (the same in every backend, every batch chunk and every thread).  The block uses the public block
protocol (:mod:`nonholo.blocks`, docs/blocks.md) and nothing else: one kernel at the ``measure`` hook, its values
as the block's parameters (``measurement_noise.q_std``, ``.dq_std``, ``.seed``, under the option names
``conditions.noise_q_std``, ``conditions.noise_dq_std`` and ``conditions.seed`` of
:data:`nonholo.compiled.values.VALUE_NAMES`; a batch sets the seed per run), no flag, constant or layout entry
of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import expand_numbers
from .blocks import Block, Sizes

__all__ = ["MeasurementNoiseBlock", "noise_measure", "mix32", "unit_uniform"]

_MASK32 = 0xFFFFFFFF


def mix32(k, x):
    """A 32-bit integer hash (two xor-shift-multiply rounds; every product stays below 2⁶³)."""
    x = ((x >> 16) ^ x) & _MASK32
    x = (x * 0x45D9F3B) & _MASK32
    x = ((x >> 16) ^ x) & _MASK32
    x = (x * 0x45D9F3B) & _MASK32
    return ((x >> 16) ^ x) & _MASK32


def unit_uniform(k, seed, sample, channel):
    """A number in (0, 1) that depends only on (seed, sample, channel)."""
    s = int(seed)
    h = mix32(k, (s & _MASK32) ^ 0x9E3779B9)
    h = mix32(k, h ^ ((s >> 32) & _MASK32))
    h = mix32(k, h ^ (sample & _MASK32))
    h = mix32(k, h ^ ((sample >> 32) & _MASK32))
    h = mix32(k, h ^ (channel & _MASK32))
    return (h + 0.5) / 4294967296.0


def noise_measure(k, sample, q, dq, cfg, qm, dqm):
    """qm += n_q, dqm += n_q̇ at control sample ``sample``: Gaussian of std q_std, dq_std per coordinate."""
    seed = cfg[k.O_seed]
    for i in range(k.N):
        for which in range(2):
            ch = 2 * (2 * i + which)
            u1 = unit_uniform(k, seed, sample, ch)
            u2 = unit_uniform(k, seed, sample, ch + 1)
            g = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
            if which == 0:
                qm[i] += cfg[k.O_q_std + i] * g
            else:
                dqm[i] += cfg[k.O_dq_std + i] * g


@dataclass(frozen=True)
class MeasurementNoiseBlock(Block):
    """The sensor noise of a case's conditions (the fields of :class:`~nonholo.Conditions`, already validated there).

    Attributes
    ----------
    q_std, dq_std : tuple of float
        Per coordinate (m or rad; m/s or rad/s), one for every coordinate or one each.
    seed : int
        The noise seed (< 2⁵³: it travels as a float64).
    """

    q_std: tuple = (0.0,)
    dq_std: tuple = (0.0,)
    seed: int = 0

    name: ClassVar[str] = "measurement_noise"
    kernels: ClassVar[dict] = {"measure": noise_measure}

    @classmethod
    def of(cls, conditions) -> MeasurementNoiseBlock:
        """The block of ``conditions``' sensor noise."""
        return cls(conditions.noise_q_std, conditions.noise_dq_std, int(conditions.seed))

    def parameters(self, sizes: Sizes) -> dict:
        """q_std, dq_std (per coordinate), seed (one float)."""
        c, n = "Conditions", sizes.n
        return {
            "q_std": expand_numbers(c, "noise_q_std", self.q_std, n, "coordinates"),
            "dq_std": expand_numbers(c, "noise_dq_std", self.dq_std, n, "coordinates"),
            "seed": np.array([float(self.seed)]),
        }
