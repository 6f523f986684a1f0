"""Ready-made cases (model + reference + gains + controller + initial state)."""

from .car import CAR_DEFAULTS, car_case
from .paper import PAPER_DEFAULTS, PAPER_GAIN, paper_case

__all__ = ["PAPER_DEFAULTS", "PAPER_GAIN", "paper_case", "CAR_DEFAULTS", "car_case"]
