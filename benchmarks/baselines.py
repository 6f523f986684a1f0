"""Hand-written versions of the paper case's closed loop, to measure nonholo against.

Each computes the same closed loop as ``nonholo.simulate(nonholo.paper_case())``
(the two-wheel robot of Jin & Fu, Section IV: circle reference, kinematic
law (15)–(16), backstepping (27) with K_e damping, adaptive law (28) with Γ,
the constrained plant with λ solved jointly with q̈), written the way a
competent user would write it:

* :func:`naive_rhs` — numpy matrices, ``np.linalg.solve`` for every small
  system and an ``np.block`` KKT solve (the benchmark's original baseline);
* :func:`careful_rhs` — Python floats and closed-form 2×2 solves, no
  temporary arrays but the returned derivative;
* :func:`njit_rhs` — the careful right-hand side compiled by numba, for
  ``solve_ivp``;
* :func:`handwritten_dopri5` — a straight ``@njit`` loop: scipy's RK45
  (Dormand–Prince 5(4), the same initial step, error norm and step-size
  control) around the numba right-hand side; final state only.

The closed forms, for the robot whose forward axis is ``(−sin θ, cos θ)``:
with ``x3 = x cos θ + y sin θ`` and ``w = −sin θ v0 + cos θ v1``,
``R2ᵀv = (x3 w + v2, w)`` and ``(R2ᵀR2)⁻¹ = [[1, −x3], [−x3, 1 + x3²]]``
(det 1), so ``(R2ᵀR2)⁻¹R2ᵀv = (v2, w − x3 v2)``; ``R2ᵀB = [[x3 + L, x3 − L],
[1, 1]]/r`` with inverse ``r/(2L)·[[1, L − x3], [−1, x3 + L]]``; and, since
``J D⁻¹ B = 0`` and ``J D⁻¹ Jᵀ = 1/m``, ``λ = −m θ̇ (−ẋ sin θ + ẏ cos θ)``.
``tests/test_benchmark_baselines.py`` checks that each computes nonholo's
final state.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "paper_constants",
    "naive_rhs",
    "careful_rhs",
    "njit_rhs",
    "solve_with",
    "handwritten_dopri5",
    "handwritten_inputs",
    "handwritten_loop",
    "initial_state",
]


def paper_constants(case) -> np.ndarray:
    """The numbers of the paper case as one float array (what the right-hand sides read), shape (17,)."""
    prm = case.plant.params
    g = case.controller.gains
    ref = case.reference
    Ke = np.asarray(g.damping, dtype=float)
    Gi = np.linalg.inv(np.asarray(g.adaptation, dtype=float))
    if np.count_nonzero(Ke - np.diag(np.diag(Ke))) or np.count_nonzero(Gi - np.diag(np.diag(Gi))):
        raise ValueError("the hand-written baselines assume diagonal K_e and Γ (the paper's)")
    K = np.asarray(g.K, dtype=float).ravel()
    return np.array(
        [prm.m, prm.I0, prm.r, prm.L, g.k1, K[0], K[1], *np.asarray(g.P, dtype=float).ravel()[[0, 1, 3]], *np.diag(Ke), *np.diag(Gi)]
        + [ref.radius, ref.angular_rate, ref.phase, *ref.center],
        dtype=float,
    )


def initial_state(case) -> np.ndarray:
    """``z0 = (q, q̇, β̂)`` of the case, shape (8,)."""
    return np.concatenate([case.initial.q, case.initial.dq, case.controller.initial_estimates]).astype(float)


# ------------------------------------------------------------------ naive (numpy matrices)
def naive_rhs(case):
    """The closed loop as a user writes it with numpy matrices (5 ``np.linalg.solve`` and a KKT ``np.block``)."""
    prm = case.plant.params
    m, I0, rw, L = prm.m, prm.I0, prm.r, prm.L
    g = case.controller.gains
    k1, K, P, Ke = g.k1, np.array(g.K[0]), np.array(g.P), np.array(g.damping)
    Gamma_inv = np.linalg.inv(g.adaptation)
    ref = case.reference
    rho, om, ph = ref.radius, ref.angular_rate, ref.phase
    cx, cy = ref.center

    def chained(q):
        s, c = np.sin(q[2]), np.cos(q[2])
        return np.array([q[2], -q[0] * s + q[1] * c, q[0] * c + q[1] * s])

    def R2_of(q):
        s, c = np.sin(q[2]), np.cos(q[2])
        x3 = q[0] * c + q[1] * s
        return np.array([[-x3 * s, -s], [x3 * c, c], [1.0, 0.0]])

    def dR2_of(q, dq):
        s, c = np.sin(q[2]), np.cos(q[2])
        w = dq[2]
        x3 = q[0] * c + q[1] * s
        dx3 = dq[0] * c + dq[1] * s + w * (-q[0] * s + q[1] * c)
        return np.array([[-dx3 * s - x3 * c * w, -c * w], [dx3 * c - x3 * s * w, -s * w], [0.0, 0.0]])

    def rhs(t, z):
        q, dq, beta = z[:3], z[3:6], z[6:]
        a = om * t + ph
        qd = np.array([cx + rho * np.cos(a), cy + rho * np.sin(a), a])
        dqd = np.array([-rho * om * np.sin(a), rho * om * np.cos(a), om])
        ddqd = np.array([-rho * om**2 * np.cos(a), -rho * om**2 * np.sin(a), 0.0])
        R2d = R2_of(qd)
        xd = chained(qd)
        ud = np.linalg.solve(R2d.T @ R2d, R2d.T @ dqd)
        dud = np.linalg.solve(R2d.T @ R2d, R2d.T @ (ddqd - dR2_of(qd, dqd) @ ud))
        R2 = R2_of(q)
        dR2 = dR2_of(q, dq)
        x = chained(q)
        u = np.linalg.solve(R2.T @ R2, R2.T @ dq)
        y = x - xd
        Y = y[1:]
        u_star = np.array([ud[0] - k1 * y[0], ud[1] + K @ Y])
        dY = np.array([u[1] - ud[1], u[0] * x[1] - ud[0] * xd[1]])
        du_star = np.array([dud[0] - k1 * (u[0] - ud[0]), dud[1] + K @ dY])
        xi = u - u_star
        PY = P @ Y
        Nv = np.array([y[0] + PY[1] * x[1], PY[0]])
        ddq_ref = R2 @ du_star + dR2 @ u_star
        Yreg = np.array([[ddq_ref[0], 0.0], [ddq_ref[1], 0.0], [0.0, ddq_ref[2]]])
        Phi = R2.T @ Yreg
        Kd = R2.T @ Ke @ R2
        s, c = np.sin(q[2]), np.cos(q[2])
        B = np.array([[-s / rw, -s / rw], [c / rw, c / rw], [L / rw, -L / rw]])
        tau = np.linalg.solve(R2.T @ B, Phi @ beta - Nv - Kd @ xi)
        D = np.diag([m, m, I0])
        J = np.array([[c, s, 0.0]])
        kkt = np.block([[D, -J.T], [J, np.zeros((1, 1))]])
        drift = dq[2] * (-dq[0] * s + dq[1] * c)
        sol = np.linalg.solve(kkt, np.concatenate([B @ tau, [-drift]]))
        rate = -Gamma_inv @ (Phi.T @ xi)
        return np.concatenate([dq, sol[:3], rate])

    return rhs


# ------------------------------------------------------------------ careful (floats, closed forms)
def _closed_loop(t, z, c, out):
    """``ż`` of the paper case into ``out`` (8,), from ``z`` (8,) and the constants ``c`` of :func:`paper_constants`."""
    m, I0, rw, L, k1, K0, K1, P00, P01, P11, e0, e1, e2, g0, g1, rho, om = (
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13], c[14], c[15], c[16]
    )  # fmt: skip
    ph, cx, cy = c[17], c[18], c[19]
    qx, qy, th, vx, vy, w, b0, b1 = z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7]
    # reference: q_d on the circle, u_d = (θ̇_d, forward speed), u̇_d = (0, 0) for a uniform circle in general form
    a = om * t + ph
    sa, ca = math.sin(a), math.cos(a)
    xd, yd = cx + rho * ca, cy + rho * sa
    dxd, dyd = -rho * om * sa, rho * om * ca
    ddxd, ddyd = -rho * om * om * ca, -rho * om * om * sa
    x3d = xd * ca + yd * sa
    x2d = -xd * sa + yd * ca
    ud0 = om
    ud1 = (-sa * dxd + ca * dyd) - x3d * om
    dx3d = dxd * ca + dyd * sa + om * x2d
    # u̇_d = G⁻¹R2ᵀ(q̈_d − Ṙ2 u_d); Ṙ2 u_d = (−(ẋ3 s + x3 c ω) ud0 − c ω ud1, (ẋ3 c − x3 s ω) ud0 − s ω ud1, 0)
    r0 = ddxd - (-(dx3d * sa) - x3d * ca * om) * ud0 + ca * om * ud1
    r1 = ddyd - (dx3d * ca - x3d * sa * om) * ud0 + sa * om * ud1
    wr = -sa * r0 + ca * r1
    dud0 = 0.0
    dud1 = wr - x3d * dud0
    # measured chained state and input
    s, co = math.sin(th), math.cos(th)
    x2 = -qx * s + qy * co
    x3 = qx * co + qy * s
    fwd = -s * vx + co * vy
    u0 = w
    u1 = fwd - x3 * w
    y0, Y0, Y1 = th - a, x2 - x2d, x3 - x3d
    us0 = ud0 - k1 * y0
    us1 = ud1 + K0 * Y0 + K1 * Y1
    dY0 = u1 - ud1
    dY1 = u0 * x2 - ud0 * x2d
    dus0 = dud0 - k1 * (u0 - ud0)
    dus1 = dud1 + K0 * dY0 + K1 * dY1
    xi0, xi1 = u0 - us0, u1 - us1
    PY0, PY1 = P00 * Y0 + P01 * Y1, P01 * Y0 + P11 * Y1
    N0, N1 = y0 + PY1 * x2, PY0
    # q̈_r = R2 u̇* + Ṙ2 u*
    dx3 = vx * co + vy * s + w * x2
    a0 = -x3 * s * dus0 - s * dus1 + (-dx3 * s - x3 * co * w) * us0 - co * w * us1
    a1 = x3 * co * dus0 + co * dus1 + (dx3 * co - x3 * s * w) * us0 - s * w * us1
    a2 = dus0
    f = -s * a0 + co * a1  # Φ = [[x3 f, a2], [f, 0]]
    Pb0 = x3 * f * b0 + a2 * b1
    Pb1 = f * b0
    # K_d ξ with K_d = R2ᵀ diag(e) R2
    ss, cc = s * s, co * co
    Kd00 = x3 * x3 * (e0 * ss + e1 * cc) + e2
    Kd01 = x3 * (e0 * ss + e1 * cc)
    Kd11 = e0 * ss + e1 * cc
    rhs0 = Pb0 - N0 - (Kd00 * xi0 + Kd01 * xi1)
    rhs1 = Pb1 - N1 - (Kd01 * xi0 + Kd11 * xi1)
    k = rw / (2.0 * L)
    tau0 = k * (rhs0 + (L - x3) * rhs1)
    tau1 = k * (-rhs0 + (x3 + L) * rhs1)
    # constrained plant: J D⁻¹ B = 0, so λ = −m θ̇ (−ẋ s + ẏ c) and q̈ = D⁻¹(Bτ + Jᵀλ)
    lam = -m * w * fwd
    tsum, tdif = (tau0 + tau1) / rw, (tau0 - tau1) * L / rw
    out[0] = vx
    out[1] = vy
    out[2] = w
    out[3] = (-s * tsum + co * lam) / m
    out[4] = (co * tsum + s * lam) / m
    out[5] = tdif / I0
    # β̂̇ = −Γ⁻¹ Φᵀ ξ
    out[6] = -g0 * (x3 * f * xi0 + f * xi1)
    out[7] = -g1 * (a2 * xi0)
    return out


def careful_rhs(case):
    """The closed loop on Python floats with closed-form solves (for ``solve_ivp``)."""
    c = paper_constants(case).tolist()

    def rhs(t, z):
        return _closed_loop(t, z.tolist(), c, np.empty(8))

    return rhs


_closed_loop_njit = numba.njit(cache=False, fastmath=False)(_closed_loop)


def njit_rhs(case):
    """The careful right-hand side compiled by numba, called by ``solve_ivp``."""
    c = paper_constants(case)

    def rhs(t, z):
        return _closed_loop_njit(t, z, c, np.empty(8))

    return rhs


def solve_with(rhs, z0: np.ndarray, t_final: float, rtol: float, atol: float, t_eval=None):
    """``solve_ivp(rhs, (0, t_final), z0, method="RK45")``."""
    return solve_ivp(rhs, (0.0, t_final), z0, method="RK45", rtol=rtol, atol=atol, t_eval=t_eval)


# ------------------------------------------------------------------ a straight numba DOPRI5 loop
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array(
    [
        [0, 0, 0, 0, 0],
        [1 / 5, 0, 0, 0, 0],
        [3 / 40, 9 / 40, 0, 0, 0],
        [44 / 45, -56 / 15, 32 / 9, 0, 0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])


@numba.njit(cache=False)
def _rms(v, scale):
    acc = 0.0
    for i in range(v.size):
        r = v[i] / scale[i]
        acc += r * r
    return math.sqrt(acc / v.size)


@numba.njit(cache=False)
def _dopri5(z0, c, t_final, rtol, atol, CC, AA, BB, EE):
    """scipy's RK45 (initial step, RMS error norm, safety 0.9, factors in [0.2, 10]) on ``_closed_loop``."""
    n = z0.size
    y = z0.copy()
    Ks = np.empty((7, n))
    f = _closed_loop_njit(0.0, y, c, np.empty(n))
    nfev = 1
    scale = atol + np.abs(y) * rtol
    d0, d1 = _rms(y, scale), _rms(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_final)
    f1 = _closed_loop_njit(h0, y + h0 * f, c, np.empty(n))
    nfev += 1
    d2 = _rms(f1 - f, scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if (d1 <= 1e-15 and d2 <= 1e-15) else (0.01 / max(d1, d2)) ** 0.2
    h_abs = min(100 * h0, h1, t_final)
    t = 0.0
    ynew = np.empty(n)
    tmp = np.empty(n)
    while t < t_final:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        rejected = False
        while True:
            t_new = t + h_abs
            if t_new > t_final:
                t_new = t_final
            h = t_new - t
            h_abs = abs(h)
            Ks[0] = f
            for s in range(1, 6):
                for i in range(n):
                    acc = 0.0
                    for j in range(s):
                        acc += AA[s, j] * Ks[j, i]
                    tmp[i] = y[i] + h * acc
                _closed_loop_njit(t + CC[s] * h, tmp, c, Ks[s])
            for i in range(n):
                acc = 0.0
                for j in range(6):
                    acc += BB[j] * Ks[j, i]
                ynew[i] = y[i] + h * acc
            _closed_loop_njit(t + h, ynew, c, Ks[6])
            nfev += 6
            err = 0.0
            for i in range(n):
                acc = 0.0
                for j in range(7):
                    acc += EE[j] * Ks[j, i]
                sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
                r = acc * h / sc
                err += r * r
            err = math.sqrt(err / n)
            if err < 1.0:
                factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err**-0.2)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(0.2, 0.9 * err**-0.2)
            rejected = True
        t = t_new
        y[:] = ynew
        f = Ks[6].copy()
    return y, nfev


def handwritten_inputs(case) -> tuple[np.ndarray, np.ndarray]:
    """(z0, constants) of :func:`handwritten_loop`, read from the case (about 35 µs of Python: done once, before timing,
    as ``compile_case`` packs nonholo's parameter row once)."""
    return initial_state(case), paper_constants(case)


def handwritten_loop(z0: np.ndarray, c: np.ndarray, t_final: float, rtol: float, atol: float) -> tuple[np.ndarray, int]:
    """The straight numba loop from prepared inputs: final state (8,) and number of right-hand-side evaluations."""
    return _dopri5(z0, c, float(t_final), float(rtol), float(atol), _C, _A, _B, _E)


def handwritten_dopri5(case, t_final: float, rtol: float, atol: float) -> tuple[np.ndarray, int]:
    """Final state (8,) and number of right-hand-side evaluations of the straight numba loop."""
    return handwritten_loop(*handwritten_inputs(case), t_final, rtol, atol)
