"""The storage of ``nonholo tune``'s studies: opening an Optuna storage, nonholo's record of a trial, the trials counted,
and the running trials of dead processes (docs/tuning.md, "Storage")."""

from __future__ import annotations

import math
import os
import socket
import warnings

from ..errors import InputError

__all__ = ["open_storage", "trial_attrs", "counted_trials", "counted", "alive", "fail_stale", "taken", "fingerprint", "check_resume"]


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


def fingerprint(scenario, controller, objective, quantile, constraints, draws, seed, space, fixed) -> dict:
    """What a study was made with (stored in the study; ``--resume`` compares it)."""
    return {
        "scenario": scenario.name,
        "sha256": scenario.provenance.get("sha256"),
        "contents": _contents(scenario),
        "controller": controller,
        "objective": objective,
        "quantile": quantile,
        "constraints": [c.text for c in constraints],
        "draws": int(draws),
        "seed": int(seed),
        "space": {p.name: [nan_to_none(p.low), nan_to_none(p.high), p.log, p.step, list(p.choices)] for p in space},
        "fixed": fixed,
    }


def _contents(scenario) -> str:
    """A digest of what the scenario runs (its resolved tables but ``[tune]``): an edit of comments or of ``[tune]``
    keeps it; an edit of the gains, plant, reference, … does not."""
    import hashlib
    import json

    doc = {k: v for k, v in scenario.resolved.items() if k != "tune"}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


def check_resume(study, fp: dict, resume: bool, where: str) -> None:
    """Record ``fp`` in a new study; refuse a study nonholo did not make, an existing one without ``resume``, or one made
    with another scenario, contents or settings."""
    have = study.user_attrs.get("nonholo")
    if have is None:
        if study.get_trials(deepcopy=False):
            raise InputError(f"{where} holds an Optuna study that nonholo tune did not make; use another --out or --storage")
        study.set_user_attr("nonholo", fp)
        return
    if not resume:
        raise InputError(f"{where} already holds a study of {have['scenario']!r}; add --resume to continue it, or use another --out")
    diff = [k for k in fp if k != "sha256" and have.get(k) != fp[k]]
    if "contents" not in have:  # a study begun before the digest was recorded: its contents cannot be compared
        diff = [k for k in diff if k != "contents"]
    if "contents" in diff and "scenario" not in diff:
        raise InputError(
            f"--resume: {where} holds a study of {have['scenario']!r} as it was when the study began; the file now runs "
            "something else (its gains, plant, reference or simulation changed): undo the edit, or tune it into another --out"
        )
    if diff:
        k = diff[0]
        raise InputError(
            f"--resume: {where} holds a study with {k} = {have.get(k)!r}, not {fp[k]!r} (another scenario or settings); "
            "resume it with its own settings or use another --out"
        )


def nan_to_none(v):
    """JSON-friendly: NaN and ±inf as None."""
    return None if isinstance(v, float) and not math.isfinite(v) else v
