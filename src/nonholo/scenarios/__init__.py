"""Scenario files: one TOML file describes a whole study (model, true plant, reference, gains, conditions, safeguards).

The schema (:data:`~nonholo.scenarios.schema.SECTIONS`) is one definition,
read by the validator, the resolver, the resolved-file writer and the
generated reference ``docs/scenarios.md`` (``python -m nonholo.scenarios.docs``).

Examples
--------
>>> from nonholo.scenarios import load_scenario, find_scenario   # doctest: +SKIP
>>> scenario = load_scenario(find_scenario("paper"))             # doctest: +SKIP
>>> scenario.case, scenario.simulate_options                     # doctest: +SKIP
"""

from .loader import Scenario, load_scenario, loads_scenario
from .schema import FAMILIES, MODEL_FACTS, SECTIONS, Key, Section
from .shipped import describe_shipped, find_scenario, shipped_folder, shipped_scenarios
from .sweep import SweepSpec, Variable
from .validate import Problem, ScenarioError

__all__ = [
    "Scenario",
    "load_scenario",
    "loads_scenario",
    "SweepSpec",
    "Variable",
    "ScenarioError",
    "Problem",
    "find_scenario",
    "shipped_scenarios",
    "shipped_folder",
    "describe_shipped",
    "SECTIONS",
    "Key",
    "Section",
    "FAMILIES",
    "MODEL_FACTS",
]
