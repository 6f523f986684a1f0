"""Sensor models, as loop stages (kernels plus packed parameters).

:class:`ForceSensor` is the measurement model of the constraint force:
λ_meas = λ + bias + noise(t).  Its kernel writes the offset λ_meas − λ, so
the continuous force loop stays affine in λ and is resolved exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .errors import InputError, check_number

__all__ = ["ForceSensorKernels", "ForceSensor", "force_sensor_offset"]


#: Most sinusoids of the noise model (each adds two packed numbers).
MAX_COMPONENTS = 4096


class ForceSensorKernels(NamedTuple):
    """``offset(t, p, out (m,))``: λ_meas − λ at t (N)."""

    offset: Callable


def force_sensor_offset(t, p, out):
    """p = (bias, amplitude, count, ω_1 … ω_K, φ_1 … φ_K): bias + amplitude Σ_{i ≤ count} sin(ω_i t + φ_i)."""
    v = p[0]
    if p[1] != 0.0:
        count = int(p[2])
        half = (p.shape[0] - 3) // 2
        s = 0.0
        for i in range(count):
            s += math.sin(p[3 + i] * t + p[3 + half + i])
        v += p[1] * s
    for i in range(out.shape[0]):
        out[i] = v


@dataclass(frozen=True)
class ForceSensor:
    """Measurement model of the constraint force: λ_meas = λ + bias + noise(t).

    The noise is a reproducible band-limited signal (a sum of ``components``
    sinusoids with random frequencies up to ``bandwidth`` Hz and random
    phases, drawn from ``seed``) whose standard deviation is ``noise_std``.
    Being smooth, it can be used with adaptive integrators; a sampled-data
    run reads it at the sampling instants.  The same offset is added to every
    component of λ.

    Attributes
    ----------
    bias : float
        Constant offset, N.
    noise_std : float
        Standard deviation of the noise, N.
    bandwidth : float
        Highest noise frequency, Hz.
    seed : int
        Seed of the noise realisation.
    components : int
        Number of sinusoids.
    """

    bias: float = 0.0
    noise_std: float = 0.0
    bandwidth: float = 20.0
    seed: int = 0
    components: int = 64
    _packed: np.ndarray = field(init=False, repr=False, compare=False)

    kernels = ForceSensorKernels(force_sensor_offset)

    def __post_init__(self) -> None:
        check_number("ForceSensor.bias", self.bias)
        check_number("ForceSensor.noise_std", self.noise_std, nonnegative=True)
        check_number("ForceSensor.bandwidth", self.bandwidth, positive=True)
        check_number("ForceSensor.components", self.components, positive=True, integer=True)
        if self.components > MAX_COMPONENTS:
            raise InputError(f"ForceSensor.components={self.components!r} is more than {MAX_COMPONENTS} sinusoids")
        check_number("ForceSensor.seed", self.seed, nonnegative=True, integer=True)
        # every component is packed even without noise, so noise on or off keeps the block length (and
        # with it the compiled structure): only the count of active components changes
        components = int(self.components)
        count = components if self.noise_std > 0 else 0
        rng = np.random.default_rng(int(self.seed))
        omega = 2 * np.pi * rng.uniform(0.0, self.bandwidth, components)
        phase = rng.uniform(0.0, 2 * np.pi, components)
        amp = self.noise_std * math.sqrt(2.0 / components) if count else 0.0
        packed = np.concatenate(([self.bias, amp, float(count)], omega, phase))
        packed.setflags(write=False)
        object.__setattr__(self, "_packed", packed)

    def kernel_parameters(self) -> np.ndarray:
        """(bias, amplitude, active count, ω (components), φ (components))."""
        return self._packed

    @property
    def ideal(self) -> bool:
        """No bias and no noise."""
        return self.bias == 0.0 and self.noise_std == 0.0

    def offset(self, t: float) -> float:
        """bias + noise(t), N (the stage's kernel)."""
        out = np.empty(1)
        force_sensor_offset(float(t), self._packed, out)
        return float(out[0])
