"""Ready-made cases (model + reference + gains + controller + initial state)."""

from .paper import PAPER_DEFAULTS, PAPER_GAIN, paper_case

__all__ = ["PAPER_DEFAULTS", "PAPER_GAIN", "paper_case"]
