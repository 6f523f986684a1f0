"""Compatibility module: the public names that ``nonholo.synthesis.lmi`` held before the split.

The LMI (19) synthesis of Jin & Fu, Section III-B, now lives in modules by role:

:mod:`~nonholo.synthesis.error_system`
    The error dynamics (16)–(17) and the numpy block matrix of (19).
:mod:`~nonholo.synthesis.certificate`
    cvxpy-free verification of (18): H∞ norm and Riccati certificate.
:mod:`~nonholo.synthesis.lmi_problem`
    The cvxpy model of (19), its solve sessions and candidate gains.
:mod:`~nonholo.synthesis.objectives`
    One function per synthesis objective.
:mod:`~nonholo.synthesis.synthesize`, :mod:`~nonholo.synthesis.result`
    ``synthesize_gain`` and its result.
:mod:`~nonholo.synthesis.uncertainty`
    ``max_feasible_uncertainty``.

Import from :mod:`nonholo.synthesis` (or the modules above); this module only re-exports.
"""

from __future__ import annotations

from .certificate import GainCertificate, check_gain, riccati_certificate, verify_gain
from .error_system import PAPER_GAIN, ChainedErrorSystem, chained_error_matrices, lmi19_matrix
from .objectives import OBJECTIVES
from .result import SynthesisResult
from .synthesize import synthesize_gain
from .uncertainty import max_feasible_uncertainty

__all__ = [
    "ChainedErrorSystem",
    "GainCertificate",
    "SynthesisResult",
    "OBJECTIVES",
    "PAPER_GAIN",
    "chained_error_matrices",
    "lmi19_matrix",
    "riccati_certificate",
    "verify_gain",
    "check_gain",
    "synthesize_gain",
    "max_feasible_uncertainty",
]
