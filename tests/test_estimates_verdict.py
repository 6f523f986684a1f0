"""The estimates verdict says what it checks (issue 25, item 3): excitation and settling, not truth; physically
impossible estimates (a negative mass or inertia) are flagged in metrics, summaries, sweep tables and the report."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import nonholo
from nonholo.report.case import case_warnings
from nonholo.results.identification import EXCITATION_THRESHOLD, identification_metrics, impossible_estimates
from nonholo.scenarios import loads_scenario
from nonholo.studies.paper import estimates_text

UNITS = ("kg", "kg·m²")


def _metrics(beta, units=UNITS, caveats=(), t_final=20.0):
    t = np.linspace(0.0, t_final, 2001)
    phi = np.tile([1.0, 0.0, 0.0, 1.0], (t.size, 1))  # Φᵀ Φ = I: every 10 s window has λ_min = 10 ≥ the threshold
    bh = np.tile(np.asarray(beta, dtype=float), (t.size, 1))
    return identification_metrics(t, bh, phi, (0.5, 0.5), ("m", "I0"), units=units, caveats=caveats)


def test_the_rule_is_excitation_and_settling_and_says_so():
    m = _metrics((0.5, 0.5))
    assert m["excitation_min_eigenvalue"] >= EXCITATION_THRESHOLD
    assert m["estimates_excited_and_settled"] and m["estimates_trusted"] and m["impossible_estimates"] == []
    assert m["identification_verdict"].startswith("estimates excited and settled") and "not the true values" in m["identification_verdict"]
    # wrong but settled and excited estimates pass the rule: it does not check truth (the errors are reported apart)
    wrong = _metrics((0.6, 0.4))
    assert wrong["estimates_excited_and_settled"] and wrong["estimate_errors"]["m"] == pytest.approx(0.2)
    assert "can be trusted" not in wrong["identification_verdict"]


def test_a_negative_mass_or_inertia_is_flagged_and_never_trusted():
    m = _metrics((-1.79, 0.5))
    assert m["impossible_estimates"] == ["m = -1.79 kg < 0"]
    assert m["estimates_excited_and_settled"] and not m["estimates_trusted"]
    assert "PHYSICALLY IMPOSSIBLE: m = -1.79 kg < 0" in m["identification_verdict"]
    assert _metrics((0.5, -0.01))["impossible_estimates"] == ["I0 = -0.01 kg·m² < 0"]
    # a first moment m·d (kg·m) may be negative: not flagged; nor a parameter of unknown unit
    assert impossible_estimates(("m", "md"), (0.5, -0.3), ("kg", "kg·m")) == []
    assert impossible_estimates(("a",), (-1.0,), ("",)) == []
    assert impossible_estimates(("m",), (-1.0,), None) == []
    # a caveat of the run (composite adaptation with a delay): excited and settled would not mean identified
    c = _metrics((0.5, 0.5), caveats=("composite adaptation with an input delay",))
    assert c["estimates_settled"] and c["excitation_min_eigenvalue"] >= EXCITATION_THRESHOLD  # the rule alone would pass
    assert not c["estimates_excited_and_settled"] and not c["estimates_trusted"]
    assert c["identification_verdict"].startswith("estimates not assessed: composite adaptation with an input delay; ")
    assert "may settle, excited, on biased values" in c["identification_verdict"]
    assert "estimates excited and settled" not in c["identification_verdict"]


def test_summaries_and_the_report_flag_an_impossible_estimate():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        case = nonholo.paper_case(initial_estimates=(-1.0, 0.5))
    res = nonholo.simulate(case, 0.3, backend="compiled")
    m = res.metrics()
    assert m["impossible_estimates"] and m["impossible_estimates"][0].startswith("m = -")
    assert "PHYSICALLY IMPOSSIBLE" in estimates_text({**m, "units": res.metric_units()})
    assert any("Physically impossible estimates" in w for w in case_warnings(m))
    assert not any("impossible" in w for w in case_warnings(nonholo.simulate(nonholo.paper_case(), 0.3, backend="compiled").metrics()))


def test_estimates_settle_excited_on_wrong_values_under_a_model_error():
    """The issue's case: the controller's r and L 5 % off the plant's; the estimates settle, excited, but off the truth."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        sc = loads_scenario(
            '[model]\nfamily = "paper"\nname = "wheeled"\n[reference]\nkind = "exciting"\nspeed_variation = 0.5\nvariation_rate = 0.5\n'
            "[controller]\ncomposite = true\n[plant]\nr = 0.0525\nL = 0.21\n[simulation]\nt_final = 60.0\n"
        )
    m = nonholo.simulate(sc.case, backend="compiled").metrics()
    assert m["estimates_excited_and_settled"] is True
    assert max(m["estimate_errors"].values()) > 0.04  # measured: m̂ 5.0 % off (the effective mass of the wrong r)
    assert "not the true values" in m["identification_verdict"]


def test_a_sweep_table_and_summary_flag_impossible_estimates(tmp_path):
    pytest.importorskip("pyarrow")
    from nonholo.studies.sweep import read_runs, run_sweep

    text = """
name = "neg"
[controller]
initial_estimates = [-1.0, 0.5]
[simulation]
t_final = 0.3
[sweep]
samples = 3
seed = 1
envelope_runs = 0
[sweep.vary]
"plant.I0" = { uniform = [0.4, 0.6] }
"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)
        report = run_sweep(loads_scenario(text), tmp_path / "sw", figures=False)
    table = read_runs(tmp_path / "sw")
    flags = table.column("impossible_estimates").to_pylist()
    est = table.column("final_estimate.m").to_numpy()
    assert len(flags) == 3 and all(f.startswith("m = -") for f in flags) and np.all(est < 0)
    assert report.summary["n_impossible_estimates"] == 3
    assert "PHYSICALLY IMPOSSIBLE" in report.text
    html = (tmp_path / "sw" / "report.html").read_text(encoding="utf-8")
    assert "physically impossible estimate" in html
