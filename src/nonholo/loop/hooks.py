"""The hook points of the loop, where blocks (:mod:`nonholo.blocks`) put their kernels.

A hook is a named place in the loop kernels with a fixed signature (:data:`nonholo.blocks.HOOKS`).  The loop calls ``k.hk_<hook>(…)``
under the structure flag ``k.H_<HOOK>`` (set when an active block has a kernel there, so a loop without one
compiles as before); the binding calls every block's kernel in the order of the case's blocks — in the Python
path a namespace function, in the compiled core a generated function whose only text is those calls
(``nonholo.compiled.codegen``).  A block's kernel is a loop kernel: it takes the binding ``k`` first and then
exactly the hook's arguments, reads the loop's sizes from ``k`` (``k.N``, ``k.R``, …) and its own values
under its own names (``k.O_bias``: the offset in ``cfg`` of its parameter ``bias``, ``k.L_bias`` its length;
``k.Z_x``, ``k.S_x``, ``k.W_x``, ``k.X_x``: the offsets of its state ``x`` in z, in the real-time state, of its record
column and of its workspace, :mod:`nonholo.loop.block_states`).
"""

from __future__ import annotations

import math

from .blocks import EXCLUSIVE_HOOKS, HOOKS, hook_arguments
from .stack import stack_empty

__all__ = [
    "HOOKS",
    "EXCLUSIVE_HOOKS",
    "hook_arguments",
    "hook_flag",
    "hook_function",
    "plant_input_offset",
    "true_plant",
    "true_plant_parameters",
    "true_beta",
    "block_derivatives",
    "block_prediction",
    "block_records",
    "sampled_block_states",
]


def hook_flag(hook: str) -> str:
    """The structure flag of ``hook`` (``H_ACTUATE``)."""
    return "H_" + hook.upper()


def hook_function(hook: str) -> str:
    """The binding name of ``hook``'s dispatcher (``hk_actuate``)."""
    return "hk_" + hook


def plant_input_offset(k, t, q, dq, Bp, cfg, extra):
    """extra (R,): what the plant receives on top of the applied input, the sum of the blocks' at the actuate hook
    (the built-in wheel friction −τ_f(ω) and input disturbance d(t) first, then the case's)."""
    for j in range(k.R):
        extra[j] = 0.0
    if k.H_ACTUATE:
        k.hk_actuate(t, q, dq, Bp, cfg, extra)


def true_plant(k, t, cfg, pp, bt):
    """The true plant at t: pp (its kernel parameters, the case's plant's on entry) and bt (P,) its true β set from
    cfg's ``BT``, both as the blocks at the plant_parameters hook leave them (a payload picked up)."""
    for a in range(k.P):
        bt[a] = cfg[k.O_BT + a]
    if k.H_PLANT_PARAMETERS:
        k.hk_plant_parameters(t, cfg, pp, bt)


def true_plant_parameters(k, t, cfg, pp):
    """pp: the true plant's kernel parameters at t (the case's plant's on entry; see :func:`true_plant`)."""
    if k.H_PLANT_PARAMETERS:
        bt = stack_empty((k.P,))
        true_plant(k, t, cfg, pp, bt)


def true_beta(k, t, cfg, bt):
    """bt (P,): the true plant's β at t (cfg's ``BT``, as the blocks at the plant_parameters hook leave it)."""
    pp = stack_empty((k.LPP,))
    for i in range(k.LPP):
        pp[i] = cfg[k.O_PP + i]
    true_plant(k, t, cfg, pp, bt)


def block_derivatives(k, t, z, tau, cfg, ws, dz):
    """dz of the blocks' states in z (``k.Z_BLK`` to ``k.NZ``): zero, then what the kernels at the derive hook write,
    with the applied input τ and the workspace ``ws``; False when one is not finite."""
    for i in range(k.Z_BLK, k.NZ):
        dz[i] = 0.0
    if k.H_DERIVE:
        k.hk_derive(t, z, tau, cfg, ws, dz)
    ok = True
    for i in range(k.Z_BLK, k.NZ):
        if not math.isfinite(dz[i]):
            ok = False
    return ok


def block_records(k, t, z, cfg, row):
    """The blocks' record columns of the row (after ``W_LNAT``): zero, then what the kernels at the record hook write."""
    for i in range(k.W_LNAT + k.M, k.NOUT):
        row[i] = 0.0
    if k.H_RECORD:
        k.hk_record(t, z, cfg, row)


def sampled_block_states(k, z0, state, z):
    """The blocks' states in z of the sampled loop: their initial values, then what the kernels at the sampled hook
    write from the real-time state."""
    for i in range(k.Z_BLK, k.NZ):
        z[i] = z0[i]
    if k.H_SAMPLED:
        k.hk_sampled(state, z)


def block_prediction(k, t, z, cfg, ws, pred):
    """pred (P,): what the blocks at the adapt hook add to Φᵀ ξ in the adaptation rate (zero without one)."""
    for j in range(k.P):
        pred[j] = 0.0
    if k.H_ADAPT:
        k.hk_adapt(t, z, cfg, ws, pred)
