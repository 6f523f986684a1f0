"""Your own blocks in the loop: a torque bias at the actuator hook and Kanayama's law as a controller block.

Written only against the public API (``nonholo``, ``nonholo.blocks``); docs/blocks.md walks through it.
Run it from the repository root::

    python examples/custom_block.py

It runs the paper case with ``TorqueBias(0.05)`` (the same run as the built-in constant input disturbance of
0.05 N·m) and the paper case driven by ``MyKanayama()`` (the same run as the built-in ``kanayama-ct``
baseline), and prints their final position errors.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

import nonholo
from nonholo.blocks import Block, reference_accelerations, reference_chained, regressor_product, stack_empty
from nonholo.cases import PAPER_DEFAULTS
from nonholo.controllers.baselines import KanayamaGains, check_unicycle
from nonholo.controllers.tuning import TunableParameter


# ----------------------------------------------------------------------------- a torque bias
def torque_bias_actuate(k, t, q, dq, Bp, cfg, extra):
    """The actuator hook: the plant receives τ + bias on each input (N·m)."""
    for j in range(k.R):
        extra[j] += cfg[k.O_bias + j]


@dataclass(frozen=True)
class TorqueBias(Block):
    """A constant torque added to each input at the actuator hook, N·m (one number or one per input)."""

    bias: float | tuple = 0.0

    name: ClassVar[str] = "torque_bias"
    kernels: ClassVar[dict] = {"actuate": torque_bias_actuate}
    units: ClassVar[dict] = {"bias": "N·m"}

    def active(self, sizes):
        return bool(np.any(np.asarray(self.bias, dtype=float) != 0.0))

    def parameters(self, sizes):
        return {"bias": np.broadcast_to(np.asarray(self.bias, dtype=float), (sizes.r,))}


def bias_case(bias) -> nonholo.Case:
    """The paper case with a :class:`TorqueBias` of ``bias`` N·m on each wheel."""
    return nonholo.paper_case(blocks=[TorqueBias(bias)])


# ----------------------------------------------------------------------------- Kanayama et al. (1990) + computed torque
def my_kanayama_control(k, t, q, dq, cfg, cp, tp, rtp, rp, x, xd, qd, dqd, u, ud, us, dus, y, xi, Nv, R2, dR2, Phi, Phi0, Kd):
    """The controller hook: Kanayama's command (v_c, ω_c), backstepped to torques by computed torque.

    e = Rot(θ + φ0)ᵀ (q_d − q), v_c = v_r cos e_θ + K_x e_x, ω_c = ω_r + v_r (K_y e_y + K_θ sin e_θ), with
    q̇ = S(q) w, w = (v, ω) and ψ = θ + φ0 the heading of travel.  The loop's torque split then gives
    Sᵀ B τ = Φ β̂ + Φ0 − K_4 ξ, ξ = w − w_c (computed torque: no cross term, N = 0).
    """
    dud = stack_empty((2,))
    reference_chained(k, t, rtp, rp, qd, dqd, xd, ud, dud)
    ddqd = stack_empty((k.N,))
    reference_accelerations(k, rtp, qd, dqd, ud, dud, ddqd)
    k.tr_to_chained(q, tp, x)
    for i in range(k.N):
        y[i] = x[i] - xd[i]  # the chained error, recorded for comparison with the paper's law
    g = k.O_gains  # (K_x, K_y, K_θ, K_4 row-major, φ0)
    kx, ky, kt, phi0 = cfg[g], cfg[g + 1], cfg[g + 2], cfg[g + 7]
    c, s = math.cos(q[2] + phi0), math.sin(q[2] + phi0)
    for i in range(k.N):  # S(q) and Ṡ(q, q̇)
        R2[i, 0] = 0.0
        R2[i, 1] = 0.0
        dR2[i, 0] = 0.0
        dR2[i, 1] = 0.0
    R2[0, 0] = c
    R2[1, 0] = s
    R2[2, 1] = 1.0
    dR2[0, 0] = -s * dq[2]
    dR2[1, 0] = c * dq[2]
    u[0] = c * dq[0] + s * dq[1]  # w = (v, ω), measured
    u[1] = dq[2]
    ex = c * (qd[0] - q[0]) + s * (qd[1] - q[1])
    ey = -s * (qd[0] - q[0]) + c * (qd[1] - q[1])
    eth = math.atan2(math.sin(qd[2] - q[2]), math.cos(qd[2] - q[2]))
    cd, sd = math.cos(qd[2] + phi0), math.sin(qd[2] + phi0)
    vr = dqd[0] * cd + dqd[1] * sd
    wr = dqd[2]
    dvr = ddqd[0] * cd + ddqd[1] * sd + dqd[2] * (-dqd[0] * sd + dqd[1] * cd)
    dwr = ddqd[2]
    dex = u[1] * ey - u[0] + vr * math.cos(eth)  # ė along the measured motion (no acceleration measured)
    dey = -u[1] * ex + vr * math.sin(eth)
    det = wr - u[1]
    us[0] = vr * math.cos(eth) + kx * ex
    us[1] = wr + vr * (ky * ey + kt * math.sin(eth))
    dus[0] = dvr * math.cos(eth) - vr * math.sin(eth) * det + kx * dex
    dus[1] = dwr + dvr * (ky * ey + kt * math.sin(eth)) + vr * (ky * dey + kt * math.cos(eth) * det)
    xi[0] = u[0] - us[0]
    xi[1] = u[1] - us[1]
    Nv[0] = 0.0
    Nv[1] = 0.0
    regressor_product(k, q, dq, cp, us, dus, R2, dR2, Phi, Phi0)  # Φ β + Φ0 = Sᵀ(D (S ẇ_c + Ṡ w_c) + C S w_c + G)
    Kd[0, 0] = cfg[g + 3]
    Kd[0, 1] = cfg[g + 4]
    Kd[1, 0] = cfg[g + 5]
    Kd[1, 1] = cfg[g + 6]


@dataclass(frozen=True)
class MyKanayama(Block):
    """Kanayama et al. (1990) with computed torque, as a controller block (the built-in ``kanayama-ct``'s gains).

    ``heading_offset`` is φ0 of the robot's unicycle kinematics (θ + φ0 the direction of travel; π/2 for the
    paper's robot, whose constraint ẋ cos θ + ẏ sin θ = 0 makes it travel along (−sin θ, cos θ)).
    """

    gains: KanayamaGains = field(default_factory=KanayamaGains)
    heading_offset: float = math.pi / 2

    name: ClassVar[str] = "my_kanayama"
    kernels: ClassVar[dict] = {"control": my_kanayama_control}
    units: ClassVar[dict] = {"heading_offset": "rad"}

    def __post_init__(self):
        if isinstance(self.gains, dict):  # a scenario's [[blocks]] table: gains = { kx = 1.0, ky = 1.0, ... }
            object.__setattr__(self, "gains", KanayamaGains(**self.gains))

    def parameters(self, sizes):
        g = self.gains
        return {"gains": np.array([g.kx, g.ky, g.ktheta, *np.asarray(g.velocity).ravel(), self.heading_offset])}

    def tuning_space(self):
        """What ``nonholo tune`` searches (docs/tuning.md): K_x, K_y, K_θ and K_4's diagonal, 0.1–10 × this block's."""
        g = self.gains
        values = {"kx": g.kx, "ky": g.ky, "ktheta": g.ktheta}
        values.update({f"velocity_{i}": float(v) for i, v in enumerate(np.diag(np.asarray(g.velocity)), start=1)})
        return [TunableParameter(name, low=0.1 * v, high=10.0 * v, log=True, doc=f"MyKanayama's {name}") for name, v in values.items()]

    def tuned(self, values):
        """This block with a trial's values of :meth:`tuning_space` (the others kept)."""
        g = self.gains
        velocity = np.diag(np.asarray(g.velocity)).copy()
        for i in range(velocity.size):
            velocity[i] = values.get(f"velocity_{i + 1}", velocity[i])
        keep = {name: values.get(name, getattr(g, name)) for name in ("kx", "ky", "ktheta")}
        return dataclasses.replace(self, gains=KanayamaGains(**keep, velocity=tuple(float(v) for v in velocity)))


def my_kanayama_case() -> nonholo.Case:
    """The paper case driven by :class:`MyKanayama`: computed torque with the exact parameters (no adaptation)."""
    exact = (PAPER_DEFAULTS["m"], PAPER_DEFAULTS["I0"])  # β = (m, I0) of the paper's robot: computed torque knows them
    case = nonholo.paper_case(adapt=False, initial_estimates=exact)
    return dataclasses.replace(case, blocks=(MyKanayama(heading_offset=check_unicycle(case.plant, case.reference)),))


def main() -> None:
    for label, case in (("TorqueBias(0.05)", bias_case(0.05)), ("MyKanayama()", my_kanayama_case())):
        res = nonholo.simulate(case)
        err = float(np.hypot(*(res.q[-1, :2] - res.q_desired[-1, :2])))
        print(f"{label:18s} status {res.status.name}, final position error {err:.3e} m")


if __name__ == "__main__":
    main()
