"""Ready-made cases (model + reference + gains + controller + initial state)."""

from ._common import BUILTIN_MODELS
from .car import CAR_DEFAULTS, car_case
from .paper import PAPER_DEFAULTS, PAPER_GAIN, PAPER_MODELS, paper_case

__all__ = ["BUILTIN_MODELS", "PAPER_DEFAULTS", "PAPER_GAIN", "PAPER_MODELS", "paper_case", "CAR_DEFAULTS", "car_case"]
