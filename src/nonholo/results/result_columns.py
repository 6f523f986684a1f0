"""The recorded series of a result with their units and descriptions, and the units of its metrics.

The one list behind ``SimulationResult.columns``, ``schema``, ``to_csv`` and ``to_pandas``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..units import input_metric_units, rate_unit
from .io import atomic_write_json, atomic_write_text

__all__ = [
    "result_series",
    "record_units",
    "metric_units_of",
    "electrical_names",
    "residual_unit",
    "series_frame",
    "write_series_csv",
    "schema_path",
]


def residual_unit(force_unit: str) -> str:
    """The unit of a row of J q̇ whose constraint force is in ``force_unit`` (their product is a power, W)."""
    return {"N": "m/s", "N·m": "rad/s"}.get(force_unit, "")


def electrical_names(r: int) -> list[str]:
    """``L1, R1, kb1, L2, …``: the labels of the electrical estimates of ``r`` motors (motor j = input j)."""
    return [f"{name}{j + 1}" for j in range(r) for name in ("L", "R", "kb")]


def result_series(result) -> list[tuple[str, np.ndarray, str, str]]:
    """(column name, 1-D series (N,), unit, description) of every recorded series of ``result``, in the CSV's order."""
    qn = result.names.get("q") or [f"q{i}" for i in range(result.q.shape[1])]
    tn = result.names.get("tau") or [f"tau{i}" for i in range(result.tau.shape[1])]
    bn = result.names.get("beta") or [f"beta{i}" for i in range(result.beta_hat.shape[1])]
    u = result.units
    rows = [("t", result.t, "s", "time")]
    for i, nme in enumerate(qn):
        rows.append((nme, result.q[:, i], u["q"][i], f"coordinate {nme} of the plant"))
        rows.append((f"d{nme}", result.dq[:, i], rate_unit(u["q"][i]), f"velocity of {nme}"))
        rows.append((f"{nme}_desired", result.q_desired[:, i], u["q"][i], f"reference {nme}_d(t)"))
    for i in range(result.y.shape[1]):
        rows.append((f"y{i + 1}", result.y[:, i], u["x"][i], f"chained tracking error x{i + 1} - x{i + 1}_d"))
    for i in range(2):
        rows.append((f"xi{i + 1}", result.xi[:, i], u["u"][i], f"xi{i + 1} = u{i + 1} - u{i + 1}* (eq. 21)"))
    for i, nme in enumerate(tn):
        rows.append((nme, result.tau[:, i], u["tau"][i], f"input {nme}"))
    for i, nme in enumerate(bn):
        rows.append((f"{nme}_hat", result.beta_hat[:, i], u["beta"][i], f"estimate of the parameter {nme}"))
    for j in range(result.lam.shape[1]):
        sfx = "" if result.lam.shape[1] == 1 else str(j + 1)
        unit = u["lambda"][j]
        rows.append((f"lambda{sfx}", result.lam[:, j], unit, f"constraint force lambda{sfx}"))
        rows.append((f"lambda{sfx}_desired", result.lam_desired[:, j], unit, f"force reference lambda{sfx}_d"))
        rows.append((f"constraint_residual{sfx}", result.constraint_residual[:, j], residual_unit(unit), f"row {j + 1} of J(q) dq"))
        if result.lam_natural.shape[1] == result.lam.shape[1]:
            what = f"lambda{sfx} the motion alone imposes (no commanded input)"
            rows.append((f"lambda{sfx}_natural", result.lam_natural[:, j], unit, what))
    rows.append(("V", result.V, "", "Lyapunov function (23) (mixed units: no single unit)"))
    if result.electric:
        for j in range(result.current.shape[1]):
            rows.append((f"current{j + 1}", result.current[:, j], "A", f"motor current i{j + 1}"))
            rows.append((f"current{j + 1}_reference", result.current_reference[:, j], "A", f"reference current i{j + 1}*"))
            rows.append((f"current{j + 1}_filtered", result.current_filtered[:, j], "A", f"filtered command i_f{j + 1}"))
            rows.append((f"voltage{j + 1}", result.voltage[:, j], "V", f"applied motor voltage v{j + 1}"))
        for i, nme in enumerate(electrical_names(result.current.shape[1])):
            unit = {"L": "H", "R": "Ω", "kb": "V·s/rad"}[nme.rstrip("0123456789")]
            rows.append((f"{nme}_hat", result.electrical_estimates[:, i], unit, f"estimate of the motor parameter {nme}"))
        rows.append(("V_e", result.V_e, "", "extended Lyapunov function (E9) (mixed units)"))
    for key, info in result.names.get("blocks", {}).items():  # the blocks' states and record columns
        what = "state in z" if info["kind"] == "state" else "record column"
        for i, (label, unit) in enumerate(zip(info["labels"], info["units"])):
            rows.append(
                (f"{key.split('.')[0]}.{label}", result.block_series[key][:, i], unit, f"block {key.split('.')[0]}: {what} {label}")
            )
    return rows


def metric_units_of(result) -> dict[str, object]:
    """Units of the keys of ``result.metrics()`` (a list for a per-parameter or per-row entry; "" for a pure number)."""
    u = result.units
    lam = u["lambda"][0] if len(set(u["lambda"])) == 1 else u["lambda"]
    out = {
        "tracking_threshold": "m",
        "convergence_window": "s",
        "t_final": "s",
        "T": "",
        "D": "",
        "hinf_norm": "",
        "final_position_error": "m",
        "final_heading_error": u["q"][2] if len(u["q"]) > 2 else "rad",
        "final_chained_error": "(mixed: " + ", ".join(x or "-" for x in u["x"]) + ")",
        "settling_time": "s",
        "settling_threshold": "m",
        "estimates": u["beta"],
        "true_parameters": u["beta"],
        "true_parameters_after_payload": u["beta"],
        "iae": "m·s",
        "rms_position_error": "m",
        **input_metric_units(u["tau"]),
        "lambda_final": lam,
        "lambda_desired": lam,
        "lambda_error_final": lam,
        "lambda_natural_final": lam,
        "lambda_error_predicted": lam,
        "max_constraint_residual": residual_unit(lam if isinstance(lam, str) else lam[0]),
        "wall_time_s": "s",
        "t_reached": "s",
        "estimate_errors": "",
        "excitation_window": "s",
        "excitation_min_eigenvalue": "(Φ units)²·s",
        "information_min_eigenvalue": "(Φ units)²·s",
        "information_condition_number": "",
    }
    if result.electric:
        r = result.current.shape[1]
        out.update(
            peak_voltage="V",
            peak_current="A",
            final_current_error="A",
            electrical_estimates=["H", "Ω", "V·s/rad"] * r,
            true_electrical_parameters=["H", "Ω", "V·s/rad"] * r,
        )
    return out


def record_units(result) -> dict:
    """Units of ``result``'s records by kind ("q", "tau", "beta", "x", "u", "lambda"; see ``SimulationResult.units``)."""
    given = result.names.get("units") or {}
    n, r, p, m = result.q.shape[1], result.tau.shape[1], result.beta_hat.shape[1], result.lam.shape[1]
    out = {}
    for kind, size in (("q", n), ("tau", r), ("beta", p), ("x", n), ("u", 2), ("lambda", m)):
        u = list(given.get(kind) or ())
        out[kind] = u if len(u) == size else (["N"] * m if kind == "lambda" else [""] * size)
    return out


def series_frame(result):
    """``result``'s records as a pandas DataFrame with their units, descriptions and names in ``attrs``."""
    from .io import import_pandas

    pd = import_pandas()
    df = pd.DataFrame(result.columns())
    schema = result.schema()
    df.attrs["units"] = {k: v["unit"] for k, v in schema.items()}
    df.attrs["descriptions"] = {k: v["description"] for k, v in schema.items()}
    df.attrs["names"] = {
        "q": list(result.names.get("q", ())),
        "tau": list(result.names.get("tau", ())),
        "beta": list(result.names.get("beta", ())),
        "units": result.units,
    }
    return df


def write_series_csv(result, path, *, schema: bool = True) -> Path:
    """Write every series of ``result`` to ``path`` as CSV, atomically, and its schema beside it (``SimulationResult.to_csv``)."""
    cols = result.columns()
    names = list(cols)
    data = np.column_stack([cols[k] for k in names])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    path = atomic_write_text(path, buf.getvalue())
    if schema:
        atomic_write_json(schema_path(path), {"file": path.name, "format": "csv", "columns": result.schema()})
    return path


def schema_path(csv_path) -> Path:
    """The schema sidecar of a CSV file: ``timeseries.csv`` → ``timeseries.schema.json``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".schema.json")
