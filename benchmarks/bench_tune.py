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
* ``tune_trials_per_s`` — trials evaluated per second of the whole ``tune`` call (sampling, storage in SQLite, the
  LMI solves, the batches, without the output files), and ``tune_outside_engine_fraction`` — the share of that time
  not spent inside :func:`nonholo.compiled.run_batch` (with ``--workers N``, the share of the N processes' combined time).

The compiled core is built before anything is timed.  The last line printed is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path


def _study(scenario, out: Path, trials: int, draws: int, constraint: str, workers: int = 1):
    from nonholo.studies.tune import tune

    r = tune(scenario, out, trials=trials, draws=draws, seed=0, objective="iae", constraints=(constraint,), write=False, workers=workers)
    return r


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
    from nonholo.compiled import run_batch
    from nonholo.scenarios import find_scenario, load_scenario

    scenario = load_scenario(find_scenario("paper"))
    run_batch(scenario.case, n_runs=2)  # the compiled core loaded (or built) before timing
    tmp = Path(tempfile.mkdtemp(prefix="bench-tune-"))
    out: dict = {"trials": trials, "draws": draws, "workers": args.workers, "cpu_count": os.cpu_count()}
    try:
        for label, constraint in (("issue", "peak_torque<=0.7"), ("admissible", "peak_torque<=1.5")):
            r = _study(scenario, tmp / label, trials, draws, constraint, args.workers)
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
                "tune_trials_per_s": r.stats["tune_trials_per_s"],
                "tune_outside_engine_fraction": r.stats["outside_engine_fraction"],
                "wall_time_s": r.stats["wall_time_s"],
            }
            print(label, json.dumps(out[label]), flush=True)
        out["tune_trials_per_s"] = out["admissible"]["tune_trials_per_s"]
        out["tune_outside_engine_fraction"] = out["admissible"]["tune_outside_engine_fraction"]
        out["load_average"] = os.getloadavg()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
