"""The storage of ``nonholo tune``'s studies: opening an Optuna storage, nonholo's record of a trial, the trials counted,
and the running trials of dead processes (docs/tuning.md, "Storage")."""

from __future__ import annotations

import math
import os
import socket

from ..errors import InputError

__all__ = [
    "open_storage",
    "trial_attrs",
    "counted_trials",
    "counted",
    "record_target",
    "alive",
    "fail_stale",
    "fingerprint",
    "check_resume",
]

#: The study's user attribute holding the N of its last ``nonholo tune`` run: :func:`counted_trials` counts up to it.
TARGET_ATTR = "nonholo:trials"


def _optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)  # a failed trial's reason is in its row, not a log line
    return optuna


def open_storage(url: str):
    """An Optuna storage: ``journal:PATH`` is a journal file, anything else an RDB URL (sqlite:///…, postgresql://…).

    No heartbeat: ``nonholo tune`` stores its trials finished (:mod:`~nonholo.studies.tune_record`), so no trial of a
    dead process is left RUNNING to be failed.
    """
    optuna = _optuna()
    if url.startswith("journal:"):
        from optuna.storages.journal import JournalFileBackend

        path = url[len("journal:") :]
        if not path:
            raise InputError("--storage journal: needs a file, e.g. --storage journal:/shared/tune.log")
        return optuna.storages.JournalStorage(JournalFileBackend(path))
    kwargs = _sqlite_kwargs(url)
    try:
        st = optuna.storages.RDBStorage(url, engine_kwargs=kwargs)
    except Exception as exc:  # sqlalchemy's many errors: a bad URL or an unreachable server
        raise InputError(
            f"--storage {url!r}: cannot open it ({type(exc).__name__}: {exc}); give sqlite:///PATH, an RDB URL or journal:PATH"
        ) from None
    if "connect_args" in kwargs:  # a SQLite URL left to SQLAlchemy: the pragmas from its next connections on
        _sqlite_wal(st.engine)
    return st


def _sqlite_wal(engine) -> None:
    """:data:`SQLITE_PRAGMAS` on the engine's connections from now on (SQLAlchemy's public ``connect`` event)."""
    from sqlalchemy import event

    def pragmas(conn, _record):
        cur = conn.cursor()
        for pragma in SQLITE_PRAGMAS:
            cur.execute(pragma)
        cur.close()

    event.listen(engine, "connect", pragmas)
    engine.dispose()  # the connections made so far reconnect with the pragmas


#: The pragmas of every connection to a SQLite study: WAL with synchronous=NORMAL, so a commit no longer waits for
#: the disk (a trial makes one, the new study's tables ~30), and a killed process still loses nothing committed (only
#: a crash of the machine could lose the last commits).
SQLITE_PRAGMAS = ("PRAGMA journal_mode=WAL", "PRAGMA synchronous=NORMAL")


def _sqlite_kwargs(url: str) -> dict:
    """SQLAlchemy's ``create_engine`` arguments for ``url``: for a SQLite file, a ``creator`` (SQLAlchemy's public
    argument) that connects with a 120 s busy timeout and :data:`SQLITE_PRAGMAS`, from the first connection on (the
    study's tables are created with them); the other RDBs: none."""
    if not url.startswith("sqlite"):
        return {}
    import sqlite3

    from sqlalchemy.engine import make_url

    u = make_url(url)
    if u.query or not u.database or u.database == ":memory:" or u.database.startswith("file:"):
        return {"connect_args": {"timeout": 120}}  # left to SQLAlchemy (options in the URL, in memory)
    path = u.database

    def connect():
        conn = sqlite3.connect(path, timeout=120, check_same_thread=False)
        for pragma in SQLITE_PRAGMAS:
            conn.execute(pragma)
        return conn

    return {"creator": connect}


def trial_attrs(t) -> dict:
    """What nonholo recorded of a trial: its ``worker`` and the one ``nonholo`` attribute (one storage write per trial)."""
    return {**t.user_attrs, **(t.user_attrs.get("nonholo") or {})}


def counted_trials(study) -> list:
    """The trials a study has evaluated (complete, pruned, or failed with a reason), in trial order: the first N,
    N the study's target (:func:`record_target`; all of them in a study without one)."""
    return counted(study.get_trials(deepcopy=False), study.user_attrs.get(TARGET_ATTR))


def counted(trials, limit: int | None = None) -> list:
    """The counted trials of ``trials`` (in trial order), the first ``limit`` of them: two workers that store their
    last batches at the same moment may both store counted trials past N, and those, later in the numbering, are
    not counted."""
    S = _optuna().trial.TrialState
    out = [t for t in trials if t.state in (S.COMPLETE, S.PRUNED) or (t.state == S.FAIL and trial_attrs(t).get("counted"))]
    return out if limit is None else sorted(out, key=lambda t: t.number)[: int(limit)]


def record_target(study, n_trials: int) -> None:
    """Record the N of this run in the study (:func:`counted_trials` counts up to it; a ``--resume`` with another N
    replaces it)."""
    study.set_user_attr(TARGET_ATTR, int(n_trials))


def alive(worker: str) -> bool:
    host, _, pid = (worker or "").rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return True  # another machine's: not known here
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fail_stale(study, storage) -> int:
    """Mark RUNNING trials of dead processes on this machine as interrupted (not counted); their number.

    ``nonholo tune`` no longer leaves RUNNING trials (it stores them finished); these are a study's of an earlier
    version.  Optuna's ``Study`` has no public way to change a trial it did not ask, so this goes through the public
    methods of the study's ``storage`` (the one it was opened with), the trial found by the study's id and its number.
    """
    S = _optuna().trial.TrialState
    n = 0
    running = study.get_trials(deepcopy=False, states=(S.RUNNING,))
    if not running:
        return 0
    sid = storage.get_study_id_from_name(study.study_name)
    for t in running:
        if not alive(trial_attrs(t).get("worker", "")):
            tid = storage.get_trial_id_from_study_id_trial_number(sid, t.number)
            storage.set_trial_user_attr(tid, "nonholo", {"state": "interrupted"})
            storage.set_trial_state_values(tid, S.FAIL)
            n += 1
    return n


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
