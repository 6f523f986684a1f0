"""``nonholo tune``: certified gains tuned for the user's objective and constraints, on Optuna (docs/tuning.md).

A study is an Optuna study in ``DIR/study.db`` (SQLite) or ``--storage URL``
(an RDB URL, or ``journal:PATH`` for Optuna's journal file).  Each trial
samples the controller's space (:func:`nonholo.controllers.tuning.tuning_space`
narrowed by the scenario's ``[tune]`` table), gets its K and P from the LMI
(19) at its T and objective (solved once per value and machine: the disk cache
of :mod:`nonholo.synthesis.cache`), and runs the nominal case and M draws on the
batch engine, four trials per call (:mod:`nonholo.studies.tune_loop`, whose
sampler runs on an in-memory mirror of the study, and
:func:`nonholo.studies.tune_batch.evaluate_many`).
``trials`` counts the trials evaluated (complete, infeasible or failed with a
reason); an interrupted or killed trial is recorded as such, not counted, and
a resumed study runs until ``trials`` are counted.
"""

from __future__ import annotations

import multiprocessing
import time
import warnings
from pathlib import Path

from ..errors import InputError
from .tune_eval import LmiCache, TrialContext, _base, check_metric, controller_of, make_draws, parse_constraint, resolve_space
from .tune_loop import work
from .tune_outputs import TuningResult
from .tune_storage import _optuna, check_resume, counted_trials, fail_stale, fingerprint, open_storage, record_target, trial_attrs

__all__ = ["tune", "TuningResult", "TuneInterrupted", "SAMPLERS", "STUDY_FILE", "open_storage", "counted_trials", "trial_attrs"]

#: The samplers of ``--sampler`` (Optuna's).
SAMPLERS = ("tpe", "cmaes", "random")

#: The study's SQLite file in the output folder.
STUDY_FILE = "study.db"


class TuneInterrupted(KeyboardInterrupt):
    """Ctrl-C: ``result`` holds what the study had (it is kept and resumable with ``--resume``)."""

    def __init__(self, result):
        super().__init__("tuning interrupted")
        self.result = result


def _sampler(name: str, seed: int):
    optuna = _optuna()
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)  # constraints: Trial.set_constraint in the objective
    if name == "cmaes":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.RandomSampler(seed=seed)


def _lmi_cache(study) -> LmiCache:
    def load(k):
        return study.user_attrs.get(k)

    return LmiCache(load=load, save=lambda k, v: study.set_user_attr(k, v))


def _setup(scenario, controller, objective, quantile, constraints, draws, seed, table):
    """(context without the LMI store, space, fixed, constraints): every input checked before any run."""
    check_metric(objective, "objective")
    if quantile is not None and not (0.0 <= float(quantile) <= 1.0):
        raise InputError(f"--quantile {quantile!r}: give a number in [0, 1] (0.5: the median over the draws)")
    cons = tuple(c if not isinstance(c, str) else parse_constraint(c) for c in constraints)
    case = scenario.case
    space, fixed = resolve_space(controller_of(case, controller), case.assumption, table, case.blocks)
    if not space:
        raise InputError("nothing to tune: every parameter is fixed in [tune]; free one in [tune] parameters")
    d = make_draws(case, draws, seed, scenario)
    lmi_objective = scenario.resolved.get("synthesis", {}).get("objective", "min_gain")
    ctx = TrialContext(case, controller, fixed, lmi_objective, LmiCache(), d, objective, quantile, cons, scenario.solver)
    return ctx, space, fixed, cons


def _worker(spec: dict, ready) -> None:
    """A ``--workers`` process: load the scenario, say it is ready, and work on the shared study."""
    from ..scenarios import loads_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = loads_scenario(spec["text"], name=spec["name"], allow_code=spec["allow_code"])
    ctx, space, *_ = _setup(scenario, *spec["setup"])
    ctx = _with(ctx, spec["threads"])
    optuna = _optuna()
    storage = open_storage(spec["storage"])
    study = optuna.load_study(study_name=spec["study_name"], storage=storage)
    ctx = _with(ctx, spec["threads"], _lmi_cache(study))
    _base(ctx)  # the compiled core loaded before the trials start
    ready.release()
    try:
        work(study, ctx, space, _sampler(spec["sampler"], spec["seed"]), spec["trials"], spec["deadline"], None)
    except KeyboardInterrupt:
        pass


def _with(ctx, threads, lmi=None):
    import dataclasses

    return dataclasses.replace(ctx, threads=threads, lmi=lmi if lmi is not None else ctx.lmi)


#: Seconds to wait for the ``--workers`` processes to load the scenario and the compiled core before the trials start.
WORKER_START_TIMEOUT = 120.0


def _spawn(n: int, spec: dict) -> list:
    """Start ``n`` worker processes and wait until each is ready (or has died), so that all of them share the trials."""
    mp = multiprocessing.get_context("spawn")
    ready = mp.Semaphore(0)
    procs = [mp.Process(target=_worker, args=({**spec, "seed": spec["seed"] + 1 + i}, ready), daemon=False) for i in range(n)]
    for p in procs:
        p.start()
    end = time.time() + WORKER_START_TIMEOUT
    started = 0
    while started < n and time.time() < end and any(p.is_alive() for p in procs):
        started += bool(ready.acquire(timeout=0.5))
    return procs


def tune(
    scenario,
    out_dir,
    *,
    controller: str = "paper",
    trials: int = 100,
    objective: str = "iae",
    quantile: float | None = None,
    constraints=(),
    draws: int = 64,
    sampler: str = "tpe",
    seed: int = 0,
    storage: str | None = None,
    workers: int = 1,
    resume: bool = False,
    timeout: float | None = None,
    progress=None,
    write: bool = True,
) -> TuningResult:
    """Tune ``controller``'s gains on a loaded scenario; write the outputs into ``out_dir`` (see docs/tuning.md).

    Parameters
    ----------
    scenario : nonholo.scenarios.Scenario
        A paper-family scenario (its ``[tune]`` table narrows the space).
    out_dir : path
        Output folder: study.db (unless ``storage``), tuned.toml, trials.csv/.parquet, tuning.png, importance.png,
        metrics.json, report.html.
    controller : str
        One of ``nonholo compare``'s controllers but the kinematic ideal.
    trials : int
        Trials to evaluate (a resumed study runs until it has them).
    objective : str
        A metric of :data:`nonholo.studies.tune_eval.METRICS`, minimised: its mean over the draws (or ``quantile``).
    constraints : sequence of str or Constraint
        ``METRIC<=VALUE`` / ``METRIC>=VALUE``, met when every draw meets it and every draw converged.
    draws : int
        M draws per trial besides the nominal run: the scenario's ``[sweep]`` runs when it has one, else masses and
        inertias ±50 % and q(0) perturbed (:func:`nonholo.studies.tune_draws.make_draws`).
    sampler : {"tpe", "cmaes", "random"}
    seed : int
        Seed of the draws and the sampler.
    storage : str, optional
        RDB URL or ``journal:PATH`` (default ``sqlite:///DIR/study.db``).
    workers : int
        Processes working on the study (this one and ``workers − 1`` more).
    resume : bool
        Continue the study in the storage (refused if it is another scenario's or has other settings).
    timeout : float, optional
        Stop starting trials after this many seconds (the study is kept).
    progress : callable (done, total), optional
    write : bool
        Write the output files (``nonholo compare --tune`` keeps only the result).

    Returns
    -------
    TuningResult

    Raises
    ------
    InputError
        A bad controller, metric, constraint, bound, storage or a resume of another study (before any run).
    TuneInterrupted
        On Ctrl-C, with the result so far (outputs written).
    """
    _check_options(scenario, sampler, trials, workers, timeout)
    table = scenario.resolved.get("tune")
    ctx, space, fixed, cons = _setup(scenario, controller, objective, quantile, constraints, draws, seed, table)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    url = storage or f"sqlite:///{(out / STUDY_FILE).resolve()}"
    fp = fingerprint(scenario, controller, objective, quantile, cons, draws, seed, space, fixed)
    name = f"nonholo-tune:{scenario.name}:{controller}"
    study = _open_study(url, storage is not None, name, scenario.name, out, fp, resume)
    setup = (controller, objective, quantile, [c.text for c in cons], draws, seed, table)
    record_target(study, trials)
    run = {"workers": workers, "trials": trials, "sampler": sampler, "seed": seed, "timeout": timeout}
    return _run(scenario, study, url, ctx, space, fixed, out, setup, run, progress, write)


#: What writing the outputs (:mod:`~nonholo.studies.tune_outputs`) imports (about 1 s; pyarrow imports pandas on its first table): :func:`preload` imports
#: it while the trials run.
OUTPUT_MODULES = (
    "matplotlib.pyplot",
    "optuna.visualization.matplotlib",
    "optuna.importance",
    "pyarrow.parquet",
    "pandas",
    "nonholo.report",
)


#: What the first LMI solve imports (cvxpy, ~0.3–0.5 s; the study's first trial at an uncached T needs it).
LMI_MODULES = ("cvxpy",)


def _preload(gate, modules=OUTPUT_MODULES):
    """Import ``modules`` in a daemon thread, each while ``gate`` is open (the batch engine runs and has released the
    GIL), and return the :class:`~nonholo.studies.tune_record.Beside` doing it (its ``join`` imports the rest at
    once): the imports run beside the trials instead of in the trials' thread or after them.  An import that fails
    here fails again, reported, where it is needed."""
    import importlib

    from .tune_record import Beside

    def imported(name):
        def step():
            try:
                importlib.import_module(name)
            except Exception:  # reported by the same import in finish()
                pass

        return step

    return Beside([imported(n) for n in modules], gate, name="nonholo-tune-preload")


def _run(scenario, study, url, ctx, space, fixed, out, setup, run: dict, progress, write: bool) -> TuningResult:
    """Work on the study in this process and ``run["workers"] − 1`` more until it has its trials (or the timeout),
    then :func:`~nonholo.studies.tune_outputs.finish` it (on Ctrl-C too, raising :class:`TuneInterrupted`)."""
    from .tune_outputs import finish
    from .tune_record import Gate

    gate = Gate()
    lmi = LMI_MODULES if {"T", "objective"} & {p.name for p in space} else ()
    loading = _preload(gate, (*lmi, *(OUTPUT_MODULES if write else ()))) if lmi or write else None
    workers, trials = run["workers"], run["trials"]
    threads = None if workers == 1 else max(1, _cores() // workers)
    ctx = _with(ctx, threads, _lmi_cache(study))
    deadline = None if run["timeout"] is None else time.time() + float(run["timeout"])
    t0 = time.perf_counter()
    procs = []
    try:
        if workers > 1:
            spec = {
                "text": scenario.to_toml(),
                "name": scenario.name,
                "allow_code": bool(scenario.provenance.get("allow_code")),
                "setup": setup,
                **{"threads": threads, "storage": url, "study_name": study.study_name},
                **{"sampler": run["sampler"], "seed": run["seed"], "trials": trials, "deadline": deadline},
            }
            procs = _spawn(workers - 1, spec)
        work(study, ctx, space, _sampler(run["sampler"], run["seed"]), trials, deadline, progress, gate)
        for p in procs:
            p.join()
    except KeyboardInterrupt:
        for p in procs:
            p.join(timeout=30)
        if loading is not None:
            loading.join()
        result = finish(scenario, study, url, ctx, fixed, out, time.perf_counter() - t0, "interrupted", write)
        raise TuneInterrupted(result) from None
    status = "complete" if len(counted_trials(study)) >= trials else "timeout"
    if loading is not None:
        loading.join()
    return finish(scenario, study, url, ctx, fixed, out, time.perf_counter() - t0, status, write)


def _check_options(scenario, sampler: str, trials, workers, timeout) -> None:
    """Refuse a bad sampler, number of trials or workers, timeout, or a scenario of another family (one line each)."""
    if sampler not in SAMPLERS:
        raise InputError(f"--sampler {sampler!r}; valid: {', '.join(SAMPLERS)}")
    if int(trials) != trials or trials < 1:
        raise InputError(f"--trials {trials!r}: give a positive whole number")
    if int(workers) != workers or workers < 1:
        raise InputError(f"--workers {workers!r}: give a positive whole number of processes")
    if timeout is not None and not (timeout > 0):
        raise InputError(f"--timeout {timeout!r}: give a positive number of seconds")
    if scenario.family != "paper":
        raise InputError(
            f"nonholo tune needs a paper-family scenario (unicycle kinematics); {scenario.name!r} is of the {scenario.family!r} family"
        )


def _open_study(url: str, given: bool, name: str, scenario_name: str, out: Path, fp: dict, resume: bool):
    """The study ``name`` in the storage at ``url`` (created, or continued with ``resume``), its fingerprint checked
    and the running trials of dead processes failed; ``given``: ``--storage`` was given (else DIR/study.db)."""
    optuna = _optuna()
    st = open_storage(url)
    names = [s.study_name for s in optuna.get_all_study_summaries(st)]
    if name in names and not resume:
        raise InputError(f"{url} already holds the study {name!r}; add --resume to continue it, or use another --out")
    others = [n for n in names if n != name and n.startswith("nonholo-tune:")]
    if name not in names and others and not given:
        raise InputError(
            f"{out} holds the study {others[0]!r} (another scenario or controller), not {name!r}; tune {scenario_name!r} into another --out"
        )
    study = optuna.create_study(study_name=name, storage=st, direction="minimize", load_if_exists=True)
    check_resume(study, fp, resume, url)
    fail_stale(study, st)
    return study


def _cores() -> int:
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)
