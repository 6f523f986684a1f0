"""Numerical confirmation that a transform puts the kinematics in chained form (9).

At random configurations q in a box and random inputs u, with q̇ = R2(q) u:

* ẋ = d/dt Ψ(q(t)) by central differences along q̇ must equal the chained
  vector fields g1(x) u1 + g2(x) u2 (ẋ1 = u1, ẋ2 = u2, ẋi = x_{i−1} u1),
* the input map must invert R2: ``chained_input(q, R2 u) = u``,
* Ψ⁻¹(Ψ(q)) = q (round trip),
* R2 must have full rank (Assumption 3; the smallest singular value is
  reported with where it occurred),
* with a model, R2 must be admissible: J(q) R2(q) = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ShapeError
from .base import ChainedTransform

__all__ = ["ChainedFormCheck", "check_chained_form"]


@dataclass(frozen=True)
class ChainedFormCheck:
    """Result of :func:`check_chained_form` (errors are max-norms over the samples).

    Attributes
    ----------
    max_error : float
        max |ẋ − g(x) u|_∞ / (1 + |g(x) u|_∞), ẋ by central differences.
    input_error : float
        max |chained_input(q, R2 u) − u|_∞.
    round_trip_error : float
        max |Ψ⁻¹(Ψ(q)) − q|_∞.
    constraint_error : float or None
        max |J(q) R2(q)| (None without a model).
    min_singular_value : float
        Smallest singular value of R2 over the regular samples.
    min_singular_at : tuple of float
        The configuration q where it occurred.
    singular_points : tuple of tuple of float
        Samples where R2 is rank deficient (σ_min ≤ ``singular_tol``·max(1, σ_max))
        or the transform is not finite; they are excluded from the errors.
    samples : int
    tolerance : float
    ok : bool
        Every error below ``tolerance`` and no singular point.
    message : str
        The verdict, naming any failed condition.
    """

    max_error: float
    input_error: float
    round_trip_error: float
    constraint_error: float | None
    min_singular_value: float
    min_singular_at: tuple
    singular_points: tuple
    samples: int
    tolerance: float
    ok: bool
    message: str

    def __bool__(self) -> bool:
        return bool(self.ok)

    def to_dict(self) -> dict:
        """JSON-serialisable form."""
        return {
            "max_error": self.max_error,
            "input_error": self.input_error,
            "round_trip_error": self.round_trip_error,
            "constraint_error": self.constraint_error,
            "min_singular_value": self.min_singular_value,
            "min_singular_at": list(self.min_singular_at),
            "singular_points": [list(p) for p in self.singular_points],
            "samples": self.samples,
            "tolerance": self.tolerance,
            "ok": self.ok,
            "message": self.message,
        }


def _box(box, n: int) -> np.ndarray:
    b = np.asarray(box, dtype=float)
    if b.ndim == 0:
        b = np.array([[-abs(float(b)), abs(float(b))]] * n)
    elif b.shape == (2,):
        b = np.tile(b, (n, 1))
    if b.shape != (n, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 1] < b[:, 0]):
        raise ShapeError(
            f"box must be a half-width, a (lo, hi) pair or an ({n}, 2) array of finite [lo, hi] rows, got {np.asarray(box).tolist()}"
        )
    return b


def check_chained_form(
    transform: ChainedTransform,
    model=None,
    *,
    samples: int = 200,
    seed: int = 0,
    box=1.0,
    step: float = 1e-6,
    tolerance: float = 1e-6,
    singular_tol: float = 1e-8,
) -> ChainedFormCheck:
    """Confirm at random states that ``transform`` turns the kinematics into chained form.

    Parameters
    ----------
    transform : ChainedTransform
        The transform to check.
    model : MechanicalModel, optional
        If given, also check J(q) R2(q) = 0 (R2 spans admissible velocities).
    samples : int
        Number of random configurations.
    seed : int
        Seed of the random states (reproducible).
    box : float, (lo, hi) or array (n, 2)
        Where q is sampled: a half-width (default ±1 in every coordinate),
        one interval for all coordinates, or one row per coordinate; keep it
        inside the transform's domain (e.g. |θ| < π/2 for the car).
    step : float
        Central-difference step along q̇, s.
    tolerance : float
        Bound on every error for ``ok``.
    singular_tol : float
        Relative singular-value threshold of R2.

    Returns
    -------
    ChainedFormCheck
    """
    if not isinstance(transform, ChainedTransform):
        raise InputError(f"transform must be a nonholo ChainedTransform, got {type(transform).__name__}")
    n = transform.n
    if model is not None and model.n_coords != n:
        raise ShapeError(f"transform is for n={n} coordinates but the model has n={model.n_coords}")
    if int(samples) != samples or samples < 1:
        raise InputError(f"samples={samples!r} must be a positive integer")
    b = _box(box, n)
    rng = np.random.default_rng(seed)
    Q = b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((int(samples), n))
    U = rng.normal(size=(int(samples), 2))
    max_err = inp_err = rt_err = 0.0
    c_err = 0.0 if model is not None else None
    smin, smin_at = np.inf, ()
    singular = []
    for q, u in zip(Q, U):
        sample = _regular_sample(transform, q, singular_tol)
        if sample is None:
            singular.append(tuple(map(float, q)))
            continue
        R2, x, sigma = sample
        if sigma < smin:
            smin, smin_at = sigma, tuple(map(float, q))
        errors = _sample_errors(transform, model, q, u, R2, x, step)
        max_err, inp_err, rt_err = max(max_err, errors[0]), max(inp_err, errors[1]), max(rt_err, errors[2])
        if model is not None:
            c_err = max(c_err, errors[3])
    failed = _failures(max_err, inp_err, rt_err, c_err, tolerance, singular, int(samples))
    if len(singular) == int(samples):
        smin = 0.0
    ok = not failed
    msg = (
        f"chained form confirmed at {int(samples)} random states (max error {max_err:.2g}, min σ(R2) {smin:.3g})"
        if ok
        else "not a valid chained form: " + "; ".join(failed)
    )
    return ChainedFormCheck(
        max_error=max_err,
        input_error=inp_err,
        round_trip_error=rt_err,
        constraint_error=c_err,
        min_singular_value=float(smin),
        min_singular_at=smin_at,
        singular_points=tuple(singular),
        samples=int(samples),
        tolerance=float(tolerance),
        ok=ok,
        message=msg,
    )


def _regular_sample(transform: ChainedTransform, q: np.ndarray, singular_tol: float):
    """(R2, x, smallest singular value of R2) at q, or None where R2 is singular or something is not finite."""
    try:
        with np.errstate(all="ignore"):
            R2 = transform.velocity_matrix(q)
            x = transform.to_chained(q)
            s = np.linalg.svd(R2, compute_uv=False) if np.all(np.isfinite(R2)) else np.array([np.nan])
    except (ValueError, ZeroDivisionError, OverflowError, np.linalg.LinAlgError):
        return None
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(x))) or s[-1] <= singular_tol * max(1.0, s[0]):
        return None
    return R2, x, float(s[-1])


def _sample_errors(transform: ChainedTransform, model, q, u, R2, x, step: float) -> tuple[float, float, float, float | None]:
    """(chained-field error (relative), input-map error, round-trip error, |J R2| or None) at one sample."""
    dq = R2 @ u
    xdot = (transform.to_chained(q + step * dq) - transform.to_chained(q - step * dq)) / (2 * step)
    g = transform.chained_vector_fields(x) @ u
    field = float(np.abs(xdot - g).max() / (1.0 + np.abs(g).max()))
    inp = float(np.abs(transform.chained_input(q, dq) - u).max())
    try:
        rt = float(np.abs(transform.from_chained(x) - q).max())
    except (InputError, ValueError, ZeroDivisionError, OverflowError):
        rt = np.inf
    rt = rt if np.isfinite(rt) else np.inf
    constraint = None if model is None else float(np.abs(model.constraint_matrix(q) @ R2).max())
    return field, inp, rt, constraint


def _failures(max_err, inp_err, rt_err, c_err, tolerance: float, singular: list, samples: int) -> list[str]:
    """What the check found wrong, one phrase per property (empty: the chained form is confirmed)."""
    failed = []
    if max_err >= tolerance:
        failed.append(f"ẋ differs from the chained vector fields by {max_err:.3g} (relative)")
    if inp_err >= tolerance:
        failed.append(f"chained_input does not invert R2 (error {inp_err:.3g})")
    if rt_err >= tolerance:
        failed.append(f"Ψ⁻¹(Ψ(q)) differs from q by {rt_err:.3g}")
    if c_err is not None and c_err >= tolerance:
        failed.append(f"J R2 ≠ 0 (max {c_err:.3g}): R2 is not an admissible velocity of the model")
    if singular:
        failed.append(
            f"R2 is singular or not finite at {len(singular)} of {samples} samples (first at q = {np.round(singular[0], 4).tolist()})"
        )
    return failed
