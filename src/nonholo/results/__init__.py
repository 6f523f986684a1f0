"""Result objects, atomic file output, and saving/loading results (:mod:`nonholo.results.store`)."""

from .context import run_context
from .io import atomic_write, atomic_write_json, atomic_write_text
from .simulation_result import SETTLING_THRESHOLD, SimulationResult, schema_path
from .store import RESULT_FILE, ResultFileError, load_result, save_result

__all__ = [
    "SimulationResult",
    "SETTLING_THRESHOLD",
    "RESULT_FILE",
    "ResultFileError",
    "load_result",
    "save_result",
    "schema_path",
    "run_context",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_text",
]
