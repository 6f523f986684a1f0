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
from .compare import (
    COLUMNS,
    CompareReport,
    ComparisonResult,
    _gains_text,
    _row,
    _write_record,
    compare_robustness,
    parse_controllers,
    robustness_line,
    write_comparison,
)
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


def _compared(names, cases) -> tuple[list, dict]:
    """(comparison rows, runs): each controller's nominal run with its tuned case (the kinematic ideal kanayama-ct's)."""
    rows, runs = [], {}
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
    return rows, runs


def _rule(trials, objective, quantile, constraints, draws, seed) -> str:
    """How every controller was tuned, in words (comparison.csv's rule)."""
    cons = ", ".join(c if isinstance(c, str) else c.text for c in constraints) or "none"
    how = "mean" if quantile is None else f"{quantile:g}-quantile of"
    return (
        f"every controller tuned by nonholo tune: {trials} trials, objective the {how} {objective} over {draws} draws (seed {seed}), "
        f"constraints {cons} on every draw; the studies are in tune/<controller>/ (docs/tuning.md)"
    )


def _result(scenario, rows, runs, cases, rule: str) -> ComparisonResult:
    energy = float(runs["paper"].metrics()["control_energy"]) if "paper" in runs else float("nan")
    units = {c: next(iter(runs.values())).metric_units().get(c, "") for c in COLUMNS if c != "controller"}
    gains = {n: getattr(c[0].controller, "kanayama", None) for n, c in cases.items()}
    return ComparisonResult(
        rows=tuple(rows),
        runs=runs,
        rule=rule,
        target_energy=energy,
        gains={k: v for k, v in gains.items() if v},
        units=units,
        conditions=conditions_text(scenario.case.conditions),
    )


def _draws_of(scenario, draws: int | None, mismatch: int) -> int:
    """The tuning's draws per trial: ``--mismatch M``'s M (the comparison's mismatch study runs the same draws), else
    ``draws`` (default 64); a [sweep] scenario, tuned on its sweep, is refused with ``--mismatch``."""
    if not mismatch:
        return 64 if draws is None else int(draws)
    if getattr(scenario, "sweep", None) is not None:
        raise InputError(
            f"--tune with --mismatch {mismatch}: {scenario.name!r} has a [sweep], which the studies tune on, not the mismatch draws; "
            "drop --mismatch, or remove [sweep] to tune and compare on the mismatch draws"
        )
    if draws is not None and int(draws) != int(mismatch):
        raise InputError(
            f"--draws {draws} and --mismatch {mismatch}: with --tune the studies tune on the mismatch study's draws; "
            f"give --mismatch {mismatch} alone (or --draws {draws} without --mismatch)"
        )
    return int(mismatch)


def run_compare_tuned(
    scenario,
    out_dir,
    *,
    trials: int,
    controllers=None,
    objective: str = "iae",
    quantile: float | None = None,
    constraints=(),
    draws: int | None = None,
    mismatch: int = 0,
    seed: int = 0,
    sampler: str = "tpe",
    workers: int = 1,
    progress=None,
) -> CompareReport:
    """Tune every controller of ``controllers`` (``trials`` each, same objective, constraints and draws), then compare them.

    Parameters
    ----------
    scenario : nonholo.scenarios.Scenario
    out_dir : path
    trials : int
        Trials per controller.
    controllers : sequence of str, optional
    objective, quantile, constraints, sampler, workers
        As :func:`nonholo.studies.tune.tune` (``workers`` processes per study).
    draws : int, optional
        Draws per trial (default 64; with ``mismatch``, the mismatch study's).
    mismatch : int
        Draws of the mismatch study run after the comparison with each controller's tuned gains (0: none): the same
        draws (seed ``seed``) as the studies tuned on.
    seed : int
    progress : callable (i, n, name), optional
    """
    if scenario.family != "paper":
        raise InputError(f"nonholo compare needs a paper-family scenario; {scenario.name!r} is of the {scenario.family!r} family")
    names = parse_controllers(None if controllers is None else ",".join(controllers))
    draws = _draws_of(scenario, draws, mismatch)
    setup = (objective, quantile, tuple(constraints), draws, seed, scenario.resolved.get("tune"))
    for name in names:  # every input checked before the first study
        if name != "kinematic":
            _setup(scenario, name, *setup)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    studies = {}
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
            quantile=quantile,
            constraints=constraints,
            draws=draws,
            seed=seed,
            sampler=sampler,
            workers=workers,
        )
    cases = {n: _tuned_case(scenario, n, studies[n], setup) for n in studies}
    rows, runs = _compared(names, cases)
    if progress is not None:
        progress(len(tuned_names), len(tuned_names), "")
    rule = _rule(trials, objective, quantile, constraints, draws, seed)
    result = _result(scenario, rows, runs, cases, rule)
    robust = compare_robustness(scenario.case, names, mismatch, seed=seed, cases={n: c[0] for n, c in cases.items()}) if mismatch else []
    files = write_comparison(out, result, robust)
    lines = [f"nonholo compare {scenario.name} --tune {trials}: {len(names)} controllers, {rule}", result.table_md().split("\n\n")[1]]
    if robust:
        lines.append(robustness_line(robust, mismatch, seed, names) + " (each controller with its tuned gains)")
    summary = "\n".join(lines)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    files += _write_record(out, scenario.name, result, robust, summary, files, scenario.case)
    return CompareReport(out_dir=out, files=tuple(files), comparison=result, robustness=tuple(robust), summary=summary)
