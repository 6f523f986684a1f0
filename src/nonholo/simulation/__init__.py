"""Simulation of the true constrained plant (eqs. 1–2) in closed loop."""

from .case import Case, InitialState
from .options import ForceSensor, RecordOptions, SolverOptions, ZeroOrderHold
from .plant import constrained_dynamics, force_sensitivity
from .simulate import closed_loop_step, simulate

__all__ = [
    "Case",
    "InitialState",
    "ForceSensor",
    "RecordOptions",
    "SolverOptions",
    "ZeroOrderHold",
    "constrained_dynamics",
    "force_sensitivity",
    "closed_loop_step",
    "simulate",
]
