"""The trial loop of ``nonholo tune``: Optuna's sampler on an in-memory mirror, the finished trials in the study's storage.

Optuna's ask/tell on an SQLite study costs about 55 ms of storage traffic per trial (each suggested parameter,
attribute and state change is its own transaction, and every read re-reads the running trials), as much as the
trial's 65 runs.  So the sampler runs on an in-memory study (:class:`Mirror`) holding a copy of the stored
study's finished trials, and a batch's trials reach the storage once they have run, each written finished in one
transaction through Optuna's public ``Study.add_trials`` (:mod:`nonholo.studies.tune_record`), by a thread that
writes only while the next batch is in the engine (:class:`~nonholo.studies.tune_record.Writer` and its
:class:`~nonholo.studies.tune_record.Gate`: the engine has released the GIL then, so the writes' Python does not slow
the sampler's and the trials' own).  A worker copies the other workers' finished
trials into its mirror before each batch, and a resumed study starts from all of them.

Nothing is stored RUNNING: a process killed with SIGKILL loses the batch it was running and the trials of the batch
before not yet written (at most 2 × :data:`TRIALS_PER_BATCH` trials), and leaves the stored trials as they were;
on Ctrl-C the batch being written is stored first.  ``--resume`` runs the missing trials.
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
import signal
import socket
import threading
import time
import uuid

from .tune_batch import evaluate_many
from .tune_record import Gate, Writer, finished_trial
from .tune_storage import _optuna, counted, trial_attrs

__all__ = ["Mirror", "SigintLatch", "work", "TRIALS_PER_BATCH"]

#: Trials asked at once and evaluated in one batch of k × (M + 1) runs.
TRIALS_PER_BATCH = 4


class SigintLatch:
    """Ctrl-C that cannot be lost in the trial loop.

    Python's handler raises KeyboardInterrupt wherever the main thread is, and where Python ignores exceptions (a
    finaliser, a weakref callback such as SQLAlchemy's ``InstanceState._cleanup``) it is printed and dropped: the study
    then ran on to its end.  Inside this context the handler raises it as Python's does and also latches it, so
    :meth:`check` raises it again at the loop's next safe point.  Only Python's default handler is replaced (a
    caller's own is left alone), and only in the main thread (signals reach no other).
    """

    def __init__(self) -> None:
        self.hit = False
        self._previous = None

    def __enter__(self) -> SigintLatch:
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.hit = True
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise the latched Ctrl-C (KeyboardInterrupt), if there was one."""
        if self.hit:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> bool:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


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


#: Counted trials still missing below which a worker re-reads the study before storing a batch (other workers'
#: trials meanwhile make this batch's surplus) and stores its batches in the foreground (the count is then exact).
END_GAME = 8 * TRIALS_PER_BATCH


def _batch(study, writer: Writer, gate: Gate, mirror: Mirror, ctx, dists: dict, k: int, done: int, n_trials: int, worker: str) -> None:
    """Ask a batch, evaluate it in one engine call (``gate`` open meanwhile: the batch before is written then) and hand
    its trials, finished, to ``writer``.

    Nothing of the batch is stored before it has run: on Ctrl-C (or any error) during the run, its trials are lost.
    """
    asked = _asked(mirror, dists, k)
    outs = evaluate_many(ctx, [dict(mt.params) for mt, _ in asked], gate.engine)
    writer.join()  # the batch before is stored
    room = k
    if n_trials - done <= END_GAME:  # the other workers' trials meanwhile
        room = n_trials - len(counted(study.get_trials(deepcopy=False), n_trials))
    trials = [
        _finished(mirror, mt, started, out, ctx, worker, i >= room) for i, ((mt, started), out) in enumerate(zip(asked, outs, strict=True))
    ]
    writer.submit(trials)


def work(study, ctx, space, sampler, n_trials: int, deadline, progress, gate: Gate | None = None) -> None:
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
    gate : Gate, optional
        Opened around each engine call (the caller's background work waits for it too); a new one by default.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C, once the batch being written is stored; the batch that was running is not (nothing of it is: no
        trial is left RUNNING).
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    mirror = Mirror(sampler)
    dists = {p.name: _distribution(p) for p in space}
    gate = gate if gate is not None else Gate()
    writer, shown = Writer(study, gate), None
    with SigintLatch() as latch:  # a Ctrl-C a callback swallowed is raised at the next batch
        try:
            while True:
                latch.check()
                trials = study.get_trials(deepcopy=False)
                done = len(counted(trials, n_trials))
                if writer.busy and n_trials - done <= 2 * TRIALS_PER_BATCH:
                    writer.join()  # near the end: count this process's last batches once stored
                    continue
                if progress is not None:  # one line per stored trial
                    for i in range(done if shown is None else min(shown + 1, done), done + 1):
                        progress(i, n_trials)
                    shown = done
                if done >= n_trials or (deadline is not None and time.time() >= deadline):
                    return
                mirror.sync(trials)
                _batch(study, writer, gate, mirror, ctx, dists, min(TRIALS_PER_BATCH, n_trials - done), done, n_trials, worker)
        except BaseException:
            writer.join(raise_error=False)  # the evaluated batch being written is kept
            raise
        finally:
            writer.join()
