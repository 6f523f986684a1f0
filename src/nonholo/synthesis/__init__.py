"""Gain synthesis for the chained-form tracking error (Jin & Fu, Section III-B).

LMI (19) synthesis of ``u2 = u2d + K Y`` with cvxpy, and cvxpy-free
verification of the quadratic-stability condition (18) (H∞ norm by the
Bruinsma–Steinbuch method, bounded-real Riccati certificate).

Modules, by role:

``error_system``
    :class:`ChainedErrorSystem` and the matrices ``A, B, E, F`` of (16)–(17);
    :func:`lmi19_matrix`, the numpy block matrix of (19); :data:`PAPER_GAIN`.
``certificate``
    cvxpy-free check of (18): :func:`verify_gain`, :func:`check_gain`,
    :func:`riccati_certificate`, :class:`GainCertificate`.
``hinf``
    H∞ norm (Bruinsma–Steinbuch), spectral abscissa.
``lmi_problem``
    The cvxpy (DPP) problems of (19), solve sessions and candidate gains.
``objectives``
    One function per objective of :data:`OBJECTIVES`.
``synthesize``, ``result``
    :func:`synthesize_gain` and :class:`SynthesisResult`.
``uncertainty``
    :func:`max_feasible_uncertainty`, the largest ``T`` for which (19) is feasible.
``supremum``
    :func:`uncertainty_supremum`, that supremum bracketed without an LMI solver
    (reduced H∞ Riccati test, explicit certified gain).
``cache``
    :func:`cached_synthesize_gain`: solutions kept on disk, verified again before use.
``validation``
    Argument checks shared by the modules.
``lmi``
    Compatibility re-export of the names it held before the split.
"""

from .cache import cached_synthesize_gain
from .certificate import GainCertificate, check_gain, riccati_certificate, verify_gain
from .error_system import PAPER_GAIN, ChainedErrorSystem, chained_error_matrices, lmi19_matrix
from .hinf import hinf_norm, sigma_max_at, spectral_abscissa
from .objectives import OBJECTIVES
from .result import SynthesisResult
from .supremum import UncertaintySupremum, uncertainty_supremum
from .synthesize import synthesize_gain
from .uncertainty import max_feasible_uncertainty

__all__ = [
    "OBJECTIVES",
    "PAPER_GAIN",
    "ChainedErrorSystem",
    "GainCertificate",
    "SynthesisResult",
    "UncertaintySupremum",
    "cached_synthesize_gain",
    "chained_error_matrices",
    "check_gain",
    "hinf_norm",
    "lmi19_matrix",
    "max_feasible_uncertainty",
    "riccati_certificate",
    "sigma_max_at",
    "spectral_abscissa",
    "synthesize_gain",
    "uncertainty_supremum",
    "verify_gain",
]
