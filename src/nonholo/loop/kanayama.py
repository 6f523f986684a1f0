"""The baseline controllers' kinematic part: Kanayama's tracking law and its backstepping to torques, as loop kernels.

For a robot with unicycle kinematics q = (x, y, θ), q̇ = S(q) w with
S = [[cos ψ, 0], [sin ψ, 0], [0, 1]], w = (v, ω) and the heading of travel
ψ = θ + φ0 (φ0 = π/2 for the paper's robot, whose constraint
ẋ cos θ + ẏ sin θ = 0 makes it travel along (−sin θ, cos θ)).  Kanayama, Kimura,
Miyazaki and Noguchi (1990), "A stable tracking control method for an
autonomous mobile robot", eq. (6), command

    e = Rot(θ)ᵀ (q_d − q) = (e_x, e_y, e_θ),
    v_c = v_r cos e_θ + K_x e_x,   ω_c = ω_r + v_r (K_y e_y + K_θ sin e_θ),

with the reference speeds v_r = ẋ_d cos θ_d + ẏ_d sin θ_d, ω_r = θ̇_d.  The
torque level premultiplies the dynamics by Sᵀ (λ drops out since J S = 0):
D_s ẇ + C_s w + G_s = Sᵀ B τ, Φ_s β = D_s ẇ_c + C_s w_c + G_s with
Φ_s = Sᵀ Y(q, q̇, S w_c, S ẇ_c + Ṡ w_c), and with ξ = w − w_c

    Sᵀ B τ = Φ_s β̂ − K_4 ξ + c · (e_x, sin e_θ / K_y),   dβ̂/dt = −Γ⁻¹ Φ_sᵀ ξ.

c = 0 is Kanayama's law made torque-level by computed torque; c = 1 adds the
backstepping term of Fierro and Lewis (1997), which cancels the cross terms
of V = V_1 + ½ ξᵀ D_s ξ (+ ½ β̃ᵀΓβ̃) with Kanayama's
V_1 = ½(e_x² + e_y²) + (1 − cos e_θ)/K_y; with Γ⁻¹ ≠ 0 the same law is the
adaptive backstepping of Fukao, Nakagawa and Adachi (2000).  The kernels fill
the same slots as the paper's :func:`nonholo.loop.law.control_terms`
(u ↔ w, u* ↔ w_c, R2 ↔ S, N ↔ −c (e_x, sin e_θ/K_y), Kd ↔ K_4), so the
paper's torque and adaptation kernels finish the law.  docs/baselines.md
derives it.
"""

from __future__ import annotations

import math

from .law import regressor_product
from .stack import stack_empty

__all__ = ["unicycle_velocity_matrix", "reference_accelerations", "kanayama_command", "kanayama_terms"]


def unicycle_velocity_matrix(k, psi, dq, S, dS):
    """S with q̇ = S (v, ω) for the heading ψ = θ + φ0, and its rate Ṡ (N × 2; rows beyond (x, y, θ) are zero)."""
    c = math.cos(psi)
    s = math.sin(psi)
    for i in range(k.N):
        S[i, 0] = 0.0
        S[i, 1] = 0.0
        dS[i, 0] = 0.0
        dS[i, 1] = 0.0
    S[0, 0] = c
    S[1, 0] = s
    S[2, 1] = 1.0
    dS[0, 0] = -s * dq[2]
    dS[1, 0] = c * dq[2]


def reference_accelerations(k, rtp, qd, dqd, ud, dud, ddqd):
    """q̈_d = R2(q_d) u̇_d + Ṙ2(q_d, q̇_d) u_d (with q̇_d = R2 u_d) from the reference's chained data."""
    R2 = stack_empty((k.N, 2))
    dR2 = stack_empty((k.N, 2))
    k.rt_velocity_matrix(qd, rtp, R2)
    for i in range(k.N):
        dqd[i] = R2[i, 0] * ud[0] + R2[i, 1] * ud[1]
    k.rt_velocity_matrix_rate(qd, dqd, rtp, dR2)
    for i in range(k.N):
        ddqd[i] = R2[i, 0] * dud[0] + R2[i, 1] * dud[1] + dR2[i, 0] * ud[0] + dR2[i, 1] * ud[1]


def kanayama_command(k, cfg, q, qd, dqd, ddqd, w, wc, dwc, e):
    """Kanayama's (v_c, ω_c), its rate from the measured velocities, and the errors e = (e_x, e_y, e_θ).

    w = (v, ω) is the measured velocity; no acceleration is measured (ė is
    a function of q, q̇ and the reference).  The heading of travel is
    ψ = θ + φ0 (φ0 = BG[8]: the model's convention for θ).
    """
    kx = cfg[k.O_BG]
    ky = cfg[k.O_BG + 1]
    kt = cfg[k.O_BG + 2]
    phi0 = cfg[k.O_BG + 8]
    c = math.cos(q[2] + phi0)
    s = math.sin(q[2] + phi0)
    dx = qd[0] - q[0]
    dy = qd[1] - q[1]
    e[0] = c * dx + s * dy
    e[1] = -s * dx + c * dy
    e[2] = math.atan2(math.sin(qd[2] - q[2]), math.cos(qd[2] - q[2]))
    cd = math.cos(qd[2] + phi0)
    sd = math.sin(qd[2] + phi0)
    vr = dqd[0] * cd + dqd[1] * sd
    wr = dqd[2]
    dvr = ddqd[0] * cd + ddqd[1] * sd + dqd[2] * (-dqd[0] * sd + dqd[1] * cd)
    dwr = ddqd[2]
    # ė of the body-frame errors along the measured motion
    dex = w[1] * e[1] - w[0] + vr * math.cos(e[2])
    dey = -w[1] * e[0] + vr * math.sin(e[2])
    det = wr - w[1]
    wc[0] = vr * math.cos(e[2]) + kx * e[0]
    wc[1] = wr + vr * (ky * e[1] + kt * math.sin(e[2]))
    dwc[0] = dvr * math.cos(e[2]) - vr * math.sin(e[2]) * det + kx * dex
    dwc[1] = dwr + dvr * (ky * e[1] + kt * math.sin(e[2])) + vr * (ky * dey + kt * math.cos(e[2]) * det)


def kanayama_terms(k, q, dq, cfg, cp, qd, dqd, ddqd, u, us, dus, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The state-dependent terms of the baseline laws in the slots of the paper's law (see the module docstring)."""
    psi = q[2] + cfg[k.O_BG + 8]
    unicycle_velocity_matrix(k, psi, dq, R2, dR2)
    u[0] = math.cos(psi) * dq[0] + math.sin(psi) * dq[1]
    u[1] = dq[2]
    e = stack_empty((3,))
    kanayama_command(k, cfg, q, qd, dqd, ddqd, u, us, dus, e)
    xi[0] = u[0] - us[0]
    xi[1] = u[1] - us[1]
    cross = cfg[k.O_BG + 3]
    Nv[0] = -cross * e[0]
    Nv[1] = -cross * math.sin(e[2]) / cfg[k.O_BG + 1]
    regressor_product(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0)
    Kd[0, 0] = cfg[k.O_BG + 4]
    Kd[0, 1] = cfg[k.O_BG + 5]
    Kd[1, 0] = cfg[k.O_BG + 6]
    Kd[1, 1] = cfg[k.O_BG + 7]
