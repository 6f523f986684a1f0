"""The payload of :class:`~nonholo.Conditions`, a built-in condition written as a block.

A payload picked up at ``time`` steps the true plant: from then on the plant's kernel parameters are those of
the plant after the pick-up, and the true β of the paper's V (23) is its β.  The block uses the public block
protocol (:mod:`nonholo.blocks`, docs/blocks.md) and nothing else: one kernel at the ``plant_parameters`` hook,
its values as the block's parameters (``payload.time``, ``payload.plant_parameters``, ``payload.beta``, under the
option names ``conditions.payload.*`` of :data:`nonholo.compiled.values.VALUE_NAMES`), no flag, constant or layout
entry of its own.  A case with conditions on gets it (:func:`nonholo.loop.condition_blocks.condition_blocks`)
whatever its values (no payload: ``time`` = inf, the values of the plant itself), as the loop ran its payload
code before the move, so no case compiles another structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ShapeError
from .blocks import Block, Sizes
from .wheel_friction import true_friction

__all__ = ["PayloadBlock", "payload_plant_parameters"]


def payload_plant_parameters(k, t, cfg, pp, beta):
    """From the payload time on, the true plant's kernel parameters pp and its true β are the plant's after it."""
    if t >= cfg[k.O_time]:
        for i in range(k.L_plant_parameters):
            pp[i] = cfg[k.O_plant_parameters + i]
        for a in range(k.P):
            beta[a] = cfg[k.O_beta + a]


def _kernel_parameters(plant) -> np.ndarray:
    """The plant's packed kernel parameters as the loop stores them (one zero for a plant without any)."""
    if not callable(getattr(plant, "kernel_parameters", None)):
        return np.zeros(1)
    kp = np.asarray(plant.kernel_parameters(), dtype=float).ravel()
    return kp if kp.size else np.zeros(1)


@dataclass(frozen=True)
class PayloadBlock(Block):
    """The true plant after a case's payload (made by :meth:`of` from the conditions and the plant).

    Attributes
    ----------
    time : float
        The pick-up time, s (inf: no payload).
    plant_parameters : tuple of float
        The kernel parameters of the true plant after the pick-up.
    beta : tuple of float
        Its true β (p,): with friction adaptation, ending with the conditions' friction (f_v, then f_c per input).
    """

    time: float = math.inf
    plant_parameters: tuple = (0.0,)
    beta: tuple = ()

    name: ClassVar[str] = "payload"
    kernels: ClassVar[dict] = {"plant_parameters": payload_plant_parameters}

    @classmethod
    def of(cls, conditions, plant) -> PayloadBlock:
        """The block of ``conditions``' payload for ``plant`` (InputError for a name that is not a plant parameter)."""
        pay = conditions.payload
        after = plant if pay is None else pay.plant_after(plant)
        beta = np.asarray(after.parameter_vector(), dtype=float)
        if getattr(plant, "adapts_friction", False):  # the true friction of β̃ is the conditions' (as for β)
            r = int(plant.n_inputs)
            beta = np.concatenate([beta[: beta.size - 2 * r], *true_friction(conditions, r)])
        time = math.inf if pay is None else float(pay.time)
        return cls(time, tuple(_kernel_parameters(after).tolist()), tuple(beta.tolist()))

    def parameters(self, sizes: Sizes) -> dict:
        """time (s), plant_parameters (the kernel parameters after), beta (p,)."""
        if len(self.beta) != sizes.p:
            raise ShapeError(f"PayloadBlock.beta has {len(self.beta)} values but the plant has p = {sizes.p}; make it with PayloadBlock.of")
        return {"time": np.array([self.time]), "plant_parameters": np.array(self.plant_parameters), "beta": np.array(self.beta)}
