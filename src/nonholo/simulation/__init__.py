"""Simulation of the true constrained plant (eqs. 1–2) in closed loop: cases, options, the scipy backend."""

from .case import DEFAULT_T_FINAL, Case, InitialState
from .options import ForceSensor, ProgressOptions, RecordOptions, SolverOptions, ZeroOrderHold
from .plant import LoopEvaluation, closed_loop_step, constrained_dynamics, force_sensitivity

__all__ = [
    "DEFAULT_T_FINAL",
    "Case",
    "InitialState",
    "ForceSensor",
    "ProgressOptions",
    "RecordOptions",
    "SolverOptions",
    "ZeroOrderHold",
    "LoopEvaluation",
    "closed_loop_step",
    "constrained_dynamics",
    "force_sensitivity",
]
