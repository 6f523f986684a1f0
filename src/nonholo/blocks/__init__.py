"""Blocks: features of the loop written once, by the package or by its users (docs/blocks.md).

A block is a frozen dataclass of options that subclasses :class:`Block` and declares its name, whether it
is active, its parameters, its states in z and in the real-time state (:class:`State`), its record columns
(:class:`Record`), its workspaces and its kernels at the loop's hooks (:data:`HOOKS`).  Give blocks to a case with
``Case(blocks=...)`` or ``paper_case(blocks=[...])``: they run in the scipy backend (both executions), the
compiled backend, the sampled loop and the batch engine, and compile once per structure.

A block's kernels are loop kernels (the binding ``k`` first).  Besides ``math`` and ``np`` they may call
:func:`stack_empty` (a small scratch array: on the stack in the compiled core, ``np.empty`` in Python) and
the loop kernels below, which the package's own laws use:

* :func:`reference_chained` ``(k, t, rtp, rp, qd, dqd, xd, ud, dud)`` — q_d, q̇_d, x_d, u_d, u̇_d at t;
* :func:`reference_accelerations` ``(k, rtp, qd, dqd, ud, dud, ddqd)`` — q̈_d (and q̇_d) from the chained data;
* :func:`regressor_product` ``(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0)`` — Φ = R2ᵀ Y, Φ0 = R2ᵀ Y0 along
  (R2 u*, R2 u̇* + Ṙ2 u*) with the controller's model.
"""

from __future__ import annotations

from ..loop.blocks import EXCLUSIVE_HOOKS, HOOKS, RESERVED_NAMES, Block, Declaration, Record, Sizes, State, declare_blocks, hook_arguments
from ..loop.kanayama import reference_accelerations
from ..loop.law import reference_chained, regressor_product
from ..loop.stack import stack_empty

__all__ = [
    "Block",
    "Declaration",
    "Sizes",
    "State",
    "Record",
    "HOOKS",
    "EXCLUSIVE_HOOKS",
    "RESERVED_NAMES",
    "declare_blocks",
    "hook_arguments",
    "stack_empty",
    "reference_chained",
    "reference_accelerations",
    "regressor_product",
]
