"""Building a :class:`~nonholo.results.SimulationResult` from the recorded states of either backend."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..models.friction import FrictionAdaptiveModel
from ..results.simulation_result import SimulationResult, provenance
from ..sensors import ForceSensor
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict
from .block_series import block_series
from .case import Case

__all__ = ["build_result", "case_summary", "STAT_KEYS"]

#: The keys of ``SimulationResult.stats``, the same for every backend (None where a backend has no such number).
STAT_KEYS = (
    "tracking_threshold",
    "backend",
    "execution",
    "method",
    "rtol",
    "atol",
    "nfev",
    "steps",
    "rejected",
    "samples",
    "control_rate_hz",
    "substeps",
    "delay_s",
    "wall_time_s",
    "record_time_s",
    "compile_time_s",
)


def case_summary(case: Case) -> dict:
    """Gains and synthesis figures of a case (K, P, T, D, ‖·‖∞, k1, …) for results and reports."""
    syn = case.synthesis
    cert = getattr(syn, "certificate", syn)
    g = case.controller.gains
    return {
        "K": np.asarray(g.K).tolist(),
        "P": np.asarray(g.P).tolist(),
        "T": float(case.assumption.T),
        "D": float(case.assumption.D),
        "hinf_norm": float(cert.hinf_norm),
        "k1": g.k1,
        "force_controllable": bool(case.controller.force_controllable),
        "force_gain": np.asarray(g.force_gain).tolist(),
        "true_parameters": true_parameters(case).tolist(),
        "payload": None
        if case.conditions.payload is None
        else {
            "time": case.conditions.payload.time,
            "true_parameters_after": case.conditions.payload.plant_after(case.plant).parameter_vector().tolist(),
        },
        "drive": "torque" if case.drive is None else "electric",
        "true_electrical_parameters": None if case.drive is None else case.drive.true_estimates(case.plant.n_inputs).tolist(),
        "adapted_parameters": [nm for nm, a in zip(case.plant.parameter_names, _adaptation_mask(case.controller)) if a],
        "composite": None if getattr(case.controller, "composite", None) is None else case.controller.composite.describe(),
        "measurement_noise": bool(case.conditions.has_noise),
    }


def true_parameters(case: Case) -> np.ndarray:
    """The plant's true β; with friction adaptation its (F_v, F_c) are the case's conditions' (docs/real_robot.md)."""
    plant = case.plant
    if isinstance(plant, FrictionAdaptiveModel):
        c = case.conditions
        plant = plant.with_friction(c.friction_viscous, c.friction_coulomb)
    return np.asarray(plant.parameter_vector(), dtype=float)


def _adaptation_mask(controller) -> list:
    """Which β̂ the controller adapts (all when it does not say)."""
    mask = getattr(controller, "adaptation_mask", None)
    return list(mask) if mask is not None else [True] * controller.model.n_params


def _empty_outputs(case: Case) -> dict:
    """The derived signals of a run that recorded nothing: every series with zero rows and its width."""
    plant = case.plant
    n, m, r = plant.n_coords, plant.n_constraints, plant.n_inputs
    electric = r if case.drive is not None else 0
    sizes = {
        "tau": r,
        "lam": m,
        "lam_desired": m,
        "lam_command": m,
        "y": n,
        "xi": 2,
        "constraint_residual": m,
        "q_desired": n,
        "x_desired": n,
        "lam_natural": m,
        "voltage": electric,
        "current_reference": electric,
        "regressor": 2 * plant.n_params,
    }
    out = {key: np.zeros((0, s)) for key, s in sizes.items()}
    out["V"] = np.zeros(0)
    out["V_e"] = np.zeros(0)
    return out


def _run_provenance(case: Case, *, t_final: float, solver, sampling, force_sensor) -> dict:
    """How the run was produced, with the force sensor's record when it is not ideal."""
    prov = provenance(case, t_final=t_final, solver=solver, sampling=sampling)
    ideal = force_sensor is None or bool(getattr(force_sensor, "ideal", False))
    prov["force_sensor"] = None if ideal else force_sensor_record(force_sensor)
    return prov


def build_result(
    case: Case,
    executor,
    ts,
    states,
    applied,
    status: RunStatus,
    message: str,
    stats: dict,
    *,
    t_final: float,
    solver,
    sampling,
    force_sensor,
) -> SimulationResult:
    """The SimulationResult of recorded (ts, states): every derived signal from the executor's recorder kernel.

    ``applied`` holds the held input ``tau`` (N, r) and ``lam_command`` of a
    sampled run (None for continuous control).
    """
    started = time.perf_counter()
    plant = case.plant
    n = plant.n_coords
    N = len(ts)
    ts = np.asarray(ts, dtype=float).reshape(N)
    states = np.asarray(states, dtype=float).reshape(N, -1 if N else executor.nz)  # a run that recorded nothing: 0 rows
    if N:
        out = executor.outputs(ts, states, None if applied is None else applied["tau"])
        if applied is not None:
            out["lam_command"] = np.asarray(applied["lam_command"], dtype=float).copy()
    else:
        out = _empty_outputs(case)
    if N and not np.all(np.isfinite(states)) and status is RunStatus.SUCCESS:
        status, message = RunStatus.NONFINITE, RunStatus.NONFINITE.describe()
    full = dict.fromkeys(STAT_KEYS)
    full.update(stats)
    full["samples"] = N
    full["tracking_threshold"] = TRACKING_THRESHOLD
    prov = _run_provenance(case, t_final=t_final, solver=solver, sampling=sampling, force_sensor=force_sensor)
    prov["backend"] = full["backend"]
    electric = electric_records(case, states)
    blocks, block_names = block_series(case, states, out.get("block_records", {}))
    result = SimulationResult(
        t=ts.copy(),
        q=states[:, :n].copy(),
        dq=states[:, n : 2 * n].copy(),
        lam=out["lam"],
        lam_desired=out["lam_desired"],
        lam_command=out["lam_command"],
        tau=out["tau"],
        beta_hat=states[:, 2 * n : 2 * n + plant.n_params].copy(),
        y=out["y"],
        xi=out["xi"],
        V=np.asarray(out["V"]).reshape(N),
        constraint_residual=out["constraint_residual"],
        q_desired=out["q_desired"],
        x_desired=out["x_desired"],
        status=status,
        message=message,
        stats=full,
        provenance=prov,
        case_summary=case_summary(case),
        names={**result_names(case), **({"blocks": block_names} if block_names else {})},
        voltage=out["voltage"],
        current_reference=out["current_reference"],
        V_e=np.asarray(out["V_e"]).reshape(N),
        regressor=out.get("regressor"),
        lam_natural=out.get("lam_natural"),
        block_series=blocks,
        **electric,
    )
    if status.ok and N and result.verdict is TrackingVerdict.NOT_CONVERGED:
        result = dataclasses.replace(result, message=f"{message}, but {not_converged_reason(result)}")
    result.stats["record_time_s"] = time.perf_counter() - started
    return result


def not_converged_reason(result: SimulationResult) -> str:
    """Why a run that reached t_final is not converged: its final error, or when it was last above the threshold."""
    thr, pe, window = result.tracking_threshold, float(result.position_error[-1]), result.convergence_window
    if not pe <= thr:
        return (
            f"the final position error {pe:.3g} m exceeds the tracking threshold {thr:g} m: the run did not track "
            "(tracking_status not_converged)"
        )
    t_end = float(result.t[-1])
    return (
        f"the position error was above the tracking threshold {thr:g} m until {result.settling_time:.4g} s, inside the final "
        f"{window:.4g} s window [{t_end - window:.4g}, {t_end:.4g}] s over which it must stay under it: the run did not stay "
        "tracked (tracking_status not_converged)"
    )


def result_names(case: Case) -> dict:
    """Labels of the records: names of q, τ, β and their units, and the chained states' units (for figures and tables).

    ``units`` maps "q", "tau", "beta" (the plant's :attr:`~nonholo.models.MechanicalModel.units`) and "x", "u"
    (the transform's ``chained_units`` and ``chained_input_units``; empty when the transform states none).
    """
    plant, transform = case.plant, case.controller.transform
    units = {kind: list(u) for kind, u in plant.units.items()}
    units["x"] = list(getattr(transform, "chained_units", ()) or ())
    units["u"] = list(getattr(transform, "chained_input_units", ()) or ())
    return {"q": plant.coordinate_names, "tau": plant.input_names, "beta": plant.parameter_names, "units": units}


def electric_records(case: Case, states: np.ndarray) -> dict:
    """The electric states of the records: i, i_f (N, r) and β̂_e (N, 3 r); (N, 0) each when torque-driven."""
    N, n, p, r = states.shape[0], case.plant.n_coords, case.plant.n_params, case.plant.n_inputs
    if case.drive is None:
        empty = np.zeros((N, 0))
        return {"current": empty, "current_filtered": empty.copy(), "electrical_estimates": empty.copy()}
    o = 2 * n + p
    return {
        "current": states[:, o : o + r].copy(),
        "current_filtered": states[:, o + r : o + 2 * r].copy(),
        "electrical_estimates": states[:, o + 2 * r : o + 5 * r].copy(),
    }


def force_sensor_record(sensor) -> dict:
    """The defining fields of a force sensor (for provenance)."""
    if not isinstance(sensor, ForceSensor):
        return {"type": type(sensor).__name__, "parameters": np.asarray(sensor.kernel_parameters(), float).tolist()}
    return {
        "bias": sensor.bias,
        "noise_std": sensor.noise_std,
        "bandwidth": sensor.bandwidth,
        "seed": sensor.seed,
        "components": sensor.components,
    }
