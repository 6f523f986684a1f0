"""Cascaded adaptive backstepping controller (Sections III-B and III-C, corrected).

Kinematic (virtual) controllers, eqs. (15)–(16):

    u1* = u1d − k1 y1,        u2* = u2d + K Y,        Y = (y2, …, yn).

Reduced dynamics (eq. 10 premultiplied by R2ᵀ, so λ drops out since R2ᵀJᵀ = 0):

    D3 u̇ + C3 u + G3 = R2ᵀ B τ,   D3 = R2ᵀ D R2,  C3 = R2ᵀ (D Ṙ2 + C R2),  G3 = R2ᵀ G.

With ξ = u − u* (eq. 21) and the regressor built from the virtual control,
``Φ β = D3 u̇* + C3 u* + G3`` (no acceleration is measured), the control and
adaptive law (eq. 27 corrected, see docs/derivation.md) are

    R2ᵀ B τ = Φ β̂ − N − Kd ξ,      dβ̂/dt = −Γ⁻¹ Φᵀ ξ,      Kd = R2ᵀ K_e R2,

with N = (y1 + Yᵀ P g(x), Yᵀ P B) and g(x) = (0, x2, …, x_{n−1}) the
interconnection of (12).  For an input that acts along Jᵀ the generalised
force additionally carries −Jᵀ λ_c, λ_c = λ_d − K_λ (λ − λ_d) (eq. 27).

Nothing here is specific to a robot: the model, the chained transform and the
reference supply every quantity.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import ForceNotControllableWarning, InputError, ShapeError, check_finite, check_shape
from ..models.base import MechanicalModel
from ..reference.base import Reference
from ..transforms.base import ChainedTransform, solve_normal2

__all__ = ["ControllerGains", "ControlEvaluation", "CascadedAdaptiveController", "RealTimeController"]


def _as_square(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1 and arr.shape == (size,):
        arr = np.diag(arr)
    return check_finite(name, check_shape(name, arr, (size, size)))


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
    def build(cls, *, k1, K, P, damping, adaptation, force_gain, n: int, p: int, m: int, interconnection: bool = True) -> "ControllerGains":
        """Validate and normalise gains; scalars and diagonals are expanded.

        Raises
        ------
        InputError, ShapeError
            On a non-positive k1, wrong shapes, a P or Γ that is not symmetric
            positive definite, a non-positive-semidefinite K_e, or K_λ with
            I + K_λ not positive definite (e.g. K_λ ≤ −1).
        """
        k1 = float(k1)
        if not np.isfinite(k1) or k1 <= 0:
            raise InputError(f"k1={k1!r} must be a positive finite number (eq. 15)")
        K = np.asarray(K, dtype=float)
        if K.ndim == 1:
            K = K.reshape(1, -1)
        K = check_finite("K", check_shape("K", K, (1, n - 1)))
        P = _as_square("P", P, n - 1)
        damping = _as_square("damping (K_e)", damping, n)
        adaptation = _as_square("adaptation (Γ)", adaptation, p)
        force_gain = _as_square("force_gain (K_λ)", force_gain, m)
        for label, M in (("P", P), ("adaptation (Γ)", adaptation)):
            if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12):
                raise InputError(f"{label} must be symmetric")
            if np.linalg.eigvalsh(M).min() <= 0:
                raise InputError(f"{label} must be positive definite; smallest eigenvalue {np.linalg.eigvalsh(M).min():.3g}")
        if np.linalg.eigvalsh(0.5 * (damping + damping.T)).min() < 0:
            raise InputError("damping (K_e) must be positive semidefinite")
        I_K = np.eye(m) + force_gain
        if np.linalg.eigvalsh(0.5 * (I_K + I_K.T)).min() <= 0:
            raise InputError(
                f"force_gain K_λ={force_gain.tolist()} makes I + K_λ not positive definite; the force error "
                "(I + K_λ)⁻¹ λ_nat would not exist or grow; use K_λ > −1 (e.g. K_λ ≥ 0)"
            )
        for a in (K, P, damping, adaptation, force_gain):
            a.setflags(write=False)
        return cls(k1=k1, K=K, P=P, damping=damping, adaptation=adaptation, force_gain=force_gain, interconnection=bool(interconnection))


@dataclass(frozen=True)
class ControlEvaluation:
    """Everything the control law computes at one instant.

    Attributes
    ----------
    tau : ndarray, shape (r,)
        Input τ (N·m, or N for a force input).
    beta_hat_rate : ndarray, shape (p,)
        dβ̂/dt = −Γ⁻¹ Φᵀ ξ.
    y : ndarray, shape (n,)
        Chained tracking error x − x_d.
    xi : ndarray, shape (2,)
        ξ = u − u* (eq. 21).
    u, u_star, du_star : ndarray, shape (2,)
        Chained input, virtual control and its derivative.
    lambda_desired, lambda_command : ndarray, shape (m,)
        λ_d and λ_c (λ_c = 0 when the force loop is inactive).
    """

    tau: np.ndarray
    beta_hat_rate: np.ndarray
    y: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    u_star: np.ndarray
    du_star: np.ndarray
    lambda_desired: np.ndarray
    lambda_command: np.ndarray


@dataclass(frozen=True)
class _Terms:
    """Measured-state terms that do not depend on β̂ or λ."""

    Phi: np.ndarray
    xi: np.ndarray
    N: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    Kd: np.ndarray
    R2: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_star: np.ndarray
    du_star: np.ndarray
    q: np.ndarray


class CascadedAdaptiveController:
    """The paper's controller (15), (16), (27) for any model of the class.

    Parameters
    ----------
    model : MechanicalModel
        The controller's model: its structure (B, J, regressor) is used, its
        unknown parameter values are never read.
    transform : ChainedTransform
        Chained form of the kinematics.
    reference : Reference
        Desired trajectory (supplies x_d, u_d, u̇_d).
    gains : ControllerGains
        Gains (see :class:`ControllerGains`).
    initial_estimates : array_like, shape (p,)
        β̂(0).
    force_reference : float, array_like (m,) or callable t -> (m,), optional
        λ_d(t); 0 by default.
    force_feedforward : bool
        Subtract the estimated natural constraint force in λ_c (full actuation only).
    """

    def __init__(
        self,
        model: MechanicalModel,
        transform: ChainedTransform,
        reference: Reference,
        gains: ControllerGains,
        initial_estimates,
        *,
        force_reference=0.0,
        force_feedforward: bool = False,
    ) -> None:
        if transform.n != model.n:
            raise ShapeError(f"transform is for n={transform.n} coordinates but the model has n={model.n}")
        self.model, self.transform, self.reference, self.gains = model, transform, reference, gains
        beta0 = check_finite("initial_estimates", check_shape("initial_estimates", initial_estimates, (model.p,)))
        beta0 = beta0.copy()
        beta0.setflags(write=False)
        self.initial_estimates = beta0
        self._Gamma_inv = np.linalg.inv(gains.adaptation)
        if callable(force_reference):
            self._lambda_d = force_reference
        else:
            lam_d = check_finite("force_reference", np.broadcast_to(np.asarray(force_reference, dtype=float), (model.m,))).copy()
            self._lambda_d = lambda t, _v=lam_d: _v
        self.force_feedforward = bool(force_feedforward)
        self._n = model.n
        self.force_controllable = model.force_controllable(transform.from_chained(reference.sample(0.0).x))
        if not self.force_controllable:
            warnings.warn(
                f"{model.name}: with r = {model.r} inputs for n = {model.n} coordinates (rank B < n) the inputs cannot "
                "act along Jᵀ independently of the motion, so the constraint force λ is set by the motion and λ_d "
                "cannot be tracked; the force loop is inactive and λ is reported as the motion imposes it",
                ForceNotControllableWarning,
                stacklevel=2,
            )

    # ---------------------------------------------------------------- helpers
    def lambda_desired(self, t: float) -> np.ndarray:
        """λ_d(t), shape (m,)."""
        return np.asarray(self._lambda_d(t), dtype=float).reshape(self.model.m)

    def _terms(self, t: float, q: np.ndarray, dq: np.ndarray) -> _Terms:
        g = self.gains
        tr = self.transform
        n = self._n
        xd, ud, dud = self.reference.chained(t)
        x = tr.to_chained(q)
        u = tr.chained_input(q, dq)
        R2 = tr.velocity_matrix(q)
        dR2 = tr.velocity_matrix_rate(q, dq)
        y = x - xd
        Y = y[1:]
        K = g.K[0]
        # virtual controls (15), (16)
        u_star = np.array([ud[0] - g.k1 * y[0], ud[1] + K @ Y])
        # error rates from measured velocities, eq. (11)
        dY = np.empty(n - 1)
        dY[0] = u[1] - ud[1]
        dY[1:] = u[0] * x[1 : n - 1] - ud[0] * xd[1 : n - 1]
        du_star = np.array([dud[0] - g.k1 * (u[0] - ud[0]), dud[1] + K @ dY])
        xi = u - u_star
        PY = g.P @ Y
        n1 = y[0]
        if g.interconnection:
            n1 += PY[1:] @ x[1 : n - 1]  # Yᵀ P g(x), g = (0, x2, …, x_{n−1})
        N = np.array([n1, PY[0]])  # (y1 + Yᵀ P g, Yᵀ P B), B = e1
        # regressor Φ = R2ᵀ Y(q, q̇, R2 u*, R2 u̇* + Ṙ2 u*):  Φβ = D3 u̇* + C3 u* + G3
        dq_ref = R2 @ u_star
        ddq_ref = R2 @ du_star + dR2 @ u_star
        Phi = R2.T @ self.model.regressor(q, dq, dq_ref, ddq_ref)
        Kd = R2.T @ g.damping @ R2
        return _Terms(Phi=Phi, xi=xi, N=N, x=x, xd=xd, Kd=Kd, R2=R2, y=y, u=u, u_star=u_star, du_star=du_star, q=q)

    def _generalised_force_split(self, terms: _Terms, beta_hat: np.ndarray):
        """τ_m (λ_c = 0) and the matrix M with τ = τ_m + M λ_c."""
        model = self.model
        q = terms.q
        w = terms.Phi @ beta_hat - terms.N - terms.Kd @ terms.xi
        B = model.input_matrix(q)
        R2 = terms.R2
        A = R2.T @ B
        if not self.force_controllable:
            if A.shape == (2, 2):  # closed form, no LAPACK call in the hot path
                det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
                if det == 0.0:
                    raise np.linalg.LinAlgError("R2ᵀ B is singular: the inputs cannot produce the chained motion here")
                tau_m = np.array([(A[1, 1] * w[0] - A[0, 1] * w[1]) / det, (A[0, 0] * w[1] - A[1, 0] * w[0]) / det])
            elif A.shape[0] == A.shape[1]:
                tau_m = np.linalg.solve(A, w)
            else:
                tau_m = np.linalg.lstsq(A, w, rcond=None)[0]
            return tau_m, None
        # Orthogonal split of the generalised force: f = R2 a − Jᵀ λ_c with R2ᵀ f = w.
        J = model.constraint_matrix(q)
        f_m = R2 @ solve_normal2(R2, w)
        B_pinv = np.linalg.pinv(B)
        return B_pinv @ f_m, -B_pinv @ J.T

    # --------------------------------------------------------------- public
    def adaptation_rate(self, terms: _Terms) -> np.ndarray:
        """dβ̂/dt = −Γ⁻¹ Φᵀ ξ (eq. 27 corrected)."""
        return -self._Gamma_inv @ (terms.Phi.T @ terms.xi)

    def force_command(self, t: float, lam: np.ndarray | None, lam_nat_hat: np.ndarray | None = None) -> np.ndarray:
        """λ_c = λ_d − K_λ (λ − λ_d) (minus the estimated natural force if feed-forward is on)."""
        lam_d = self.lambda_desired(t)
        lam_meas = lam_d if lam is None else np.asarray(lam, dtype=float).reshape(self.model.m)
        lam_c = lam_d - self.gains.force_gain @ (lam_meas - lam_d)
        if self.force_feedforward and lam_nat_hat is not None:
            lam_c = lam_c - lam_nat_hat
        return lam_c

    def estimated_natural_force(self, terms: _Terms, tau_m: np.ndarray, beta_hat: np.ndarray) -> np.ndarray:
        """λ̂ the motion torque alone would cause, from the estimated reduced model.

        Uses λ = −(J R2 ⊥) … evaluated with the regressor: the generalised force
        needed for the virtual motion is Φ_full β̂ and λ̂ = (J Jᵀ)⁻¹ J (Φ_full β̂ − B τ_m).
        """
        model = self.model
        q = terms.q
        R2 = terms.R2
        u = terms.u
        dR2 = self.transform.velocity_matrix_rate(q, R2 @ u)
        Yfull = model.regressor(q, R2 @ u, R2 @ u, R2 @ terms.du_star + dR2 @ u)
        J = model.constraint_matrix(q)
        JJ = J @ J.T
        return -np.linalg.solve(JJ, J @ (model.input_matrix(q) @ tau_m - Yfull @ beta_hat))

    def evaluate(self, t: float, q, dq, beta_hat, lam=None) -> ControlEvaluation:
        """Evaluate the control law at one instant.

        Parameters
        ----------
        t : float
            Time, s.
        q, dq : array_like, shape (n,)
            Measured configuration and velocity.
        beta_hat : array_like, shape (p,)
            Current estimates β̂.
        lam : array_like, shape (m,), optional
            Measured constraint force (N); only used by the force loop.
        """
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        beta_hat = np.asarray(beta_hat, dtype=float)
        terms = self._terms(t, q, dq)
        return self._finish(t, terms, beta_hat, lam)

    def _finish(self, t, terms, beta_hat, lam) -> ControlEvaluation:
        tau_m, M = self._generalised_force_split(terms, beta_hat)
        lam_d = self.lambda_desired(t)
        if M is None:
            lam_c = np.zeros(self.model.m)
            tau = tau_m
        else:
            lam_hat = self.estimated_natural_force(terms, tau_m, beta_hat) if self.force_feedforward else None
            lam_c = self.force_command(t, lam, lam_hat)
            tau = tau_m + M @ lam_c
        return ControlEvaluation(
            tau=tau,
            beta_hat_rate=self.adaptation_rate(terms),
            y=terms.y,
            xi=terms.xi,
            u=terms.u,
            u_star=terms.u_star,
            du_star=terms.du_star,
            lambda_desired=lam_d,
            lambda_command=lam_c,
        )

    def lyapunov(self, y: np.ndarray, xi: np.ndarray, q: np.ndarray, beta_hat: np.ndarray, plant: MechanicalModel, R2: np.ndarray | None = None) -> float:
        """V of eq. (23) with the true D3 and β̃ = β − β̂ of ``plant`` (R2 at q if known)."""
        if R2 is None:
            R2 = self.transform.velocity_matrix(q)
        D3 = R2.T @ plant.mass_matrix(q) @ R2
        Y = y[1:]
        bt = plant.parameter_vector() - beta_hat
        return float(0.5 * y[0] ** 2 + 0.5 * Y @ self.gains.P @ Y + 0.5 * xi @ D3 @ xi + 0.5 * bt @ self.gains.adaptation @ bt)

    def real_time(self) -> "RealTimeController":
        """A :class:`RealTimeController` face of this controller."""
        return RealTimeController(self)


@dataclass
class RealTimeController:
    """Discrete-time face for a real robot or another simulator.

    Call :meth:`update` at every control instant with the measured state; it
    integrates the adaptive law between calls (trapezoidal rule, exact for a
    rate that is linear in time; the rate does not depend on β̂ so the rule
    stays explicit) and returns τ to hold until the next call.

    Examples
    --------
    >>> rt = case.controller.real_time()          # doctest: +SKIP
    >>> tau = rt.update(t, q, dq)                 # doctest: +SKIP
    """

    controller: CascadedAdaptiveController
    _beta: np.ndarray = field(init=False, repr=False)
    _t_last: float | None = field(init=False, default=None, repr=False)
    _rate_last: np.ndarray | None = field(init=False, default=None, repr=False)
    last: ControlEvaluation | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self, estimates=None) -> None:
        """Forget the history; restart from β̂(0) or the given estimates."""
        c = self.controller
        beta = c.initial_estimates if estimates is None else check_shape("estimates", estimates, (c.model.p,))
        self._beta = np.array(beta, dtype=float)
        self._t_last = None
        self._rate_last = None
        self.last = None

    @property
    def estimates(self) -> np.ndarray:
        """Current β̂, shape (p,) (a copy)."""
        return self._beta.copy()

    def update(self, t: float, q, dq, lam=None) -> np.ndarray:
        """Advance to time t and return τ, shape (r,).

        Raises
        ------
        InputError
            If t does not increase, or q, q̇ are not finite.
        ShapeError
            If q or q̇ are not of shape (n,).
        """
        c = self.controller
        n = c.model.n
        q = check_finite("q", check_shape("q", q, (n,)))
        dq = check_finite("dq", check_shape("dq", dq, (n,)))
        t = float(t)
        terms = c._terms(t, q, dq)
        rate = c.adaptation_rate(terms)
        if self._t_last is not None:
            dt = t - self._t_last
            if not dt > 0:
                raise InputError(f"update times must increase: got t={t} after t={self._t_last}")
            self._beta = self._beta + 0.5 * dt * (self._rate_last + rate)
        self._t_last, self._rate_last = t, rate
        ev = c._finish(t, terms, self._beta, lam)
        self.last = ev
        return ev.tau
