"""The result of an LMI (19) gain synthesis (Jin & Fu, Section III-B)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..files import to_jsonable
from .certificate import GainCertificate

__all__ = ["SynthesisResult"]


@dataclass(frozen=True)
class SynthesisResult:
    """Result of :func:`~nonholo.synthesis.synthesize_gain`.

    Attributes
    ----------
    K : ndarray, shape (1, n-1)
        Gain, ``K = W X^{-1}``.
    P : ndarray, shape (n-1, n-1)
        ``X^{-1}``, certificate of (18).
    X : ndarray, shape (n-1, n-1)
        LMI variable of (19).
    W : ndarray, shape (1, n-1)
        LMI variable ``W = K X``.
    n : int
    D, T : float
    objective : str
        One of :data:`~nonholo.synthesis.OBJECTIVES`.
    decay_rate : float
        Decay rate ``α`` certified by (19) at the returned solution (the
        requested one, or the maximised one for ``"max_decay"``).
    requested_decay_rate : float
        The ``decay_rate`` argument (0 if not given).
    gain_bound : float or None
        Bound on ``‖K‖`` imposed (``None`` if none).
    gain_norm : float
        ``‖K‖_2`` of the returned gain.
    gain_norm_bound : float
        LMI bound ``sqrt(μ/ν) >= ‖K‖`` (or the imposed ``gain_bound``) when
        available, ``nan`` otherwise.
    status : str
        cvxpy status of the solve that produced ``K``.
    solver : str
    solve_time_s : float
        Wall time spent in ``Problem.solve`` (all solves).
    n_solves : int
        Number of SDPs solved.
    certificate : GainCertificate
        :func:`~nonholo.synthesis.verify_gain` applied with ``P``.
    message : str
    cached : bool
        True when the solution was read from the disk cache
        (:func:`~nonholo.synthesis.cache.cached_synthesize_gain`) and verified again, not solved.
    """

    K: np.ndarray
    P: np.ndarray
    X: np.ndarray
    W: np.ndarray
    n: int
    D: float
    T: float
    objective: str
    decay_rate: float
    gain_norm: float
    status: str
    solver: str
    solve_time_s: float
    n_solves: int
    certificate: GainCertificate
    message: str
    requested_decay_rate: float = 0.0
    gain_bound: float | None = None
    gain_norm_bound: float = float("nan")
    cached: bool = False

    def to_dict(self) -> dict:
        """JSON-serialisable dictionary (plain lists/floats, non-finite -> None)."""
        return to_jsonable(
            {
                "K": self.K,
                "P": self.P,
                "X": self.X,
                "W": self.W,
                "n": self.n,
                "D": self.D,
                "T": self.T,
                "objective": self.objective,
                "decay_rate": self.decay_rate,
                "requested_decay_rate": self.requested_decay_rate,
                "gain_bound": self.gain_bound,
                "gain_norm": self.gain_norm,
                "gain_norm_bound": self.gain_norm_bound,
                "status": self.status,
                "solver": self.solver,
                "solve_time_s": self.solve_time_s,
                "n_solves": self.n_solves,
                "certificate": self.certificate.to_dict(),
                "message": self.message,
                "cached": self.cached,
            }
        )
