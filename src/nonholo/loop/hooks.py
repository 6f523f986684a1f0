"""The hook points of the loop, where blocks (:mod:`nonholo.blocks`) put their kernels.

A hook is a named place in the loop kernels with a fixed signature (:data:`nonholo.blocks.HOOKS`).  The loop calls ``k.hk_<hook>(…)``
under the structure flag ``k.H_<HOOK>`` (set when an active block has a kernel there, so a loop without one
compiles as before); the binding calls every block's kernel in the order of the case's blocks — in the Python
path a namespace function, in the compiled core a generated function whose only text is those calls
(``nonholo.compiled.codegen``).  A block's kernel is a loop kernel: it takes the binding ``k`` first and then
exactly the hook's arguments, reads the loop's sizes from ``k`` (``k.N``, ``k.R``, …) and its own values
under its own names (``k.O_bias``: the offset in ``cfg`` of its parameter ``bias``, ``k.L_bias`` its length).
"""

from __future__ import annotations

from .blocks import EXCLUSIVE_HOOKS, HOOKS, hook_arguments

__all__ = ["HOOKS", "EXCLUSIVE_HOOKS", "hook_arguments", "hook_flag", "hook_function", "plant_input_offset"]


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
