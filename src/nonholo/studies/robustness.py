"""Robustness study: thousands of perturbed runs of the paper case on the batch engine."""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cases.paper import paper_case
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write, atomic_write_json, atomic_write_text
from ..simulation.options import SolverOptions

__all__ = ["RobustnessReport", "robustness_study"]


@dataclass(frozen=True)
class RobustnessReport:
    """What :func:`robustness_study` produced."""

    out_dir: Path
    summary: dict
    files: tuple[Path, ...]
    text: str


def _batch_csv(batch) -> str:
    from ..compiled.batch import SCALAR_METRICS

    names = list(SCALAR_METRICS)
    est = np.asarray(batch.metrics["estimates"])
    beta_names = [f"{b}_hat" for b in batch.names.get("beta", [f"beta{j}" for j in range(est.shape[1])])]
    x0 = np.asarray(batch.inputs["initial_state"])
    n = len(batch.names.get("q", ())) or (x0.shape[1] // 2)
    q_names = [f"{c}0" for c in batch.names.get("q", [f"q{i}" for i in range(n)])]
    buf = io.StringIO()
    buf.write(",".join(["run", "status"] + names + beta_names + q_names + ["message"]) + "\n")
    for i in range(batch.n_runs):
        vals = [str(i), str(int(batch.status[i]))]
        vals += [f"{float(batch.metrics[k][i]):.10g}" for k in names]
        vals += [f"{v:.10g}" for v in est[i]]
        vals += [f"{v:.10g}" for v in x0[i, :n]]
        vals.append('"' + batch.messages[i].replace('"', "'") + '"')
        buf.write(",".join(vals) + "\n")
    return buf.getvalue()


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
    **overrides,
) -> RobustnessReport:
    """Perturb the paper case ``n_runs`` times and summarise the closed-loop metrics.

    Each run draws q(0) offsets (normal, ``q0_std`` in m, m, rad), true plant
    parameters m, I0, r, L scaled by exp(σ ξ) with σ = ``parameter_std``, and
    initial estimates scaled likewise with ``estimate_std``, reproducibly from
    ``seed``; the runs go through :func:`nonholo.compiled.run_batch` in
    parallel over the cores.

    Writes ``batch_runs.csv`` (one row per run), ``batch_summary.json``
    (percentiles, failures, runs per second, provenance) and
    ``batch_histograms.png``.
    """
    from ..compiled import perturb, run_batch
    from ..plotting.figures import plot_batch_histograms

    if not (isinstance(n_runs, (int, np.integer)) and n_runs >= 1):
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        case = paper_case(t_final=t_final, **overrides)
    spread = perturb(case, int(n_runs), seed=seed, q0=q0_std, plant_parameters=parameter_std, initial_estimates=estimate_std)
    batch = run_batch(case, t_final=t_final, solver=solver, **spread)
    summary = batch.summary()
    summary["stats"] = batch.stats
    summary["perturbation"] = {
        "seed": seed,
        "q0_std": np.atleast_1d(q0_std).tolist(),
        "parameter_std": parameter_std,
        "estimate_std": estimate_std,
        "n_runs": int(n_runs),
        "t_final": float(t_final),
    }
    summary["case_options"] = case.info["options"]
    files = [atomic_write_json(out / "batch_summary.json", summary)]
    files.append(atomic_write_text(out / "batch_runs.csv", _batch_csv(batch)))
    import matplotlib.pyplot as plt

    fig = plot_batch_histograms(batch)
    path = out / "batch_histograms.png"
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    plt.close(fig)
    files.append(path)
    pe = summary.get("final_position_error", {})
    st = summary.get("settling_time", {})
    text = "\n".join(
        [
            f"nonholo study: {batch.n_runs} perturbed runs of the paper case, t_final = {t_final:g} s, "
            f"{batch.stats.get('runs_per_s', float('nan')):,.0f} runs/s on {batch.stats.get('threads', '?')} threads",
            f"  failed runs: {batch.n_failed}" + (f" ({summary.get('failures')})" if batch.n_failed else ""),
            f"  final position error [m]: median {pe.get('p50', float('nan')):.3e}, p95 {pe.get('p95', float('nan')):.3e}, max {pe.get('max', float('nan')):.3e}",
            f"  settling time (0.02 m) [s]: median {st.get('p50', float('nan')):.3g}, p95 {st.get('p95', float('nan')):.3g}",
            f"  wrote {len(files)} files to {out}",
        ]
    )
    return RobustnessReport(out_dir=out, summary=summary, files=tuple(files), text=text)
