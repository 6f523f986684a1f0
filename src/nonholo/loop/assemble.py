"""From the objects of a case to a :class:`~nonholo.loop.structure.LoopStructure` and its packed ``cfg``.

Objects without kernels (a model written with numpy methods, a reference
given as Python callables, a λ_d given as a function) are adapted with
Python-only kernels that call their methods: they run in the Python path,
and the compiled backend refuses them with the reason.
"""

from __future__ import annotations

import numpy as np

from ..conditions import IDEAL, Conditions
from ..errors import InputError, ShapeError
from ..motors import ElectricDrive
from .binding import check_sizes
from .blocks import Sizes, declare_blocks
from .condition_blocks import condition_blocks, condition_values
from .structure import ROLES, BlockSpec, Layout, LoopStructure
from .wheel_friction import true_friction

__all__ = [
    "loop_structure",
    "pack_parameters",
    "python_only_reasons",
    "electric_blocks",
    "block_specs",
    "block_initial_states",
    "block_declarations",
    "controller_blocks",
    "loop_blocks",
    "realtime_initial",
]

#: The method of a stage object each kernel adapts, with its argument count before ``p``.
_ADAPTED = {
    "mass_matrix": ("mass_matrix", 1),
    "coriolis_matrix": ("coriolis_matrix", 2),
    "gravity": ("gravity", 1),
    "input_matrix": ("input_matrix", 1),
    "constraint_matrix": ("constraint_matrix", 1),
    "constraint_drift": ("constraint_drift", 2),
    "regressor": ("regressor", 4),
    "known_terms": ("known_terms", 4),
    "to_chained": ("to_chained", 1),
    "from_chained": ("from_chained", 1),
    "velocity_matrix": ("velocity_matrix", 1),
    "velocity_matrix_rate": ("velocity_matrix_rate", 2),
    "chained_input": ("chained_input", 2),
    "position": ("position", 1),
    "velocity": ("velocity", 1),
    "acceleration": ("acceleration", 1),
}


def _adapter(obj, method: str, nargs: int, reason: str):
    bound = getattr(obj, method)

    def kernel(*args):
        args[-1][...] = np.asarray(bound(*args[:nargs]), dtype=float).reshape(args[-1].shape)

    kernel.__loop_python_only__ = reason
    kernel.__qualname__ = f"python_only.{type(obj).__name__}.{method}"
    return kernel


def _trajectory_adapter(reference, name: str, reason: str):
    fn = {"position": reference.position, "velocity": reference.velocity, "acceleration": reference.acceleration}[name]

    def kernel(t, p, out):
        out[...] = np.asarray(fn(t), dtype=float).reshape(out.shape)

    kernel.__loop_python_only__ = reason
    return kernel


def overridden_methods(obj, names) -> list[str]:
    """Methods of ``obj`` among the kernels' ``names`` that a subclass redefines in Python.

    A base class lists the methods it computes through its kernels in its own
    ``KERNEL_BACKED``; a subclass that defines such a method again computes it
    some other way, so its kernels no longer say what the object does.
    """
    out = []
    for name in names:
        method = _ADAPTED.get(name, (name, 0))[0]
        owner = next((cls for cls in type(obj).__mro__ if method in vars(cls)), None)
        backed = any(method in vars(cls).get("KERNEL_BACKED", ()) for cls in type(obj).__mro__)
        if owner is not None and backed and method not in vars(owner).get("KERNEL_BACKED", ()):
            out.append(method)
    return out


def stage_kernels(obj, role: str, what: str) -> dict:
    """The kernels of ``obj`` for ``role`` by name, adapting methods where it has no ``kernels``.

    A method a subclass redefines (see :func:`overridden_methods`) is adapted
    too: the loop then runs the method (in the Python path only) rather than
    a kernel that no longer matches it.
    """
    names = ROLES[role]
    bundle = getattr(obj, "kernels", None)
    if bundle is not None and all(callable(getattr(bundle, f, None)) for f in names):
        kernels = {f: getattr(bundle, f) for f in names}
        for method in overridden_methods(obj, names):
            reason = (
                f"the {what} ({type(obj).__name__}) redefines {method}() in Python, so its kernels do not "
                f"compute what it does; give it a kernel for {method} to compile it"
            )
            kernel_name = next(f for f in names if _ADAPTED.get(f, (f,))[0] == method)
            kernels[kernel_name] = _adapter(obj, *_ADAPTED[kernel_name], reason)
        return kernels
    reason = f"the {what} ({type(obj).__name__}) has no kernels (allocation-free functions; see docs/architecture.md)"
    if role == "rf":
        return {f: _trajectory_adapter(obj, f, reason) for f in names}
    missing = [f for f in names if f not in _ADAPTED or not callable(getattr(obj, _ADAPTED[f][0], None))]
    if missing:
        raise InputError(f"the {what} ({type(obj).__name__}) provides neither kernels nor the methods {missing}")
    return {f: _adapter(obj, *_ADAPTED[f], reason) for f in names}


def python_only_reasons(st: LoopStructure) -> list[str]:
    """Why a structure cannot be compiled (empty when it can)."""
    reasons = []
    for _name, fn in st.kernels:
        why = getattr(fn, "__loop_python_only__", None)
        if why and why not in reasons:
            reasons.append(why)
    return reasons


def _length(obj, what: str) -> int:
    kp = np.asarray(obj.kernel_parameters(), dtype=float) if callable(getattr(obj, "kernel_parameters", None)) else np.zeros(0)
    if kp.ndim != 1:
        raise ShapeError(f"{what} kernel_parameters() must be a 1-D array, got shape {kp.shape}")
    return max(1, int(kp.size))


def _params(obj) -> np.ndarray:
    if not callable(getattr(obj, "kernel_parameters", None)):
        return np.zeros(1)
    kp = np.asarray(obj.kernel_parameters(), dtype=float).ravel()
    return kp if kp.size else np.zeros(1)


def kernel_model(model):
    """The model whose kernels the loop runs: the base of a friction-adaptive model (the loop adds its friction
    columns, ``k.FA``), else the model itself."""
    return model.base if _adapts_friction(model) else model


def _adapts_friction(model) -> bool:
    """Whether β of ``model`` ends with the inputs' friction (:class:`nonholo.models.FrictionAdaptiveModel`)."""
    return bool(getattr(model, "adapts_friction", False))


def _stages(plant, controller, force_sensor) -> dict:
    """Block name → (role, object, description) of every stage of the loop."""
    ref = controller.reference
    return {
        "PP": ("pl", kernel_model(plant), "plant model"),
        "CP": ("cm", kernel_model(controller.model), "controller model"),
        "TP": ("tr", controller.transform, "chained transform"),
        "RTP": ("rt", ref.transform, "reference's chained transform"),
        "RP": ("rc" if _is_chained(ref) else "rf", ref, "reference"),
        "FR": ("fr", controller.force_reference, "force reference"),
        "FS": ("fs", force_sensor, "force sensor"),
    }


def _is_chained(reference) -> bool:
    bundle = getattr(reference, "kernels", None)
    return bundle is not None and all(hasattr(bundle, f) for f in ROLES["rc"]) and not hasattr(bundle, "position")


def block_specs(blocks, sizes) -> tuple:
    """The :class:`BlockSpec` of every active block (validated by :func:`nonholo.blocks.declare_blocks`)."""
    return tuple(
        BlockSpec(
            d.name,
            d.source,
            tuple((name, v.size) for name, v in d.values.items()),
            d.kernels,
            tuple((name, s["initial"].size) for name, s in d.states.items()),
            tuple((name, s["initial"].size) for name, s in d.realtime_states.items()),
            tuple((name, r["size"]) for name, r in d.records.items()),
            tuple(d.workspace.items()),
        )
        for d in declare_blocks(list(blocks), sizes)
        if d.active
    )


def loop_structure(plant, controller, force_sensor, conditions: Conditions | None = None, blocks=()) -> LoopStructure:
    """The :class:`LoopStructure` of a plant, a controller (model, transform, reference, λ_d), a force sensor, conditions
    and blocks (:mod:`nonholo.blocks`; only the active ones are part of the structure)."""
    conditions = IDEAL if conditions is None else conditions
    n, m, r, p = int(plant.n_coords), int(plant.n_constraints), int(plant.n_inputs), int(plant.n_params)
    check_sizes(n, m, r, p)
    model = controller.model
    if (model.n_coords, model.n_constraints, model.n_inputs, model.n_params) != (n, m, r, p):
        raise ShapeError(
            f"the controller model has sizes (n, m, r, p) = {(model.n_coords, model.n_constraints, model.n_inputs, model.n_params)} but the plant has "
            f"{(n, m, r, p)}; give the controller a model of the same structure"
        )
    friction = _adapts_friction(model)
    if friction != _adapts_friction(plant):
        raise ShapeError(
            "the controller model adapts its friction but the plant does not carry the true friction coefficients "
            "(or the reverse); give both as FrictionAdaptiveModel (paper_case(adapt_friction=True) does)"
        )
    stages = _stages(plant, controller, force_sensor)
    found = {role: stage_kernels(obj, role, what) for _, (role, obj, what) in stages.items()}
    chained = stages["RP"][0] == "rc"
    kernels = []
    for role, names in ROLES.items():
        for name in names:
            fn = found[role][name] if role in found else None
            kernels.append((f"{role}_{name}", fn))
    lengths = tuple((block, _length(obj, what)) for block, (_, obj, what) in stages.items())
    specs = block_specs(loop_blocks(conditions, plant, controller, blocks), Sizes(n, m, r, p))
    if _current_loop(controller) is not None and any(h == "adapt" for b in specs for h, _ in b.kernels):
        raise InputError(
            f"blocks {[b.name for b in specs if any(h == 'adapt' for h, _ in b.kernels)]} adapt β̂ at the adapt hook, which "
            "the electric drive's loop does not call: drop the current loop or the block"
        )
    label = (
        f"{getattr(plant, 'name', type(plant).__name__)} n={n} m={m} r={r} p={p} "
        f"force_loop={bool(controller.force_controllable)} reference={'chained' if chained else 'trajectory'}"
    )
    return LoopStructure(
        n=n,
        m=m,
        r=r,
        p=p,
        force_loop=bool(controller.force_controllable),
        ref_chained=chained,
        lengths=lengths,
        kernels=tuple(kernels),
        label=label
        + (" conditions" if conditions.in_loop else "")
        + (" safeguards" if controller.safeguards.active else "")
        + (" electric" if _current_loop(controller) is not None else "")
        + (" known-terms" if _has_known_terms(model) else "")
        + (f" blocks={','.join(b.name for b in specs)}" if specs else "")
        + (" friction-adaptive" if friction else "")
        + (" delay-prediction" if getattr(controller, "delay_prediction", False) else ""),
        safeguards=controller.safeguards.active,
        electric=_current_loop(controller) is not None,
        known_terms=_has_known_terms(model),
        blocks=specs,
        friction=friction,
        prediction=bool(getattr(controller, "delay_prediction", False)),
    )


def controller_blocks(controller) -> tuple:
    """The blocks a controller brings to the loop (:meth:`~nonholo.controllers.CascadedAdaptiveController.loop_blocks`:
    its composite adaptation), none for an object without ``loop_blocks``."""
    own = getattr(controller, "loop_blocks", None)
    return tuple(own()) if callable(own) else ()


def loop_blocks(conditions, plant, controller, blocks=()) -> tuple:
    """Every block of a loop, in its order: the conditions', the controller's, then the case's own."""
    return (*condition_blocks(conditions, plant), *controller_blocks(controller), *blocks)


def _has_known_terms(model) -> bool:
    """Whether the controller's model has known terms Y0 (:attr:`~nonholo.models.MechanicalModel.has_known_terms`)."""
    return bool(getattr(model, "has_known_terms", False))


def _current_loop(controller):
    """The controller's current loop (None: torque-driven)."""
    return getattr(controller, "current_loop", None)


def realtime_initial(st: LoopStructure, blocks) -> np.ndarray:
    """The initial values of the active ``blocks``' real-time states (all of the structure's blocks, in its order):
    cfg's SINIT."""
    parts = [s["initial"] for d in declare_blocks(list(blocks), Sizes(st.n, st.m, st.r, st.p)) for s in d.realtime_states.values()]
    return np.concatenate(parts) if parts else np.zeros(0)


def block_declarations(case) -> list:
    """The declarations of a case's active blocks, in the loop's order (the condition blocks' first, then the case's)."""
    plant = case.plant
    sizes = Sizes(int(plant.n_coords), int(plant.n_constraints), int(plant.n_inputs), int(plant.n_params))
    blocks = loop_blocks(case.conditions, plant, case.controller, case.blocks)
    return [d for d in declare_blocks(list(blocks), sizes) if d.active]


def block_initial_states(case) -> np.ndarray:
    """The initial values of the active blocks' states in z (the condition blocks' first, then the case's)."""
    parts = [s["initial"] for d in block_declarations(case) for s in d.states.values()]
    return np.concatenate(parts) if parts else np.zeros(0)


def electric_blocks(st: LoopStructure, controller, drive) -> dict:
    """The cfg blocks of an electric structure: the true motors (``drive``; the controller's nominal ones when None,
    as for the law alone) and the current loop's."""
    loop = _current_loop(controller)
    if not st.electric:
        if drive is not None:
            raise InputError("an electric drive needs a controller with a current loop (CascadedAdaptiveController(current_loop=...))")
        return {}
    if drive is None:
        drive = ElectricDrive(loop.motors)
    return {**drive.packed(st.r), **loop.packed(st.r)}


def pack_parameters(
    st: LoopStructure,
    plant,
    controller,
    force_sensor,
    stabilization: float,
    conditions: Conditions | None = None,
    drive=None,
    blocks=(),
) -> np.ndarray:
    """The run-time vector ``cfg`` (layout :class:`Layout`): every object packs its own values.

    The plant's values (its kernel parameters and its β for V) come from the
    one plant object; the gains from ``controller.gains.packed()``, the
    conditions from :func:`~nonholo.loop.condition_blocks.condition_values` (the parameters of the conditions'
    blocks), the safeguards from
    ``controller.safeguards.packed(β̂(0))`` and, for an electric structure,
    the true motors from ``drive.packed(r)`` (:class:`~nonholo.motors.ElectricDrive`)
    and the current loop's values from ``controller.current_loop.packed(r)``; each active block's values
    (``blocks``, :meth:`nonholo.blocks.Block.parameters`) under ``<name>.<parameter>``.
    """
    conditions = IDEAL if conditions is None else conditions
    lay: Layout = st.layout
    cfg = np.zeros(lay.ncfg)
    packed = {name: _params(obj) for name, (_, obj, _) in _stages(plant, controller, force_sensor).items()}
    packed.update(controller.gains.packed())
    packed["FF"] = 1.0 if controller.force_feedforward else 0.0
    packed["BT"] = plant.parameter_vector()
    packed["STAB"] = float(stabilization)
    packed.update(condition_values(conditions, plant))  # the built-in condition blocks' values too
    if st.friction:  # the true friction of β̃ is the run's (a sweep may change it), ω_s the controller's
        packed["BT"] = np.concatenate([np.asarray(packed["BT"], float)[: st.p - 2 * st.r], *true_friction(conditions, st.r)])
        packed["FAW"] = controller.model.friction_velocity
    packed.update(controller.safeguards.packed(controller.initial_estimates))
    if callable(getattr(controller, "adaptation_packed", None)):
        packed.update(controller.adaptation_packed())  # Γ⁻¹ on the adapted parameters only (adapt=)
    elif not getattr(controller, "adapt", True):
        packed["GI"] = np.zeros_like(np.asarray(packed["GI"]))  # Γ⁻¹ = 0: the estimates stay at β̂(0)
    packed.update(electric_blocks(st, controller, drive))
    for d in declare_blocks([*controller_blocks(controller), *blocks], Sizes(st.n, st.m, st.r, st.p)):  # the others' blocks
        packed.update({f"{d.name}.{name}": v for name, v in d.values.items()})
    packed["SINIT"] = realtime_initial(st, loop_blocks(conditions, plant, controller, blocks))
    for name, value in packed.items():
        o, size = lay.cfg[name]
        v = np.asarray(value, dtype=float).ravel()
        if v.size != size:
            raise ShapeError(f"packed block {name} needs {size} numbers, got {v.size}")
        cfg[o : o + size] = v
    return cfg
