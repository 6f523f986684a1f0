"""The output folder of ``nonholo tune``: tuned.toml, trials.csv/.parquet, tuning.png, importance.png, metrics.json, report.html."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from ..backends import simulate
from ..files import atomic_write, atomic_write_json, atomic_write_text
from .tune_document import tuned_document
from .tune_eval import METRICS, evaluate
from .tune_storage import counted_trials, trial_attrs

__all__ = ["finish", "tuned_document", "TuningResult", "TUNED_FILE", "TRIAL_COLUMNS"]


@dataclass(frozen=True)
class TuningResult:
    """What :func:`~nonholo.studies.tune.tune` found: the study, the best trial (None if no trial met the constraints), the default gains'
    evaluation on the same draws, the counts and speeds, the trial rows and the files written."""

    status: str
    study_name: str
    storage: str
    controller: str
    objective: str
    best: dict | None
    closest: dict | None
    default: dict
    counts: dict
    stats: dict
    trials: tuple = field(repr=False)
    files: tuple = ()
    metrics: dict = field(default_factory=dict, repr=False)

    def _repr_html_(self) -> str:
        """The notebook view: status and the best trial against the default gains first, the counts, the history figure."""
        from .notebook import tuning_html

        return tuning_html(self)


#: The scenario with the best gains.
TUNED_FILE = "tuned.toml"

#: The first columns of trials.csv (the parameters, each constraint's worst draw follow).
TRIAL_COLUMNS = ("number", "state", "value", "reason", "duration_s", "engine_s", "T", "objective_lmi", "hinf_norm", "certified", "K")


def _state(t) -> str:
    s = trial_attrs(t).get("state")
    return s if s else t.state.name.lower()


def trial_rows(study, params: list[str], constraints) -> list[dict]:
    """One row per trial of the study: parameters, objective, each constraint's worst draw, state, reason, duration."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        g = trial_attrs(t).get("gains") or {}
        row = {
            "number": t.number,
            "state": _state(t),
            "value": t.value if t.values else None,
            "reason": trial_attrs(t).get("reason", ""),
            "duration_s": trial_attrs(t).get("duration_s", t.duration.total_seconds() if t.duration else None),
            "engine_s": trial_attrs(t).get("engine_s"),
            "T": g.get("T"),
            "objective_lmi": g.get("objective"),
            "hinf_norm": g.get("hinf_norm"),
            "certified": g.get("certified"),
            "K": " ".join(f"{k:.6g}" for k in g["K"]) if g.get("K") else "",
        }
        row.update({p: t.params.get(p) for p in params})
        row.update({c.text: (trial_attrs(t).get("constraints") or {}).get(c.text) for c in constraints})
        rows.append(row)
    return rows


def _allow(scenario) -> bool:
    return bool(scenario.provenance.get("allow_code"))


def _write_tuned(scenario, values: dict, out: Path, controller: str = "paper"):
    """tuned.toml and the nominal run of it (what ``nonholo run tuned.toml`` computes): (path, metrics)."""
    from ..scenarios import loads_scenario
    from ..scenarios.loader import dumps_toml

    head = f"# nonholo tune: {scenario.name} with the best trial's gains; run it with: nonholo run {TUNED_FILE} --out DIR\n\n"
    text = head + dumps_toml(tuned_document(scenario, values, controller))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tuned = loads_scenario(text, name="tuned", folder=scenario.file.parent if scenario.file else out, allow_code=_allow(scenario))
        m = simulate(tuned.case, tuned.t_final, **tuned.simulate_options).metrics()
    return atomic_write_text(out / TUNED_FILE, text), {k: m.get(k) for k in (*METRICS, "rms_position_error", "converged")}


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    cols = list(rows[0]) if rows else list(TRIAL_COLUMNS)
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    return buf.getvalue()


def _parquet(path: Path, rows: list[dict]) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = list(rows[0]) if rows else list(TRIAL_COLUMNS)
    table = pa.table({c: [r.get(c) for r in rows] for c in cols}) if rows else pa.table({c: [] for c in cols})
    return atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def _labels(ctx) -> tuple[str, str]:
    """(the objective's axis label, the figures' subtitle: controller, draws, constraints)."""
    how = "mean" if ctx.quantile is None else f"{ctx.quantile:g}-quantile"
    target = f"{how} {ctx.objective} over {ctx.draws.n_draws} draws"
    cons = ", ".join(c.text for c in ctx.constraints)
    return target, "every draw must converge" + (f" and meet {cons}" if cons else "")


def _history(study, ctx, default, title: str):
    """Optuna's optimisation history, labelled: the objective, the infeasible trials (grey), the scenario's gains."""
    import matplotlib.lines as mlines
    from optuna.visualization import matplotlib as ovm

    target, sub = _labels(ctx)
    ax = ovm.plot_optimization_history(study, target_name=target)
    fig = ax.figure
    fig.set_size_inches(8.0, 4.8)
    ax.set_title(f"{title}\n{sub}", fontsize=10)
    ax.set_ylabel(target)
    states = [trial_attrs(t).get("state") for t in study.get_trials(deepcopy=False)]
    handles = []
    if "complete" in states:
        handles.append(mlines.Line2D([], [], ls="", marker="o", color="tab:blue", label="trial meeting the constraints"))
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab == "Best Value":
                h.set_label("best so far (meeting the constraints)")
                handles.append(h)
    else:
        ax.text(
            0.02, 0.97, "no trial met the constraints", transform=ax.transAxes, va="top", color="tab:red", bbox={"fc": "w", "ec": "none"}
        )
    if "infeasible" in states:
        handles.append(mlines.Line2D([], [], ls="", marker="o", color="#cccccc", label="trial missing them (infeasible)"))
    if math.isfinite(default.value):
        meets = "" if default.state == "complete" else ", missing the constraints"
        handles.append(ax.axhline(default.value, color="k", ls="--", lw=1.0, label=f"the scenario's gains ({default.value:.3g}{meets})"))
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def _importance(study, ctx, title: str):
    """Optuna's PED-ANOVA importances, labelled (the LMI objective named as such), or a note when there are none."""
    import matplotlib.pyplot as plt
    import optuna
    from optuna.visualization import matplotlib as ovm

    target, _ = _labels(ctx)
    try:
        ev = optuna.importance.PedAnovaImportanceEvaluator()  # fANOVA needs scikit-learn
        ax = ovm.plot_param_importances(study, evaluator=ev, target_name=target)
    except (ValueError, RuntimeError) as exc:  # fewer than two complete trials
        fig, ax = plt.subplots(figsize=(6, 3))
        ax.text(0.5, 0.5, f"no importances: {exc}", ha="center", va="center", wrap=True)
        ax.set_axis_off()
        return fig
    fig = ax.figure
    fig.set_size_inches(8.0, 4.8)
    ticks = [t.get_text() for t in ax.get_yticklabels()]
    ax.set_yticks(ax.get_yticks(), ["LMI objective" if t == "objective" else t for t in ticks])
    ax.set_title(f"{title}\nPED-ANOVA importance for the {target}", fontsize=10, loc="left")
    ax.set_xlabel("importance (they sum to 1; feasible and infeasible trials)")
    ax.set_ylabel("parameter")
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    fig.tight_layout()
    return fig


def _figures(study, ctx, default, scenario_name: str, out: Path) -> list[Path]:
    """tuning.png (Optuna's optimisation history) and importance.png (Optuna's PED-ANOVA importances), labelled."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..plotting.output import save_figure

    title = f"nonholo tune {scenario_name} --controller {ctx.controller}: {len(study.get_trials(deepcopy=False))} trials"
    files = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        files += save_figure(_history(study, ctx, default, title), out / "tuning.png", "png")
        files += save_figure(_importance(study, ctx, title), out / "importance.png", "png")
    plt.close("all")
    return files


def _row_state(t, counted: set) -> str:
    """A trial's state in the counts: its record's, or ``surplus`` for an evaluated trial past the study's first N
    (two workers stored their last batches at once)."""
    state = trial_attrs(t).get("state") or t.state.name.lower()
    return "surplus" if t.number not in counted and trial_attrs(t).get("counted") else state


def _counts(study) -> dict:
    counted = counted_trials(study)
    mine = {t.number for t in counted}
    rows = [_row_state(t, mine) for t in study.get_trials(deepcopy=False)]
    return {
        "trials": len(counted),
        "complete": rows.count("complete"),
        "infeasible": rows.count("infeasible"),
        "failed": rows.count("failed"),
        "pruned": rows.count("pruned"),
        "interrupted": rows.count("interrupted") + rows.count("fail"),
        "surplus": rows.count("surplus"),
    }


def _best(study):
    """(best trial, closest trial): the lowest objective among the trials meeting every constraint, else the
    infeasible trial that misses them by the least."""
    done = [t for t in counted_trials(study) if t.values]  # the study's first N counted trials
    ok = [t for t in done if trial_attrs(t).get("state") == "complete"]
    if ok:
        return min(ok, key=lambda t: t.value), None
    bad = [t for t in done if trial_attrs(t).get("state") == "infeasible"]
    return None, (min(bad, key=lambda t: max(trial_attrs(t).get("constraint_values") or [math.inf])) if bad else None)


def _trial_dict(t) -> dict | None:
    if t is None:
        return None
    a = trial_attrs(t)
    return {
        "number": t.number,
        "value": t.value,
        "params": dict(t.params),
        "constraints": a.get("constraints"),
        "reason": a.get("reason"),
        "nominal": a.get("nominal"),
        "gains": a.get("gains"),
    }


def finish(scenario, study, url, ctx, fixed, out: Path, wall: float, status: str, write: bool):
    """The TuningResult of a study, and its files (``write``)."""

    best_t, closest_t = _best(study)
    default = evaluate(dataclasses.replace(ctx, fixed={}), {})
    counts = _counts(study)
    stats = _session_stats(study, wall, default.engine_s)
    best, closest = _trial_dict(best_t), _trial_dict(closest_t)
    dflt = {
        "value": default.value,
        "state": default.state,
        "reason": default.reason,
        "constraints": default.constraints,
        "nominal": default.nominal,
    }
    if best is not None and math.isfinite(default.value) and default.value:
        best["improvement"] = 1.0 - best["value"] / default.value
    files: list[Path] = []
    if best is not None and write:
        path, nominal_run = _write_tuned(scenario, {**fixed, **best["params"]}, out, ctx.controller)
        best["nominal_run"] = nominal_run
        files.append(path)
    metrics = {
        "status": status if best is not None or status != "complete" else "no_feasible_trial",
        "scenario": scenario.name,
        "controller": ctx.controller,
        "storage": url,
        "study_name": study.study_name,
        "objective": ctx.objective,
        "quantile": ctx.quantile,
        "constraints": [c.text for c in ctx.constraints],
        "draws": {
            "count": ctx.draws.n_draws,
            "seed": ctx.draws.seed,
            "source": ctx.draws.source,
            "what": ctx.draws.description,
            "nominal_first": True,
        },
        "fixed": fixed,
        "best_value": None if best is None else best["value"],
        "best_params": None if best is None else best["params"],
        "best": best,
        "closest": closest,
        "default": dflt,
        "counts": counts,
        **stats,
    }
    params = [p for p in _param_names(study)]
    rows = trial_rows(study, params, ctx.constraints)
    if write:
        files.append(atomic_write_text(out / "trials.csv", _csv(rows)))
        files.append(_parquet(out / "trials.parquet", rows))
        files += _figures(study, ctx, default, scenario.name, out)
        files.append(atomic_write_json(out / "metrics.json", metrics))
        files.append(_report(out, metrics, rows, files))
    return TuningResult(
        status=metrics["status"],
        study_name=study.study_name,
        storage=url,
        controller=ctx.controller,
        objective=ctx.objective,
        best=best,
        closest=closest,
        default=dflt,
        counts=counts,
        stats=stats,
        trials=tuple(rows),
        files=tuple(files),
        metrics=metrics,
    )


def _session_stats(study, wall: float, default_engine_s: float) -> dict:
    """This session's speed: its trials, their rate and the share of the wall time spent outside the engine."""
    mine = [t for t in study.get_trials(deepcopy=False) if trial_attrs(t).get("counted") and t.datetime_start and t.duration]
    engine = sum(trial_attrs(t).get("engine_s") or 0.0 for t in mine if t.datetime_complete and _in_session(t, wall))
    session = sum(1 for t in mine if _in_session(t, wall))
    # the processes that worked in this session: the engine's share is of their combined time (wall × workers)
    procs = max(1, len({trial_attrs(t).get("worker") for t in mine if _in_session(t, wall)}))
    return {
        "wall_time_s": wall,
        "trials_this_run": session,
        "tune_trials_per_s": session / wall if wall > 0 else math.nan,
        "engine_time_s": engine,
        "outside_engine_fraction": max(0.0, 1.0 - engine / (wall * procs)) if wall > 0 and session else math.nan,
        "workers": procs,
        "default_engine_s": default_engine_s,  # the scenario's gains on the same draws (after the loop, in the batch engine)
    }


def _in_session(t, wall: float) -> bool:
    import datetime

    return t.datetime_start >= datetime.datetime.now() - datetime.timedelta(seconds=wall + 1.0)


def _param_names(study) -> list[str]:
    seen: dict = {}
    for t in study.get_trials(deepcopy=False):
        seen.update(dict.fromkeys(t.params))
    return list(seen)


def _report(out: Path, metrics: dict, rows: list[dict], files: list) -> Path:
    from ..report import Section, Table, write_report

    best = metrics["best"]
    summary = {
        "status": metrics["status"],
        "objective": f"{metrics['objective']} (mean over {metrics['draws']['count']} draws)",
        "constraints": ", ".join(metrics["constraints"]) or "none",
        "best value": metrics["best_value"],
        "default gains' value": metrics["default"]["value"],
        "improvement": None if not best else best.get("improvement"),
        "trials": metrics["counts"]["trials"],
        "trials per second (this run)": metrics["tune_trials_per_s"],
    }
    sections = [Section("Summary", summary)]
    if best:
        sections.append(
            Section("Best parameters", best["params"], note=f"trial {best['number']}; K certified: {best['gains'] or 'the scenario K'}")
        )
    elif metrics["closest"]:
        c = metrics["closest"]
        sections.append(
            Section("Warnings", [f"no trial met the constraints; closest trial {c['number']}: {c['reason']}"], css_class="warnings")
        )
    sections += [Section("Figures", None), Section("Trials", Table(rows=rows[-50:]), note="the last 50 trials; all in trials.csv")]
    title = f"nonholo tune {metrics['scenario']}: {metrics['controller']}"
    return write_report(out, title=title, subtitle=metrics["study_name"], sections=sections, files=files)
