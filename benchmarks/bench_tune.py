"""Benchmark: ``nonholo tune`` on the paper case, the study of issue 22's "Must show" (docs/tuning.md).

Run from the repository root::

    python benchmarks/bench_tune.py [--trials 200] [--draws 64] [--quick]

What is measured, on this machine (2 cores, shared: ``load_average`` is reported with the rates):

* the study of issue 22's Must-show, ``nonholo tune paper --trials 200 --objective iae --constraint peak_torque<=0.7``
  (64 draws, seed 0, TPE, the default search space): the tuned mean IAE against the default gains' on the same
  draws (``improvement``, ≥ 0.2 is the goal; the default gains miss the constraint on their worst draws and are
  compared all the same), or the closest trial when none meets the constraint;
* the same study with the constraint at the default gains' own worst draw (``peak_torque<=1.5``);
* every trial's K re-verified by :func:`nonholo.verify_gain` with its P (``all_certified``);
* ``tune_trials_per_s`` — trials per second of the whole ``tune`` call as ``nonholo tune`` makes it: opening
  DIR/study.db, the trials (sampling, the SQLite writes, the LMI solves or their disk cache, the batches) and every
  output file (tuned.toml and its run, trials.csv/.parquet, the two figures, metrics.json, report.html);
  ``tune_outside_engine_fraction`` — the share of that same wall time not spent inside
  :func:`nonholo.compiled.run_batch` (with ``--workers N``, of the N processes' combined time): the trials'
  batches and the batch of the scenario's gains on the same draws that the outputs compare with
  (``default_engine_s``; before 2026-12-24 that batch was counted outside the engine although it runs in it);
* ``loop_trials_per_s`` and ``loop_outside_engine_fraction`` — the same over the trial loop alone (what the
  command's summary line prints), and ``outputs_s`` — the rest of the call (the storage opened, the files written).

Each study's numbers are under its name (``issue``, ``admissible``); the top-level ``tune_trials_per_s``,
``tune_outside_engine_fraction``, ``loop_trials_per_s`` and ``loop_outside_engine_fraction`` are the issue
study's, the one issue 22's goal is on (≥ 10 trials/s, ≤ 30 % outside the engine).

The LMI solutions of the T grid are read from the disk cache (``$NONHOLO_CACHE_DIR/lmi``) when an earlier run
solved them, as the compiled core is: ``lmi_cached`` counts them (of 9; a first run solves them all, ~2 s).
The compiled core (the batch's and the single run's) is built before anything is timed.  The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
import warnings
from pathlib import Path


def _study(scenario, out: Path, trials: int, draws: int, constraint: str, workers: int = 1):
    """(the TuningResult, the wall time of the whole call, outputs written)."""
    from nonholo.studies.tune import tune

    t0 = time.perf_counter()
    r = tune(scenario, out, trials=trials, draws=draws, seed=0, objective="iae", constraints=(constraint,), workers=workers)
    return r, time.perf_counter() - t0


def _lmi_cached(scenario) -> int:
    """How many of the default T grid's 9 LMI solutions the disk cache holds (the others this run solves; an
    infeasible one, T = 0.9 with ``max_decay``, is never stored)."""
    from nonholo.controllers.tuning import tuning_space
    from nonholo.synthesis.cache import _path

    a = scenario.case.assumption
    t = next(p for p in tuning_space(scenario.case.controller, a) if p.name == "T")
    grid = [t.low + i * t.step for i in range(round((t.high - t.low) / t.step) + 1)]
    return sum(1 for T in grid if (p := _path(3, a.D, T, "max_decay")) is not None and p.is_file())


def _certified(out: Path, scenario) -> tuple[int, int]:
    """(trials with a K, of them certified by verify_gain with their P)."""
    import numpy as np
    import optuna

    from nonholo.studies.tune import trial_attrs
    from nonholo.synthesis import verify_gain

    study = optuna.load_study(study_name="nonholo-tune:paper:paper", storage=f"sqlite:///{out / 'study.db'}")
    a = scenario.case.assumption
    n = ok = 0
    for t in study.get_trials():
        g = trial_attrs(t).get("gains") or {}
        if g.get("K"):
            n += 1
            ok += bool(verify_gain(np.array(g["K"]), 3, a.D, g["T"], np.array(g["P"])).admissible)
    return n, ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--draws", type=int, default=64)
    ap.add_argument("--quick", action="store_true", help="20 trials, 16 draws (a smoke run)")
    ap.add_argument("--workers", type=int, default=1, help="processes on each study (the engine's threads are split between them)")
    args = ap.parse_args()
    trials, draws = (20, 16) if args.quick else (args.trials, args.draws)
    warnings.simplefilter("ignore")
    from nonholo.backends import simulate
    from nonholo.compiled import run_batch
    from nonholo.scenarios import find_scenario, load_scenario

    scenario = load_scenario(find_scenario("paper"))
    run_batch(scenario.case, n_runs=2)  # the compiled core loaded (or built) before timing
    simulate(scenario.case, 0.1, **scenario.simulate_options)  # and the single run's (tuned.toml's run)
    tmp = Path(tempfile.mkdtemp(prefix="bench-tune-"))
    out: dict = {"trials": trials, "draws": draws, "workers": args.workers, "cpu_count": os.cpu_count()}
    try:
        for label, constraint in (("issue", "peak_torque<=0.7"), ("admissible", "peak_torque<=1.5")):
            cached = _lmi_cached(scenario)
            r, call = _study(scenario, tmp / label, trials, draws, constraint, args.workers)
            procs = max(1, r.stats["workers"])
            n, ok = _certified(tmp / label, scenario)
            best = r.best or {}
            out[label] = {
                "constraint": constraint,
                "status": r.status,
                "counts": r.counts,
                "default_mean_iae": r.default["value"],
                "default_worst_peak_torque": r.default["constraints"].get(constraint),
                "best_mean_iae": best.get("value"),
                "best_params": best.get("params"),
                "best_worst_peak_torque": (best.get("constraints") or {}).get(constraint),
                "improvement": best.get("improvement"),
                "closest": None if r.closest is None else {k: r.closest[k] for k in ("number", "value", "reason", "params")},
                "trials_with_K": n,
                "all_certified": n == ok,
                "tune_trials_per_s": r.stats["trials_this_run"] / call,
                "tune_outside_engine_fraction": 1.0 - (r.stats["engine_time_s"] + r.stats.get("default_engine_s", 0.0)) / (call * procs),
                "loop_trials_per_s": r.stats["tune_trials_per_s"],
                "loop_outside_engine_fraction": r.stats["outside_engine_fraction"],
                "wall_time_s": call,
                "engine_time_s": r.stats["engine_time_s"],
                "outputs_s": call - r.stats["wall_time_s"],
                "lmi_cached": cached,
            }
            print(label, json.dumps(out[label]), flush=True)
        # The goal of issue 22 is on its own study: the top-level keys are the issue study's (the other's are under "admissible").
        for key in ("tune_trials_per_s", "tune_outside_engine_fraction", "loop_trials_per_s", "loop_outside_engine_fraction"):
            out[key] = out["issue"][key]
        out["load_average"] = os.getloadavg()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
