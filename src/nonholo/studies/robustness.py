"""Robustness study: thousands of perturbed runs of the paper case on the batch engine."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import numbers
import shlex
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cases.paper import paper_case
from ..compiled.batch import SCALAR_METRICS, BatchInterrupted, verdict_name
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write, atomic_write_json, atomic_write_text
from ..simulation.options import SolverOptions
from ..status import RunStatus

__all__ = [
    "RobustnessReport",
    "StudyInterrupted",
    "robustness_study",
    "check_study_inputs",
    "study_run_case",
    "rerun_study_run",
    "WORST_RUNS",
]

#: How many of the worst runs the summary names.
WORST_RUNS = 5


@dataclass(frozen=True)
class RobustnessReport:
    """What :func:`robustness_study` produced.

    ``status`` is "complete", or "interrupted" when the batch was stopped
    (Ctrl-C): then ``batch_runs.csv`` holds the finished runs only.
    """

    out_dir: Path
    summary: dict
    files: tuple[Path, ...]
    text: str
    status: str = "complete"
    batch: object = field(default=None, repr=False)


class StudyInterrupted(BatchInterrupted):
    """:func:`robustness_study` was interrupted: ``report`` says what was kept (``result`` is the partial batch)."""

    def __init__(self, report: RobustnessReport, result):
        super().__init__(result)
        self.report = report


def _real(name: str, value, *, minimum: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise InputError(f"{name}={value!r} must be a finite number")
    if float(value) < minimum or (strict and float(value) <= minimum):
        raise InputError(f"{name}={value!r} must be {'>' if strict else '>='} {minimum:g}")
    return float(value)


def check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final) -> np.ndarray:
    """Refuse bad study inputs before anything runs; returns q0_std as an array of 3."""
    if isinstance(n_runs, bool) or not isinstance(n_runs, numbers.Integral) or n_runs < 1:
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"seed={seed!r} must be a non-negative integer")
    try:
        q = np.asarray(q0_std, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"q0_std={q0_std!r} must be 1 or 3 standard deviations (m, m, rad)") from None
    q = np.broadcast_to(q, (3,)).copy() if q.ndim == 0 or q.shape == (1,) else q
    if q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q < 0):
        raise InputError(f"q0_std={q0_std!r} must be 1 or 3 finite, non-negative standard deviations (m, m, rad)")
    _real("parameter_std", parameter_std)
    _real("estimate_std", estimate_std)
    _real("t_final", t_final, strict=True)
    return q


def _plant_parameter_names(plant, size: int) -> list[str]:
    """Names of the plant's kernel parameters (its parameter fields when they match them one to one)."""
    if dataclasses.is_dataclass(plant.params):
        names = [f.name for f in dataclasses.fields(plant.params)]
        if len(names) == size and np.allclose([getattr(plant.params, n) for n in names], plant.kernel_parameters()):
            return names
    return [f"p{j}" for j in range(size)]


def _columns(batch, case) -> tuple[list[str], list[np.ndarray], list[str]]:
    """Header, numeric columns and their formats of batch_runs.csv (status, verdict, message added per row)."""
    n = case.plant.n_coords
    est = np.asarray(batch.metrics["estimates"])
    beta = list(batch.names.get("beta", [f"beta{j}" for j in range(est.shape[1])]))
    qn = list(batch.names.get("q", [f"q{i}" for i in range(n)]))
    from ..compiled import compile_case

    o, size = compile_case(case, warm=()).layout.cfg["PP"]
    pp = np.asarray(batch.inputs["cfg"])[:, o : o + size]
    x0 = np.asarray(batch.inputs["initial_state"])
    header, cols, fmts = [], [], []
    for k in SCALAR_METRICS:
        header.append(k)
        cols.append(np.asarray(batch.metrics[k], dtype=float))
        fmts.append("{:.10g}")
    for j, b in enumerate(beta):
        header.append(f"{b}_hat")
        cols.append(est[:, j])
        fmts.append("{:.10g}")
    # the perturbed inputs, exactly (17 digits round-trip), so a run can be rebuilt alone
    for j, name in enumerate(_plant_parameter_names(case.plant, size)):
        header.append(f"{name}_true")
        cols.append(pp[:, j])
        fmts.append("{!r}")
    for i, name in enumerate(qn):
        header.append(f"{name}0")
        cols.append(x0[:, i])
        fmts.append("{!r}")
    for i, name in enumerate(qn):
        header.append(f"d{name}0")
        cols.append(x0[:, n + i])
        fmts.append("{!r}")
    for j, b in enumerate(beta):
        header.append(f"{b}_hat0")
        cols.append(x0[:, 2 * n + j])
        fmts.append("{!r}")
    return header, cols, fmts


def _batch_csv(batch, case) -> str:
    """One row per finished run: run, status, verdict, metrics, final estimates, the perturbed inputs, message."""
    header, cols, fmts = _columns(batch, case)
    rows = np.nonzero(batch.finished)[0]
    text_cols = [[fmt.format(float(v)) for v in c[rows].tolist()] for c, fmt in zip(cols, fmts, strict=True)]
    status = {m.code: m.value for m in RunStatus}
    buf = io.StringIO()
    buf.write(",".join(["run", "status", "verdict", *header, "message"]) + "\n")
    for j, i in enumerate(rows.tolist()):
        msg = batch.messages[i].replace('"', "'")
        buf.write(f'{i},{status[int(batch.status[i])]},{verdict_name(int(batch.verdict[i]))},{",".join(c[j] for c in text_cols)},"{msg}"\n')
    return buf.getvalue()


def _rerun_snippet(out: Path, run: int) -> str:
    code = f"from nonholo.studies.robustness import rerun_study_run; r = rerun_study_run({json.dumps(str(out))}, {run}); print(r.message)"
    return "python -c " + shlex.quote(code)


def _worst(batch, out: Path) -> list[dict]:
    rows = []
    for i in batch.worst(WORST_RUNS).tolist():
        pe = float(batch.metrics["final_position_error"][i])
        rows.append(
            {
                "run": i,
                "status": RunStatus.from_code(int(batch.status[i])).value,
                "verdict": verdict_name(int(batch.verdict[i])),
                "final_position_error": pe if math.isfinite(pe) else None,
                "message": batch.messages[i],
                "rerun": _rerun_snippet(out, i),
            }
        )
    return rows


def _summary(batch, case, out: Path, *, status: str, perturbation: dict) -> dict:
    summary = {"status": status, **batch.summary()}
    summary["stats"] = batch.stats
    summary["perturbation"] = perturbation
    summary["case_options"] = case.info["options"]
    summary["worst_runs"] = _worst(batch, out)
    summary["rerun"] = "rerun a run alone with nonholo.studies.robustness.rerun_study_run(out_dir, run), e.g. " + (
        summary["worst_runs"][0]["rerun"] if summary["worst_runs"] else _rerun_snippet(out, 0)
    )
    return summary


def _text(batch, summary: dict, out: Path, t_final: float, n_files: int) -> str:
    pe = summary.get("final_position_error", {})
    st = summary.get("settling_time", {})
    thr = batch.tracking_threshold
    n_ok = int(np.count_nonzero(batch.success))
    fails = summary.get("failures") or {}
    lines = [
        f"nonholo study: {batch.n_runs} perturbed runs of the paper case, t_final = {t_final:g} s, "
        f"{batch.stats.get('runs_per_s', float('nan')):,.0f} runs/s on {batch.stats.get('threads', '?')} threads",
        f"  converged (final position error <= {thr:g} m): {batch.n_converged}",
        f"  not converged (reached t_final, final position error > {thr:g} m): {batch.n_not_converged}",
        f"  failed (the integrator stopped before t_final): {batch.n_failed}"
        + (" (" + ", ".join(f"{k}: {v}" for k, v in fails.items()) + ")" if fails else ""),
        f"  final position error [m] over the {n_ok} runs that reached t_final: median {pe.get('p50', float('nan')):.3e}, "
        f"p95 {pe.get('p95', float('nan')):.3e}, max {pe.get('max', float('nan')):.3e}",
        f"  settling time ({thr:g} m) [s]: median {st.get('p50', float('nan')):.3g}, p95 {st.get('p95', float('nan')):.3g}",
    ]
    worst = summary.get("worst_runs") or []
    if worst:
        lines.append("  worst runs:")
        for w in worst:
            err = "n/a" if w["final_position_error"] is None else f"{w['final_position_error']:.3e} m"
            why = "" if w["status"] == RunStatus.SUCCESS.value else f" ({w['message']})"
            lines.append(f"    run {w['run']}: {w['verdict']}, final position error {err}{why}")
        lines.append(f"  rerun one alone (the worst, run {worst[0]['run']}; a SimulationResult with figures and metrics):")
        lines.append(f"    {worst[0]['rerun']}")
    lines.append(f"  wrote {n_files} files to {out}")
    return "\n".join(lines)


def robustness_study(
    out_dir,
    *,
    n_runs: int = 10_000,
    seed: int = 0,
    q0_std=(0.5, 0.5, 0.3),
    parameter_std: float = 0.3,
    estimate_std: float = 0.3,
    t_final: float = 20.0,
    solver: SolverOptions = SolverOptions(rtol=1e-6, atol=1e-9),
    progress=None,
    **overrides,
) -> RobustnessReport:
    """Perturb the paper case ``n_runs`` times and summarise the closed-loop metrics.

    Each run draws q(0) offsets (normal, ``q0_std`` in m, m, rad), true plant
    parameters m, I0, r, L scaled by exp(σ ξ) with σ = ``parameter_std``, and
    initial estimates scaled likewise with ``estimate_std``, reproducibly from
    ``seed``; the runs go through :func:`nonholo.compiled.run_batch` in
    parallel over the cores (``progress(runs_done, n_runs)`` after each chunk).
    Each run gets a verdict: converged, not converged (reached t_final with a
    final position error above the tracking threshold) or diverged.

    Writes ``batch_runs.csv`` (one row per run: status, verdict, metrics and
    every perturbed input, so that :func:`rerun_study_run` rebuilds it),
    ``batch_summary.json`` (counts, percentiles, failures, the worst runs,
    runs per second, provenance) and ``batch_histograms.png``.

    Raises
    ------
    InputError
        On a bad input, before anything runs.
    StudyInterrupted
        On Ctrl-C during the batch, after writing ``batch_runs.csv`` (the
        finished runs) and ``batch_summary.json`` with ``"status": "interrupted"``.
    """
    from ..compiled import perturb, run_batch
    from ..plotting.figures import plot_batch_histograms

    q0_std = check_study_inputs(n_runs, seed, q0_std, parameter_std, estimate_std, t_final)
    if not isinstance(solver, SolverOptions):
        raise InputError(f"solver must be a nonholo SolverOptions, got {type(solver).__name__}")
    out = Path(out_dir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        case = paper_case(t_final=t_final, **overrides)
    try:
        spread = perturb(case, int(n_runs), seed=int(seed), q0=q0_std, plant_parameters=parameter_std, initial_estimates=estimate_std)
    except InputError as exc:  # name the study's parameter (and its command-line option)
        which = {"plant_parameters": ("parameter_std", parameter_std), "initial_estimates": ("estimate_std", estimate_std)}
        name, value = next((v for k, v in which.items() if str(exc).startswith(k)), ("q0_std", q0_std.tolist()))
        raise InputError(f"{name}={value!r} (--{name.replace('_', '-')}) is too large: {exc}") from None
    out.mkdir(parents=True, exist_ok=True)
    perturbation = {
        "seed": int(seed),
        "q0_std": q0_std.tolist(),
        "parameter_std": float(parameter_std),
        "estimate_std": float(estimate_std),
        "n_runs": int(n_runs),
        "t_final": float(t_final),
    }
    try:
        batch = run_batch(case, t_final=t_final, solver=solver, progress=progress, **spread)
    except BatchInterrupted as exc:
        partial = exc.result
        summary = _summary(partial, case, out, status="interrupted", perturbation=perturbation)
        files = [
            atomic_write_text(out / "batch_runs.csv", _batch_csv(partial, case)),
            atomic_write_json(out / "batch_summary.json", summary),
        ]
        text = (
            f"nonholo study: interrupted after {partial.n_finished} of {partial.n_runs} runs; kept the finished runs in "
            f"{files[0]} and {files[1]} (status interrupted)"
        )
        report = RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text, status="interrupted", batch=partial)
        raise StudyInterrupted(report, partial) from None
    summary = _summary(batch, case, out, status="complete", perturbation=perturbation)
    files: list[Path] = []
    try:
        files.append(atomic_write_text(out / "batch_runs.csv", _batch_csv(batch, case)))
        files.append(atomic_write_json(out / "batch_summary.json", summary))
        import matplotlib.pyplot as plt

        fig = plot_batch_histograms(batch)
        path = out / "batch_histograms.png"
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
        plt.close(fig)
        files.append(path)
    except KeyboardInterrupt:  # every run finished, some files are missing: say so in the summary
        summary = {**summary, "status": "interrupted", "interrupted_while": f"writing the files; written: {[f.name for f in files]}"}
        files = [f for f in files if f.name != "batch_summary.json"] + [atomic_write_json(out / "batch_summary.json", summary)]
        text = f"nonholo study: interrupted while writing the files of the {batch.n_runs} finished runs; wrote {[str(f) for f in files]}"
        report = RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text, status="interrupted", batch=batch)
        raise StudyInterrupted(report, batch) from None
    text = _text(batch, summary, out, t_final, len(files))
    return RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text, status="complete", batch=batch)


def study_run_case(out_dir, run: int):
    """The single-run :class:`~nonholo.Case` of run ``run`` of a study written in ``out_dir``.

    The nominal case is rebuilt from ``batch_summary.json`` (``case_options``),
    then the true plant parameters, q(0), q̇(0) and β̂(0) of the run are taken
    from its row of ``batch_runs.csv`` (stored to 17 digits); the controller
    keeps the nominal model, as in the batch.

    Returns
    -------
    case : Case
    options : dict
        ``t_final`` and ``solver`` of the study, for :func:`nonholo.simulate`.
    """
    from ..controllers.cascaded import CascadedAdaptiveController
    from ..simulation.case import InitialState

    out = Path(out_dir)
    try:
        summary = json.loads((out / "batch_summary.json").read_text(encoding="utf-8"))
        with open(out / "batch_runs.csv", newline="", encoding="utf-8") as fh:
            row = next((r for r in csv.DictReader(fh) if r["run"] == str(int(run))), None)
    except (OSError, ValueError) as exc:
        raise InputError(f"{out} does not hold a readable study (batch_summary.json, batch_runs.csv): {exc}") from None
    if row is None:
        raise InputError(f"run {run} is not in {out / 'batch_runs.csv'} (runs 0 … {summary.get('n_runs', '?')} - 1, finished ones only)")
    options = dict(summary["case_options"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        base = paper_case(**options)
        plant = base.plant
        size = len(plant.kernel_parameters())
        names = _plant_parameter_names(plant, size)
        plant = plant.replace(**{nm: float(row[f"{nm}_true"]) for nm in names})
        qn, beta = plant.coordinate_names, plant.parameter_names
        c0 = base.controller
        ctrl = CascadedAdaptiveController(
            c0.model,
            c0.transform,
            c0.reference,
            c0.gains,
            [float(row[f"{b}_hat0"]) for b in beta],
            force_reference=c0.force_reference,
            force_feedforward=c0.force_feedforward,
        )
    initial = InitialState.build([float(row[f"{c}0"]) for c in qn], [float(row[f"d{c}0"]) for c in qn], plant.n_coords)
    info = {**base.info, "scenario": f"run {int(run)} of the robustness study in {out}"}
    case = dataclasses.replace(base, plant=plant, controller=ctrl, initial=initial, info=info)
    st = summary["stats"]
    solver = SolverOptions(method=st["method"], rtol=st["rtol"], atol=st["atol"], max_steps=st.get("max_steps", SolverOptions().max_steps))
    return case, {"t_final": float(summary["perturbation"]["t_final"]), "solver": solver}


def rerun_study_run(out_dir, run: int, *, backend: str = "compiled", **simulate_options):
    """Simulate run ``run`` of the study in ``out_dir`` alone (see :func:`study_run_case`); returns its SimulationResult."""
    from ..backends import simulate

    case, options = study_run_case(out_dir, run)
    options.update(simulate_options)
    return simulate(case, options.pop("t_final"), backend=backend, **options)
