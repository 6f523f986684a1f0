"""Composite adaptation as a block (docs/identification.md, docs/derivation.md §12): the filter states it owns and
its kernels at the loop's hooks, written with the public block protocol (:mod:`nonholo.blocks`) and nothing else.

The controller's :class:`~nonholo.controllers.composite.CompositeAdaptation` gives the block
(:meth:`nonholo.controllers.CascadedAdaptiveController.loop_blocks`); its values are the block's parameters
``composite.bandwidth`` (a of a/(s + a), 1/s) and ``composite.weight`` (R, 2 × 2, row-major).  It owns

* in z, ``composite.filter`` = (z_W (2P), z_τ (2)), started where W β − τ_f ≡ 0 (the ``initial`` hook), integrated
  at the ``derive`` hook, and its prediction term Wᵀ R (W β̂ − τ_f) added to the adaptation at the ``adapt`` hook;
  the filtered dynamics (Ψp, Ψc, p0, c0) computed there are kept for ``derive`` in its workspace ``terms``;
* in the real-time state, the filter states ``rt_filter``, their rates ``rt_rate`` held from the last call and
  the input ``rt_input`` the filter is fed until the next call: the ``realtime_adapt`` hook advances them by
  the trapezoidal rule and gives the prediction term and its stiffness Γ⁻¹ Wᵀ R W (the real-time update's
  implicit step), the ``update`` hook stores the rate with the command, the ``applied`` hook again with the torque
  the plant receives (a delay: the sampled loop, the real-time face told its delay), the ``sampled`` hook copies
  the filter states into the sampled loop's record of z.

The real-time hooks get the measured point (with delay prediction, not the predicted state the law sees).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .block_states import State
from .blocks import Block, Sizes
from .identification import (
    composite_filter_rate,
    composite_initial_state,
    filtered_dynamics_terms,
    prediction_stiffness,
    prediction_term,
    realtime_filter_rate,
    reduced_input,
)
from .stack import stack_empty

__all__ = ["CompositeBlock"]


def _unpack(k, cfg, cp, tp):
    for i in range(k.LCP):
        cp[i] = cfg[k.O_CP + i]
    for i in range(k.LTP):
        tp[i] = cfg[k.O_TP + i]


def composite_adapt(k, t, z, cfg, ws, pred):
    """The adapt hook: pred += Wᵀ R (W β̂ − τ_f) at (q, q̇, β̂, z_W, z_τ) of z; Ψp, Ψc, p0, c0 kept in ``terms``."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    _unpack(k, cfg, cp, tp)
    q = stack_empty((k.N,))
    dq = stack_empty((k.N,))
    beta = stack_empty((k.P,))
    for i in range(k.N):
        q[i] = z[i]
        dq[i] = z[k.N + i]
    for j in range(k.P):
        beta[j] = z[2 * k.N + j]
    Pm = stack_empty((2, k.P))
    Cm = stack_empty((2, k.P))
    p0 = stack_empty((2,))
    c0 = stack_empty((2,))
    filtered_dynamics_terms(k, q, dq, cfg, cp, tp, Pm, Cm, p0, c0)
    zw = stack_empty((k.NPHI,))
    zt = stack_empty((2,))
    for j in range(2 * k.P):
        zw[j] = z[k.Z_filter + j]
    zt[0] = z[k.Z_filter + 2 * k.P]
    zt[1] = z[k.Z_filter + 2 * k.P + 1]
    pr = stack_empty((k.P,))
    prediction_term(k, cfg[k.O_bandwidth], k.O_weight, cfg, Pm, p0, zw, zt, beta, pr)
    for j in range(k.P):
        pred[j] += pr[j]
    for r in range(2):
        for j in range(k.P):
            ws[k.X_terms + r * k.P + j] = Pm[r, j]
            ws[k.X_terms + 2 * k.P + r * k.P + j] = Cm[r, j]
        ws[k.X_terms + 4 * k.P + r] = p0[r]
        ws[k.X_terms + 4 * k.P + 2 + r] = c0[r]


def composite_derive(k, t, z, tau, cfg, ws, dz):
    """The derive hook: ż_W, ż_τ of (C2) with the applied input τ and the terms the adapt hook kept."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    _unpack(k, cfg, cp, tp)
    q = stack_empty((k.N,))
    for i in range(k.N):
        q[i] = z[i]
    Pm = stack_empty((2, k.P))
    Cm = stack_empty((2, k.P))
    p0 = stack_empty((2,))
    c0 = stack_empty((2,))
    for r in range(2):
        for j in range(k.P):
            Pm[r, j] = ws[k.X_terms + r * k.P + j]
            Cm[r, j] = ws[k.X_terms + 2 * k.P + r * k.P + j]
        p0[r] = ws[k.X_terms + 4 * k.P + r]
        c0[r] = ws[k.X_terms + 4 * k.P + 2 + r]
    zw = stack_empty((k.NPHI,))
    zt = stack_empty((2,))
    for j in range(2 * k.P):
        zw[j] = z[k.Z_filter + j]
    zt[0] = z[k.Z_filter + 2 * k.P]
    zt[1] = z[k.Z_filter + 2 * k.P + 1]
    tu = stack_empty((2,))
    reduced_input(k, q, cp, tp, tau, tu)
    dzw = stack_empty((k.NPHI,))
    dzt = stack_empty((2,))
    composite_filter_rate(k, cfg[k.O_bandwidth], Pm, Cm, p0, c0, zw, zt, tu, dzw, dzt)
    for j in range(2 * k.P):
        dz[k.Z_filter + j] = dzw[j]
    dz[k.Z_filter + 2 * k.P] = dzt[0]
    dz[k.Z_filter + 2 * k.P + 1] = dzt[1]


def composite_initial(k, q, dq, cfg, z):
    """The initial hook: z_W(0) = −a Ψp(0), z_τ(0) = a p0(0), so that W β − τ_f ≡ 0 from the start."""
    zc = stack_empty((k.L_filter,))
    composite_initial_state(k, cfg[k.O_bandwidth], q, dq, cfg, zc)
    for j in range(k.L_filter):
        z[k.Z_filter + j] = zc[j]


def composite_realtime_adapt(k, dt, q, dq, cfg, state, stiff, pred):
    """The realtime_adapt hook: the filter states advanced to t, then pred += Wᵀ R (W β̂ − τ_f) and stiff += Γ⁻¹ Wᵀ R W.

    The filter states are integrated from the last call by the trapezoidal rule: the rate stored at the last call
    (with the input then held) and the rate now with the same held input (the filter is linear in z, so its rate is
    the z-free part minus a z); the first call (dt = 0) starts them where W β − τ_f = 0.
    """
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    _unpack(k, cfg, cp, tp)
    a = cfg[k.O_bandwidth]
    Pm = stack_empty((2, k.P))
    p0 = stack_empty((2,))
    dzc = stack_empty((k.L_filter,))
    held = stack_empty((k.R,))
    for j in range(k.R):
        held[j] = state[k.S_rt_input + j]  # the input the filter was fed over the last interval
    realtime_filter_rate(k, a, q, dq, cfg, cp, tp, held, Pm, p0, dzc)
    if dt > 0.0:
        for j in range(k.L_filter):
            # ż = f − a z by the trapezoidal rule (implicit in the linear term): z⁺ = (z + ½dt (f⁻ − a z + f⁺)) / (1 + ½ a dt)
            zj = state[k.S_rt_filter + j]
            zj = (zj + 0.5 * dt * (state[k.S_rt_rate + j] - a * zj + dzc[j])) / (1.0 + 0.5 * a * dt)
            state[k.S_rt_filter + j] = zj
    else:
        for r in range(2):
            for j in range(k.P):
                state[k.S_rt_filter + r * k.P + j] = -a * Pm[r, j]
            state[k.S_rt_filter + 2 * k.P + r] = a * p0[r]
    zw = stack_empty((k.NPHI,))
    zt = stack_empty((2,))
    for j in range(2 * k.P):
        zw[j] = state[k.S_rt_filter + j]
    zt[0] = state[k.S_rt_filter + 2 * k.P]
    zt[1] = state[k.S_rt_filter + 2 * k.P + 1]
    beta = stack_empty((k.P,))
    for j in range(k.P):
        beta[j] = state[k.S_BETA + j]  # β̂ before the step
    pr = stack_empty((k.P,))
    sf = stack_empty((k.P, k.P))
    prediction_term(k, a, k.O_weight, cfg, Pm, p0, zw, zt, beta, pr)
    prediction_stiffness(k, a, k.O_weight, cfg, Pm, zw, sf)
    for i in range(k.P):
        pred[i] += pr[i]
        for j in range(k.P):
            stiff[i, j] += sf[i, j]


def composite_store(k, t, q, dq, tau, cfg, state):
    """The update and applied hooks: store the z-free filter rate at (q, q̇) with the input τ the plant receives until
    the next call (``rt_rate``) and τ (``rt_input``)."""
    cp = stack_empty((k.LCP,))
    tp = stack_empty((k.LTP,))
    _unpack(k, cfg, cp, tp)
    Pm = stack_empty((2, k.P))
    p0 = stack_empty((2,))
    dzc = stack_empty((k.L_filter,))
    realtime_filter_rate(k, cfg[k.O_bandwidth], q, dq, cfg, cp, tp, tau, Pm, p0, dzc)
    for j in range(k.L_filter):
        state[k.S_rt_rate + j] = dzc[j]
    for j in range(k.R):
        state[k.S_rt_input + j] = tau[j]


def composite_sampled(k, state, z):
    """The sampled hook: the filter states of the real-time state into the sampled loop's record of z."""
    for j in range(k.L_filter):
        z[k.Z_filter + j] = state[k.S_rt_filter + j]


@dataclass(frozen=True)
class CompositeBlock(Block):
    """The composite adaptation of a controller (its options validated by
    :class:`~nonholo.controllers.composite.CompositeAdaptation`).

    Attributes
    ----------
    bandwidth : float
        a of the filter a/(s + a), 1/s.
    weight : tuple
        R, the prediction-error weight, 2 × 2 row-major (4 numbers).
    """

    bandwidth: float = 5.0
    weight: tuple = (20.0, 0.0, 0.0, 20.0)

    name: ClassVar[str] = "composite"
    kernels: ClassVar[dict] = {
        "initial": composite_initial,
        "adapt": composite_adapt,
        "derive": composite_derive,
        "realtime_adapt": composite_realtime_adapt,
        "update": composite_store,
        "applied": composite_store,
        "sampled": composite_sampled,
    }
    units: ClassVar[dict] = {"bandwidth": "1/s"}

    @classmethod
    def of(cls, composite) -> CompositeBlock:
        """The block of a :class:`~nonholo.controllers.composite.CompositeAdaptation`."""
        return cls(composite.bandwidth, tuple(np.asarray(composite.weight_matrix, float).ravel().tolist()))

    def parameters(self, sizes: Sizes) -> dict:
        """bandwidth (1/s), weight (R row-major)."""
        return {"bandwidth": np.array([self.bandwidth]), "weight": np.asarray(self.weight, dtype=float)}

    def states(self, sizes: Sizes) -> dict:
        """z_W (2 × p, row-major) and z_τ (2): 0 until the initial hook sets them from (q(0), q̇(0))."""
        labels = tuple(f"z_W[{r},{j}]" for r in range(2) for j in range(sizes.p)) + ("z_tau[0]", "z_tau[1]")
        return {"filter": State(np.zeros(2 * sizes.p + 2), labels=labels)}

    def realtime_states(self, sizes: Sizes) -> dict:
        """The filter states, their held rates and the input the filter is fed (all 0 before the first call)."""
        nc = 2 * sizes.p + 2
        return {"rt_filter": State(np.zeros(nc)), "rt_rate": State(np.zeros(nc)), "rt_input": State(np.zeros(sizes.r))}

    def workspace(self, sizes: Sizes) -> dict:
        """``terms``: Ψp, Ψc (2 × p each), p0, c0 (2 each) from the adapt hook to the derive hook."""
        return {"terms": 4 * sizes.p + 4}
