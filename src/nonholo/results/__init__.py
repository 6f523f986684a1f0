"""Result objects and atomic file output."""

from .io import atomic_write, atomic_write_json, atomic_write_text
from .simulation_result import SETTLING_THRESHOLD, SimulationResult

__all__ = ["SimulationResult", "SETTLING_THRESHOLD", "atomic_write", "atomic_write_json", "atomic_write_text"]
