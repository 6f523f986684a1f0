"""Comparisons under conditions are like for like (issue 27): the kinematic baseline runs the controller-side
conditions (checked against a zero-order-hold loop of the unicycle written here), every row names the conditions it
ran under, and a row that did not run under all of them is not marked comparable, in the tables, report and figures."""

from __future__ import annotations

import csv
import json
import math
import warnings

import numpy as np
import pytest
import scipy.integrate
from numpy.testing import assert_allclose

import nonholo
from nonholo.conditions import CONDITION_NAMES, Conditions
from nonholo.controllers import KanayamaGains
from nonholo.simulation.kinematic import simulate_kinematic, wheel_speed_limit

#: The paper robot travels along (−sin θ, cos θ) = (cos(θ + φ0), sin(θ + φ0)): its constraint is ẋ cos θ + ẏ sin θ = 0.
PHI0 = math.pi / 2

#: Every condition on (the issue's "scenario with every condition on").
EVERY = """
name = "every-condition"
[model]
family = "paper"
name = "wheeled"
[simulation]
t_final = 3.0
[conditions]
control_rate = 100.0
control_substeps = 4
delay = 0.005
noise_q_std = [0.001, 0.001, 0.0005]
noise_dq_std = 0.01
torque_limit = 0.8
torque_rate_limit = 200.0
friction_viscous = 1e-4
friction_coulomb = 0.002
[conditions.disturbance]
kind = "constant"
amplitude = 0.01
[conditions.payload]
time = 1.5
add = { m = 0.1 }
"""


def paper(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(**kw)


def with_conditions(case, conditions):
    import dataclasses

    return dataclasses.replace(case, conditions=conditions)


# ----------------------------------------------------------------- an independent kinematic ZOH loop
def kanayama_by_hand(g: KanayamaGains, t, q, reference):
    """Kanayama et al. (1990), eq. (6), for the paper robot (heading of travel θ + π/2), written from the paper."""
    s = reference.sample(t)
    psi = q[2] + PHI0
    dx, dy = s.q[0] - q[0], s.q[1] - q[1]
    ex = math.cos(psi) * dx + math.sin(psi) * dy
    ey = -math.sin(psi) * dx + math.cos(psi) * dy
    et = math.atan2(math.sin(s.q[2] - q[2]), math.cos(s.q[2] - q[2]))
    psid = s.q[2] + PHI0
    vr = s.dq[0] * math.cos(psid) + s.dq[1] * math.sin(psid)
    wr = s.dq[2]
    return np.array([vr * math.cos(et) + g.kx * ex, wr + vr * (g.ky * ey + g.ktheta * math.sin(et))])


def unicycle(q, w, length):
    """q after ``length`` s of q̇ = (v cos ψ, v sin ψ, ω) with w = (v, ω) held (scipy's DOP853, tight tolerances)."""
    if length <= 0:
        return q

    def f(_, x):
        return [w[0] * math.cos(x[2] + PHI0), w[0] * math.sin(x[2] + PHI0), w[1]]

    return scipy.integrate.solve_ivp(f, (0.0, length), q, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]


def zoh_by_hand(case, measured, h, delay):
    """The digital controller by hand: at t_k the law sees ``measured[k]``; its command reaches the wheels ``delay`` s
    later (delay < h), the previous command (zero before the first) acts until then; the wheels follow at once."""
    g = KanayamaGains()
    q = np.asarray(case.initial.q, float)
    out, previous = [q], np.zeros(2)
    for k in range(len(measured) - 1):
        now = kanayama_by_hand(g, k * h, measured[k], case.controller.reference)
        q = unicycle(unicycle(q, previous, delay), now, h - delay)
        out.append(q)
        previous = now
    return np.array(out)


def test_the_kinematic_baseline_runs_a_sampled_delayed_noisy_loop_as_written_by_hand():
    """Hold, delay and noise of the kinematic baseline against the loop above; it fails without the delay or the noise."""
    h, delay = 0.02, 0.007
    noise = (0.004, 0.004, 0.002)
    cond = Conditions(control_rate=1 / h, control_substeps=5, delay=delay, noise_q_std=noise, seed=3)
    case = with_conditions(paper(t_final=4.0), cond)
    r = simulate_kinematic(case, interval=h)
    assert r.status == "success" and r.stats["method"] == "RK4-ZOH" and r.stats["delay_s"] == pytest.approx(delay)
    assert_allclose(r.t, np.arange(201) * h, rtol=0, atol=1e-12)
    # the law saw noisy q: zero mean, the configured spread (200 samples: ±25 %), different for another seed
    n = r.q_measured - r.q
    assert_allclose(n.std(axis=0), noise, rtol=0.25)
    assert np.all(np.abs(n.mean(axis=0)) <= 4 * np.array(noise) / math.sqrt(len(n)))
    other = simulate_kinematic(with_conditions(case, Conditions(**{**cond.to_dict(), "seed": 4})), interval=h)
    assert np.abs(other.q_measured[0] - r.q_measured[0]).max() > 1e-5
    # the trajectory is the hand-written loop's with the same measurements (RK4 with 5 substeps: to 1e-8 m)
    hand = zoh_by_hand(case, r.q_measured, h, delay)
    assert_allclose(r.q, hand, rtol=0, atol=1e-8)
    # ... and not the loop's without the delay, or with the true q: the check tells them apart
    assert np.abs(r.q - zoh_by_hand(case, r.q_measured, h, 0.0)).max() > 1e-4
    assert np.abs(r.q - zoh_by_hand(case, r.q, h, delay)).max() > 1e-4
    # before the first command arrives (t < delay) the wheels are at rest
    assert_allclose(unicycle(np.asarray(case.initial.q, float), np.zeros(2), delay), case.initial.q, atol=0)


def test_the_wheel_speed_limit_follows_from_the_torque_limit_and_the_friction():
    """ω_max solves f_v ω + f_c tanh(ω/ω_s) = τ_max; the kinematic run's wheel speeds (v ± L ω)/r stay within it and reach it."""
    c = paper(t_final=6.0)
    cond = Conditions(control_rate=100.0, torque_limit=0.3, friction_viscous=0.01, friction_coulomb=0.02, friction_velocity=0.05)
    lim = wheel_speed_limit(cond, c.plant)
    w = lim[0]
    assert_allclose(0.01 * w + 0.02 * math.tanh(w / 0.05), 0.3, rtol=1e-10)
    assert_allclose(lim, [w, w], rtol=0) and 27.0 < w < 28.0  # (0.3 − 0.02)/0.01 = 28, less the tanh's shortfall
    assert np.all(np.isinf(wheel_speed_limit(Conditions(torque_limit=0.3), c.plant)))  # no friction: no speed bound
    r = simulate_kinematic(with_conditions(c, cond))
    p = c.plant.params
    speeds = np.column_stack([(r.w[:, 0] + p.L * r.w[:, 1]) / p.r, (r.w[:, 0] - p.L * r.w[:, 1]) / p.r])
    assert np.abs(speeds).max() <= w * (1 + 1e-9)
    assert np.abs(speeds).max() >= w * (1 - 1e-9)  # the 2 m/s circle needs 40 rad/s: the limit binds
    free = simulate_kinematic(with_conditions(c, Conditions(control_rate=100.0)))
    assert np.abs(np.column_stack([(free.w[:, 0] + p.L * free.w[:, 1]) / p.r])).max() > 1.2 * w
    assert "torque_limit (as the wheel-speed limit it sets with the friction)" in r.conditions.applied


@pytest.fixture(scope="module")
def every(tmp_path_factory):
    """``nonholo compare`` on a scenario with every condition on (three controllers)."""
    from nonholo.scenarios import load_scenario
    from nonholo.studies.compare import run_compare

    folder = tmp_path_factory.mktemp("every")
    (folder / "every.toml").write_text(EVERY)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        scenario = load_scenario(folder / "every.toml")
    assert scenario.case.conditions.active() == CONDITION_NAMES  # the scenario really has every condition on
    return run_compare(scenario, folder / "out", controllers=("paper", "fukao", "kinematic"), mismatch=3), folder / "out"


def _names(cell: str) -> set:
    return {part.split(" (")[0] for part in cell.split("; ") if part}


def test_compare_with_every_condition_on_names_each_rows_conditions_and_marks_only_full_rows_comparable(every):
    from nonholo.studies.compare import COLUMNS, CONDITION_COLUMNS

    report, out = every
    rows = {r["controller"]: r for r in report.comparison.rows}
    for name, r in rows.items():
        ran_all = _names(r["conditions"]) >= set(CONDITION_NAMES) and not r["not_applied"]
        assert r["comparable"] == ran_all, name  # no row is comparable unless it ran under every condition
        assert bool(r["comparable_reason"]) != r["comparable"], name
    for name in ("paper", "fukao"):
        assert _names(rows[name]["conditions"]) == set(CONDITION_NAMES) and rows[name]["comparable"]
    kin = rows["kinematic"]
    assert not kin["comparable"]
    assert _names(kin["conditions"]) == {"control_rate", "delay", "noise_q_std", "noise_dq_std", "torque_limit"}
    assert set(kin["not_applied"].split("; ")) == {"torque_limit", "torque_rate_limit", "friction", "disturbance", "payload"}
    assert kin["comparable_reason"].startswith("not run under ")
    for name in kin["not_applied"].split("; "):
        assert f"{name} (" in kin["comparable_reason"]
    # comparison.csv: the contract's columns first, the conditions after
    with open(out / "comparison.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0])[: len(COLUMNS) + 3] == (*COLUMNS, "tuned", "gains", "tuning") and tuple(table[0])[-4:] == CONDITION_COLUMNS
    assert {r["controller"]: r["comparable"] for r in table} == {"paper": "true", "fukao": "true", "kinematic": "false"}
    # comparison.md names the row and what it did not run under; its converged is marked †
    md = (out / "comparison.md").read_text()
    line = next(x for x in md.splitlines() if x.startswith("| kinematic |"))
    assert " †" in line.split("|")[8] and line.rstrip(" |").endswith("no")
    assert "† `kinematic`" in md and all(f"{n} (" in md for n in ("payload", "disturbance", "torque_rate_limit"))
    assert next(x for x in md.splitlines() if x.startswith("| paper |")).count("†") == 0
    # the mismatch table names the conditions too, and the report says the kinematic row is not comparable
    with open(out / "comparison_robustness.csv", newline="") as fh:
        robust = list(csv.DictReader(fh))
    assert [r["controller"] for r in robust] == ["paper", "fukao"] and {r["comparable"] for r in robust} == {"true"}
    assert all(_names(r["conditions"]) == set(CONDITION_NAMES) for r in robust)
    html = (out / "report.html").read_text()
    assert "kinematic is not comparable with the others" in html and "(not comparable)" in html
    metrics = json.loads((out / "metrics.json").read_text())
    assert [r["comparable"] for r in metrics["comparison"]] == [True, True, False]
    assert metrics["conditions"].startswith("control_rate 100 Hz, delay 0.005 s")


def test_only_controller_side_conditions_leave_the_kinematic_row_comparable():
    """The rule reads the case's conditions: with only a digital controller's (rate, delay, noise) every row is comparable."""
    from nonholo.studies.compare import condition_cells, condition_use

    c = with_conditions(paper(t_final=2.0), Conditions(control_rate=100.0, delay=0.005, noise_q_std=0.001))
    for name in ("paper", "kanayama-ct", "kinematic"):
        cells = condition_cells(condition_use(name, c))
        assert cells["comparable"] and cells["conditions"] == "control_rate; delay; noise_q_std" and not cells["not_applied"], name
    ideal = condition_cells(condition_use("kinematic", paper()))
    assert ideal["comparable"] and ideal["conditions"] == ""


def test_the_kinematic_row_under_realistic_is_no_longer_the_ideal_cases():
    from nonholo.scenarios import find_scenario, load_scenario
    from nonholo.studies.compare import compare_controllers

    rows = {}
    for name in ("paper", "realistic"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
            sc = load_scenario(find_scenario(name))  # their 20 s: past the transient
        res = compare_controllers(sc.case, ("paper", "kinematic"))
        rows[name] = next(r for r in res.rows if r["controller"] == "kinematic")
        assert res.runs["kinematic"].stats["method"] == ("RK4-ZOH" if name == "realistic" else "scipy RK45")
    ideal, real = rows["paper"], rows["realistic"]
    assert ideal["comparable"] and not real["comparable"]
    assert ideal["final_position_error"] < 1e-6  # the ideal case's row (docs/baselines.md: 4.9e-8 m)
    assert real["final_position_error"] > 100 * ideal["final_position_error"]  # the noise floor of the sampled loop
    for column in ("iae", "rms_position_error", "final_position_error"):
        assert real[column] != pytest.approx(ideal[column], rel=1e-3), column
    assert real["conditions"].startswith("control_rate; delay; noise_q_std")


def test_a_row_that_ran_under_other_conditions_is_drawn_and_labelled_apart():
    from nonholo.plotting.comparison import plot_comparison_errors, plot_comparison_paths

    c = paper(t_final=2.0)
    runs = {"paper": nonholo.simulate(c, 2.0, backend="compiled"), "kinematic": simulate_kinematic(c)}
    for plot in (plot_comparison_paths, plot_comparison_errors):
        fig = plot(runs, apart={"kinematic": "friction; payload"})
        lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines() if not ln.get_label().startswith("_")}
        kin = next(ln for label, ln in lines.items() if label.startswith("kinematic"))
        assert kin.get_label() == "kinematic † (not run under friction, payload)"
        assert kin.get_linestyle() == "-." and lines["paper"].get_linestyle() == "-"
        assert kin.get_color() != lines["paper"].get_color()
        assert any("† not comparable" in t.get_text() for t in fig.texts)
        plain = plot(runs)  # all comparable: no dagger, no footnote
        assert not any("†" in ln.get_label() for ln in plain.axes[0].get_lines())
        assert not any("†" in t.get_text() for t in plain.texts)
