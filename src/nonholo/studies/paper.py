"""Reproduction of Section IV: simulate, then write figures, CSV and metrics."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..backends import simulate
from ..cases import PAPER_GAIN, paper_case
from ..errors import ForceNotControllableWarning
from ..files import atomic_write, atomic_write_json, atomic_write_text
from ..simulation.options import SolverOptions
from ..synthesis import verify_gain

__all__ = ["CaseReport", "PaperReport", "reproduce_paper", "write_case_outputs", "FORCE_NOTE"]

FORCE_NOTE = (
    "With two wheel torques the constraint force cannot be assigned: J D^-1 B = 0, so lambda is set by the "
    "motion (lambda = -m v omega, -1 N on the paper's circle) and the paper's lambda_d = 10 N cannot be reached. "
    "Use --actuation full for a variant with an input along J^T."
)


@dataclass(frozen=True)
class CaseReport:
    """What a case run that writes an output folder produced (paper, car)."""

    out_dir: Path
    metrics: dict
    files: tuple[Path, ...]
    summary: str
    status: str


#: The report of :func:`reproduce_paper`.
PaperReport = CaseReport


def reproduce_paper(
    out_dir, *, t_final: float = 20.0, solver: SolverOptions = SolverOptions(), progress=None, backend: str = "scipy", **overrides
) -> PaperReport:
    """Run the paper case and write its figures, time series and metrics into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (created).
    t_final : float
        Horizon, s.
    solver : SolverOptions
        Integrator options.
    progress : callable (t, t_final), optional
        Progress callback.
    backend : {"scipy", "compiled"}
        Simulation backend (see :func:`nonholo.simulate`).
    **overrides
        Passed to :func:`nonholo.paper_case`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)  # stated in the summary instead
        case = paper_case(t_final=t_final, **overrides)
    result = simulate(case, t_final, solver=solver, progress=progress, backend=backend)
    metrics = result.metrics()
    paper_gain = verify_gain(PAPER_GAIN, 3, case.assumption.D, case.assumption.T)
    metrics["synthesis"] = case.synthesis.to_dict()
    metrics["gain_source"] = case.info["gain_source"]
    metrics["paper_gain_check"] = {
        "K": np.asarray(PAPER_GAIN).ravel().tolist(),
        "admissible": bool(paper_gain.admissible),
        "hinf_norm": float(paper_gain.hinf_norm),
        "max_uncertainty": float(paper_gain.max_uncertainty),
    }
    files = write_case_outputs(out, case, result, metrics)
    sweep = None
    if case.controller.force_controllable:
        from ..plotting.figures import plot_force_error_law
        from .force import force_gain_sweep, natural_force

        lam_nat = natural_force(case, result.q[-1], result.dq[-1])
        K_l = np.asarray(case.controller.gains.force_gain)
        metrics["lambda_natural_final"] = float(lam_nat[0]) if lam_nat.size == 1 else lam_nat.tolist()
        metrics["lambda_error_predicted"] = float(np.linalg.norm(np.linalg.solve(np.eye(K_l.shape[0]) + K_l, lam_nat)))
        gains = sorted({0.0, 0.36, 1.0, 3.0, 10.0, 30.0, float(K_l[0, 0])})
        sweep = force_gain_sweep(
            gains,
            t_final=t_final,
            solver=solver,
            backend=backend,
            **{k: v for k, v in overrides.items() if k not in ("force_gain", "force_feedforward")},
        )
        metrics["force_gain_sweep"] = sweep.to_dict()
        sweep.to_csv(out / "force_gain_sweep.csv")
        files.append(out / "force_gain_sweep.csv")
        import matplotlib.pyplot as plt

        fig = plot_force_error_law(sweep)
        path = out / "force_error_vs_gain.png"
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
        plt.close(fig)
        files.append(path)
        files[0] = atomic_write_json(out / "metrics.json", metrics)
    summary = _summary(metrics, result, sweep)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    return PaperReport(out_dir=out, metrics=metrics, files=tuple(files), summary=summary, status=result.status)


def write_case_outputs(out: Path, case, result, metrics: dict, figures=None) -> list[Path]:
    """Write metrics.json (with Assumption 1 and provenance), timeseries.csv and the figures.

    Parameters
    ----------
    out : Path
        Existing output folder.
    case : Case
        The simulated case.
    result : SimulationResult
        Its result.
    metrics : dict
        ``result.metrics()`` plus any case-specific entries; completed in place.
    figures : sequence of (stem, plot function), optional
        Defaults to :data:`nonholo.plotting.PAPER_FIGURES`.

    Returns
    -------
    list of Path
        The files written (atomically).
    """
    import matplotlib.pyplot as plt

    from ..plotting.figures import PAPER_FIGURES

    metrics["assumption1"] = case.assumption.to_dict()
    metrics["provenance"] = result.provenance
    files = [atomic_write_json(out / "metrics.json", metrics)]
    result.to_csv(out / "timeseries.csv")
    files.append(out / "timeseries.csv")
    for stem, fn in figures if figures is not None else PAPER_FIGURES:
        fig = fn(result)
        path = out / f"{stem}.png"
        atomic_write(path, lambda tmp, fig=fig: fig.savefig(tmp, dpi=120, format="png"))
        plt.close(fig)
        files.append(path)
    return files


def _fmt(v, spec=".4g"):
    return "n/a" if v is None else format(v, spec)


def _summary(m: dict, result, sweep=None) -> str:
    K = np.asarray(m["K"]).ravel()
    lines = [
        f"nonholo paper: Section IV, {'two-wheel robot' if not m['force_controllable'] else 'fully actuated variant (input along J^T)'}, t_final = {_fmt(m['t_final'])} s — status {m['status']}, tracking {m['tracking_status']} (threshold {m['tracking_threshold']:g} m) ({m['message']})",
        f"  gain K = [{', '.join(f'{k:.4f}' for k in K)}] ({m['gain_source']}), D = {m['D']:g}, T = {m['T']:g}, "
        f"||F(sI-A-BK)^-1 E||_inf = {m['hinf_norm']:.4f}",
        f"  paper's K = {m['paper_gain_check']['K']}: admissible = {m['paper_gain_check']['admissible']}, "
        f"for T < {m['paper_gain_check']['max_uncertainty']:.4f}",
        f"  final position error {_fmt(m['final_position_error'], '.3e')} m, heading error {_fmt(m['final_heading_error'], '.3e')} rad, "
        f"||y|| {_fmt(m['final_chained_error'], '.3e')}, settling time (0.02 m) {_fmt(m['settling_time'])} s",
        f"  estimates {', '.join(f'{n}={v:.4f}' for n, v in zip(m['parameter_names'], m['estimates']))} "
        f"(true {', '.join(f'{v:g}' for v in m['true_parameters'])}); peak |tau| {_fmt(m['peak_torque'])}",
        f"  lambda(t_final) = {_fmt(m['lambda_final'])} N, lambda_d = {_fmt(m['lambda_desired'])} N, force_controllable = {m['force_controllable']}",
    ]
    if not m["force_controllable"]:
        lines.append("  NOTE: " + FORCE_NOTE)
    else:
        lines.append(
            f"  force loop: K_lambda = {np.asarray(m['force_gain']).ravel().tolist()}, final |lambda - lambda_d| = "
            f"{m['lambda_error_final']:.4g} N; predicted (I + K_lambda)^-1 lambda_nat = {m['lambda_error_predicted']:.4g} N "
            f"(lambda_nat = {m['lambda_natural_final']} N)"
        )
    if sweep is not None:
        lines.append("  final force error against K_lambda (force_gain_sweep.csv, force_error_vs_gain.png):")
        lines.append(sweep.table())
    return "\n".join(lines)
