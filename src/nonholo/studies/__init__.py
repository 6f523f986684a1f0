"""Studies built on the core: the paper reproduction (and later, batches)."""

from .paper import FORCE_NOTE, PaperReport, reproduce_paper, write_case_outputs

__all__ = ["FORCE_NOTE", "PaperReport", "reproduce_paper", "write_case_outputs"]
