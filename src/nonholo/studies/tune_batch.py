"""Several tuning trials in one batch: their M + 1 runs each, side by side in one :func:`~nonholo.compiled.run_batch` call.

A trial is a controller (its certified gains) and blocks over the draws of
:mod:`nonholo.studies.tune_draws`; what differs from the base case is passed
per run as packed values (``run_batch(values=...)``), so trials that keep the
loop's structure share one compiled case and one call: the engine runs
``k × (M + 1)`` runs at once instead of ``k`` calls of ``M + 1``.  Each run is
computed alone, so a trial's numbers do not depend on the trials beside it
(:func:`nonholo.studies.tune_eval.evaluate` gives the same to the last bit).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..compiled.batch import run_batch
from ..compiled.values import named_values, resolve_values
from ..errors import InputError, SynthesisError
from .tune_eval import METRICS, TrialContext, TrialOutcome, _base, _outcome, _trial_blocks, evaluate, trial_controller

__all__ = ["evaluate_many"]


@dataclass(frozen=True)
class _Rows:
    """One trial's rows of a shared batch (what :func:`~nonholo.studies.tune_eval._outcome` reads of a BatchResult)."""

    metrics: dict
    converged: np.ndarray
    success: np.ndarray


def _per_run(value, n: int) -> bool:
    return isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n


def _stack_inputs(inputs: dict, codes: list[dict], cc) -> dict:
    """The draws' run_batch inputs repeated once per trial, with each trial's packed values (codes → (runs, size))."""
    n, k = int(inputs["n_runs"]), len(codes)
    out = {"n_runs": n * k}
    for key, v in inputs.items():
        if key in ("n_runs", "values"):
            continue
        v = np.asarray(v) if isinstance(v, (list, tuple)) else v
        out[key] = np.concatenate([v] * k) if _per_run(v, n) else v
    union = sorted({c for trial in codes for c in trial})
    if union:
        rows = {}
        for c in union:
            o, size = cc.layout.cfg[c]
            base = np.tile(cc.cfg[o : o + size], (n, 1))
            rows[c] = np.concatenate([np.asarray(trial.get(c, base), dtype=float).reshape(n, size) for trial in codes])
        out["values"] = named_values(rows)
    return out


def _prepare(ctx: TrialContext, cc, values: dict):
    """(codes of the trial's packed values over the draws', certificate info) or a TrialOutcome to report at once
    (its LMI failed) or None (its parameters change the loop's structure: run alone)."""
    t0 = time.perf_counter()
    try:
        ctrl, tblocks, cert = trial_controller(ctx, values)
    except (SynthesisError, InputError) as exc:
        return TrialOutcome("failed", math.nan, {}, math.inf, {}, {}, str(exc), 0.0, time.perf_counter() - t0)
    d = ctx.draws
    blocks = _trial_blocks(cc, ctrl, tblocks, d.n_runs)
    if blocks is None:
        return None
    drawn = resolve_values(d.inputs.get("values"), cc.layout.cfg, "tune draws")
    return {**drawn, **blocks}, cert, time.perf_counter() - t0


def evaluate_many(ctx: TrialContext, values: list[dict], engine=contextlib.nullcontext) -> list[TrialOutcome]:
    """:func:`~nonholo.studies.tune_eval.evaluate` of several trials, their runs in one batch (one engine call).

    Parameters
    ----------
    ctx : TrialContext
    values : list of dict
        Each trial's parameter values.
    engine : callable returning a context manager, optional
        Entered around the engine call (:meth:`nonholo.studies.tune_record.Gate.engine`: background work runs then).

    Returns
    -------
    list of TrialOutcome
        In the order of ``values``; ``engine_s`` is the batch's engine time shared equally by its trials,
        ``total_s`` the trial's own preparation plus its share of the batch.
    """
    cc = _base(ctx)
    prepared = [_prepare(ctx, cc, v) for v in values]
    out: list = [None] * len(values)
    batch = []
    for i, (p, v) in enumerate(zip(prepared, values, strict=True)):
        if p is None:
            out[i] = evaluate(ctx, v)  # its own compiled case
        elif isinstance(p, TrialOutcome):
            out[i] = p
        else:
            batch.append(i)
    if not batch:
        return out
    d = ctx.draws
    t0 = time.perf_counter()
    inputs = _stack_inputs(d.inputs, [prepared[i][0] for i in batch], cc)
    with engine():
        te = time.perf_counter()
        b = run_batch(cc, solver=ctx.solver, metrics_on="grid", threads=ctx.threads, chunk=inputs["n_runs"], **inputs)
        engine_s = (time.perf_counter() - te) / len(batch)
    share = (time.perf_counter() - t0) / len(batch)
    n = d.n_runs
    for j, i in enumerate(batch):
        s = slice(j * n, (j + 1) * n)
        rows = _Rows({m: np.asarray(b.metrics[m])[s] for m in METRICS}, b.converged[s], b.success[s])
        o = _outcome(ctx, rows, prepared[i][1], engine_s, time.perf_counter())
        out[i] = dataclasses.replace(o, total_s=prepared[i][2] + share)
    return out
