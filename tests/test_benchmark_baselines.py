"""The benchmark's hand-written baselines compute nonholo's closed loop (so a ratio compares like with like).

Each baseline of ``benchmarks/baselines.py`` is integrated tightly and must end where
``nonholo.simulate(paper_case())`` ends; a baseline with a dropped term or a flipped sign
must not (checked on the careful right-hand side, which the numba ones compile).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import nonholo

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import baselines
import dopri5_around

T_FINAL = 20.0
TIGHT = dict(rtol=1e-10, atol=1e-12)
AGREE = 1e-6  # the bound on the final state; measured ~1e-13


@pytest.fixture(scope="module")
def nonholo_final(paper):
    res = nonholo.simulate(paper, T_FINAL, solver=nonholo.SolverOptions(method="RK45", **TIGHT))
    return np.concatenate([res.q[-1], res.dq[-1], res.beta_hat[-1]])


@pytest.mark.parametrize("make", [baselines.naive_rhs, baselines.careful_rhs, baselines.njit_rhs], ids=["naive", "careful", "njit"])
def test_each_solve_ivp_baseline_ends_where_nonholo_ends(paper, nonholo_final, make):
    sol = baselines.solve_with(make(paper), baselines.initial_state(paper), T_FINAL, **TIGHT)
    assert sol.success
    np.testing.assert_allclose(sol.y[:, -1], nonholo_final, rtol=0, atol=AGREE)


def test_the_handwritten_loop_ends_where_nonholo_ends_with_scipys_step_control(paper, nonholo_final):
    z, _ = baselines.handwritten_dopri5(paper, T_FINAL, TIGHT["rtol"], TIGHT["atol"])
    np.testing.assert_allclose(z, nonholo_final, rtol=0, atol=AGREE)
    # scipy's RK45 error control, step for step: the same evaluations as solve_ivp on the same RHS
    _, nfev = baselines.handwritten_dopri5(paper, T_FINAL, 1e-6, 1e-9)
    sol = baselines.solve_with(baselines.careful_rhs(paper), baselines.initial_state(paper), T_FINAL, 1e-6, 1e-9)
    assert nfev == sol.nfev


def test_the_hand_loop_around_nonholos_rhs_ends_where_nonholo_ends_step_for_step(paper, nonholo_final):
    """benchmarks/dopri5_around.py: the hand loop calling the compiled core's rhs, same end and evaluations."""
    from nonholo.compiled import compile_case

    cc = compile_case(paper, warm=("RK45",))
    z, _ = dopri5_around.loop_around(cc, T_FINAL, TIGHT["rtol"], TIGHT["atol"])
    np.testing.assert_allclose(z, nonholo_final, rtol=0, atol=AGREE)
    _, nfev = dopri5_around.loop_around(cc, T_FINAL, 1e-6, 1e-9)
    assert nfev == baselines.handwritten_dopri5(paper, T_FINAL, 1e-6, 1e-9)[1]


def test_a_wrong_baseline_would_be_caught(paper, nonholo_final, monkeypatch):
    # flip the sign of the adaptive law's rate: the final state moves far beyond AGREE
    real = baselines._closed_loop

    def flipped(t, z, c, out):
        real(t, z, c, out)
        out[6] = -out[6]
        out[7] = -out[7]
        return out

    monkeypatch.setattr(baselines, "_closed_loop", flipped)
    sol = baselines.solve_with(baselines.careful_rhs(paper), baselines.initial_state(paper), T_FINAL, **TIGHT)
    assert np.abs(sol.y[:, -1] - nonholo_final).max() > 1e3 * AGREE
