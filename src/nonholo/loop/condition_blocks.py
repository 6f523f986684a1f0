"""The built-in conditions that are blocks (:mod:`nonholo.blocks`): which a case's conditions give, and their values.

A case with conditions on (:attr:`nonholo.Conditions.in_loop`) gets the wheel friction block
(:mod:`nonholo.loop.wheel_friction`), the torque limits block (:mod:`nonholo.loop.torque_limits`), the
measurement noise block (:mod:`nonholo.loop.measurement_noise`) and the payload block (:mod:`nonholo.loop.payload`)
whatever their values, as the loop ran its condition code before the move (so no case compiles another structure
than it did); an input disturbance gives its block
(:mod:`nonholo.loop.disturbance`).  They come in the loop's order, ahead of the case's own blocks.
"""

from __future__ import annotations

from .blocks import Sizes
from .disturbance import InputDisturbanceBlock
from .measurement_noise import MeasurementNoiseBlock
from .payload import PayloadBlock
from .torque_limits import TorqueLimitsBlock
from .wheel_friction import WheelFrictionBlock

__all__ = ["condition_blocks", "condition_values"]


def condition_blocks(conditions, plant, in_loop: bool | None = None) -> tuple:
    """The blocks of ``conditions`` for ``plant`` (the payload's values are the plant's after it), in the loop's order.

    ``in_loop``: whether the loop's condition blocks are there (default ``conditions.in_loop``); a sweep passes its
    base case's, so that a run whose values turn every condition off still fills the base structure's blocks.
    """
    if conditions is None:
        return ()
    on = conditions.in_loop if in_loop is None else bool(in_loop)
    out = []
    if on:
        out = [WheelFrictionBlock.of(conditions), TorqueLimitsBlock.of(conditions), MeasurementNoiseBlock.of(conditions)]
        out.append(PayloadBlock.of(conditions, plant))
    if conditions.disturbance is not None:
        out.append(InputDisturbanceBlock(conditions.disturbance, int(conditions.seed)))
    return tuple(out)


def condition_values(conditions, plant, in_loop: bool | None = None) -> dict:
    """Every packed value of ``conditions`` for ``plant``: its blocks' parameters under ``<block>.<parameter>``
    (``in_loop`` as for :func:`condition_blocks`; InputError for a payload that names no parameter of the plant)."""
    out = {}
    sizes = Sizes(int(plant.n_coords), int(plant.n_constraints), int(plant.n_inputs), int(plant.n_params))
    for b in condition_blocks(conditions, plant, in_loop):
        out.update({f"{b.name}.{name}": v for name, v in b.parameters(sizes).items()})
    return out
