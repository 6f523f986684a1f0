"""Adaptive explicit Runge–Kutta integration of the closed loop, step for step as scipy's solve_ivp.

One kernel serves RK45, RK23 and DOP853: the binding supplies the method's
tableau (``k.ERK_A``, ``k.ERK_B``, ``k.ERK_C``, the error weights and the
dense-output coefficients, taken from scipy) and ``k.ERK_DOP853`` selects
DOP853's error norm and dense output.  The error control is scipy's: RMS
norm of the scaled local error, safety 0.9, step factors 0.2–10, the
initial step of ``select_initial_step``, FSAL, and the same dense output
at the recording instants.  The divergence bound is checked after every
accepted step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .closed_loop import rhs
from .markers import entry
from .metrics import final_errors, observe, start_metrics, write_metrics
from .stack import stack_empty

__all__ = ["integrate", "integrate_many"]


def initial_step(k, t_final, y, f, cfg, rtol, atol, max_step, ytmp, fs, aux2):
    """scipy.integrate._ivp.common.select_initial_step; returns (h, ok)."""
    d0 = 0.0
    d1 = 0.0
    for i in range(k.NZ):
        sc = atol + abs(y[i]) * rtol
        d0 += (y[i] / sc) ** 2
        d1 += (f[i] / sc) ** 2
    d0 = math.sqrt(d0) / math.sqrt(k.NZ)
    d1 = math.sqrt(d1) / math.sqrt(k.NZ)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, t_final)
    for i in range(k.NZ):
        ytmp[i] = y[i] + h0 * f[i]
    ok = rhs(k, h0, ytmp, cfg, fs, aux2)
    d2 = 0.0
    for i in range(k.NZ):
        sc = atol + abs(y[i]) * rtol
        d2 += ((fs[i] - f[i]) / sc) ** 2
    d2 = math.sqrt(d2) / math.sqrt(k.NZ) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / (k.ERK_ORDER + 1))
    return min(100 * h0, h1, t_final, max_step), ok


def error_norm(k, K, h, y, ynew, rtol, atol):
    """The scaled RMS error norm of the step (scipy's, DOP853's with its two estimates)."""
    if k.ERK_DOP853:
        s5 = 0.0
        s3 = 0.0
        for i in range(k.NZ):
            sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
            e5 = 0.0
            e3 = 0.0
            for j in range(k.ERK_NS + 1):
                e5 += k.ERK_E5[j] * K[j, i]
                e3 += k.ERK_E3[j] * K[j, i]
            e5 = e5 / sc
            e3 = e3 / sc
            s5 += e5 * e5
            s3 += e3 * e3
        if s5 == 0.0 and s3 == 0.0:
            return 0.0
        return abs(h) * s5 / math.sqrt((s5 + 0.01 * s3) * k.NZ)
    ss = 0.0
    for i in range(k.NZ):
        e = 0.0
        for j in range(k.ERK_NS + 1):
            e += k.ERK_E[j] * K[j, i]
        e = e * h
        sc = atol + max(abs(y[i]), abs(ynew[i])) * rtol
        rr = e / sc
        ss += rr * rr
    return math.sqrt(ss) / math.sqrt(k.NZ)


def attempt_step(k, t, h, y, K, cfg, ytmp, ynew, aux):
    """The stages of one step of size h from (t, y) (K[0] = f(t, y) given); ynew and K[NS] = f(t + h, ynew)."""
    ok = True
    for s in range(1, k.ERK_NS):
        if ok:
            for i in range(k.NZ):
                acc = 0.0
                for j in range(s):
                    acc += k.ERK_A[s, j] * K[j, i]
                ytmp[i] = y[i] + acc * h
            ok = rhs(k, t + k.ERK_C[s] * h, ytmp, cfg, K[s], aux)
    if not ok:
        return False
    for i in range(k.NZ):
        acc = 0.0
        for j in range(k.ERK_NS):
            acc += k.ERK_B[j] * K[j, i]
        ynew[i] = y[i] + h * acc
    return rhs(k, t + h, ynew, cfg, K[k.ERK_NS], aux)


def dense_prepare(k, K, t_old, h, yold, y, f_new, cfg, ytmp, Q, aux2):
    """Coefficients of the dense output on the last step; False if a DOP853 extra stage is not finite."""
    ok = True
    if k.ERK_DOP853:
        for s in range(k.ERK_NS + 1, k.ERK_NK):
            for i in range(k.NZ):
                acc = 0.0
                for j in range(s):
                    acc += K[j, i] * k.ERK_A[s, j]
                ytmp[i] = yold[i] + acc * h
            if not rhs(k, t_old + k.ERK_C[s] * h, ytmp, cfg, K[s], aux2):
                ok = False
        for i in range(k.NZ):
            dy = y[i] - yold[i]
            Q[i, 0] = dy
            Q[i, 1] = h * K[0, i] - dy
            Q[i, 2] = 2 * dy - h * (f_new[i] + K[0, i])
            for c in range(4):
                acc = 0.0
                for j in range(k.ERK_NK):
                    acc += k.ERK_D[c, j] * K[j, i]
                Q[i, 3 + c] = h * acc
    else:
        for i in range(k.NZ):
            for c in range(k.ERK_NP):
                acc = 0.0
                for j in range(k.ERK_NS + 1):
                    acc += K[j, i] * k.ERK_P[j, c]
                Q[i, c] = acc
    return ok


def dense_eval(k, Q, xx, h, yold, out):
    """The dense output at the fraction xx of the last step into out."""
    if k.ERK_DOP853:
        for i in range(k.NZ):
            acc = 0.0
            for c in range(7):
                acc += Q[i, 6 - c]
                if c % 2 == 0:
                    acc *= xx
                else:
                    acc *= 1 - xx
            out[i] = acc + yold[i]
    else:
        for i in range(k.NZ):
            pw = xx
            acc = 0.0
            for c in range(k.ERK_NP):
                acc += Q[i, c] * pw
                pw *= xx
            out[i] = h * acc + yold[i]


@entry
def integrate(k, t_final, z0, cfg_row, rtol, atol, max_step, first_step, max_steps, bound, thr, rec_t, rec_z, met_t, res, zf):
    """Integrate the closed loop on [0, t_final] from z0; records at rec_t, metrics, status in res (offsets ``k.RES_*``).

    ``met_t`` (optional, may be empty) is a grid on which the peak input and
    the settling time are evaluated (else on the accepted steps); ``thr`` is
    the settling threshold (m); ``bound`` the divergence bound.
    """
    cfg = stack_empty((k.NCFG,))
    for i in range(k.NCFG):
        cfg[i] = cfg_row[i]
    K = stack_empty((k.ERK_NK, k.NZ))
    y = stack_empty((k.NZ,))
    yold = stack_empty((k.NZ,))
    ynew = stack_empty((k.NZ,))
    ytmp = stack_empty((k.NZ,))
    f = stack_empty((k.NZ,))
    fs = stack_empty((k.NZ,))
    zg = stack_empty((k.NZ,))
    aux = stack_empty((k.NAUX,))
    aux2 = stack_empty((k.NAUX,))
    Q = stack_empty((k.NZ, k.ERK_NQ))
    nrec = rec_t.shape[0]
    nmet = met_t.shape[0]
    use_grid = nmet > 0
    t = 0.0
    for i in range(k.NZ):
        y[i] = z0[i]
    nfev = 0
    nstep = 0
    nrej = 0
    status = k.S_SUCCESS
    acc = stack_empty((10,))  # metrics.NACC
    start_metrics(k, acc)
    h_prev = 0.0
    t_old = 0.0
    ok = rhs(k, t, y, cfg, f, aux)
    nfev += 1
    ir = 0
    while ir < nrec and rec_t[ir] <= t:
        for i in range(k.NZ):
            rec_z[ir, i] = y[i]
        ir += 1
    im = 0
    if use_grid:
        while im < nmet and met_t[im] <= t:
            observe(k, acc, met_t[im], aux[k.A_PEAK], aux[k.A_PE], aux[k.A_TT], thr)
            im += 1
    else:
        observe(k, acc, t, aux[k.A_PEAK], aux[k.A_PE], aux[k.A_TT], thr)
    if not ok:
        status = k.S_NONFINITE
    h_abs = first_step
    if status == k.S_SUCCESS and not (first_step > 0.0):
        h_abs, ok = initial_step(k, t_final, y, f, cfg, rtol, atol, max_step, ytmp, fs, aux2)
        nfev += 1
        if not ok:
            status = k.S_NONFINITE
    while status == k.S_SUCCESS and t < t_final:
        if nstep >= max_steps:
            status = k.S_TOO_MANY_STEPS
            break
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = h_abs
        t_new = t
        while not accepted:
            if h_abs < min_step:
                status = k.S_STEP_TOO_SMALL
                break
            h = h_abs
            t_new = t + h
            if t_new - t_final > 0:
                t_new = t_final
            h = t_new - t
            h_abs = abs(h)
            for i in range(k.NZ):
                K[0, i] = f[i]
            ok = attempt_step(k, t, h, y, K, cfg, ytmp, ynew, aux)
            nfev += k.ERK_NS
            if not ok:
                status = k.S_NONFINITE
                break
            err = error_norm(k, K, h, y, ynew, rtol, atol)
            if err < 1:
                if err == 0:
                    factor = k.ERK_MAX_FACTOR
                else:
                    factor = min(k.ERK_MAX_FACTOR, k.ERK_SAFETY * err**k.ERK_EXP)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(k.ERK_MIN_FACTOR, k.ERK_SAFETY * err**k.ERK_EXP)
                rejected = True
                nrej += 1
        if status != k.S_SUCCESS:
            break
        h_prev = h
        t_old = t
        t = t_new
        for i in range(k.NZ):
            yold[i] = y[i]
            y[i] = ynew[i]
            f[i] = K[k.ERK_NS, i]
        nstep += 1
        if not use_grid:
            observe(k, acc, t, aux[k.A_PEAK], aux[k.A_PE], aux[k.A_TT], thr)
        if (ir < nrec and rec_t[ir] <= t) or (im < nmet and met_t[im] <= t):
            if not dense_prepare(k, K, t_old, h_prev, yold, y, f, cfg, ytmp, Q, aux2):
                status = k.S_NONFINITE
                break
            if k.ERK_DOP853:
                nfev += k.ERK_NK - k.ERK_NS - 1
            while ir < nrec and rec_t[ir] <= t:
                if rec_t[ir] == t:
                    for i in range(k.NZ):
                        rec_z[ir, i] = y[i]
                else:
                    dense_eval(k, Q, (rec_t[ir] - t_old) / h_prev, h_prev, yold, ytmp)
                    for i in range(k.NZ):
                        rec_z[ir, i] = ytmp[i]
                ir += 1
            while im < nmet and met_t[im] <= t:
                if met_t[im] == t:
                    for i in range(k.NZ):
                        zg[i] = y[i]
                else:
                    dense_eval(k, Q, (met_t[im] - t_old) / h_prev, h_prev, yold, zg)
                rhs(k, met_t[im], zg, cfg, fs, aux2)
                observe(k, acc, met_t[im], aux2[k.A_PEAK], aux2[k.A_PE], aux2[k.A_TT], thr)
                im += 1
        big = 0.0
        for i in range(k.NZ):
            big = max(big, abs(y[i]))
        if not (big <= bound):
            status = k.S_DIVERGED
            break
    res[k.RES_STATUS] = status
    res[k.RES_T_END] = t
    res[k.RES_NFEV] = nfev
    res[k.RES_STEPS] = nstep
    res[k.RES_REJECTED] = nrej
    write_metrics(k, acc, res)
    res[k.RES_RECORDS] = ir
    res[k.RES_DETAIL] = 0
    for i in range(k.NZ):
        zf[i] = y[i]
    final_errors(k, t, y, cfg, res)
    return status


@entry(parallel=True)
def integrate_many(k, t_final, Z0, CFG, rtol, atol, max_step, first_step, max_steps, bound, thr, rec_t, REC, met_t, RES, ZF):
    """:func:`integrate` for every row of Z0 / CFG, in parallel over the numba threads."""
    for i in prange(Z0.shape[0]):
        integrate(k, t_final, Z0[i], CFG[i], rtol, atol, max_step, first_step, max_steps, bound, thr, rec_t, REC[i], met_t, RES[i], ZF[i])
