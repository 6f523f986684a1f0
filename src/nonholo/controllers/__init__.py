"""Controllers: the paper's cascaded adaptive backstepping law."""

from .cascaded import CascadedAdaptiveController, ControlEvaluation, ControllerGains, RealTimeController

__all__ = ["CascadedAdaptiveController", "ControlEvaluation", "ControllerGains", "RealTimeController"]
