"""The batch engine: many compiled runs of one case, in parallel over the cores."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..simulation.executor import RESULT_INDEX
from ..simulation.options import RecordOptions, SolverOptions
from ..simulation.scipy_backend import finite_horizon
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window
from .batch_chunks import CHUNK_SECONDS, CHUNKSIZE, _batch_grids, _run_chunks, _run_sampled_chunks, _sampled_arguments, _threads  # noqa: F401
from .batch_inputs import _apply_blocks, _batch_inputs, _batch_seeds, apply_gains, batch_values, perturb, run_seed  # noqa: F401
from .batch_result import NO_VERDICT, SCALAR_METRICS, BatchInterrupted, BatchResult, batch_verdicts, verdict_name  # noqa: F401
from .core import check_method, compile_case

__all__ = ["BatchResult", "BatchInterrupted", "perturb", "run_batch", "batch_verdicts", "NO_VERDICT", "CHUNK_SECONDS"]

_RES = RESULT_INDEX


def _check_batch_options(metrics_on, decimate, max_steps, tracking_threshold, progress, chunk) -> None:
    """Refuse malformed batch options before any run."""
    if metrics_on not in ("steps", "grid"):
        raise InputError(f"metrics_on={metrics_on!r}; expected 'steps' or 'grid'")
    if int(decimate) != decimate or decimate < 1:
        raise InputError(f"decimate={decimate!r} must be a positive integer")
    if int(max_steps) != max_steps or max_steps < 1:
        raise InputError(f"max_steps={max_steps!r} must be a positive integer")
    if isinstance(tracking_threshold, bool) or not isinstance(tracking_threshold, (int, float, np.integer, np.floating)):
        raise InputError(f"tracking_threshold={tracking_threshold!r} must be a positive distance in m")
    if not (math.isfinite(tracking_threshold) and tracking_threshold > 0):
        raise InputError(f"tracking_threshold={tracking_threshold!r} must be a positive finite distance in m")
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable (runs_done, n_runs) -> None, got {type(progress).__name__}")
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1):
        raise InputError(f"chunk={chunk!r} must be a positive integer (runs per chunk) or None")


def _batch_result(cc, Z0, CFG, out, rec_t, tracking_threshold, interrupted, t_final) -> BatchResult:
    """The BatchResult of the filled result rows (metrics NaN where a run failed or did not run)."""
    RES, REC, ZF = out["RES"], out["REC"], out["ZF"]
    n, p = cc.structure.n, cc.structure.p
    status = RES[:, _RES["status"]].astype(np.int64)
    ran = status != RunStatus.INTERRUPTED.code
    ok = status == RunStatus.SUCCESS.code
    t_end = np.where(ran, RES[:, _RES["t_end"]], np.nan)

    def nanif(a):
        return np.where(ok, a, np.nan)

    metrics = {
        "final_position_error": nanif(RES[:, _RES["final_position"]]),
        "final_heading_error": nanif(RES[:, _RES["final_heading"]]),
        "final_chained_error": nanif(RES[:, _RES["final_chained"]]),
        "peak_torque": np.where(ran, RES[:, _RES["peak"]], np.nan),
        "settling_time": nanif(RES[:, _RES["settling"]]),
        "iae": nanif(RES[:, _RES["iae"]]),
        "rms_position_error": nanif(np.sqrt(RES[:, _RES["ise"]] / np.where(t_end > 0, t_end, np.nan))),  # √(∫pe² dt / t_end), m
        "control_energy": np.where(ran, RES[:, _RES["energy"]], np.nan),
        "t_end": t_end,
        "nfev": RES[:, _RES["nfev"]].astype(np.int64),
        "steps": RES[:, _RES["steps"]].astype(np.int64),
        "rejected": RES[:, _RES["rejected"]].astype(np.int64),
        "estimates": np.where(ok[:, None], ZF[:, 2 * n : 2 * n + p], np.nan),
        "settling_threshold": float(tracking_threshold),
    }
    verdict = batch_verdicts(
        status, metrics["final_position_error"], tracking_threshold, settling_time=metrics["settling_time"], t_final=t_final
    )
    messages = tuple(_messages(status, t_end, metrics, verdict, tracking_threshold, t_final))
    traj = None
    if rec_t is not None:
        traj = {"t": rec_t, "q": REC[:, :, :n], "dq": REC[:, :, n : 2 * n], "beta_hat": REC[:, :, 2 * n : 2 * n + p]}
    stats = {"backend": "compiled", "nfev_total": int(metrics["nfev"].sum()), "compiled_core": cc.core.key}
    plant = cc.case.plant
    return BatchResult(
        metrics=metrics,
        status=status,
        messages=messages,
        final_state=ZF,
        inputs={"initial_state": Z0, "cfg": CFG},
        trajectories=traj,
        stats=stats,
        names={"q": plant.coordinate_names, "beta": plant.parameter_names, "units": {k: list(v) for k, v in plant.units.items()}},
        verdict=verdict,
        tracking_threshold=float(tracking_threshold),
        partial=interrupted,
        t_final=float(t_final),
    )


def run_batch(
    case,
    *,
    n_runs: int | None = None,
    initial_states=None,
    q0=None,
    dq0=None,
    plant_parameters=None,
    initial_estimates=None,
    gains: dict | None = None,
    t_final: float | None = None,
    solver: SolverOptions = SolverOptions(),
    record: RecordOptions = RecordOptions(),
    keep_trajectories: bool = False,
    decimate: int = 10,
    metrics_on: str = "steps",
    threads: int | None = None,
    max_steps: int | None = None,
    tracking_threshold: float = TRACKING_THRESHOLD,
    progress=None,
    chunk: int | None = None,
    seeds=None,
    values: dict | None = None,
    blocks: dict | None = None,
) -> BatchResult:
    """Run many compiled simulations of one case with different inputs, in parallel.

    Every run is the continuous closed loop of ``case`` integrated like
    :func:`~nonholo.compiled.simulate_compiled`; what is not given per run is
    taken from the case.  Runs are distributed over numba's threads
    (``numba.set_num_threads`` or ``threads``); a run that fails (non-finite
    state, divergence bound, too small a step, more than ``max_steps``) is
    reported in ``status`` / ``messages`` and does not affect the others.
    Each run also gets a tracking verdict (``BatchResult.verdict``): a run
    that reached t_final but whose position error was above
    ``tracking_threshold`` at an observed instant of the final window
    (:func:`nonholo.status.convergence_window`) is *not converged*, and its
    message says so.

    The runs go to the compiled core in chunks of about
    :data:`CHUNK_SECONDS` of work each (compiled code cannot be interrupted
    inside a chunk), so Ctrl-C is honoured between chunks: the batch then
    raises :class:`BatchInterrupted` whose ``result`` holds the finished runs
    (``partial`` True, the others with status ``interrupted``).  The chunking
    does not change the results: each run is computed alone.

    Parameters
    ----------
    case : Case or CompiledCase
        The case to vary.
    n_runs : int, optional
        Number of runs (else the length of the per-run arrays).
    initial_states : array_like (N, 2n), optional
        (q(0), q̇(0)) of each run; or give ``q0`` (N, n) and/or ``dq0`` (N, n).
    plant_parameters : array_like (N, len(plant.kernel_parameters())), optional
        The true plant's kernel parameters of each run (the controller's
        model keeps the case's: the adaptive law does not know them).
    initial_estimates : array_like (N, p), optional
        β̂(0) of each run.
    gains : dict, optional
        Per-run controller gains: ``k1`` (N,), ``K`` (N, n−1), ``P``
        (N, n−1, n−1), ``damping`` (K_e), ``adaptation`` (Γ), ``force_gain``
        (K_λ); scalars and diagonals are expanded, validity is checked as
        in ``ControllerGains.build``.
    t_final : float, optional
        Horizon, s (default ``case.t_final``).
    solver : SolverOptions
        Method (RK45, DOP853 or RK23), tolerances, max_step, Baumgarte gain.
    record : RecordOptions
        ``divergence_bound``; ``interval`` sets the metric grid and, times
        ``decimate``, the trajectory grid.
    keep_trajectories : bool
        Also return q, q̇, β̂ of every run every ``record.interval · decimate`` s.
    decimate : int
        Trajectory sampling in record intervals.
    metrics_on : {"steps", "grid"}
        Where peak torque and settling time are evaluated: at the accepted
        integrator steps (free) or on the ``record.interval`` grid by dense
        output (the samples :meth:`SimulationResult.metrics` uses; about one
        extra right-hand side per grid point).
    threads : int, optional
        Number of threads for this call (default: numba's current setting).
    max_steps : int, optional
        Step limit per run (default ``solver.max_steps``).
    tracking_threshold : float
        Position error (m) a converged run stays at or under over the final window
        (:func:`nonholo.status.convergence_window`); the settling time is measured against it.
    progress : callable (runs_done, n_runs) -> None, optional
        Called after each chunk.
    chunk : int, optional
        Runs per chunk (default: sized from the measured speed to about
        :data:`CHUNK_SECONDS` of work, at least one run per thread).
    seeds : array_like of int (N,), optional
        Noise seed of each run (sensor noise, noise disturbance); default
        :func:`~nonholo.compiled.batch_inputs.run_seed` ``(case.conditions.seed, i)``
        for run i, a SplitMix64 hash of both (not ``seed + i``).
    values : dict of str to array_like, optional
        Per-run packed values by option name (:data:`nonholo.compiled.values.VALUE_NAMES`:
        ``conditions.torque_limit``, ``conditions.friction_viscous``, ``conditions.noise_q_std``,
        ``plant.beta``, ``conditions.payload.plant_parameters``, ``safeguards.leakage_centre``, …) or a
        block's ``<block>.<parameter>``, each of shape (N, size), or (N,): one number per run, the same in
        every slot of the block. They are written after ``plant_parameters`` and ``gains``;
        ``conditions.seed`` is set by ``seeds``. Values are in the packed form the loop reads (the units of
        :class:`~nonholo.loop.structure.Layout`) and are not checked beyond their shape and not being NaN
        (±inf is allowed: ``conditions.torque_limit``, ``conditions.payload.time``): the caller packs them as
        the objects and blocks do (``condition_values``). A value whose code the case's structure compiled out (the
        conditions' when ``case.conditions`` is ideal, the safeguards' without safeguards) has no effect.
        The old two-letter codes (``TL``, ``FV``, …) are accepted for one release, with a DeprecationWarning.
    blocks : dict of str to array_like, optional
        Deprecated (one release, DeprecationWarning): ``values`` under its old name, keyed by the old codes.

    Returns
    -------
    BatchResult

    Raises
    ------
    BatchInterrupted
        On KeyboardInterrupt between chunks, with the partial result.

    Notes
    -----
    With a digital controller (``case.conditions.control_rate``) every run
    is the sampled-data loop :func:`nonholo.loop.sampled.zoh` (its metrics
    at the control instants; ``solver`` and ``metrics_on`` do not apply, and
    trajectories are not kept).
    """
    cc = compile_case(case, warm=())
    t_final = finite_horizon(cc.case.t_final if t_final is None else t_final)
    method = check_method(solver)
    max_steps = solver.max_steps if max_steps is None else max_steps
    _check_batch_options(metrics_on, decimate, max_steps, tracking_threshold, progress, chunk)
    named = batch_values(cc, values, blocks)
    sizes = {int(np.shape(v)[0]) for v in named.values() if np.ndim(v) >= 1}
    n_runs = sizes.pop() if n_runs is None and len(sizes) == 1 else n_runs  # the number of runs from the values too
    Z0, CFG = _batch_inputs(cc, n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, gains)
    _apply_blocks(cc, CFG, named)
    rec_t, met_t = _batch_grids(t_final, record, keep_trajectories, decimate, metrics_on)
    N, nz = Z0.shape
    out = {
        "RES": np.zeros((N, len(RESULT_INDEX))),
        "REC": np.full((N, len(rec_t), nz), np.nan) if keep_trajectories else np.zeros((N, 0, nz)),
        "ZF": np.full((N, nz), np.nan),
    }
    out["RES"][:, _RES["status"]] = RunStatus.INTERRUPTED.code  # overwritten by every run that runs
    _batch_seeds(cc, CFG, seeds)
    args = (float(solver.rtol), float(solver.atol), float(solver.max_step), 0.0, int(max_steps), float(record.divergence_bound))
    sampled = _sampled_arguments(cc, t_final, record, keep_trajectories)
    with _threads(threads) as n_threads:
        if sampled is None:
            wall, n_chunks, interrupted = _run_chunks(
                cc, method, t_final, Z0, CFG, args, rec_t, met_t, out, n_threads, chunk, progress, float(tracking_threshold)
            )
        else:
            wall, n_chunks, interrupted = _run_sampled_chunks(
                cc, sampled, Z0, CFG, out, n_threads, chunk, progress, float(tracking_threshold)
            )
            method = "RK4-ZOH"
    result = _batch_result(cc, Z0, CFG, out, rec_t if keep_trajectories else None, tracking_threshold, interrupted, t_final)
    result.stats.update(
        method=method,
        rtol=solver.rtol,
        atol=solver.atol,
        t_final=t_final,
        threads=n_threads,
        wall_time_s=wall,
        runs_per_s=int(np.count_nonzero(result.status != RunStatus.INTERRUPTED.code)) / wall if wall > 0 else math.inf,
        chunks=n_chunks,
        metrics_on=metrics_on,
        max_steps=int(max_steps),
    )
    if interrupted:
        raise BatchInterrupted(result)
    return result


def _messages(status, t_end, metrics, verdict, threshold, t_final):
    """One message per run: the integrator's outcome, and whether a run that reached t_final stayed tracked."""
    done = RunStatus.SUCCESS.summary
    not_conv = TrackingVerdict.NOT_CONVERGED.code
    window = convergence_window(t_final)
    pes, settle = metrics["final_position_error"].tolist(), metrics["settling_time"].tolist()
    for c, t, pe, ts, v in zip(status.tolist(), t_end.tolist(), pes, settle, verdict.tolist(), strict=True):
        if c == RunStatus.SUCCESS.code:
            if v == not_conv and not pe <= threshold:
                yield (
                    f"{done}, but the final position error {pe:.3g} m exceeds the tracking threshold {threshold:g} m: "
                    "the run did not track (verdict not_converged)"
                )
            elif v == not_conv:
                yield (
                    f"{done}, but the position error was above the tracking threshold {threshold:g} m until {ts:.4g} s, inside the "
                    f"final {window:.4g} s window over which it must stay under it: the run did not stay tracked (verdict not_converged)"
                )
            elif v == TrackingVerdict.DIVERGED.code:
                yield f"{done}, but the final position error is not finite (verdict diverged)"
            else:
                yield done
        elif c == RunStatus.INTERRUPTED.code:
            yield RunStatus.INTERRUPTED.describe()
        else:
            yield RunStatus.from_code(c).describe(t)
