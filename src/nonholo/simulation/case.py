"""A closed-loop case: true plant, controller, reference and initial state."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..blocks import Sizes, declare_blocks
from ..conditions import Conditions
from ..controllers.cascaded import CascadedAdaptiveController
from ..errors import InputError, ShapeError, check_finite, check_shape
from ..loop.assemble import block_initial_states
from ..loop.condition_blocks import condition_values
from ..models.base import MechanicalModel
from ..motors import ElectricDrive
from ..reference.base import Assumption1
from .block_series import initial_block_states
from .checks import check_case

__all__ = ["InitialState", "Case", "DEFAULT_T_FINAL", "initial_vector"]

#: The horizon of a case when none is given, s (the paper's Section IV).
DEFAULT_T_FINAL = 20.0


@dataclass(frozen=True)
class InitialState:
    """q(0) and q̇(0), shape (n,) each (m, rad; m/s, rad/s)."""

    q: np.ndarray
    dq: np.ndarray

    @classmethod
    def build(cls, q, dq, n: int) -> InitialState:
        q = check_finite("initial q", check_shape("initial q", q, (n,))).copy()
        dq = check_finite("initial dq", check_shape("initial dq", dq, (n,))).copy()
        q.setflags(write=False)
        dq.setflags(write=False)
        return cls(q=q, dq=dq)


@dataclass(frozen=True)
class Case:
    """Everything a simulation needs, and what it was built from.

    Attributes
    ----------
    name : str
        Scenario name.
    plant : MechanicalModel
        The true plant (its parameters are the "real" ones).
    controller : CascadedAdaptiveController
        The controller, with its own model, reference and gains.
    initial : InitialState
        Plant initial state; β̂(0) is ``controller.initial_estimates``.
    synthesis : SynthesisResult or GainCertificate
        The gain synthesis or certificate (anything with ``hinf_norm`` or a
        ``certificate`` that has it).
    assumption : Assumption1
        The Assumption 1 bounds over the horizon.
    t_final : float
        The horizon, s: the default of every simulation of the case.
    plant_stabilization : float
        Baumgarte gain α ≥ 0 (1/s) of the plant on J q̇ = 0 (0: the exact
        index-1 model, whose residual J q̇ is only integration error).
    conditions : Conditions
        Realistic conditions of its runs (digital controller, noise, limits, friction, disturbance,
        payload); all off by default.
    info : dict
        Provenance: how the case was built (JSON-serialisable).
    drive : ElectricDrive or None
        The true motors of an electrically driven plant (:class:`nonholo.motors.ElectricDrive`); needed exactly
        when the controller has a current loop (``controller.current_loop``).  None: torque-driven.
    blocks : tuple of Block
        Blocks of the loop (:mod:`nonholo.blocks`, docs/blocks.md): features written with the block protocol, the
        package's or a user's; validated against the plant's sizes when the case is built.
    memo : dict
        Objects derived from the case and cached with it (executors, compiled bindings), keyed by what
        else they depend on; they live as long as the case.
    """

    name: str
    plant: MechanicalModel
    controller: CascadedAdaptiveController
    initial: InitialState
    synthesis: Any
    assumption: Assumption1
    t_final: float = DEFAULT_T_FINAL
    plant_stabilization: float = 0.0
    conditions: Conditions = field(default_factory=Conditions)
    info: dict = field(default_factory=dict)
    drive: ElectricDrive | None = None
    blocks: tuple = ()
    memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.plant, MechanicalModel):
            raise InputError(f"Case.plant must be a nonholo MechanicalModel, got {type(self.plant).__name__}")
        if not isinstance(self.controller, CascadedAdaptiveController):
            raise InputError(f"Case.controller must be a CascadedAdaptiveController, got {type(self.controller).__name__}")
        if not isinstance(self.initial, InitialState):
            raise InputError(f"Case.initial must be an InitialState (InitialState.build(q, dq, n)), got {type(self.initial).__name__}")
        if self.initial.q.shape != (self.plant.n_coords,):
            raise ShapeError(f"initial state has {self.initial.q.shape[0]} coordinates but the plant has n = {self.plant.n_coords}")
        if not isinstance(self.assumption, Assumption1):
            raise InputError(f"Case.assumption must be an Assumption1 (check_assumption1), got {type(self.assumption).__name__}")
        if not (isinstance(self.t_final, (int, float)) and math.isfinite(self.t_final) and self.t_final > 0):
            raise InputError(f"Case.t_final={self.t_final!r} must be a positive finite time in s")
        if not (
            isinstance(self.plant_stabilization, (int, float)) and math.isfinite(self.plant_stabilization) and self.plant_stabilization >= 0
        ):
            raise InputError(f"Case.plant_stabilization={self.plant_stabilization!r} must be a finite number >= 0 (1/s)")
        if not isinstance(self.conditions, Conditions):
            raise InputError(f"Case.conditions must be a nonholo Conditions, got {type(self.conditions).__name__}")
        condition_values(self.conditions, self.plant)  # sizes and payload names against the plant, now rather than at the first run
        if isinstance(self.blocks, list):
            object.__setattr__(self, "blocks", tuple(self.blocks))
        p = self.plant
        declare_blocks(self.blocks, Sizes(p.n_coords, p.n_constraints, p.n_inputs, p.n_params))  # BlockError before any run
        _check_drive(self)
        check_case(self)

    @property
    def reference(self):
        """The controller's reference."""
        return self.controller.reference

    @property
    def transform(self):
        """The chained-form transform."""
        return self.controller.transform

    def real_time(self, delay=None):
        """The discrete-time face of what this case runs, for a real robot or another simulator: its controller with the
        case's blocks (a user law at the control hook, a limit block) and its controller-side conditions (the torque and
        rate limits; :meth:`nonholo.Conditions.controller_side`).  The plant-side conditions (delay, noise, friction,
        payload) are the robot's own and are not applied.

        Parameters
        ----------
        delay : float, optional
            The robot's input delay, s, for composite adaptation's filter and ``delay_prediction``; default the case's
            ``conditions.delay`` when the controller uses it (composite adaptation or prediction), else none.

        Returns
        -------
        RealTimeController
            The kernel run as Python; ``nonholo.compiled.CompiledRealTimeController(case.real_time())`` compiles the
            same update (blocks and limits included; microseconds a call).
        """
        from ..controllers.realtime_face import RealTimeController

        c = self.controller
        if delay is None and (c.composite is not None or c.delay_prediction):
            delay = self.conditions.delay
        return RealTimeController(c, conditions=self.conditions.controller_side(), delay=delay, blocks=self.blocks)

    def export_c(self, out, *, precision: str = "double", prefix: str = "nh"):
        """Write what this case runs as dependency-free C99 into the folder ``out`` (docs/export_c.md): the controller with
        the case's blocks, its controller-side conditions (torque and rate limits, the control period), its certificate
        and its name, exactly as ``nonholo export-c SCENARIO`` does (:func:`nonholo.export.export_case`).

        Returns
        -------
        ExportedController
        """
        from ..export.api import export_case

        return export_case(self, out, precision=precision, prefix=prefix)


def _check_drive(case: Case) -> None:
    """A drive exactly with a current loop, one motor per input, no torque limits on an electric drive."""
    loop, drive, r = case.controller.current_loop, case.drive, case.plant.n_inputs
    if drive is not None and not isinstance(drive, ElectricDrive):
        raise InputError(f"Case.drive must be a nonholo ElectricDrive or None, got {type(drive).__name__}")
    if (loop is None) != (drive is None):
        raise InputError(
            "Case.drive (the plant's motors) and controller.current_loop (the controller's voltage law) go together: "
            + ("give the plant's motors, Case(drive=ElectricDrive(...))" if drive is None else "give the controller a current_loop")
        )
    if drive is None:
        return
    drive.motors_for(r)
    drive.initial_currents(r)
    cond = case.conditions
    limited = [name for name in ("torque_limit", "torque_rate_limit") if any(math.isfinite(v) for v in getattr(cond, name))]
    if limited:
        raise InputError(
            f"Case.conditions {', '.join(limited)} act on torque inputs; with an electric drive the input is the voltage: "
            "give CurrentLoop(voltage_limit=...) (paper_case(voltage_limit=...)) instead"
        )


def initial_vector(case: Case) -> np.ndarray:
    """z(0) = (q(0), q̇(0), β̂(0)), continued for an electric drive by (i(0), i_f(0), β̂_e(0)), then by the blocks' states
    at their initial values (:meth:`nonholo.blocks.Block.states`), which their kernels at the ``initial`` hook may set
    from (q(0), q̇(0)) (composite adaptation's filter states z_W(0), z_τ(0), :mod:`nonholo.loop.composite`: W β − τ_f ≡ 0
    from t = 0).

    The command filter starts at the reference current of the law at t = 0, i_f(0) = i*(0) = τ*(0)/(N k_t)
    (no filter error at the start), β̂_e(0) at the current loop's nominal values.
    """
    ctrl = case.controller
    parts = [case.initial.q, case.initial.dq, ctrl.initial_estimates]
    if ctrl.current_loop is not None:
        r = case.plant.n_inputs
        tau0 = ctrl.evaluate(0.0, case.initial.q, case.initial.dq, ctrl.initial_estimates).tau
        parts += [case.drive.initial_currents(r), tau0 / ctrl.current_loop.torque_per_ampere(r), ctrl.current_loop.initial_estimates(r)]
    parts.append(block_initial_states(case))  # the blocks' states (nonholo.blocks.State)
    return initial_block_states(case, np.concatenate(parts).astype(float))  # as their initial hooks set them
