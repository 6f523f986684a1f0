"""The block protocol: one frozen dataclass of options that declares what it adds to the loop.

A block declares, for the sizes of a case (:class:`Sizes`):

* its **name**, the namespace of everything it adds (``torque_bias``: its values are ``cfg`` blocks
  ``torque_bias.bias``, its binding names ``torque_bias__O_bias``, its scenario keys ``torque_bias.bias``);
* whether it is **active** (:meth:`Block.active`; an inactive block is left out of the loop's structure, so
  its code is not compiled at all);
* its **parameters**, packed values by local name (:meth:`Block.parameters`, one 1-D float vector each;
  new values of the same sizes never recompile);
* its **kernels** at the loop's **hooks** (:data:`HOOKS`), loop kernels written once that the Python path
  runs and the compiled core inlines;
* its **scenario keys** with their units (:attr:`Block.units`: option field → unit);
* its **states** (:meth:`Block.states`: slices of z, :meth:`Block.realtime_states`: of the real-time state, each a
  :class:`~nonholo.loop.block_states.State` with its initial values) and its **record columns**
  (:meth:`Block.records`, each a :class:`~nonholo.loop.block_states.Record`).

:func:`declare_blocks` validates a list of blocks at once (every problem named, raised once) and gives
their :class:`Declaration` s; the loop's layout, binding, cache key and packing are derived from them.
"""

from __future__ import annotations

import dataclasses
import keyword
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..errors import BlockError
from .block_states import Record, State, record_problems, state_problems, workspace_problems

__all__ = [
    "State",
    "Record",
    "HOOKS",
    "EXCLUSIVE_HOOKS",
    "RESERVED_NAMES",
    "Sizes",
    "Block",
    "Declaration",
    "declare_blocks",
    "hook_arguments",
]

#: Each hook's arguments after the binding ``k``, with their number of dimensions (0: a float; shapes in
#: docs/blocks.md: N coordinates, R inputs, M constraints, P parameters).
#:
#: * ``actuate`` — add to ``extra`` (R,) what the plant receives on top of the applied input τ, N·m, at
#:   (t, q, q̇) with the true input matrix ``Bp`` (N, R).  The conditions' disturbance and friction are
#:   already in ``extra``; the exact force loop sees the sum as the plant does.
#: * ``limit`` — the actuators' output stage: limit the applied input τ (R,) in place and set ``at[j] = 1.0``
#:   for each input it leaves at its magnitude limit (the loop zeroes ``at`` first; the saturation-aware
#:   adaptation freezes on it).  ``prev`` (R,) is the input held until now and ``dt`` > 0 the time since it was
#:   commanded, s; ``dt = 0`` when there is none: the first command of a digital controller (``prev = 0``, the
#:   actuator at rest) and the continuous loop (``prev = τ``).
#: * ``measure`` — what a digital controller measures at control sample ``sample`` (an integer): add to ``qm``,
#:   ``dqm`` (N,), which the loop sets to the true q, q̇ first, what the sensors add (the sampled loop calls it).
#: * ``plant_parameters`` — the true plant at t: overwrite its kernel parameters ``pp`` (the plant's, ``k.LPP``)
#:   and its true β ``beta`` (P,), which the loop sets to the case's plant's first, where they change (a payload
#:   picked up).  The plant's dynamics read ``pp`` (every evaluation of the true plant calls it); ``beta`` is read
#:   only by the paper's V (23).
#: * ``control`` — the controller's law in the slots of the paper's (:func:`nonholo.loop.law.control_terms`):
#:   from (t, q, q̇, cfg and the stages' parameters cp, tp, rtp, rp) fill x, x_d, q_d, q̇_d (N,), u, u_d, u*,
#:   u̇* (2,), y (N,), ξ (2,), N (2,), R2, Ṙ2 (N, 2), Φ (2, P), Φ0 (2,), Kd (2, 2); the paper's adaptation
#:   rate and torque split finish the law.  One block at most (:data:`EXCLUSIVE_HOOKS`).
#: * ``initial`` — z(0): overwrite the block's states in z (``z[k.Z_<name> + i]``, at their declared initial values on
#:   entry) from the initial q, q̇ (N,) (run once in Python before a continuous run).
#: * ``adapt`` — the continuous loop, before the law: add to ``pred`` (P,; zero on entry) what joins Φᵀ ξ in the
#:   adaptation rate dβ̂/dt = −Γ⁻¹ (Φᵀ ξ + pred), at the state ``z`` (NZ,: q, q̇, β̂, …, the blocks' states); ``ws``
#:   is the workspace (the block's scratch at ``ws[k.X_<name> + i]``, kept for its ``derive`` kernel).  Torque-driven
#:   loops only.
#: * ``derive`` — the continuous loop, after the plant: write the derivative of the block's states in z at
#:   ``dz[k.Z_<name> + i]`` (zero on entry) from ``z``, the applied input τ (R,) and the workspace ``ws``.
#: * ``record`` — write the block's record columns at ``row[k.W_<name> + i]`` (zero on entry) at the recorded (t, z).
#: * ``realtime_adapt`` — a digital controller's call, before the estimate step: from the time since the last call
#:   ``dt`` (s; 0 at the first call), the measured q, q̇ (with delay prediction the measured point, not the predicted
#:   one) and the real-time ``state`` (β̂ before the step at ``state[k.S_BETA + j]``), add to ``pred`` (P,) as at
#:   ``adapt`` and to ``stiff`` (P, P) −∂(dβ̂/dt)/∂β̂ of that term (both zero on entry): the estimate step is then the
#:   trapezoidal rule implicit in it.
#: * ``update`` — a digital controller's call, after the command: keep the block's real-time states at
#:   ``state[k.S_<name> + i]`` from the measured q, q̇ and the command τ (R,) just computed.
#: * ``applied`` — the input the plant receives over the coming period when a delay makes it differ from the command
#:   (the sampled loop after ``update``; the real-time face told its delay, at its next call, with the previous
#:   call's q, q̇).
#: * ``sampled`` — the sampled loop's record of z: write the block's states in z from its real-time ``state``
#:   (without it they hold their initial values: the plant alone is integrated between samples).
HOOKS = {
    "actuate": (("t", 0), ("q", 1), ("dq", 1), ("Bp", 2), ("cfg", 1), ("extra", 1)),
    "limit": (("t", 0), ("dt", 0), ("prev", 1), ("cfg", 1), ("tau", 1), ("at", 1)),
    "measure": (("sample", 0), ("q", 1), ("dq", 1), ("cfg", 1), ("qm", 1), ("dqm", 1)),
    "plant_parameters": (("t", 0), ("cfg", 1), ("pp", 1), ("beta", 1)),
    "control": (
        ("t", 0),
        ("q", 1),
        ("dq", 1),
        ("cfg", 1),
        ("cp", 1),
        ("tp", 1),
        ("rtp", 1),
        ("rp", 1),
        ("x", 1),
        ("xd", 1),
        ("qd", 1),
        ("dqd", 1),
        ("u", 1),
        ("ud", 1),
        ("us", 1),
        ("dus", 1),
        ("y", 1),
        ("xi", 1),
        ("Nv", 1),
        ("R2", 2),
        ("dR2", 2),
        ("Phi", 2),
        ("Phi0", 1),
        ("Kd", 2),
    ),
    "initial": (("q", 1), ("dq", 1), ("cfg", 1), ("z", 1)),
    "adapt": (("t", 0), ("z", 1), ("cfg", 1), ("ws", 1), ("pred", 1)),
    "derive": (("t", 0), ("z", 1), ("tau", 1), ("cfg", 1), ("ws", 1), ("dz", 1)),
    "record": (("t", 0), ("z", 1), ("cfg", 1), ("row", 1)),
    "realtime_adapt": (("dt", 0), ("q", 1), ("dq", 1), ("cfg", 1), ("state", 1), ("stiff", 2), ("pred", 1)),
    "update": (("t", 0), ("q", 1), ("dq", 1), ("tau", 1), ("cfg", 1), ("state", 1)),
    "applied": (("t", 0), ("q", 1), ("dq", 1), ("tau", 1), ("cfg", 1), ("state", 1)),
    "sampled": (("state", 1), ("z", 1)),
}

#: Hooks that replace a part of the loop rather than add to it: at most one block may use each.
EXCLUSIVE_HOOKS = ("control",)

#: Names a block may not take: the scenario files' sections and the loop's own stages.
RESERVED_NAMES = ("case", "plant", "controller", "reference", "conditions", "safeguards", "drive", "simulate", "sweep", "gains")

_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


def hook_arguments(hook: str) -> tuple[str, ...]:
    """The argument names of ``hook`` after ``k``."""
    return tuple(name for name, _ in HOOKS[hook])


class Sizes(NamedTuple):
    """The sizes of a case a block declares itself for: coordinates n, constraints m, inputs r, parameters p."""

    n: int
    m: int
    r: int
    p: int


class Block:
    """Base class of a block; subclass it as a ``@dataclass(frozen=True)`` of its options.

    Class attributes
    ----------------
    name : str
        The namespace (lowercase identifier, unique among a case's blocks, not in :data:`RESERVED_NAMES`).
    kernels : mapping of str to callable
        Hook (:data:`HOOKS`) → loop kernel ``f(k, <the hook's arguments>)``, importable by module and name.
    units : mapping of str to str
        Option field → its unit: the block's scenario keys (``<name>.<field>``).

    Override :meth:`active` (default: always), :meth:`parameters`, :meth:`states`, :meth:`realtime_states`,
    :meth:`records` and :meth:`workspace` (default: none).
    """

    name: ClassVar[str] = ""
    kernels: ClassVar[Mapping[str, Callable]] = {}
    units: ClassVar[Mapping[str, str]] = {}

    def active(self, sizes: Sizes) -> bool:
        """Whether the block acts in a case of these sizes (False: left out of the compiled loop)."""
        return True

    def parameters(self, sizes: Sizes) -> dict:
        """Its values by local name, each a 1-D float vector (the kernels read ``k.O_<name>``, ``k.L_<name>``)."""
        return {}

    def states(self, sizes: Sizes) -> dict:
        """Its slices of z by local name, each a :class:`State` (the ``derive`` kernel writes ``dz[k.Z_<name> + i]``)."""
        return {}

    def realtime_states(self, sizes: Sizes) -> dict:
        """Its slices of the real-time state by local name, each a :class:`State` (``state[k.S_<name> + i]``)."""
        return {}

    def records(self, sizes: Sizes) -> dict:
        """Its record columns by local name, each a :class:`Record` (the ``record`` kernel writes ``row[k.W_<name> + i]``)."""
        return {}

    def workspace(self, sizes: Sizes) -> dict:
        """Its named scratch by local name → size (``ws[k.X_<name> + i]`` at the adapt and derive hooks of one
        evaluation of the loop, declared once as Pinocchio's ``Data``)."""
        return {}

    def declare(self, sizes: Sizes) -> Declaration:
        """The validated declaration for ``sizes`` (:class:`BlockError` naming every problem)."""
        return declare_blocks([self], sizes)[0]


@dataclass(frozen=True)
class Declaration:
    """What one block adds to a case of given sizes.

    Attributes
    ----------
    block : Block
    name : str
    active : bool
    values : dict
        Local parameter name → float64 vector (empty when inactive).
    kernels : tuple of (str, callable)
        (hook, kernel) in the order the block gave them (empty when inactive).
    scenario_keys : dict
        ``<name>.<field>`` → unit.
    states, realtime_states : dict
        Local name → ``{"initial", "units", "labels"}`` (empty when inactive).
    records : dict
        Local name → ``{"size", "units", "labels"}`` (empty when inactive).
    workspace : dict
        Local name → size (empty when inactive).
    """

    block: Block
    name: str
    active: bool
    values: dict
    kernels: tuple
    scenario_keys: dict
    states: dict = dataclasses.field(default_factory=dict)
    realtime_states: dict = dataclasses.field(default_factory=dict)
    records: dict = dataclasses.field(default_factory=dict)
    workspace: dict = dataclasses.field(default_factory=dict)

    @property
    def source(self) -> tuple[str, str]:
        """Module and qualified name of the block's class."""
        cls = type(self.block)
        return cls.__module__, cls.__qualname__


def _kernel_problems(block, hook: str, fn) -> list[str]:
    what = f"block {block.name!r} ({type(block).__name__}): kernel at hook {hook!r}"
    if hook not in HOOKS:
        return [f"{what}: no such hook; the hooks are {', '.join(HOOKS)}"]
    fn = getattr(fn, "py_func", fn)
    code = getattr(fn, "__code__", None)
    expected = ("k", *hook_arguments(hook))
    if code is None:
        return [f"{what} is {type(fn).__name__}, not a Python function; write it as a module-level function {expected}"]
    got = code.co_varnames[: code.co_argcount]
    if len(got) != len(expected) or got[0] != "k" or code.co_flags & 0x0C:
        return [
            f"{what} {fn.__qualname__}{tuple(got)} does not have the hook's signature; expected "
            f"({', '.join(expected)}): the binding k first, then exactly the hook's arguments"
        ]
    return []


def _one(block, sizes: Sizes, problems: list) -> Declaration | None:
    owner = f"block {type(block).__name__}"
    if not isinstance(block, Block):
        problems.append(f"{owner}: a block must subclass nonholo.blocks.Block, got {type(block).__name__}")
        return None
    params = getattr(type(block), "__dataclass_params__", None)
    if not dataclasses.is_dataclass(block) or not params.frozen:
        problems.append(f"{owner}: a block must be a @dataclass(frozen=True) of its options (blocks are immutable values)")
    name = type(block).name
    if not isinstance(name, str) or not _NAME.match(name) or "__" in name or keyword.iskeyword(name) or name in RESERVED_NAMES:
        problems.append(
            f"{owner}: name={name!r} must be a lowercase identifier without '__', not one of {', '.join(RESERVED_NAMES)}; "
            "set the class attribute name"
        )
        return None
    fields = {f.name for f in dataclasses.fields(block)} if dataclasses.is_dataclass(block) else set()
    for key in block.units:
        if key not in fields:
            problems.append(f"block {name!r}: units names {key!r}, which is not an option field (fields: {sorted(fields)})")
    kernels = tuple(dict(block.kernels).items())
    for hook, fn in kernels:
        problems.extend(_kernel_problems(block, hook, fn))
    active = bool(block.active(sizes))
    values = {}
    if active:
        for pname, value in dict(block.parameters(sizes)).items():
            v = np.asarray(value, dtype=float)
            if not (isinstance(pname, str) and pname.isidentifier()) or v.ndim != 1 or v.size == 0 or np.isnan(v).any():
                problems.append(
                    f"block {name!r}: parameter {pname!r} must be a non-empty 1-D vector of numbers without NaN (±inf "
                    f"allowed, e.g. for 'no limit') named by an identifier, got shape {v.shape}"
                )
                continue
            values[pname] = np.ascontiguousarray(v)
    keys = {f"{name}.{key}": unit for key, unit in block.units.items()}
    if not active:
        return Declaration(block, name, active, {}, (), keys)
    owned = _owned(block, name, sizes, set(values), problems)
    return Declaration(block, name, active, values, kernels, keys, *owned)


def _owned(block, name: str, sizes: Sizes, taken: set, problems: list) -> tuple[dict, dict, dict, dict]:
    """The block's states, real-time states, records and workspace, validated; every local name used once."""
    out: tuple = ({}, {}, {}, {})
    kinds = (
        ("state", block.states),
        ("real-time state", block.realtime_states),
        ("record", block.records),
        ("workspace", block.workspace),
    )
    for (kind, method), into in zip(kinds, out):
        for local, decl in dict(method(sizes)).items():
            if local in taken:
                problems.append(
                    f"block {name!r}: the {kind} {local!r} has the name of another of its parameters, states or records "
                    "(one namespace: k.L_<name> is each one's length); rename one of them"
                )
                continue
            if kind == "workspace":
                got = workspace_problems(name, local, decl, problems)
            elif kind == "record":
                got = record_problems(name, local, decl, problems)
            else:
                got = state_problems(name, kind, local, decl, problems)
            if got is not None:
                taken.add(local)
                into[local] = got
    return out


def declare_blocks(blocks, sizes: Sizes) -> list[Declaration]:
    """Validate ``blocks`` for ``sizes`` and give their declarations, in order.

    Raises
    ------
    BlockError
        Naming every block that breaks the protocol (not a frozen dataclass, a bad or clashing name, an unknown hook,
        a kernel without the hook's signature, a bad parameter vector, two blocks at an exclusive hook), with the fix.
    """
    if isinstance(blocks, Block) or not isinstance(blocks, (list, tuple)):
        raise BlockError(f"blocks must be a list or tuple of nonholo.blocks.Block, got {type(blocks).__name__}")
    problems: list[str] = []
    out = [d for d in (_one(b, Sizes(*sizes), problems) for b in blocks) if d is not None]
    seen: dict = {}
    for d in out:
        if d.name in seen:
            problems.append(
                f"two blocks are named {d.name!r} ({type(seen[d.name]).__name__}, {type(d.block).__name__}): give each its own name"
            )
        seen.setdefault(d.name, d.block)
    for hook in EXCLUSIVE_HOOKS:
        users = [d.name for d in out if any(h == hook for h, _ in d.kernels)]
        if len(users) > 1:
            problems.append(f"blocks {users} all have a kernel at hook {hook!r}, which replaces part of the loop: keep one")
    if problems:
        raise BlockError("; ".join(problems))
    return out
