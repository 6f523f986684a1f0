"""``nonholo compare SCENARIO --tune N``: every controller tuned with the same objective, constraints, draws and N trials,
then compared on the nominal case (docs/tuning.md).

Each controller's study is kept in ``DIR/tune/<controller>/`` (its own ``nonholo tune`` folder); the kinematic
ideal, which has no torque level, uses the gains tuned for ``kanayama-ct``.  A controller whose study found no
trial meeting the constraints keeps its default gains (``tuned`` false in comparison.csv, the reason in ``tuning``).
"""

from __future__ import annotations

from pathlib import Path

from ..backends import simulate
from ..errors import InputError
from ..files import atomic_write_text
from ..simulation.kinematic import simulate_kinematic
from .compare import COLUMNS, CompareReport, ComparisonResult, _gains_text, _row, _write_record, parse_controllers, write_comparison
from .compare_conditions import condition_cells, condition_use, conditions_text
from .tune import _setup, tune
from .tune_eval import trial_case

__all__ = ["run_compare_tuned"]


def _tuned_case(scenario, name, r, setup):
    """(case, gains text, tuning note, tuned?) of controller ``name`` after its study ``r``."""
    ctx, *_ = _setup(scenario, name, *setup)
    params = dict(r.best["params"]) if r.best else {}
    case, _ = trial_case(ctx, params)
    kg = getattr(case.controller, "kanayama", None)
    if r.best:
        note = (
            f"tuned: {r.objective} {r.best['value']:.4g} over the draws (default gains {r.default['value']:.4g}), trial {r.best['number']}"
        )
    else:
        why = r.closest["reason"] if r.closest else "every trial failed"
        note = f"not tuned (no trial met the constraints: {why}); default gains"
    return case, _gains_text(name, case, kg), note, r.best is not None


def run_compare_tuned(
    scenario,
    out_dir,
    *,
    trials: int,
    controllers=None,
    objective: str = "iae",
    constraints=(),
    draws: int = 64,
    seed: int = 0,
    sampler: str = "tpe",
    progress=None,
) -> CompareReport:
    """Tune every controller of ``controllers`` (``trials`` each, same objective, constraints and draws), then compare them."""
    if scenario.family != "paper":
        raise InputError(f"nonholo compare needs a paper-family scenario; {scenario.name!r} is of the {scenario.family!r} family")
    names = parse_controllers(None if controllers is None else ",".join(controllers))
    setup = (objective, None, tuple(constraints), draws, seed, scenario.resolved.get("tune"))
    for name in names:  # every input checked before the first study
        if name != "kinematic":
            _setup(scenario, name, *setup)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    studies, rows, runs = {}, [], {}
    tuned_names = [n for n in names if n != "kinematic"] + (["kanayama-ct"] if "kinematic" in names and "kanayama-ct" not in names else [])
    for i, name in enumerate(tuned_names):
        if progress is not None:
            progress(i, len(tuned_names), name)
        studies[name] = tune(
            scenario,
            out / "tune" / name,
            controller=name,
            trials=trials,
            objective=objective,
            constraints=constraints,
            draws=draws,
            seed=seed,
            sampler=sampler,
        )
    cases = {n: _tuned_case(scenario, n, studies[n], setup) for n in studies}
    for name in names:
        key = "kanayama-ct" if name == "kinematic" else name
        case, text, note, tuned = cases[key]
        if name == "kinematic":
            run = simulate_kinematic(case, case.t_final, gains=case.controller.kanayama)
            note = "the gains tuned for kanayama-ct (no torque level)"
        else:
            run = simulate(case, case.t_final, backend="compiled")
        runs[name] = run
        row = {**_row(name, run, text, note), **condition_cells(condition_use(name, case, run))}
        row["tuned"] = tuned
        rows.append(row)
    if progress is not None:
        progress(len(tuned_names), len(tuned_names), "")
    cons = ", ".join(c if isinstance(c, str) else c.text for c in constraints) or "none"
    rule = (
        f"every controller tuned by nonholo tune: {trials} trials, objective the mean {objective} over {draws} draws (seed {seed}), "
        f"constraints {cons} on every draw; the studies are in tune/<controller>/ (docs/tuning.md)"
    )
    energy = float(runs["paper"].metrics()["control_energy"]) if "paper" in runs else float("nan")
    units = {c: next(iter(runs.values())).metric_units().get(c, "") for c in COLUMNS if c != "controller"}
    gains = {n: getattr(c[0].controller, "kanayama", None) for n, c in cases.items()}
    result = ComparisonResult(
        rows=tuple(rows),
        runs=runs,
        rule=rule,
        target_energy=energy,
        gains={k: v for k, v in gains.items() if v},
        units=units,
        conditions=conditions_text(scenario.case.conditions),
    )
    files = write_comparison(out, result)
    lines = [f"nonholo compare {scenario.name} --tune {trials}: {len(names)} controllers, {rule}", result.table_md().split("\n\n")[1]]
    summary = "\n".join(lines)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    files += _write_record(out, scenario.name, result, [], summary, files, scenario.case)
    return CompareReport(out_dir=out, files=tuple(files), comparison=result, robustness=(), summary=summary)
