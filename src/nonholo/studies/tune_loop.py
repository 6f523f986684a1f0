"""The trial loop of ``nonholo tune``: Optuna's sampler on an in-memory mirror, the finished trials in the study's storage.

Optuna's ask/tell on an SQLite study costs about 55 ms of storage traffic per trial (each suggested parameter,
attribute and state change is its own transaction, and every read re-reads the running trials), as much as the
trial's 65 runs.  So the sampler runs on an in-memory study (:class:`Mirror`) holding a copy of the stored
study's finished trials, and a batch's trials reach the storage once they have run, each written finished in one
transaction through Optuna's public ``Study.add_trials`` (:mod:`nonholo.studies.tune_record`).  A worker copies
the other workers' finished trials into its mirror before each batch, and a resumed study starts from all of them.

Nothing is stored RUNNING: a killed process (SIGKILL, Ctrl-C) loses the batch it was running, at most
:data:`TRIALS_PER_BATCH` trials, and leaves the stored trials as they were; ``--resume`` runs the missing ones.
The storage numbers the trials as they are written, and the study's first N counted trials in that order are
its N (:func:`~nonholo.studies.tune_storage.counted`): before writing, a worker marks the trials beyond the N
still missing as ``surplus``; two workers that write their last batches at the same moment may both store
counted trials past N, and those, later in the numbering, are not counted.

Each batch asks up to :data:`TRIALS_PER_BATCH` trials and runs their draws in one engine call
(:func:`nonholo.studies.tune_batch.evaluate_many`).  The sampler is Optuna's as configured by
:func:`nonholo.studies.tune._sampler` (TPE without its constant liar: the batch's trials are each drawn from the
finished trials' model, with their own random draws).
"""

from __future__ import annotations

import datetime
import math
import os
import socket
import time
import uuid

from .tune_batch import evaluate_many
from .tune_record import finished_trial, store
from .tune_storage import _optuna, counted, trial_attrs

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
        self.run = uuid.uuid4().hex[:16]  # this process's trials carry it: they are in the mirror already
        self.seen: set[int] = set()  # numbers (in the stored study) of the trials mirrored or skipped

    def sync(self, trials) -> None:
        """Copy the stored trials that are finished, not this process's and not yet mirrored (complete and pruned:
        what samplers read)."""
        S = _optuna().trial.TrialState
        for t in trials:
            if t.number in self.seen or t.state not in (S.COMPLETE, S.PRUNED, S.FAIL):
                continue
            self.seen.add(t.number)
            if t.state == S.FAIL or trial_attrs(t).get("run") == self.run:
                continue
            frozen = _optuna().trial.create_trial(
                state=t.state, value=t.value, params=t.params, distributions=t.distributions, system_attrs=t.system_attrs
            )
            self.study.add_trial(frozen)

    def system_attrs(self, trial) -> dict:
        """What the sampler recorded on a mirrored trial (CMA-ES's state, the constraint)."""
        return dict(self.study.get_trials(deepcopy=False)[trial.number].system_attrs)


def _asked(mirror: Mirror, dists: dict, k: int) -> list:
    """Ask the mirror for ``k`` trials: [(the mirror's trial, when it was asked)]."""
    return [(mirror.study.ask(dists), datetime.datetime.now()) for _ in range(k)]


def _finished(mirror: Mirror, mt, started, out, ctx, worker: str, surplus: bool):
    """Tell the mirror how trial ``mt`` ended (its constraint, state and value) and return the stored trial: finished,
    with the worker, nonholo's record and the sampler's system attributes."""
    S = _optuna().trial.TrialState
    record, miss = _record(ctx, out)
    mt.set_constraint("nonholo", miss)  # nonholo's constraint (the sum of the misses; <= 0: met), for TPE
    value = None if out.state == "failed" else out.value
    ok = value is not None and math.isfinite(value)
    state, value = (S.COMPLETE, float(value)) if ok else (S.FAIL, None)
    mirror.study.tell(mt, value, state=state)
    attrs = mirror.system_attrs(mt)
    if surplus:  # the other workers stored the last of the N trials meanwhile: kept (FAIL, its value in the record), not counted
        record, state, value = {**record, "state": "surplus", "counted": False, "value": value}, S.FAIL, None
    user = {"worker": worker, "nonholo": {**record, "run": mirror.run}}
    return finished_trial(mt.params, mt.distributions, state, value, user, attrs, started)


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


def _batch(study, mirror: Mirror, ctx, dists: dict, k: int, n_trials: int, worker: str) -> int:
    """Ask a batch, evaluate it in one engine call and store its trials finished: the number stored.

    Nothing is stored until the batch has run: on Ctrl-C (or any error) its trials are lost, the study is as it was.
    """
    asked = _asked(mirror, dists, k)
    outs = evaluate_many(ctx, [dict(mt.params) for mt, _ in asked])
    room = n_trials - len(counted(study.get_trials(deepcopy=False), n_trials))  # the other workers' trials meanwhile
    trials = [
        _finished(mirror, mt, started, out, ctx, worker, i >= room) for i, ((mt, started), out) in enumerate(zip(asked, outs, strict=True))
    ]
    store(study, trials)
    return len(trials)


def work(study, ctx, space, sampler, n_trials: int, deadline, progress) -> None:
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

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C; the batch that was running is not stored (nothing of it is: no trial is left RUNNING).
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    mirror = Mirror(sampler)
    dists = {p.name: _distribution(p) for p in space}
    while True:
        trials = study.get_trials(deepcopy=False)
        done = len(counted(trials, n_trials))
        if progress is not None:
            progress(done, n_trials)
        if done >= n_trials or (deadline is not None and time.time() >= deadline):
            return
        mirror.sync(trials)
        stored = _batch(study, mirror, ctx, dists, min(TRIALS_PER_BATCH, n_trials - done), n_trials, worker)
        if progress is not None:
            for i in range(1, stored):  # one line per trial (the last is the loop's)
                progress(min(n_trials, done + i), n_trials)
