"""Gain synthesis for the chained-form tracking error (Jin & Fu, Section III-B).

LMI (19) synthesis of ``u2 = u2d + K Y`` with cvxpy, and cvxpy-free
verification of the quadratic-stability condition (18) (H∞ norm by the
Bruinsma–Steinbuch method, bounded-real Riccati certificate).
"""

from .hinf import hinf_norm, sigma_max_at, spectral_abscissa
from .lmi import (
    OBJECTIVES,
    PAPER_GAIN,
    ChainedErrorSystem,
    GainCertificate,
    SynthesisResult,
    chained_error_matrices,
    check_gain,
    lmi19_matrix,
    max_feasible_uncertainty,
    riccati_certificate,
    synthesize_gain,
    verify_gain,
)

__all__ = [
    "OBJECTIVES",
    "PAPER_GAIN",
    "ChainedErrorSystem",
    "GainCertificate",
    "SynthesisResult",
    "chained_error_matrices",
    "check_gain",
    "hinf_norm",
    "lmi19_matrix",
    "max_feasible_uncertainty",
    "riccati_certificate",
    "sigma_max_at",
    "spectral_abscissa",
    "synthesize_gain",
    "verify_gain",
]
