"""The storage of ``nonholo tune``'s studies: opening an Optuna storage, nonholo's record of a trial, the trials counted,
and the running trials of dead processes (docs/tuning.md, "Storage")."""

from __future__ import annotations

import os
import socket
import warnings

from ..errors import InputError

__all__ = ["open_storage", "trial_attrs", "counted_trials", "counted", "alive", "fail_stale", "taken"]


def _optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)  # a failed trial's reason is in its row, not a log line
    return optuna


def open_storage(url: str, heartbeat: bool = True):
    """An Optuna storage: ``journal:PATH`` is a journal file, anything else an RDB URL (sqlite:///…, postgresql://…).

    ``heartbeat``: an RDB storage records a heartbeat of each running trial, so that a trial of a dead process on
    another machine is failed after a minute; a study in ``DIR/study.db`` is worked on by this machine's processes
    only, whose running trials :func:`fail_stale` checks by process id, so it goes without (a storage write and a
    thread less per trial).
    """
    optuna = _optuna()
    if url.startswith("journal:"):
        from optuna.storages.journal import JournalFileBackend

        path = url[len("journal:") :]
        if not path:
            raise InputError("--storage journal: needs a file, e.g. --storage journal:/shared/tune.log")
        return optuna.storages.JournalStorage(JournalFileBackend(path))
    kwargs = {"connect_args": {"timeout": 120}} if url.startswith("sqlite") else {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # the heartbeat (stale trials of a dead worker)
            beat = {"heartbeat_interval": 10, "grace_period": 60} if heartbeat else {}
            st = optuna.storages.RDBStorage(url, engine_kwargs=kwargs, **beat)
    except Exception as exc:  # sqlalchemy's many errors: a bad URL or an unreachable server
        raise InputError(
            f"--storage {url!r}: cannot open it ({type(exc).__name__}: {exc}); give sqlite:///PATH, an RDB URL or journal:PATH"
        ) from None
    if url.startswith("sqlite"):
        _sqlite_wal(st.engine)
    return st


def _sqlite_wal(engine) -> None:
    """SQLite in WAL mode with synchronous=NORMAL: a commit no longer waits for the disk (a trial makes ~20), and a
    killed process still loses nothing committed (only a crash of the machine could lose the last commits)."""
    from sqlalchemy import event

    def pragmas(conn, _record):
        cur = conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    event.listen(engine, "connect", pragmas)
    engine.dispose()  # the connections made so far reconnect with the pragmas


def trial_attrs(t) -> dict:
    """What nonholo recorded of a trial: its ``worker`` and the one ``nonholo`` attribute (one storage write per trial)."""
    return {**t.user_attrs, **(t.user_attrs.get("nonholo") or {})}


def counted_trials(study) -> list:
    """The trials a study has evaluated (complete, pruned, or failed with a reason), in trial order."""
    return counted(study.get_trials(deepcopy=False))


def counted(trials) -> list:
    S = _optuna().trial.TrialState
    return [t for t in trials if t.state in (S.COMPLETE, S.PRUNED) or (t.state == S.FAIL and trial_attrs(t).get("counted"))]


def alive(worker: str) -> bool:
    host, _, pid = (worker or "").rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return True  # another machine's: its heartbeat (RDB storages) decides
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_stale(study) -> int:
    """Mark RUNNING trials of dead processes on this machine as interrupted (not counted); their number."""
    optuna = _optuna()
    S = optuna.trial.TrialState
    n = 0
    for t in study.get_trials(deepcopy=False, states=(S.RUNNING,)):  # Optuna has no public face for another trial's state
        if not alive(trial_attrs(t).get("worker", "")):
            study._storage.set_trial_user_attr(t._trial_id, "nonholo", {"state": "interrupted"})
            study._storage.set_trial_state_values(t._trial_id, S.FAIL)
            n += 1
    return n


def taken(study, number: int, n_trials: int) -> bool:
    """Whether the trials ahead of trial ``number`` (counted, or running in a live process) already make ``n_trials``.

    Only a trial numbered ``n_trials`` or more can find them taken (fewer trials are ahead of it), so a study's first
    ``n_trials`` trials never read the storage here.
    """
    S = _optuna().trial.TrialState
    ahead = [t for t in study.get_trials(deepcopy=False) if t.number < number]
    busy = sum(1 for t in ahead if t.state == S.RUNNING and alive(trial_attrs(t).get("worker", "")))
    return len(counted(ahead)) + busy >= n_trials
