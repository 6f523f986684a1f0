"""The hand-written DOPRI5 loop of ``baselines.py`` around nonholo's own compiled right-hand side.

``compiled_vs_handwritten`` compares two loops that differ in both their integrator and their right-hand side
(nonholo's generic loop kernels against the paper case's closed forms).  This loop is the hand one, step for
step (the same stages, error norm and step control as :func:`baselines.handwritten_loop`), calling the
compiled core's ``rhs(t, z, cfg, dz, aux)`` instead: its time against the hand loop's is the cost of
nonholo's right-hand side, against nonholo's integration the cost of nonholo's integrator around it.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from baselines import _A, _B, _C, _E, _rms

__all__ = ["loop_around"]


@numba.njit(cache=False)
def _dopri5_around(rhs, z0, cfg, aux, t_final, rtol, atol, CC, AA, BB, EE):
    n = z0.size
    y = z0.copy()
    Ks = np.empty((7, n))
    f = np.empty(n)
    rhs(0.0, y, cfg, f, aux)
    scale = atol + np.abs(y) * rtol
    d0, d1 = _rms(y, scale), _rms(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_final)
    f1 = np.empty(n)
    rhs(h0, y + h0 * f, cfg, f1, aux)
    nfev = 2
    d2 = _rms(f1 - f, scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if (d1 <= 1e-15 and d2 <= 1e-15) else (0.01 / max(d1, d2)) ** 0.2
    h_abs = min(100 * h0, h1, t_final)
    t = 0.0
    ynew = np.empty(n)
    tmp = np.empty(n)
    while t < t_final:
        h_abs = max(h_abs, 10.0 * abs(np.nextafter(t, np.inf) - t))
        rejected = False
        while True:
            t_new = min(t + h_abs, t_final)
            h = t_new - t
            h_abs = abs(h)
            Ks[0] = f
            for s in range(1, 6):
                for i in range(n):
                    acc = 0.0
                    for j in range(s):
                        acc += AA[s, j] * Ks[j, i]
                    tmp[i] = y[i] + h * acc
                rhs(t + CC[s] * h, tmp, cfg, Ks[s], aux)
            for i in range(n):
                acc = 0.0
                for j in range(6):
                    acc += BB[j] * Ks[j, i]
                ynew[i] = y[i] + h * acc
            rhs(t + h, ynew, cfg, Ks[6], aux)
            nfev += 6
            err = 0.0
            for i in range(n):
                acc = 0.0
                for j in range(7):
                    acc += EE[j] * Ks[j, i]
                r = acc * h / (atol + max(abs(y[i]), abs(ynew[i])) * rtol)
                err += r * r
            err = math.sqrt(err / n)
            if err < 1.0:
                factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err**-0.2)
                h_abs *= min(1.0, factor) if rejected else factor
                break
            h_abs *= max(0.2, 0.9 * err**-0.2)
            rejected = True
        t = t_new
        y[:] = ynew
        f = Ks[6].copy()
    return y, nfev


def loop_around(cc, t_final: float, rtol: float, atol: float) -> tuple[np.ndarray, int]:
    """Final state and evaluations of the hand loop around the compiled ``rhs`` of ``cc`` (a ``CompiledCase``)."""
    z0 = np.array(cc.z0, dtype=float)
    cfg = np.array(cc.cfg, dtype=float)
    aux = np.empty(cc.layout.naux)
    return _dopri5_around(cc.function("rhs"), z0, cfg, aux, float(t_final), float(rtol), float(atol), _C, _A, _B, _E)
