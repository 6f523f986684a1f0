"""Figures read from their plotted data: desired drawn above the actual and visible, units from the model, one unit
per axis, log axes for decaying errors, the threshold on histograms, λ_nat on the force figure, result.plot, --format.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import nonholo
from nonholo.cli.main import main
from nonholo.errors import InputError
from nonholo.plotting.figures import (
    figure_kinds,
    plot_batch_histograms,
    plot_chained_states,
    plot_configuration,
    plot_estimates,
    plot_force,
    plot_path,
    plot_torques,
    plot_tracking_errors,
)
from nonholo.plotting.output import figure_formats, parse_formats, save_figure

T_FINAL = 3.0


@pytest.fixture(scope="module")
def paper_case():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        return nonholo.paper_case(t_final=T_FINAL)


@pytest.fixture(scope="module")
def paper_run(paper_case):
    return nonholo.simulate(paper_case, T_FINAL)


@pytest.fixture(scope="module")
def car_run():
    case = nonholo.car_case(t_final=T_FINAL)
    return nonholo.simulate(case, T_FINAL)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _line_with_data(ax, x, y) -> tuple[int, Line2D]:
    """The (draw index, line) of ``ax`` whose data are (x, y); fails when there is none."""
    for k, line in enumerate(ax.get_lines()):
        lx, ly = line.get_xdata(), line.get_ydata()
        if len(lx) == len(x) and np.allclose(lx, x, atol=0, rtol=0) and np.allclose(ly, y, atol=0, rtol=0, equal_nan=True):
            return k, line
    raise AssertionError(f"no line with the given data on the axis {ax.get_ylabel()!r}")


def _assert_desired_above_and_visible(ax, actual_xy, desired_xy) -> None:
    ka, actual = _line_with_data(ax, *actual_xy)
    kd, desired = _line_with_data(ax, *desired_xy)
    # drawn above: a higher zorder, or the same zorder and drawn later
    assert (desired.get_zorder(), kd) > (actual.get_zorder(), ka), "the desired line is drawn under the actual one"
    assert desired.get_linestyle() in ("--", "-.", ":"), f"desired linestyle {desired.get_linestyle()!r} is not broken"
    assert actual.get_linestyle() == "-"
    assert desired.get_visible() and (desired.get_alpha() is None or desired.get_alpha() >= 0.8)
    assert desired.get_linewidth() >= 1.0
    gap = np.abs(np.subtract(to_rgba(desired.get_color())[:3], to_rgba(actual.get_color())[:3])).sum()
    assert gap > 0.5, f"desired and actual colours differ by {gap:.2f} only"


def _units_in(text: str) -> list[str]:
    return re.findall(r"\[([^\]]*)\]", text)


def test_desired_path_is_drawn_above_the_actual_one_and_visible(paper_run):
    fig = plot_path(paper_run)
    ax = fig.axes[0]
    q, qd = paper_run.q, paper_run.q_desired
    _assert_desired_above_and_visible(ax, (q[:, 0], q[:, 1]), (qd[:, 0], qd[:, 1]))
    assert ax.get_aspect() == 1.0  # equal scales
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    xs, ys = np.concatenate([q[:, 0], qd[:, 0]]), np.concatenate([q[:, 1], qd[:, 1]])
    assert x0 < xs.min() and x1 > xs.max() and y0 < ys.min() and y1 > ys.max()  # a frame around both paths
    labels = [line.get_label() for line in ax.get_lines()]
    assert {"robot start", "robot end", "desired start", "desired end"} <= set(labels)
    assert ax.collections, "no heading arrows"


@pytest.mark.parametrize("run", ["paper_run", "car_run"])
def test_the_heading_arrows_point_along_the_motion(run, request):
    """The paper's robot moves along (−sin θ, cos θ), the car along (cos θ, sin θ): the arrows follow the velocity."""
    res = request.getfixturevalue(run)
    arrows = plot_path(res).axes[0].collections[0]
    start = arrows.get_offsets()
    direction = np.column_stack([arrows.U, arrows.V])
    for (x, y), d in zip(start, direction):
        k = int(np.argmin(np.hypot(res.q[:, 0] - x, res.q[:, 1] - y)))
        v = res.dq[k, :2]
        if np.hypot(*v) > 1e-3:
            assert np.dot(d, v) / (np.hypot(*d) * np.hypot(*v)) > 0.9, f"arrow at t = {res.t[k]:.2f} s is off the motion"


def test_a_desired_path_drawn_under_the_actual_one_is_caught(paper_run):
    """The check fails on the old figure (desired drawn first, same zorder)."""
    _, ax = plt.subplots()
    q, qd = paper_run.q, paper_run.q_desired
    ax.plot(qd[:, 0], qd[:, 1], "--")
    ax.plot(q[:, 0], q[:, 1])
    with pytest.raises(AssertionError, match="drawn under"):
        _assert_desired_above_and_visible(ax, (q[:, 0], q[:, 1]), (qd[:, 0], qd[:, 1]))


def test_desired_signals_are_above_in_the_time_figures(car_run):
    res = car_run
    x = res.y + res.x_desired
    for i, ax in enumerate(plot_chained_states(res).axes):
        _assert_desired_above_and_visible(ax, (res.t, x[:, i]), (res.t, res.x_desired[:, i]))
    for i, ax in enumerate(plot_configuration(res).axes):
        _assert_desired_above_and_visible(ax, (res.t, res.q[:, i]), (res.t, res.q_desired[:, i]))


def test_axis_labels_carry_the_units_of_the_model(paper_run, car_run):
    car = [ax.get_ylabel() for ax in plot_chained_states(car_run).axes]
    assert [_units_in(s) for s in car] == [["m"], ["1/m"], ["-"], ["m"]]  # x1 = x, x2 a curvature, x3 = tan θ, x4 = y
    paper = [ax.get_ylabel() for ax in plot_chained_states(paper_run).axes]
    assert [_units_in(s) for s in paper] == [["rad"], ["m"], ["m"]]
    conf = [_units_in(ax.get_ylabel()) for ax in plot_configuration(car_run).axes]
    assert conf == [["m"], ["m"], ["rad"], ["rad"]]
    torques = [_units_in(ax.get_ylabel()) for ax in plot_torques(car_run).axes]
    assert torques == [["N"], ["N·m"]]  # a force and a torque: two axes


def test_no_axis_mixes_units(paper_run, car_run, paper_case):
    for res in (paper_run, car_run):
        for kind, fig in res.plot("all").items():
            for ax in fig.axes:
                units = _units_in(ax.get_ylabel())
                assert len(units) <= 1, f"{kind}: axis {ax.get_ylabel()!r} mixes units"
    est = plot_estimates(paper_run)
    assert sorted(_units_in(ax.get_ylabel())[0] for ax in est.axes) == ["kg", "kg·m²"]
    car_est = plot_estimates(car_run)
    assert len(car_est.axes) == len(set(car_run.names["units"]["beta"]))  # one axis per unit


def test_the_tracking_errors_have_a_log_axis_of_their_magnitude(paper_run):
    fig = plot_tracking_errors(paper_run)
    logs = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    assert logs, "no log-scale panel"
    shown = set()
    for ax in logs:
        for line in ax.get_lines():
            for i in range(paper_run.y.shape[1]):
                mag = np.abs(paper_run.y[:, i])
                if len(line.get_ydata()) == len(mag) and np.allclose(line.get_ydata(), np.where(mag > 0, mag, np.nan), equal_nan=True):
                    shown.add(i)
    assert shown == set(range(paper_run.y.shape[1]))


def test_the_force_figure_overlays_the_natural_force(paper_run, paper_case):
    res = paper_run
    ax = plot_force(res, plant=paper_case.plant).axes[0]
    th = res.q[:, 2]
    v = -res.dq[:, 0] * np.sin(th) + res.dq[:, 1] * np.cos(th)  # the paper robot moves along (−sin θ, cos θ)
    expected = -paper_case.plant.params.m * v * res.dq[:, 2]
    nat = [line for line in ax.get_lines() if "nat" in line.get_label()]
    assert len(nat) == 1 and "-m" in nat[0].get_label()
    assert np.abs(nat[0].get_ydata() - expected).max() <= 1e-6 * max(1.0, np.abs(expected).max())
    _assert_desired_above_and_visible(ax, (res.t, res.lam[:, 0]), (res.t, res.lam_desired[:, 0]))
    assert nat[0].get_zorder() > _line_with_data(ax, res.t, res.lam[:, 0])[1].get_zorder()  # λ_nat over λ it equals
    # the run records λ_nat, so the figure draws it without the plant too (a loaded result has no plant)
    recorded = [line for line in plot_force(res).axes[0].get_lines() if "nat" in line.get_label()]
    assert len(recorded) == 1
    assert np.abs(recorded[0].get_ydata() - expected).max() <= 1e-6 * max(1.0, np.abs(expected).max())
    bare = dataclasses.replace(res, lam_natural=np.zeros((res.t.size, 0)))  # a result without the record
    assert plot_force(bare).axes[0].texts, "without the record or the plant the figure says λ_nat is not drawn"


def test_coinciding_true_values_stay_visible(paper_run):
    """Two parameters of one unit with the same true value: distinct dash patterns and labels that do not overlap."""
    units = {**paper_run.names["units"], "beta": ["kg", "kg"]}
    res = dataclasses.replace(paper_run, names={**paper_run.names, "units": units})
    fig = plot_estimates(res)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    true = [line for line in ax.get_lines() if line.get_label().startswith("true")]
    assert len(true) == 2 and np.allclose(true[0].get_ydata(), true[1].get_ydata())
    assert true[0]._dash_pattern != true[1]._dash_pattern  # matplotlib keeps the dash pattern private
    est = [line for line in ax.get_lines() if line.get_label().startswith("estimate")]
    assert all(t.get_zorder() > e.get_zorder() for t in true for e in est)
    offsets = [a.xyann for a in ax.texts]
    assert len(offsets) == 2 and offsets[0] != offsets[1]


def _batch(threshold=0.005, n=200, seed=1):
    rng = np.random.default_rng(seed)
    errors = 10 ** rng.uniform(-4, -1, n)
    return SimpleNamespace(
        success=np.ones(n, bool),
        metrics={
            "final_position_error": errors,
            "settling_time": rng.uniform(1, 10, n),
            "peak_torque": rng.uniform(0.4, 0.6, n),
            "control_energy": 10 ** rng.uniform(-2, 0, n),
        },
        tracking_threshold=threshold,
        n_converged=int((errors <= threshold).sum()),
        n_not_converged=int((errors > threshold).sum()),
        n_failed=0,
        n_runs=n,
    )


@pytest.mark.parametrize("threshold", [0.005, 0.03])
def test_the_histogram_marks_the_batch_threshold(threshold):
    fig = plot_batch_histograms(_batch(threshold))
    ax = fig.axes[0]
    lines = [line for line in ax.get_lines() if np.allclose(line.get_xdata(), threshold)]
    assert len(lines) == 1 and f"{threshold:g}" in lines[0].get_label()  # the data's threshold, not a constant
    assert ax.get_xscale() == "log" and ax.get_xlim()[0] < threshold < ax.get_xlim()[1]
    within, above = (sum(p.get_height() for p in c) for c in ax.containers)  # bars split at the threshold
    assert within == (_batch(threshold).metrics["final_position_error"] <= threshold).sum() and within + above == 200


def test_the_histograms_take_the_units_and_subtitle_from_the_model(paper_run, car_run):
    """The input panels' units are the base case's (N·m for the wheels; N and N·m for the car's force and torque)."""
    peak = {}
    for name, res in (("paper", paper_run), ("car", car_run)):
        fig = plot_batch_histograms(_batch(), result=res)
        labels = [a.get_xlabel() for a in fig.axes]
        assert labels[0] == "final position error [m]" and labels[1].startswith("settling time")
        peak[name] = labels[2]
        assert "case" not in fig.axes[0].get_title(loc="left") and name in fig.axes[0].get_title(loc="left")  # the case subtitle
    assert peak["paper"].endswith("[N·m]") and peak["car"].endswith("[N, N·m]")
    assert plot_batch_histograms(_batch()).axes[2].get_xlabel() == "peak input max |τ_j|"  # no model, no unit claimed


def test_the_envelope_figure_draws_the_nominal_run_on_top(paper_run):
    from nonholo.plotting.sweep import plot_error_envelopes

    t = paper_run.t
    runs = [{"run": k, "t": t, "error": paper_run.position_error * (1 + 0.1 * k)} for k in (3, 7)]
    fig = plot_error_envelopes(runs, 0.004, nominal=paper_run)
    ax = fig.axes[0]
    nominal = [line for line in ax.get_lines() if line.get_label().startswith("nominal")]
    assert len(nominal) == 1 and np.allclose(nominal[0].get_ydata(), np.maximum(paper_run.position_error, 1e-16))
    assert all(nominal[0].get_zorder() > line.get_zorder() for line in ax.get_lines() if line.get_label().startswith("run"))
    assert [line for line in ax.get_lines() if np.allclose(line.get_ydata(), 0.004)]  # the threshold given
    assert "paper" in ax.get_title(loc="left") and ax.get_yscale() == "log"


def test_the_success_share_labels_each_input_with_its_unit(paper_run):
    from nonholo.plotting.sweep import plot_success_share

    shares = [
        {"key": "plant.m", "values": [0.4, 0.5, 0.6], "share": [1.0, 1.0, 0.5]},
        {"key": "conditions.seed", "values": [0, 1], "share": [1, 0]},
    ]
    fig = plot_success_share(shares, 0.02, units={"plant.m": "kg", "conditions.seed": "–"}, result=paper_run)
    assert [a.get_xlabel() for a in fig.axes[:2]] == ["plant.m [kg]", "conditions.seed"]
    assert "0.02 m" in fig.get_suptitle() and "paper" in fig.axes[0].get_title(loc="left")


def test_coinciding_electrical_estimates_stay_visible_and_the_legend_is_off_the_data(paper_run):
    """Identical motors: motor 1's and motor 2's ratios coincide; their lines differ in style, the legend sits outside."""
    from nonholo.plotting.figures import plot_electrical_estimates

    n = paper_run.t.size
    ratio = 1.0 + 0.2 * np.exp(-paper_run.t)
    true = np.array([0.01, 2.0, 0.05] * 2)
    est = np.column_stack([ratio * v for v in true])
    zeros = np.zeros((n, 2))
    res = dataclasses.replace(
        paper_run,
        current=zeros,
        current_filtered=zeros,
        current_reference=zeros,
        voltage=zeros,
        electrical_estimates=est,
        case_summary={**paper_run.case_summary, "true_electrical_parameters": true.tolist()},
    )
    fig = plot_electrical_estimates(res)
    ax = fig.axes[0]
    by = {line.get_label().split()[0]: line for line in ax.get_lines()}
    for p in ("L", "R", "k_b"):
        one, two = by[f"{p}1"], by[f"{p}2"]
        assert np.allclose(one.get_ydata(), two.get_ydata())  # they coincide ...
        assert one.get_color() == two.get_color()
        assert (one.get_linestyle(), one.get_marker(), one.get_linewidth()) != (two.get_linestyle(), two.get_marker(), two.get_linewidth())
        assert two.get_zorder() > one.get_zorder() and two.get_linestyle() != "-"  # ... the dashed one on top of the wide one
    fig.canvas.draw()
    legend, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert legend.x0 >= frame.x1  # beside the axis, not on the ratios at 1


def test_the_force_law_figure_names_the_case_and_the_force_unit(paper_run):
    from nonholo.plotting.figures import plot_force_error_law

    sweep = SimpleNamespace(
        gains=np.array([0.0, 1.0, 10.0]),
        error_simulated=np.array([0.4, 0.2, 0.04]),
        lambda_natural=np.array([0.4, 0.4, 0.4]),
        t_final=3.0,
        result=paper_run,
    )
    fig = plot_force_error_law(sweep)
    ax = fig.axes[0]
    assert "paper" in ax.get_title(loc="left") and fig.get_suptitle()
    assert ax.get_ylabel().endswith(f"[{paper_run.units['lambda'][0]}]")


def test_the_robustness_figure_reads_the_threshold_and_the_drawn_parameters(paper_run):
    from nonholo.plotting.comparison import plot_robustness

    rows = [
        {"controller": name, "runs": 10, "_errors": np.geomspace(1e-4, 1e-1, 10), "_threshold": 0.01, "_mismatch": "true m_x × U[0.5, 1.5]"}
        for name in ("a", "b")
    ]
    fig = plot_robustness(rows, result=paper_run)
    ax = fig.axes[0]
    assert [line for line in ax.get_lines() if np.allclose(line.get_xdata(), 0.01)]
    assert "m_x" in fig.get_suptitle() and "I0" not in fig.get_suptitle() and "paper" in ax.get_title(loc="left")


def test_result_plot_returns_every_figure_and_never_shows(paper_run, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("show() called")

    monkeypatch.setattr(plt, "show", refuse)
    monkeypatch.setattr(Figure, "show", refuse)
    figures = paper_run.plot()
    assert tuple(figures) == figure_kinds(paper_run) and len(figures) == 8
    assert all(isinstance(f, Figure) for f in figures.values())
    assert isinstance(paper_run.plot("path"), Figure)
    for fig in figures.values():
        assert fig.get_suptitle() and "paper" in fig.axes[0].get_title(loc="left")  # title and the case subtitle
    with pytest.raises(InputError, match="currents"):
        paper_run.plot("currents")  # an electric figure of a torque-driven run


def test_formats_are_checked_and_written(paper_run, tmp_path):
    assert parse_formats("png, PDF,png") == ("png", "pdf")
    with pytest.raises(InputError, match="bmp"):
        parse_formats("bmp")
    with figure_formats("svg,pdf"):
        files = save_figure(paper_run.plot("lyapunov"), tmp_path / "lyapunov.png")
    assert [p.name for p in files] == ["lyapunov.svg", "lyapunov.pdf"]
    assert files[0].read_text().lstrip().startswith("<?xml") and b"%PDF" in files[1].read_bytes()[:8]


def test_the_format_option_writes_svg_figures(tmp_path, capsys):
    out = tmp_path / "car"
    assert main(["car", "--out", str(out), "--t-final", "2", "--quiet", "--format", "svg"]) == 0
    svgs = sorted(p.stem for p in out.glob("*.svg"))
    assert svgs == sorted(stem for stem, _ in nonholo.plotting.PAPER_FIGURES)  # the paper's names for the same figures
    assert not list(out.glob("*.png"))
    assert main(["car", "--out", str(out), "--format", "bmp"]) == 2
    assert "bmp" in capsys.readouterr().err


def test_conditions_the_result_records_are_marked(paper_run):
    """The payload's time on the time axes, the input limit on the inputs, the projection box on the estimates."""
    prov = {
        **paper_run.provenance,
        "conditions": {"torque_limit": 0.3},
        "safeguards": {"projection_lower": 0.1, "projection_upper": [2.0, None]},
    }
    summary = {**paper_run.case_summary, "payload": {"time": 1.5, "true_parameters_after": [0.8, 0.55]}}
    res = dataclasses.replace(paper_run, provenance=prov, case_summary=summary)
    for ax in plot_torques(res).axes:
        levels = sorted(
            float(line.get_ydata()[0])
            for line in ax.get_lines()
            if len(line.get_ydata()) == 2 and line.get_ydata()[0] == line.get_ydata()[1]
        )
        assert levels == [-0.3, 0.3]
        assert any(np.allclose(line.get_xdata(), 1.5) for line in ax.get_lines()), "payload time not marked"
    m_axis = plot_estimates(res).axes[0]
    true_m = next(line for line in m_axis.get_lines() if line.get_label().startswith("true"))
    assert np.allclose(true_m.get_ydata(), np.where(res.t >= 1.5, 0.8, 0.5))  # the true value steps at the payload
    flat = {round(float(line.get_ydata()[0]), 9) for line in m_axis.get_lines() if len(line.get_ydata()) == 2}
    assert {0.1, 2.0} <= flat  # the projection box of m
    assert "payload at t = 1.5 s" in m_axis.get_title(loc="left") and "input limit 0.3 N·m" in m_axis.get_title(loc="left")


def test_the_force_note_names_the_model_inputs(car_run):
    ax = plot_force(car_run).axes[0]
    note = ax.get_legend().get_title().get_text()
    assert "f_drive" in note and "τ_steer" in note and "wheel" not in note
