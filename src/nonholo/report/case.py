"""The report of one simulated case (paper, car, run, the MuJoCo variant), built from its metrics.json dictionary.

Everything comes from the metrics the command wrote (its ``units``, ``provenance``, ``synthesis``, …), so the
report says what metrics.json says, for any model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from ..units import guess_unit
from .html import FIGURES_TITLE, Heading, Section, Table, format_value, write_report

__all__ = ["write_case_report", "case_sections", "case_overview_sections", "case_warnings", "provenance_section", "status_badges"]

#: metrics.json entries shown in their own sections (not in the metrics table).
_STRUCTURED = ("synthesis", "provenance", "assumption1", "units", "K", "P", "gain_source", "message", "parameter_names")
#: Scalar entries of the metrics table that only restate the case (shown under "Case").
_CASE_KEYS = (
    "T",
    "D",
    "k1",
    "force_gain",
    "force_controllable",
    "true_parameters",
    "settling_threshold",
    "tracking_threshold",
    "convergence_window",
)


def status_badges(metrics: Mapping) -> list[tuple[str, str]]:
    """(text, kind) labels: the run's status and its tracking verdict."""
    status = str(metrics.get("status", "unknown"))
    track = metrics.get("tracking_status")
    out = [(f"status {status}", "ok" if status in ("success", "complete") else "bad")]
    if track:
        out.append((f"tracking {track}", {"converged": "ok", "not_converged": "mid"}.get(track, "bad")))
    return out


def not_converged_text(metrics: Mapping) -> str:
    """Why a run that reached t_final is not converged, from its metrics (final error, or settling inside the final window)."""
    pe, thr, win = metrics.get("final_position_error"), metrics.get("tracking_threshold"), metrics.get("convergence_window")
    if isinstance(pe, (int, float)) and isinstance(thr, (int, float)) and pe > thr:
        return (
            f"Not converged: the final position error {pe:.4g} m exceeds the tracking threshold {thr:g} m "
            "(a longer horizon or other gains may be needed)."
        )
    win_text = f"{win:.4g} s" if isinstance(win, (int, float)) else "window"
    return (
        f"Not converged: the position error was above the tracking threshold {thr:g} m until {metrics.get('settling_time')} s, "
        f"inside the final {win_text} over which a converged run must stay under it (a longer horizon or other gains may be needed)."
    )


def case_warnings(metrics: Mapping, notes: Sequence[str] = ()) -> list[str]:
    """What a reader must not miss: a failed or interrupted run, no convergence, an unassignable λ_d, missing figures."""
    out = []
    status = metrics.get("status")
    if status not in (None, "success", "complete"):
        out.append(f"The run did not complete (status {status}): {metrics.get('message', '')}")
    if metrics.get("tracking_status") == "not_converged":
        out.append(not_converged_text(metrics))
    if metrics.get("impossible_estimates"):
        out.append(
            "Physically impossible estimates: " + ", ".join(metrics["impossible_estimates"]) + " (a mass or an inertia below zero: "
            "the adaptation compensated something else, e.g. a model error, a limit or a disturbance; do not read them as the plant's)."
        )
    lam_d = metrics.get("lambda_desired")
    wants_force = any(abs(v) > 0 for v in (lam_d if isinstance(lam_d, list) else [lam_d]) if isinstance(v, (int, float)))
    if metrics.get("force_controllable") is False and wants_force:
        out.append(
            "ForceNotControllableWarning: λ_d is not assignable with these inputs (J D⁻¹ B = 0): the constraint force "
            f"follows the motion: λ = {_short(metrics.get('lambda_final'))} N at the end of the run against λ_d = {_short(lam_d)} N."
        )
    for stem, why in (metrics.get("figures_not_written") or {}).items():
        out.append(f"Figure {stem} was not written: {why}")
    out.extend(notes)
    return out


def _short(v) -> str:
    return format_value(v)


def _parameters(prov: Mapping, units: Mapping, metrics: Mapping) -> tuple[dict, dict]:
    """The plant's parameters and their units (the model's, recorded in the provenance; an older result's β units
    from the metrics' units and the others read from their names)."""
    names = list(metrics.get("parameter_names") or ())
    beta_units = list(units.get("estimates") or ())
    known = {**dict(zip(names, beta_units, strict=False)), **(prov.get("plant_parameter_units") or {})}
    params = dict(prov.get("plant_parameters") or {})
    return params, {k: known.get(k) or guess_unit(k, "beta") for k in params}


def _case_section(metrics: Mapping, units: Mapping, note: str = "") -> Section:
    prov = metrics.get("provenance") or {}
    info = prov.get("case_info") or {}
    head = {
        "case": prov.get("case"),
        "model": prov.get("model"),
        "plant class": prov.get("plant"),
        "chained transform": prov.get("transform"),
        "reference": prov.get("reference"),
        "force reference": prov.get("force_reference"),
        "drive": "electric (DC motors)" if prov.get("drive") else "torque",
        "horizon t_final": prov.get("t_final"),
        "backend": prov.get("backend"),
        "scenario": (metrics.get("scenario") or {}).get("name"),
    }
    head = {k: v for k, v in head.items() if v is not None}
    params, p_units = _parameters(prov, units, metrics)
    names = list(metrics.get("parameter_names") or ())
    estimates = Table(
        rows=[
            {"parameter": n, "true": t, "initial estimate": i, "final estimate": e}
            for n, t, i, e in zip(
                names,
                metrics.get("true_parameters") or [None] * len(names),
                (info.get("options") or {}).get("initial_estimates") or info.get("initial_estimates") or [None] * len(names),
                metrics.get("estimates") or [None] * len(names),
                strict=False,
            )
        ],
    )
    unit_col = dict(zip(names, units.get("estimates") or (), strict=False))
    for row in estimates.rows:
        row["unit"] = unit_col.get(row["parameter"], "")
    options = {k: v for k, v in (info.get("options") or {}).items() if not isinstance(v, Mapping) and k not in params}
    content = [head, "Plant parameters", params, "Unknown parameters β", estimates]
    if options:
        content += ["Case options", options]
    return Section("Case", _labelled(content), units={**p_units, "horizon t_final": "s"}, note=note)


def _labelled(content: list) -> list:
    """Strings between tables become sub-headings."""
    return [Heading(c) if isinstance(c, str) else c for c in content]


def _gains_section(metrics: Mapping) -> Section:
    syn = metrics.get("synthesis") or {}
    cert = syn.get("certificate") or {}
    gains = (metrics.get("provenance") or {}).get("gains") or {}
    values = {
        "gain source": metrics.get("gain_source"),
        "K (kinematic gain, eq. 19)": metrics.get("K"),
        "P (Lyapunov matrix)": metrics.get("P"),
        "k1": metrics.get("k1", gains.get("k1")),
        "damping": gains.get("damping"),
        "adaptation": gains.get("adaptation"),
        "force gain K_λ": metrics.get("force_gain", gains.get("force_gain")),
        "Assumption 1: D": metrics.get("D"),
        "Assumption 1: T": metrics.get("T"),
    }
    certificate = {
        "admissible": cert.get("admissible"),
        "‖F(sI − A − BK)⁻¹E‖∞ (< 1 required)": cert.get("hinf_norm", metrics.get("hinf_norm")),
        "spectral abscissa": cert.get("spectral_abscissa"),
        "LMI (18) residual (< 0 required)": cert.get("lmi_residual"),
        "min eigenvalue of P": cert.get("p_min_eigenvalue"),
        "tolerated T": cert.get("max_uncertainty"),
        "objective": syn.get("objective"),
        "solver": syn.get("solver"),
        "verdict": cert.get("message") or syn.get("message"),
    }
    certificate = {k: v for k, v in certificate.items() if v is not None}
    return Section("Gains and certificate", _labelled([{k: v for k, v in values.items() if v is not None}, "LMI certificate", certificate]))


def _metrics_section(metrics: Mapping, units: Mapping) -> Section:
    rows = {
        k: v
        for k, v in metrics.items()
        if k not in _STRUCTURED
        and k not in _CASE_KEYS
        and not isinstance(v, Mapping)
        and not (isinstance(v, list) and v and isinstance(v[0], Mapping))
    }
    shown = {k: v for k, v in rows.items() if v is not None}
    empty = [k for k, v in rows.items() if v is None]
    note = "as in metrics.json; units from the model and the transform"
    if empty:
        note += "; no value for this run: " + ", ".join(empty)
    return Section("Metrics", shown, units=units, note=note)


def _block_sections(metrics: Mapping, units: Mapping) -> list[Section]:
    """Every other dict-valued entry of metrics.json (comparisons, sweeps, scenario, …) as a table of its own."""
    out = []
    for key, value in metrics.items():
        if key in _STRUCTURED or key == "figures_not_written":
            continue
        if isinstance(value, Mapping):
            flat = _flatten(value)
            out.append(Section(key.replace("_", " "), flat, units={k: units.get(k.rsplit(".", 1)[-1]) for k in flat}))
        elif isinstance(value, list) and value and isinstance(value[0], Mapping):
            out.append(Section(key.replace("_", " "), Table(rows=value)))
    return out


def _flatten(d: Mapping, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def provenance_section(prov: Mapping) -> Section:
    """Version, git commit, command line, time, and how the run was made."""
    git = prov.get("git") or {}
    versions = prov.get("versions") or {}
    values = {
        "nonholo": versions.get("nonholo", prov.get("nonholo")),
        "git commit": (git.get("commit", "") + (" (uncommitted changes)" if git.get("dirty") else "")) if git else "not in a git work tree",
        "command line": prov.get("command_line"),
        "created (UTC)": prov.get("created"),
        "backend": prov.get("backend"),
        "solver": prov.get("solver"),
        "sampling": prov.get("sampling"),
        "conditions": prov.get("conditions"),
        "safeguards": prov.get("safeguards"),
        "force sensor": prov.get("force_sensor"),
        "versions": versions or None,
    }
    return Section("Provenance", {k: v for k, v in values.items() if v is not None})


def case_overview_sections(metrics: Mapping, *, note: str = "") -> list[Section]:
    """The "Case" section (model, parameters with units, reference, β) and "Gains and certificate" (K, P, the LMI's).

    Parameters
    ----------
    metrics : mapping
        A run's metrics.json dictionary (with ``units``, ``provenance`` and, for the certificate, ``synthesis``), e.g.
        the representative run of a command of many runs.
    note : str
        Said under the "Case" heading (e.g. which run the tables show).

    Returns
    -------
    list of Section
        The sections the metrics allow (none without provenance or gains).
    """
    units = metrics.get("units") or {}
    secs = []
    if metrics.get("provenance"):
        secs.append(_case_section(metrics, units, note))
    if metrics.get("K") is not None:
        secs.append(_gains_section(metrics))
    return secs


def case_sections(metrics: Mapping, *, summary: str = "", notes: Sequence[str] = ()) -> list[Section]:
    """The sections of a case report: warnings, case, gains and certificate, metrics, other blocks, summary, provenance."""
    units = metrics.get("units") or {}
    secs = []
    warn = case_warnings(metrics, notes)
    if warn:
        secs.append(Section("Warnings", warn, css_class="warnings"))
    secs += case_overview_sections(metrics)
    secs.append(_metrics_section(metrics, units))
    secs.append(Section(FIGURES_TITLE, None))
    secs += _block_sections(metrics, units)
    if summary:
        secs.append(Section("Summary", summary, preformatted=True, note="summary.txt"))
    if metrics.get("provenance"):
        secs.append(provenance_section(metrics["provenance"]))
    return secs


def write_case_report(
    out_dir, metrics: Mapping, *, title: str, summary: str = "", notes: Sequence[str] = (), figures=None, files=None
) -> Path:
    """Write ``report.html`` of a case run into ``out_dir`` (see :func:`nonholo.report.write_report`).

    Parameters
    ----------
    out_dir : path
        The output folder.
    metrics : mapping
        The run's metrics.json dictionary (with ``units`` and ``provenance``).
    title : str
        The page's title (e.g. "nonholo paper: Section IV").
    summary : str
        The text of summary.txt, shown as it is.
    notes : sequence of str
        Extra warnings of the command.
    figures, files : sequence of path, optional
        The figures to embed (default: those among ``files``) and the files written (default: the folder's).
    """
    prov = metrics.get("provenance") or {}
    subtitle = " · ".join(
        str(x)
        for x in (
            prov.get("model") and f"model {prov.get('model')}",
            metrics.get("t_final") is not None and f"t_final = {metrics.get('t_final'):g} s",
            metrics.get("final_position_error") is not None and f"final position error {metrics['final_position_error']:.3g} m",
        )
        if x
    )
    return write_report(
        out_dir,
        title=title,
        subtitle=subtitle,
        badges=status_badges(metrics),
        sections=case_sections(metrics, summary=summary, notes=notes),
        figures=figures,
        files=files,
    )
