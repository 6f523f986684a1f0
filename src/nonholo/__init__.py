"""nonholo: motion/force tracking control of nonholonomic mechanical systems.

The pipeline of Jin & Fu, "Adaptive Tracking Control of a Class of Mechanical
Systems" (corrected, see docs/derivation.md): a Lagrangian system with
nonholonomic constraints → chained form → LMI-certified kinematic gains →
adaptive backstepping to torques with a force loop → simulation of the true
constrained plant.

Examples
--------
>>> import nonholo
>>> case = nonholo.paper_case()                      # doctest: +SKIP
>>> result = nonholo.simulate(case, t_final=20.0)    # doctest: +SKIP
>>> result.metrics()["final_position_error"]         # doctest: +SKIP
"""

from .backends import simulate
from .cases import CAR_DEFAULTS, PAPER_DEFAULTS, PAPER_GAIN, car_case, paper_case
from .conditions import Conditions, InputDisturbance, Payload
from .controllers import AdaptationSafeguards, CascadedAdaptiveController, ControlEvaluation, ControllerGains, RealTimeController
from .errors import (
    AssumptionError,
    ForceFeedforwardWarning,
    ForceNotControllableWarning,
    InaccurateSolveWarning,
    InfeasibleError,
    InputError,
    NonholoError,
    NonholoWarning,
    ShapeError,
    SimulationError,
    SynthesisError,
)
from .models import FullyActuatedWheeledRobot, LagrangianModel, MechanicalModel, WheeledRobot, WheeledRobotParameters, from_lagrangian
from .motors import CurrentLoop, ElectricDrive, MotorParameters
from .reference import ChainedReference, CircleReference, Reference, TrajectoryReference, check_assumption1
from .results import ResultFileError, SimulationResult, load_result
from .sensors import ForceSensor
from .simulation import Case, InitialState, ProgressOptions, RecordOptions, SolverOptions, ZeroOrderHold
from .status import RunStatus
from .synthesis import synthesize_gain, verify_gain
from .transforms import ChainedFormCheck, ChainedTransform, SymbolicChainedTransform, UnicycleChainedTransform, check_chained_form
from .version import __version__

__all__ = [
    "AdaptationSafeguards",
    "Conditions",
    "CurrentLoop",
    "ElectricDrive",
    "MotorParameters",
    "InputDisturbance",
    "Payload",
    "__version__",
    "from_lagrangian",
    "LagrangianModel",
    "car_case",
    "CAR_DEFAULTS",
    "ChainedReference",
    "SymbolicChainedTransform",
    "check_chained_form",
    "ChainedFormCheck",
    "paper_case",
    "simulate",
    "ForceSensor",
    "ProgressOptions",
    "RunStatus",
    "PAPER_DEFAULTS",
    "PAPER_GAIN",
    "Case",
    "InitialState",
    "SolverOptions",
    "ZeroOrderHold",
    "RecordOptions",
    "SimulationResult",
    "load_result",
    "ResultFileError",
    "MechanicalModel",
    "WheeledRobot",
    "WheeledRobotParameters",
    "FullyActuatedWheeledRobot",
    "ChainedTransform",
    "UnicycleChainedTransform",
    "Reference",
    "TrajectoryReference",
    "CircleReference",
    "check_assumption1",
    "synthesize_gain",
    "verify_gain",
    "CascadedAdaptiveController",
    "ControllerGains",
    "ControlEvaluation",
    "RealTimeController",
    "NonholoError",
    "InputError",
    "ShapeError",
    "AssumptionError",
    "SynthesisError",
    "InfeasibleError",
    "SimulationError",
    "NonholoWarning",
    "InaccurateSolveWarning",
    "ForceFeedforwardWarning",
    "ForceNotControllableWarning",
]
