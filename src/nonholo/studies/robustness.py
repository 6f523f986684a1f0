"""Robustness study (``nonholo study``): the sweep of the shipped scenario ``robustness`` (scenarios/robustness.toml).

The study is defined by the scenario: the paper case over random initial poses around the reference circle,
±50 % errors in the initial parameter estimates and ±20 % in the true plant parameters.  It runs on
:func:`nonholo.studies.sweep.run_sweep` (locally or on a Dask cluster, resumable) and writes the sweep's
folder, plus the study's own files of before: ``batch_runs.csv`` (one row per run with every effective input
under its old name: ``m_true``, ``x0``, ``m_hat0``, …), ``batch_summary.json`` and ``batch_histograms.png`` (the sweep's ``fig_histograms.png`` under its old name).
The old perturbation options stay as replacements of the scenario's draws: ``q0_std`` (normal offsets of q(0)
instead of the poses), ``parameter_std`` and ``estimate_std`` (log-normal factors exp(σ ξ) of the true
parameters and of β̂(0)).
"""

from __future__ import annotations

import math
import numbers
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ForceNotControllableWarning, InputError
from ..scenarios import find_scenario, loads_scenario
from ..scenarios.loader import dumps_toml
from ..scenarios.sweep import Variable
from ..simulation.options import SolverOptions
from .robustness_files import WORST_RUNS, finished_table, study_report, write_study_files
from .sweep import RESOLVED, SweepInterrupted, read_runs, run_sweep, scenario_of_run

__all__ = [
    "RobustnessReport",
    "StudyInterrupted",
    "robustness_study",
    "check_study_inputs",
    "study_run_case",
    "rerun_study_run",
    "WORST_RUNS",
    "STUDY_SCENARIO",
]

#: The shipped scenario that defines the study.
STUDY_SCENARIO = "robustness"


@dataclass(frozen=True)
class RobustnessReport:
    """What :func:`robustness_study` produced.

    ``status`` is "complete", or "interrupted" when the sweep was stopped (Ctrl-C): then ``batch_runs.csv``
    holds the finished runs only, and ``nonholo study --resume`` continues.
    """

    out_dir: Path
    summary: dict
    files: tuple[Path, ...]
    text: str
    status: str = "complete"
    batch: object = field(default=None, repr=False)

    def _repr_html_(self) -> str:
        """The notebook view: counts and verdicts first, the metrics with units, the histogram figure."""
        from .notebook import sweep_html

        return sweep_html(self, "nonholo study (robustness)")


class StudyInterrupted(SweepInterrupted):
    """:func:`robustness_study` was interrupted: ``report`` says what was kept."""

    def __init__(self, report: RobustnessReport, done: int, total: int):
        super().__init__(report.out_dir, done, total, report.text)
        self.report = report
        self.result = report.batch


# ------------------------------------------------------------------ inputs
def _real(name: str, value, *, minimum: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise InputError(f"{name}={value!r} must be a finite number")
    if float(value) < minimum or (strict and float(value) <= minimum):
        raise InputError(f"{name}={value!r} must be {'>' if strict else '>='} {minimum:g}")
    return float(value)


def _spread(name: str, sigma: float) -> None:
    """Refuse a log-normal spread whose extreme draws are 0 or inf (exp under- or overflows)."""
    lo, hi = Variable(name, "lognormal", (1.0, sigma), low=0.0, relative=True, base=1.0).support()
    if not (lo > 0 and math.isfinite(hi)):
        raise InputError(
            f"{name}={sigma!r} (--{name.replace('_', '-')}) is too large: exp(σ ξ) under- or overflows, so some runs would get "
            "a value of 0 or inf; use a spread of a few units at most (σ = 1 already spans a factor e² ≈ 7.4 at 2σ)"
        )


def check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final):
    """Refuse bad study inputs before anything runs (None: the scenario's); returns q0_std as an array of 3 (or None)."""
    if n_runs is not None and (isinstance(n_runs, bool) or not isinstance(n_runs, numbers.Integral) or n_runs < 1):
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0):
        raise InputError(f"seed={seed!r} must be a non-negative integer")
    q = None
    if q0_std is not None:
        try:
            q = np.asarray(q0_std, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"q0_std={q0_std!r} must be 1 or 3 standard deviations (m, m, rad)") from None
        q = np.broadcast_to(q, (3,)).copy() if q.ndim == 0 or q.shape == (1,) else q
        if q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q < 0):
            raise InputError(f"q0_std={q0_std!r} must be 1 or 3 finite, non-negative standard deviations (m, m, rad)")
    for name, value in (("parameter_std", parameter_std), ("estimate_std", estimate_std)):
        if value is not None:
            _spread(name, _real(name, value))
    if t_final is not None:
        _real("t_final", t_final, strict=True)
    return q


def _replace_draws(doc: dict, prefix: str, draws: dict) -> None:
    """Drop the [sweep.vary] entries of ``prefix`` and add ``draws``."""
    vary = doc.setdefault("sweep", {}).setdefault("vary", {})
    for key in [k for k in vary if k.startswith(prefix)]:
        del vary[key]
    vary.update(draws)


def _study_document(scenario, n_runs, seed, q0_std, parameter_std, estimate_std, t_final, solver) -> tuple[dict, Path]:
    """The robustness scenario's document with the study's options applied (the old options replace draws)."""
    path = find_scenario(scenario)
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    sweep = doc.setdefault("sweep", {})
    if n_runs is not None:
        sweep["samples"] = int(n_runs)
    if seed is not None:
        sweep["seed"] = int(seed)
    sim = doc.setdefault("simulation", {})
    if t_final is not None:
        sim["t_final"] = float(t_final)
    if solver is not None:
        sim.update(method=solver.method, rtol=float(solver.rtol), atol=float(solver.atol), max_step=float(solver.max_step))
        sim["max_steps"] = int(solver.max_steps)
    if q0_std is not None:
        sweep.pop("pose", None)
        q0 = doc.get("initial", {}).get("q0", [3.0, 0.0, 0.5])
        _replace_draws(doc, "initial.q0", {f"initial.q0[{i}]": {"normal": [float(q0[i]), float(s)]} for i, s in enumerate(q0_std) if s > 0})
    for value, prefix, names in (
        (parameter_std, "plant.", [f"plant.{k}" for k in ("m", "I0", "r", "L")]),
        (estimate_std, "controller.initial_estimates", [f"controller.initial_estimates[{j}]" for j in range(2)]),
    ):
        if value is not None:
            _replace_draws(doc, prefix, {k: {"lognormal": [1.0, float(value)], "relative": True} for k in names} if value > 0 else {})
    return doc, path


# ------------------------------------------------------------------ the study
def robustness_study(
    out_dir,
    *,
    n_runs: int | None = None,
    seed: int | None = None,
    q0_std=None,
    parameter_std: float | None = None,
    estimate_std: float | None = None,
    t_final: float | None = None,
    solver: SolverOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    progress=None,
    scenario: str = STUDY_SCENARIO,
    scheduler: str | None = None,
    security=None,
    resume: bool = False,
    threads: int | None = None,
) -> RobustnessReport:
    """Run the robustness sweep (scenario ``robustness``) and write the sweep's folder and the study's files.

    Parameters
    ----------
    out_dir : path
    n_runs, seed : int, optional
        The sweep's ``samples`` and ``seed`` (default: the scenario's).
    q0_std : float or (3,) floats, optional
        Normal offsets of q(0) (m, m, rad) instead of the scenario's poses around the circle.
    parameter_std, estimate_std : float, optional
        Log-normal relative spreads σ (factors exp(σ ξ)) of the true m, I0, r, L and of β̂(0), instead of the
        scenario's uniform ±20 % and ±50 %.
    t_final : float, optional
    solver : SolverOptions, optional
        Or ``rtol`` / ``atol`` alone (default: the scenario's).
    progress : callable (runs_done, n_runs), optional
    scenario : str
        The scenario (a file or a shipped name) that defines the study.
    scheduler, security, resume, threads
        As :func:`nonholo.studies.sweep.run_sweep`.

    Raises
    ------
    InputError
        On a bad input, before anything runs.
    StudyInterrupted
        On Ctrl-C, after writing ``batch_runs.csv`` (the finished runs) and ``batch_summary.json`` with status
        "interrupted"; ``resume=True`` continues.
    """
    q0_std = check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final)
    if solver is not None and not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    doc, path = _study_document(scenario, n_runs, seed, q0_std, parameter_std, estimate_std, t_final, solver)
    doc.setdefault("simulation", {}).update(
        {k: float(_real(k, v, strict=True)) for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        sc = loads_scenario(dumps_toml(doc), name=path.stem, folder=path.parent)
    out = Path(out_dir)
    try:
        report = run_sweep(sc, out, progress=progress, scheduler=scheduler, security=security, resume=resume, threads=threads)
    except SweepInterrupted as exc:
        table = finished_table(out)
        if table is None:
            raise
        batch, summary, files = write_study_files(sc, out, sc.sweep.n_runs, "interrupted", {}, table)
        text = (
            f"nonholo study: interrupted after {batch.n_finished} of {batch.n_runs} runs; kept the finished runs in {files[0]} and "
            f"{files[1]} (status interrupted); continue with the same command and --resume"
        )
        rep = RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text, status="interrupted", batch=batch)
        raise StudyInterrupted(rep, exc.done, exc.total) from None
    table = read_runs(out)
    batch, summary, files = write_study_files(sc, out, sc.sweep.n_runs, "complete", report.summary["stats"], table)
    text = report.text + "\n  rerun one alone in Python (a SimulationResult):\n    " + summary["worst_runs"][0]["rerun"]
    study_report(out, summary, text, sc, (*report.files, *files))  # report.html, already among the sweep's files
    return RobustnessReport(out_dir=out, summary=summary, files=(*report.files, *files), text=text, batch=batch)


def _study_scenario(out: Path):
    try:
        text = (out / RESOLVED).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{out} does not hold a readable study ({RESOLVED}): {exc}") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        return loads_scenario(text, name=STUDY_SCENARIO)


def study_run_case(out_dir, run: int):
    """The single-run :class:`~nonholo.Case` of run ``run`` of a study (or any sweep) written in ``out_dir``.

    The run's drawn inputs are recomputed from the sweep in ``scenario.resolved.toml`` (they are a function of
    the seed and the run only) and set in the scenario, whose case is then built.

    Returns
    -------
    case : Case
    options : dict
        ``t_final`` and ``solver`` of the study, for :func:`nonholo.simulate`.
    """
    sc = _study_scenario(Path(out_dir))
    alone = scenario_of_run(sc, int(run))
    return alone.case, {"t_final": alone.t_final, "solver": alone.solver}


def rerun_study_run(out_dir, run: int, *, backend: str = "compiled", **simulate_options):
    """Simulate run ``run`` of the study in ``out_dir`` alone (see :func:`study_run_case`); returns its SimulationResult."""
    from ..backends import simulate

    case, options = study_run_case(out_dir, run)
    options.update(simulate_options)
    return simulate(case, options.pop("t_final"), backend=backend, **options)
