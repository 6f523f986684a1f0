"""Studies built on the core: the paper reproduction, scenario runs, comparisons with the baselines, sweeps."""

from .compare import run_compare
from .paper import FORCE_NOTE, PaperReport, reproduce_paper, write_case_outputs
from .robustness import RobustnessReport, robustness_study
from .scenario import run_scenario, run_scenario_file
from .sweep import run_sweep

__all__ = [
    "RobustnessReport",
    "robustness_study",
    "FORCE_NOTE",
    "PaperReport",
    "reproduce_paper",
    "write_case_outputs",
    "run_scenario",
    "run_scenario_file",
    "run_compare",
    "run_sweep",
]
