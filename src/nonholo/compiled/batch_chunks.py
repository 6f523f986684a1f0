"""Running a batch on the compiled core chunk by chunk (Ctrl-C honoured between chunks), in numba's threads."""

from __future__ import annotations

import contextlib
import threading
import time

import numba
import numpy as np

from ..errors import InputError
from ..simulation.options import ZeroOrderHold
from ..simulation.scipy_backend import check_delay, sampled_steps

#: Serialises parallel batches (numba's workqueue threading layer is not re-entrant).
_PARALLEL_LOCK = threading.Lock()

#: Runs handed to a thread at a time: dynamic scheduling keeps the cores busy
#: when some runs are much more expensive than others (e.g. a diverging run).
CHUNKSIZE = 0


@contextlib.contextmanager
def _threads(threads):
    limit = numba.config.NUMBA_NUM_THREADS
    if threads is not None and (int(threads) != threads or not 1 <= threads <= limit):
        raise InputError(f"threads={threads!r} must be an integer in [1, {limit}] (numba.config.NUMBA_NUM_THREADS)")
    with _PARALLEL_LOCK:
        old = numba.get_num_threads()
        if threads is not None:
            numba.set_num_threads(int(threads))
        old_chunk = numba.set_parallel_chunksize(CHUNKSIZE)
        try:
            yield numba.get_num_threads()
        finally:
            numba.set_parallel_chunksize(old_chunk)
            numba.set_num_threads(old)


def _grid(t_final: float, dt: float) -> np.ndarray:
    k = int(round(t_final / dt))
    return np.linspace(0.0, t_final, k + 1) if k >= 1 else np.array([0.0, t_final])


def _batch_grids(t_final, record, keep_trajectories, decimate, metrics_on):
    """(trajectory instants, metric instants); empty arrays when not wanted."""
    rec_t = _grid(t_final, record.interval * decimate) if keep_trajectories else np.zeros(0)
    met_t = _grid(t_final, record.interval) if metrics_on == "grid" else np.zeros(0)
    return rec_t, met_t


def _run_chunks(cc, method, t_final, Z0, CFG, args, rec_t, met_t, out, n_threads, chunk, progress, thr):
    """Run the batch chunk by chunk (Ctrl-C is honoured between chunks); returns (wall time, chunks, interrupted).

    ``thr`` (m) is the tracking threshold the core's settling time is measured against."""
    fn = cc.function(f"batch_{method}")
    N = Z0.shape[0]
    RES, REC, ZF = out["RES"], out["REC"], out["ZF"]
    n_chunks, interrupted = 0, False
    t0 = time.perf_counter()
    try:
        cc.warm(f"batch_{method}")  # compile or load before the first chunk (not interruptible inside)
        t0 = time.perf_counter()
        done, size = 0, (int(chunk) if chunk is not None else 2 * n_threads)
        while done < N:
            a, b = done, min(N, done + size)
            tc = time.perf_counter()
            fn(t_final, Z0[a:b], CFG[a:b], *args, thr, rec_t, REC[a:b], met_t, RES[a:b], ZF[a:b])
            elapsed = time.perf_counter() - tc
            done, n_chunks = b, n_chunks + 1
            if chunk is None:
                size = _next_chunk(b - a, elapsed, n_threads)
            if progress is not None:
                progress(done, N)
    except KeyboardInterrupt:
        interrupted = True
    return time.perf_counter() - t0, n_chunks, interrupted


def _run_sampled_chunks(cc, sampled, Z0, CFG, out, n_threads, chunk, progress, thr):
    """:func:`_run_chunks` for the digital controller (zoh_many); ``sampled`` = (n_steps, h, substeps, lag, phase, bound)."""
    n_steps, h, sub, lag, phase, bound = sampled
    fn = cc.function("zoh_many")
    N, nz = Z0.shape
    r, m = cc.structure.r, cc.structure.m
    n_chunks, interrupted = 0, False
    t0 = time.perf_counter()
    try:
        done, size = 0, (int(chunk) if chunk is not None else 2 * n_threads)
        while done < N:
            a, b = done, min(N, done + size)
            c = b - a
            tc = time.perf_counter()
            fn(
                n_steps, h, sub, n_steps + 1, bound, thr, lag, phase, Z0[a:b], CFG[a:b],
                np.zeros((c, lag + 2, r)), np.zeros((c, 0)), np.zeros((c, 0, nz)), np.zeros((c, 0, r)), np.zeros((c, 0, m)),
                out["RES"][a:b], out["ZF"][a:b],
            )  # fmt: skip
            elapsed = time.perf_counter() - tc
            done, n_chunks = b, n_chunks + 1
            if chunk is None:
                size = _next_chunk(c, elapsed, n_threads)
            if progress is not None:
                progress(done, N)
    except KeyboardInterrupt:
        interrupted = True
    return time.perf_counter() - t0, n_chunks, interrupted


def _sampled_arguments(cc, t_final, record, keep_trajectories):
    """(n_steps, h, substeps, lag, phase, bound) of a digital controller's batch, or None for continuous control."""
    cond = cc.case.conditions
    if not cond.sampled:
        return None
    if keep_trajectories:
        raise InputError(
            "keep_trajectories is not available with a digital controller (conditions.control_rate); simulate single runs to record them"
        )
    sampling = ZeroOrderHold(rate=cond.control_rate, substeps=cond.control_substeps)
    n_steps, h, _ = sampled_steps(t_final, sampling, record)
    lag, phase = cond.delay_steps(h)
    check_delay(lag, phase, h, n_steps)
    return n_steps, h, int(cond.control_substeps), lag, phase, float(record.divergence_bound)


#: Wall time (s) of work handed to the compiled core at a time: Ctrl-C is honoured between chunks.
CHUNK_SECONDS = 0.2
#: At most this many runs a chunk: a chunk's full parameter rows are materialised (8·len(cfg) bytes a run), and
#: a few hundred runs already keep every thread busy for far longer than the call costs.
MAX_CHUNK_RUNS = 1024


def _next_chunk(last: int, elapsed: float, n_threads: int) -> int:
    """Runs in the next chunk: about CHUNK_SECONDS of work at the last chunk's speed, growing at most 4× at a time."""
    if elapsed <= 0:
        return min(4 * last, MAX_CHUNK_RUNS)
    target = int(last * CHUNK_SECONDS / elapsed)
    return max(n_threads, min(4 * last, target, MAX_CHUNK_RUNS))
