"""The gains of the cascaded controller, validated and packed: k1, K with its certificate P, K_e, Γ, K_λ (eqs. 15–27)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ShapeError, check_finite, check_shape
from ..synthesis.validation import as_float_array

__all__ = ["ControllerGains"]


def _as_square(name: str, value, size: int) -> np.ndarray:
    arr = as_float_array(name, value, f"a number, {size} numbers or a ({size}, {size}) matrix")
    # finite before inf · I makes NaN off the diagonal (a RuntimeWarning)
    if arr.ndim == 0 and not np.isfinite(arr):
        raise InputError(f"{name}={float(arr)!r} must be a finite number (or an array of finite numbers)")
    arr = check_finite(name, arr)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1 and arr.shape == (size,):
        arr = np.diag(arr)
    return check_finite(name, check_shape(name, arr, (size, size)))


def _check_gain_definiteness(P, damping, adaptation, force_gain) -> None:
    """P and Γ symmetric positive definite, K_e positive definite, I + K_λ positive definite."""
    for label, M in (("P", P), ("adaptation (Γ)", adaptation)):
        if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12):
            raise InputError(f"{label} must be symmetric")
        if np.linalg.eigvalsh(M).min() <= 0:
            raise InputError(f"{label} must be positive definite; smallest eigenvalue {np.linalg.eigvalsh(M).min():.3g}")
    ke_min = float(np.linalg.eigvalsh(0.5 * (damping + damping.T)).min())
    if ke_min <= 0:
        raise InputError(
            f"damping (K_e) must be positive definite (the derivation needs Kd = R2ᵀ K_e R2 > 0); its smallest "
            f"eigenvalue is {ke_min:.3g}; use e.g. K_e = 5 I"
        )
    I_K = np.eye(force_gain.shape[0]) + force_gain
    if np.linalg.eigvalsh(0.5 * (I_K + I_K.T)).min() <= 0:
        raise InputError(
            f"force_gain K_λ={force_gain.tolist()} makes I + K_λ not positive definite; the force error "
            "(I + K_λ)⁻¹ λ_nat would not exist or grow; use K_λ > −1 (e.g. K_λ ≥ 0)"
        )


@dataclass(frozen=True)
class ControllerGains:
    """Gains of the cascaded adaptive law.

    Attributes
    ----------
    k1 : float
        Gain of u1* (eq. 15), 1/s, > 0.
    K : ndarray, shape (1, n−1)
        Gain of u2* (eq. 16) from the LMI (19).
    P : ndarray, shape (n−1, n−1)
        Lyapunov matrix of (18); enters N and V (eq. 23).
    damping : ndarray, shape (n, n)
        K_e; the ξ-damping is Kd = R2ᵀ K_e R2 (the paper's γ R2).
    adaptation : ndarray, shape (p, p)
        Γ of V (eq. 23); the adaptation rate is Γ⁻¹.
    force_gain : ndarray, shape (m, m)
        K_λ of λ_c = λ_d − K_λ (λ − λ_d); I + K_λ must be positive definite.
    interconnection : bool
        Keep the term Yᵀ P g(x) of the interconnection f in N1 (errata).
    """

    k1: float
    K: np.ndarray
    P: np.ndarray
    damping: np.ndarray
    adaptation: np.ndarray
    force_gain: np.ndarray
    interconnection: bool = True

    @classmethod
    def build(cls, *, k1, K, P, damping, adaptation, force_gain, n: int, p: int, m: int, interconnection: bool = True) -> ControllerGains:
        """Validate and normalise gains; scalars and diagonals are expanded.

        Raises
        ------
        InputError, ShapeError
            On a non-positive k1, wrong shapes, a P or Γ that is not symmetric
            positive definite, a K_e that is not positive definite, or K_λ with
            I + K_λ not positive definite (e.g. K_λ ≤ −1).
        """
        K = np.asarray(K, dtype=float)
        if K.ndim == 1:
            K = K.reshape(1, -1)
        return cls(
            k1=k1,
            K=check_shape("K", K, (1, n - 1)),
            P=_as_square("P", P, n - 1),
            damping=_as_square("damping (K_e)", damping, n),
            adaptation=_as_square("adaptation (Γ)", adaptation, p),
            force_gain=_as_square("force_gain (K_λ)", force_gain, m),
            interconnection=interconnection,
        )

    def __post_init__(self) -> None:
        """Every gain is checked however the object is made (``build`` only expands scalars and diagonals)."""
        if isinstance(self.k1, bool) or not isinstance(self.k1, (int, float, np.floating, np.integer)):
            raise InputError(f"k1={self.k1!r} must be a positive finite number (eq. 15)")
        k1 = float(self.k1)
        if not np.isfinite(k1) or k1 <= 0:
            raise InputError(f"k1={k1!r} must be a positive finite number (eq. 15)")
        arrays = {}
        for name, label in (
            ("K", "K"),
            ("P", "P"),
            ("damping", "damping (K_e)"),
            ("adaptation", "adaptation (Γ)"),
            ("force_gain", "force_gain (K_λ)"),
        ):
            a = check_finite(label, np.array(getattr(self, name), dtype=float))
            if a.ndim != 2 or (name != "K" and a.shape[0] != a.shape[1]):
                raise ShapeError(f"{label} must be a {'row' if name == 'K' else 'square'} matrix, got shape {a.shape}")
            arrays[name] = a
        n = arrays["damping"].shape[0]
        check_shape("K", arrays["K"], (1, n - 1))
        check_shape("P", arrays["P"], (n - 1, n - 1))
        _check_gain_definiteness(arrays["P"], arrays["damping"], arrays["adaptation"], arrays["force_gain"])
        for name, a in arrays.items():
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "k1", k1)
        object.__setattr__(self, "interconnection", bool(self.interconnection))

    def packed(self) -> dict:
        """The gains as the loop's packed blocks (``K1, K, P, KE, GI = Γ⁻¹, G = Γ, KL, IC``)."""
        return {
            "K1": self.k1,
            "K": self.K[0],
            "P": self.P,
            "KE": self.damping,
            "GI": np.linalg.inv(self.adaptation),
            "G": self.adaptation,
            "KL": self.force_gain,
            "IC": 1.0 if self.interconnection else 0.0,
        }
