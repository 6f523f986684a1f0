"""Baseline controllers (nonholo.controllers.baselines): each tracks under its own assumptions, they agree where
they must, adaptation pays under mismatch, and the composite Lyapunov function of the adaptive baseline decreases."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

import nonholo
from nonholo.controllers import BASELINES, KanayamaGains, baseline_case
from nonholo.errors import InputError
from nonholo.simulation.kinematic import simulate_kinematic

THRESHOLD = nonholo.status.TRACKING_THRESHOLD


def paper(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


def late_error(r, t_from=10.0):
    return float(r.position_error[r.t >= t_from].mean())


@pytest.fixture(scope="module")
def runs():
    c = paper()
    return {name: nonholo.simulate(baseline_case(c, name), 20.0, backend="compiled") for name in BASELINES}


def test_every_baseline_tracks_the_circle_under_its_own_assumptions(runs):
    for name, r in runs.items():
        assert r.status.ok, name
        assert r.metrics()["final_position_error"] < THRESHOLD, name
    kin = simulate_kinematic(paper(), 20.0)
    assert kin.metrics()["converged"] and kin.metrics()["final_position_error"] < 1e-6


def test_computed_torque_approaches_the_kinematic_ideal_as_the_velocity_gain_grows():
    """Perfect velocity tracking is the limit K_4 → ∞ of the computed-torque law (a singular perturbation):
    the gap between the two paths shrinks with K_4 (5, 50, 500)."""
    c = paper(t_final=10.0)
    kin = simulate_kinematic(c, 10.0)
    gaps = []
    for k4 in (5.0, 50.0, 500.0):
        r = nonholo.simulate(baseline_case(c, "kanayama-ct", gains=KanayamaGains(velocity=k4)), 10.0, backend="compiled")
        gaps.append(float(np.abs(r.q[:, :2] - kin.q[:, :2]).max()))
    assert gaps[0] > 3 * gaps[1] > 9 * gaps[2], gaps
    assert gaps[2] < 1e-2


def test_with_exact_parameters_the_laws_agree_after_the_transient():
    """On the circle the torque that holds the robot on the reference is unique: adaptive, computed-torque and
    non-adaptive laws started at the exact parameters apply the same τ once the transient has died out.  (The
    off-axle robot: its centre of mass d ahead of the axle needs τ ≠ 0 on the circle, F = −m d ω², T = m d v ω.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        offset = nonholo.paper_case(model="wheeled-offset")
    exact = paper(model="wheeled-offset", initial_estimates=tuple(offset.plant.parameter_vector()))
    taus = {}
    for name in ("paper", "paper-nonadaptive", "kanayama-ct", "fukao"):
        r = nonholo.simulate(baseline_case(exact, name), 40.0, backend="compiled")
        taus[name] = r.tau[r.t >= 35.0]
    scale = np.abs(taus["kanayama-ct"]).max()
    assert scale > 1e-3
    for name, tau in taus.items():
        assert_allclose(tau, taus["kanayama-ct"], rtol=0, atol=0.05 * scale, err_msg=name)


def test_under_mismatch_the_nonadaptive_law_leaves_a_larger_error():
    """True m, I0 = 1.5× nominal and β̂(0) the nominal values: adapting removes the model error, freezing keeps it."""
    c = paper(m=0.75, I0=0.75, initial_estimates=(0.5, 0.5))
    fixed = nonholo.simulate(baseline_case(c, "paper-nonadaptive"), 20.0, backend="compiled")
    for name in ("paper", "fukao"):
        adaptive = nonholo.simulate(baseline_case(c, name), 20.0, backend="compiled")
        assert late_error(fixed) > 1.2 * late_error(adaptive), name
    assert np.array_equal(fixed.beta_hat[-1], [0.5, 0.5])  # Γ⁻¹ = 0 really freezes the estimates


def _fukao_lyapunov(case, run, gains: KanayamaGains, gamma):
    """(V, V̇ predicted) along a run: V = ½(e_x² + e_y²) + (1 − cos e_θ)/K_y + ½ ξᵀ D_s ξ + ½ β̃ᵀΓβ̃ and
    V̇ = −K_x e_x² − v_r K_θ sin² e_θ / K_y − ξᵀ K_4 ξ (the cross and β̃ terms cancel; docs/baselines.md)."""
    phi0 = baseline_case(case, "fukao").controller.heading_offset
    vr, wr = 2.0, 1.0  # the paper's circle: v_r = R ω = 2 m/s, ω_r = 1 rad/s
    K4 = np.asarray(gains.velocity)
    V, dV = [], []
    for q, dq, b, qd in zip(run.q, run.dq, run.beta_hat, run.q_desired, strict=True):
        psi = q[2] + phi0
        cs, sn = math.cos(psi), math.sin(psi)
        ex = cs * (qd[0] - q[0]) + sn * (qd[1] - q[1])
        ey = -sn * (qd[0] - q[0]) + cs * (qd[1] - q[1])
        et = qd[2] - q[2]
        S = np.array([[cs, 0.0], [sn, 0.0], [0.0, 1.0]])
        w = np.array([cs * dq[0] + sn * dq[1], dq[2]])
        wc = np.array([vr * math.cos(et) + gains.kx * ex, wr + vr * (gains.ky * ey + gains.ktheta * math.sin(et))])
        xi = w - wc
        bt = np.asarray(case.plant.parameter_vector()) - b
        Ds = S.T @ case.plant.mass_matrix(q) @ S
        V.append(0.5 * (ex**2 + ey**2) + (1 - math.cos(et)) / gains.ky + 0.5 * xi @ Ds @ xi + 0.5 * bt @ gamma @ bt)
        dV.append(-gains.kx * ex**2 - vr * gains.ktheta * math.sin(et) ** 2 / gains.ky - xi @ K4 @ xi)
    return np.array(V), np.array(dV)


def test_adaptive_baseline_lyapunov_derivative_identity():
    """Along the Fukao et al. loop (β̂(0) ≠ β) V̇ equals −K_x e_x² − v_r K_θ sin² e_θ/K_y − ξᵀK_4ξ ≤ 0 (central
    differences, 1e-3 of the largest |V̇|); with the backstepping term's sign flipped the identity fails."""
    c = paper(q0=(2.2, 0.3, 1.9))
    g, gamma = KanayamaGains(), np.asarray(c.controller.gains.adaptation)
    solver = nonholo.SolverOptions(rtol=1e-11, atol=1e-13)

    def mismatch(case):
        r = nonholo.simulate(case, 6.0, solver=solver, record=nonholo.RecordOptions(interval=1e-3), execution="python")
        V, dV = _fukao_lyapunov(c, r, g, gamma)
        fd = (V[2:] - V[:-2]) / (r.t[2:] - r.t[:-2])
        return np.abs(fd - dV[1:-1]).max() / np.abs(dV).max(), V

    err, V = mismatch(baseline_case(c, "fukao"))
    assert err < 1e-3 and V[0] > 0.1 and np.diff(V).max() <= 1e-9
    flipped = baseline_case(c, "fukao")
    law = dataclasses.replace(flipped.controller.law_block(), cross=-1.0)  # the cross term with the wrong sign
    flipped.controller.law_block = lambda: law  # the cancellation fails
    assert mismatch(flipped)[0] > 1e-2


def test_backends_agree_for_the_baselines():
    bc = baseline_case(paper(), "fukao")
    py = nonholo.simulate(bc, 3.0, execution="python")
    co = nonholo.simulate(bc, 3.0, backend="compiled")
    assert_allclose(co.q, py.q, rtol=0, atol=1e-9)
    assert_allclose(co.beta_hat, py.beta_hat, rtol=0, atol=1e-9)


def test_unknown_controller_and_wrong_kinematics_are_refused():
    with pytest.raises(InputError, match="valid names: paper, paper-nonadaptive, kanayama-ct, fierro-lewis, fukao"):
        baseline_case(paper(), "pid")
    with pytest.raises(InputError, match="unicycle kinematics"):
        baseline_case(nonholo.car_case(), "fukao")
    with pytest.raises(InputError, match="positive"):
        KanayamaGains(kx=-1.0)


def test_comparison_table_holds_every_controller_and_column_with_matched_energy(tmp_path):
    from nonholo.studies.compare import (
        COLUMNS,
        CONTROLLERS,
        MATCH_TOLERANCE,
        ROBUST_COLUMNS,
        compare_controllers,
        compare_robustness,
        write_comparison,
    )

    c = paper(t_final=8.0)
    res = compare_controllers(c)
    assert [r["controller"] for r in res.rows] == list(CONTROLLERS)
    # the target is the paper controller's energy with its Section IV gains: ∫τᵀτ dt of a run of its own (the scipy
    # backend here, not the row's run), by the trapezoidal rule on its records
    own = nonholo.simulate(c, 8.0, solver=nonholo.SolverOptions(rtol=1e-10, atol=1e-12))
    assert res.target_energy == pytest.approx(np.trapezoid(np.sum(own.tau**2, axis=1), own.t), rel=1e-4)
    paper_row = next(r for r in res.rows if r["controller"] == "paper")
    assert paper_row["control_energy"] == res.target_energy and paper_row["tuning"].startswith("the paper's Section IV")
    assert MATCH_TOLERANCE == 0.01  # the rule the docs state (1 %)
    for r in res.rows:
        assert set(COLUMNS) <= set(r)
        if r["controller"] in ("kanayama-ct", "fierro-lewis", "fukao"):  # tuned to the paper's energy
            assert abs(r["control_energy"] / res.target_energy - 1) <= MATCH_TOLERANCE  # the rule, no slack (measured ≤ 0.72 %)
            factor = float(r["tuning"].removeprefix("energy matched: s = "))
            assert abs(factor - 1) > 0.1  # the tuning acted (s = 0.68, 0.81, 0.79)
            run = res.runs[r["controller"]]
            assert r["control_energy"] == pytest.approx(np.trapezoid(np.sum(run.tau**2, axis=1), run.t), rel=1e-6)
    rob = compare_robustness(c, [r["controller"] for r in res.rows], 8, seed=1, gains=res.gains)
    assert [r["controller"] for r in rob] == [n for n in CONTROLLERS if n != "kinematic"]
    files = write_comparison(tmp_path, res, rob)
    import csv

    with open(tmp_path / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0])[: len(COLUMNS)] == COLUMNS and len(rows) == len(CONTROLLERS)
    with open(tmp_path / "comparison_robustness.csv", newline="") as fh:
        assert tuple(next(csv.reader(fh))) == ROBUST_COLUMNS
    assert "Tuning rule" in (tmp_path / "comparison.md").read_text()
    # one source of units: the paper run's metric_units (no second table that spells (N·m)²·s as N²·m²·s)
    mu = res.runs["paper"].metric_units()
    md = (tmp_path / "comparison.md").read_text()
    assert f"control_energy [{mu['control_energy']}]" in md and f"peak_torque [{mu['peak_torque']}]" in md
    assert res.units["control_energy"] == mu["control_energy"] and "N²·m²" not in md + res.rule
    import nonholo.studies.compare as compare

    assert not hasattr(compare, "UNITS")
    assert {r["_threshold"] for r in rob} == {res.runs["paper"].metrics()["tracking_threshold"]}
    assert all("m, I0" in r["_mismatch"] for r in rob)  # the paper plant's masses and inertias, read from the plant
    assert all(p.is_file() and p.stat().st_size > 0 for p in files)


def test_compare_refuses_an_unknown_controller_with_the_valid_names():
    from nonholo.studies.compare import parse_controllers

    with pytest.raises(InputError, match="valid names: paper, paper-nonadaptive, kanayama-ct, fierro-lewis, fukao, kinematic"):
        parse_controllers("paper,lqr")
    assert parse_controllers("fukao, paper") == ("fukao", "paper")


def test_nonholo_compare_writes_the_tables_and_figures(tmp_path, capsys):
    from nonholo.cli.main import main

    out = tmp_path / "cmp"
    rc = main(["compare", "paper", "--out", str(out), "--t-final", "4", "--controllers", "paper,fukao", "--mismatch", "4", "--quiet"])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"comparison.csv", "comparison.md", "comparison_robustness.csv", "comparison_robustness.png", "comparison_path.png"} <= names
    assert main(["compare", "paper", "--out", str(out), "--controllers", "paper,lqr"]) == 2
    assert "valid names" in capsys.readouterr().err
