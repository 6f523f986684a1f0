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
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .blocks import Block, Sizes
from .law import reference_chained, regressor_product
from .stack import stack_empty

__all__ = [
    "unicycle_velocity_matrix",
    "reference_accelerations",
    "kanayama_command",
    "kanayama_terms",
    "kanayama_control",
    "KanayamaLawBlock",
]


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


def kanayama_command(k, cfg, g0, q, qd, dqd, ddqd, w, wc, dwc, e):
    """Kanayama's (v_c, ω_c), its rate from the measured velocities, and the errors e = (e_x, e_y, e_θ).

    w = (v, ω) is the measured velocity; no acceleration is measured (ė is
    a function of q, q̇ and the reference).  The gains are ``cfg[g0:g0 + 9]`` (the block's ``gains``:
    K_x, K_y, K_θ, c, K_4 row-major, φ0); the heading of travel is ψ = θ + φ0 (the model's convention for θ).
    """
    kx = cfg[g0]
    ky = cfg[g0 + 1]
    kt = cfg[g0 + 2]
    phi0 = cfg[g0 + 8]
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


def kanayama_terms(k, q, dq, cfg, g0, cp, qd, dqd, ddqd, u, us, dus, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The state-dependent terms of the baseline laws in the slots of the paper's law (see the module docstring);
    the gains at ``cfg[g0:g0 + 9]``."""
    psi = q[2] + cfg[g0 + 8]
    unicycle_velocity_matrix(k, psi, dq, R2, dR2)
    u[0] = math.cos(psi) * dq[0] + math.sin(psi) * dq[1]
    u[1] = dq[2]
    e = stack_empty((3,))
    kanayama_command(k, cfg, g0, q, qd, dqd, ddqd, u, us, dus, e)
    xi[0] = u[0] - us[0]
    xi[1] = u[1] - us[1]
    cross = cfg[g0 + 3]
    Nv[0] = -cross * e[0]
    Nv[1] = -cross * math.sin(e[2]) / cfg[g0 + 1]
    regressor_product(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0)
    Kd[0, 0] = cfg[g0 + 4]
    Kd[0, 1] = cfg[g0 + 5]
    Kd[1, 0] = cfg[g0 + 6]
    Kd[1, 1] = cfg[g0 + 7]


def kanayama_control(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The ``control`` hook of :class:`KanayamaLawBlock`: the reference, y = x − x_d (recorded for comparison with the
    paper's law) and :func:`kanayama_terms` with the block's gains."""
    dud = stack_empty((2,))
    reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud)
    ddqd = stack_empty((k.N,))
    reference_accelerations(k, rtp, qd, dqd, ud, dud, ddqd)
    k.tr_to_chained(q, tp, x)
    for i in range(k.N):
        y[i] = x[i] - xd[i]
    kanayama_terms(k, q, dq, cfg, k.O_gains, cp, qd, dqd, ddqd, u, us, dus, xi, Nv, R2, dR2, Phi, Phi0, Kd)


@dataclass(frozen=True)
class KanayamaLawBlock(Block):
    """The Kanayama-based baselines' law (``kanayama-ct``, ``fierro-lewis``, ``fukao``; docs/baselines.md), a built-in
    controller block: one kernel at the ``control`` hook, its gains as the block's parameter ``kanayama.gains``
    (the option name ``controller.baseline_gains``).  :class:`nonholo.controllers.baselines.BaselineController` brings
    it to the loop; the paper's adaptation rate and torque split finish the law.

    Attributes
    ----------
    kx, ky, ktheta : float
        Kanayama's K_x (1/s), K_y (1/m²), K_θ (1/m).
    cross : float
        c: 0 computed torque (Kanayama), 1 the backstepping term of Fierro and Lewis (and Fukao et al.).
    velocity : tuple of tuple of float
        K_4 (2 × 2), the velocity loop's damping on ξ = w − w_c (SI: Sᵀ B τ per (v, ω)).
    heading_offset : float
        φ0, rad: the heading of travel is θ + φ0 (π/2 for the paper's robot).
    """

    kx: float
    ky: float
    ktheta: float
    cross: float
    velocity: tuple
    heading_offset: float

    name: ClassVar[str] = "kanayama"
    kernels: ClassVar[dict] = {"control": kanayama_control}
    units: ClassVar[dict] = {"kx": "1/s", "ky": "1/m²", "ktheta": "1/m", "cross": "1", "velocity": "SI", "heading_offset": "rad"}

    def parameters(self, sizes: Sizes) -> dict:
        """gains: (K_x, K_y, K_θ, c, K_4 row-major, φ0)."""
        K4 = np.asarray(self.velocity, dtype=float).ravel()
        return {"gains": np.array([self.kx, self.ky, self.ktheta, self.cross, *K4, self.heading_offset], dtype=float)}
