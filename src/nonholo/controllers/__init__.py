"""Controllers: the paper's cascaded adaptive backstepping law."""

from .baselines import BASELINES, BaselineController, KanayamaGains, baseline_case, baseline_controller
from .cascaded import CascadedAdaptiveController, ControlEvaluation, ControllerGains
from .realtime_face import RealTimeController
from .safeguards import AdaptationSafeguards

__all__ = [
    "BASELINES",
    "BaselineController",
    "KanayamaGains",
    "baseline_case",
    "baseline_controller",
    "AdaptationSafeguards",
    "CascadedAdaptiveController",
    "ControlEvaluation",
    "ControllerGains",
    "RealTimeController",
]
