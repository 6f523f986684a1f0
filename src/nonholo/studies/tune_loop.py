"""The trial loop of ``nonholo tune``: Optuna's sampler on an in-memory mirror, the study's record in its storage.

Optuna's ask/tell on an SQLite study costs about 55 ms of storage traffic per trial (each suggested parameter,
attribute and state change is its own transaction, and every read re-reads the running trials), as much as the
trial's 65 runs.  So the sampler runs on an in-memory study (:class:`Mirror`) holding a copy of the stored
study's finished trials, and a batch's trials reach the storage in two writes
(:mod:`nonholo.studies.tune_record`): created RUNNING with their parameters and their worker (the storage numbers
them, which reserves them against the other workers), then closed with their nonholo record, their constraint and
their final state and value.  A worker copies the other workers' finished trials into its mirror before each
batch, and a resumed study starts from all of them.

Each batch asks up to :data:`TRIALS_PER_BATCH` trials and runs their draws in one engine call
(:func:`nonholo.studies.tune_batch.evaluate_many`).  The sampler is Optuna's as configured by
:func:`nonholo.studies.tune._sampler` (TPE without its constant liar: the batch's trials are each drawn from the
finished trials' model, with their own random draws).
"""

from __future__ import annotations

import contextlib
import datetime
import math
import os
import socket
import threading
import time
import warnings

from .tune_batch import evaluate_many
from .tune_record import Closing, record_of
from .tune_storage import _optuna, alive, counted, taken, trial_attrs

__all__ = ["Mirror", "work", "TRIALS_PER_BATCH"]

#: Trials asked at once and evaluated in one batch of k × (M + 1) runs.
TRIALS_PER_BATCH = 4


def _distribution(p):
    """The Optuna distribution of a :class:`~nonholo.controllers.tuning.TunableParameter` (a float on its bounds, log
    scale or grid; or a category)."""
    d = _optuna().distributions
    if p.categorical:
        return d.CategoricalDistribution(list(p.choices))
    return d.FloatDistribution(p.low, p.high, log=p.log and p.step is None, step=p.step)


class Mirror:
    """The sampler's in-memory study: the stored study's finished trials, and this process's trials as it asks them."""

    def __init__(self, sampler):
        optuna = _optuna()
        self.study = optuna.create_study(direction="minimize", sampler=sampler)
        self.seen: set[int] = set()  # numbers (in the stored study) of the trials mirrored

    def sync(self, trials) -> None:
        """Copy the stored trials that are finished and not yet mirrored (complete and pruned: what samplers read)."""
        S = _optuna().trial.TrialState
        for t in trials:
            if t.number in self.seen or t.state not in (S.COMPLETE, S.PRUNED):
                continue
            self.seen.add(t.number)
            frozen = _optuna().trial.create_trial(
                state=t.state, value=t.value, params=t.params, distributions=t.distributions, system_attrs=t.system_attrs
            )
            self.study.add_trial(frozen)

    def system_attrs(self, trial) -> dict:
        """What the sampler recorded on a mirrored trial (TPE's constant liar, CMA-ES's state, the constraint)."""
        return dict(self.study.get_trials(deepcopy=False)[trial.number].system_attrs)


class _Trial:
    """One trial of a batch: the mirror's trial and the stored one (id, number)."""

    def __init__(self, mirrored, trial_id: int, number: int, attrs: dict):
        self.mirrored, self.trial_id, self.number, self.attrs = mirrored, trial_id, number, attrs


def _ask(mirror: Mirror, dists: dict, worker: str):
    """(the mirror's new trial, its system attributes, the template of the stored trial: RUNNING, its parameters)."""
    optuna = _optuna()
    mt = mirror.study.ask(dists)
    attrs = mirror.system_attrs(mt)
    template = optuna.trial.FrozenTrial(
        number=-1,
        state=optuna.trial.TrialState.RUNNING,
        value=None,
        datetime_start=datetime.datetime.now(),
        datetime_complete=None,
        params=dict(mt.params),
        distributions=dict(mt.distributions),
        user_attrs={"worker": worker},
        system_attrs=attrs,
        intermediate_values={},
        trial_id=-1,
    )
    return mt, attrs, template


def _reserve(rec, mirror: Mirror, dists: dict, worker: str, k: int) -> list[_Trial]:
    """Ask the mirror for ``k`` trials and create them RUNNING in the storage (one transaction for an RDB storage:
    the storage numbers them, which reserves them against the other workers)."""
    asked = [_ask(mirror, dists, worker) for _ in range(k)]
    stored = rec.reserve([a[2] for a in asked])
    return [_Trial(mt, tid, number, attrs) for (mt, attrs, _), (tid, number) in zip(asked, stored, strict=True)]


def _closing(mirror: Mirror, t: _Trial, record: dict, value: float | None, miss: float | None) -> Closing:
    """What to store of a trial: its record, the constraint (set on the mirror's trial too), its state and value."""
    S = _optuna().trial.TrialState
    changed = {}
    if miss is not None:
        t.mirrored.set_constraint("nonholo", miss)
        changed = {k: v for k, v in mirror.system_attrs(t.mirrored).items() if t.attrs.get(k) != v}
    ok = value is not None and math.isfinite(value)
    return Closing(t.trial_id, record, changed, S.COMPLETE if ok else S.FAIL, float(value) if ok else None)


def _close(rec, mirror: Mirror, trials: list[_Trial], closings: list[Closing]) -> None:
    """Store the trials (one transaction for an RDB storage), then tell the mirror."""
    rec.close(closings)
    for t, c in zip(trials, closings, strict=True):
        mirror.study.tell(t.mirrored, c.value, state=c.state)
        mirror.seen.add(t.number)


def _record(ctx, out) -> tuple[dict, float]:
    """(the nonholo record of a trial's outcome, its constraint: the sum of the misses, <= 0 when met)."""
    violations = [c.violation(out.constraints[c.text]) if c.text in out.constraints else 1.0 for c in ctx.constraints]
    attrs = {
        "state": out.state,
        "reason": out.reason,
        "constraints": out.constraints,
        "constraint_values": [*violations, 0.0 if out.state != "infeasible" or out.violation == 0 else out.violation],
        "nominal": out.nominal,
        "gains": out.gains,
        "engine_s": out.engine_s,
        "duration_s": out.total_s,
        "counted": True,
    }
    # One Optuna constraint, the sum of the misses (each constraint's and the non-converged share; <= 0: met): TPE
    # ranks infeasible trials by that sum and samples around the feasible ones.
    miss = sum(max(0.0, v) if math.isfinite(v) else 1e300 for v in attrs["constraint_values"])
    return attrs, min(miss, 1e300)


def _interval(study, heartbeat: bool) -> float | None:
    """The heartbeat interval of an RDB storage opened with one (``--storage URL``); None for a journal file or
    DIR/study.db."""
    get = getattr(study._storage, "get_heartbeat_interval", None)
    return get() if heartbeat and get is not None else None


def _fail_stale(study, heartbeat: bool) -> None:
    """With a heartbeat: fail the running trials whose process stopped beating (another machine's, killed)."""
    if _interval(study, heartbeat) is not None:
        optuna = _optuna()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)


@contextlib.contextmanager
def _beating(study, heartbeat: bool, trials):
    """With a heartbeat: record one for each of ``trials`` now and every interval until the block ends (Optuna's
    ``optimize`` does the same for its trial)."""
    interval = _interval(study, heartbeat)
    if interval is None or not trials:
        yield
        return
    stop = threading.Event()

    def beat():
        while True:
            for t in trials:
                study._storage.record_heartbeat(t.trial_id)
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def _batch(study, rec, mirror, ctx, space, n_trials, k, worker, heartbeat) -> tuple[list, bool]:
    """Reserve up to ``k`` trials, evaluate them in one batch and store them: (the trials evaluated, surplus seen).

    On Ctrl-C (or any error) the batch's trials not yet stored are recorded as interrupted (not counted).
    """
    dists = {p.name: _distribution(p) for p in space}
    open_: list[_Trial] = []
    try:
        open_ = reserved = _reserve(rec, mirror, dists, worker, k)
        n = next((i for i, t in enumerate(reserved) if t.number >= n_trials and taken(study, t.number, n_trials)), len(reserved))
        batch, extra = reserved[:n], reserved[n:]
        if extra:  # another worker took the last trials: these are not counted
            _close(rec, mirror, extra, [_closing(mirror, t, {"state": "surplus"}, None, None) for t in extra])
            open_ = batch
        with _beating(study, heartbeat, batch):
            outs = evaluate_many(ctx, [dict(t.mirrored.params) for t in batch])
        closings = []
        for t, out in zip(batch, outs, strict=True):
            attrs, miss = _record(ctx, out)
            closings.append(_closing(mirror, t, attrs, None if out.state == "failed" else out.value, miss))
        _close(rec, mirror, batch, closings)
        open_ = []
    except BaseException:
        _interrupted(rec, mirror, open_)
        raise
    return batch, bool(extra)


def _interrupted(rec, mirror: Mirror, trials: list[_Trial]) -> None:
    """Record the batch's trials not yet stored as interrupted (not counted)."""
    try:
        _close(rec, mirror, trials, [_closing(mirror, t, {"state": "interrupted"}, None, None) for t in trials])
    except Exception:  # stored already (stopped inside the close): they stand; a RUNNING one is failed at the next start
        pass


def work(study, ctx, space, sampler, n_trials: int, deadline, progress, heartbeat: bool = False) -> None:
    """Run trials in this process until the study has ``n_trials`` counted (or the deadline passes).

    Parameters
    ----------
    study : optuna.Study
        The stored study (its storage is written to; its own sampler is not used).
    ctx : TrialContext
    space : sequence of TunableParameter
        The searched parameters.
    sampler : optuna.samplers.BaseSampler
        The sampler of this process's mirror.
    n_trials : int
        Counted trials the study must reach (with every worker's).
    deadline : float or None
        ``time.time()`` after which no batch starts.
    progress : callable (done, total) or None
    heartbeat : bool
        The storage was opened with a heartbeat (an RDB ``--storage``): record it for the running trials and fail
        the stale trials of dead processes.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C, once the batch's trials are recorded as interrupted (not counted).
    """
    S = _optuna().trial.TrialState
    worker = f"{socket.gethostname()}:{os.getpid()}"
    mirror = Mirror(sampler)
    rec = record_of(study)
    while True:
        _fail_stale(study, heartbeat)
        trials = study.get_trials(deepcopy=False)
        done = len(counted(trials))
        if progress is not None:
            progress(done, n_trials)
        if done >= n_trials or (deadline is not None and time.time() >= deadline):
            return
        busy = [t for t in trials if t.state == S.RUNNING and alive(trial_attrs(t).get("worker", ""))]
        free = n_trials - done - len(busy)
        if free <= 0:  # the other workers hold the last trials: wait for them (a new one would be surplus)
            time.sleep(0.2)
            continue
        mirror.sync(trials)
        batch, surplus = _batch(study, rec, mirror, ctx, space, n_trials, min(TRIALS_PER_BATCH, free), worker, heartbeat)
        if progress is not None:
            for i in range(1, len(batch)):  # one line per trial (the last is the loop's)
                progress(done + i, n_trials)
        if surplus:
            return
