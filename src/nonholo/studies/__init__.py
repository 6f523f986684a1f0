"""Studies built on the core: the paper reproduction (and later, batches)."""

from .paper import FORCE_NOTE, PaperReport, reproduce_paper

__all__ = ["FORCE_NOTE", "PaperReport", "reproduce_paper"]
