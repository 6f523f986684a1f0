"""The argument parser of the ``nonholo`` command line (:func:`build_parser`): its commands and their options."""

from __future__ import annotations

import argparse

from ..cases import BUILTIN_MODELS
from ..controllers.baselines import BASELINES
from ..version import __version__
from . import convergence
from .export import add_export_parser
from .options import (
    _animate_options,
    _cluster_options,
    _finite,
    _format_option,
    _Formatter,
    _gain,
    _horizon,
    _mismatch,
    _Parser,
    _q0_std,
    _runs,
    _seed,
    _std,
    _study_defaults,
    _threads,
    _tolerance,
    _voltage,
)
from .tune import add_compare_tune_options, add_tune_parser

#: The controllers of nonholo compare (nonholo.studies.compare.CONTROLLERS).
_CONTROLLER_NAMES = (*BASELINES, "kinematic")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="nonholo", description="Motion/force tracking control of nonholonomic mechanical systems.", formatter_class=_Formatter
    )
    parser.add_argument("--version", action="version", version=f"nonholo {__version__}")
    sub = parser.add_subparsers(
        dest="command", required=True, metavar="{paper,car,run,compare,scenarios,sweep,study,animate,models,tune,export-c}"
    )

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help, formatter_class=_Formatter)

    p = _paper_command(command)
    c = _car_command(command)
    add_tune_parser(command)  # nonholo tune: cli/tune.py
    k = _compare_command(command)
    s = _run_command(command)
    command("scenarios", "list the shipped scenarios (the names nonholo run accepts)")
    w = _sweep_command(command)
    for figures in (p, c, k, s, w):
        _format_option(figures)
    for one in (p, c, s):
        convergence.add_require_convergence(one)
    convergence.add_require_convergence(k, "any controller's run (or any mismatch draw)")
    convergence.add_require_convergence(w, "any run of the sweep")
    _study_command(command)
    _animate_options(command("animate", "animate a saved result: the robot (body, wheels, heading), its desired point and trail"))
    command("models", "list the built-in models (the names --model and model= accept)")
    add_export_parser(command)  # nonholo export-c: cli/export.py
    return parser


def _paper_command(command) -> argparse.ArgumentParser:
    """``nonholo paper``."""
    p = command("paper", "reproduce Section IV of the paper into an output folder")
    p.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    p.add_argument("--t-final", type=_horizon, default=20.0, help="horizon in s")
    p.add_argument(
        "--gain", type=_gain, default="lmi", help="'lmi' (solve (19)), 'paper' (printed K) or 'k1,k2' (e.g. --gain -1.1388,-1.5583)"
    )
    p.add_argument("--objective", default="min_gain", choices=["min_gain", "feasibility", "max_decay"], help="LMI objective")
    p.add_argument(
        "--model",
        choices=list(BUILTIN_MODELS),
        default=argparse.SUPPRESS,
        help="plant model, a name of 'nonholo models' (default: 'wheeled', or 'wheeled-full' with --actuation full)",
    )
    p.add_argument(
        "--actuation",
        choices=["wheels", "full"],
        default=argparse.SUPPRESS,
        help="two wheel torques, or with an input along J^T (default: wheels, or what --model has)",
    )
    p.add_argument("--force-gain", type=_finite, default=argparse.SUPPRESS, help="force feedback gain K_lambda (default: 0.36)")
    p.add_argument(
        "--drive",
        choices=["torque", "electric"],
        default=argparse.SUPPRESS,
        help="torque inputs (the paper's), or DC motors driven by voltages (docs/electric.md; adds currents, voltages, a comparison) (default: torque)",
    )
    p.add_argument(
        "--voltage-limit",
        type=_voltage,
        default=argparse.SUPPRESS,
        help="supply voltage of the motors in V, with --drive electric (default: none)",
    )
    p.add_argument("--rtol", type=_tolerance, default=1e-8, help="relative tolerance of the integrator")
    p.add_argument("--atol", type=_tolerance, default=1e-10, help="absolute tolerance of the integrator")
    p.add_argument(
        "--backend", default="scipy", choices=["scipy", "compiled"], help="simulation backend (compiled: numba, cached after the first run)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument(
        "--plant",
        choices=["ideal", "mujoco"],
        default="ideal",
        help="the ideal-constraint simulation, or a MuJoCo robot beside it (needs nonholo[mujoco]; docs/mujoco.md)",
    )
    return p


def _car_command(command) -> argparse.ArgumentParser:
    """``nonholo car``."""
    c = command("car", "simulate the car-like robot (4-D chained form) into an output folder")
    c.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    c.add_argument("--t-final", type=_horizon, default=20.0, help="horizon in s")
    c.add_argument("--path", default="sine", choices=["sine", "lane-change"], help="reference path y = f(x)")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return c


def _compare_command(command) -> argparse.ArgumentParser:
    """``nonholo compare``."""
    k = command("compare", "the paper's controller against the baselines under a scenario's conditions (docs/baselines.md)")
    k.add_argument("scenario", metavar="SCENARIO", help="a paper-family scenario file, or the name of a shipped one")
    k.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    k.add_argument(
        "--controllers",
        default=None,
        help="comma-separated names (default: all): "
        + ", ".join(_CONTROLLER_NAMES)
        + ", or module:Class, a controller block of yours (docs/blocks.md; needs --allow-code)",
    )
    k.add_argument(
        "--mismatch", type=_mismatch, default=0, help="draws of the mismatch study (±50 %% in m and I0, perturbed q(0)); 0: none"
    )
    k.add_argument("--seed", type=_seed, default=0, help="seed of the mismatch draws (>= 0)")
    k.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's)")
    k.add_argument(
        "--allow-code", action="store_true", help="allow Python entry points: a scenario's model or blocks, a controller module:Class"
    )
    k.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_compare_tune_options(k)  # compare --tune N: cli/tune.py
    return k


def _run_command(command) -> argparse.ArgumentParser:
    """``nonholo run``."""
    s = command("run", "run a scenario file (TOML, see docs/scenarios.md) into an output folder")
    s.add_argument("scenario", metavar="SCENARIO", help="a scenario file, or the name of a shipped scenario (nonholo scenarios)")
    s.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    s.add_argument(
        "--allow-code",
        action="store_true",
        help="allow a scenario whose model is a Python entry point 'module:function', or whose [[blocks]] name 'module:Class' "
        "(imports and runs that code; default: refused)",
    )
    s.add_argument(
        "--backend",
        choices=["scipy", "compiled"],
        default=argparse.SUPPRESS,
        help="simulation backend (default: the scenario's simulation.backend)",
    )
    s.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's simulation.t_final)")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return s


def _sweep_command(command) -> argparse.ArgumentParser:
    """``nonholo sweep``."""
    w = command("sweep", "run the [sweep] of a scenario (docs/sweeps.md): many runs on the batch engine, locally or on Dask, resumable")
    w.add_argument("scenario", metavar="SCENARIO", help="a scenario file with a [sweep] table, or a shipped name (e.g. robustness)")
    w.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    w.add_argument(
        "--samples", type=_runs, default=argparse.SUPPRESS, help="random draws per grid point (default: the scenario's sweep.samples)"
    )
    w.add_argument("--seed", type=_seed, default=argparse.SUPPRESS, help="seed of the draws (default: the scenario's sweep.seed)")
    w.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help="horizon in s (default: the scenario's simulation.t_final)")
    _cluster_options(w)
    w.add_argument(
        "--threads", type=_threads, default=argparse.SUPPRESS, help="numba threads of a local sweep (default: numba's setting, all cores)"
    )
    w.add_argument(
        "--allow-code",
        action="store_true",
        help="allow a scenario whose model is a Python entry point 'module:function', or whose [[blocks]] name 'module:Class' "
        "(imports and runs that code)",
    )
    w.add_argument("--no-figures", action="store_true", help="skip the figures and the envelope runs")
    w.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return w


def _study_command(command) -> argparse.ArgumentParser:
    """``nonholo study`` (its defaults read from the shipped robustness scenario)."""
    d = _study_defaults()
    b = command("study", "robustness study: the sweep of the shipped scenario 'robustness' (scenarios/robustness.toml, docs/sweeps.md)")
    _format_option(b)
    b.add_argument("--out", required=True, default=argparse.SUPPRESS, help="output folder (created; must not be a file)")
    b.add_argument(
        "--runs", type=_runs, default=argparse.SUPPRESS, help=f"number of runs, the scenario's sweep.samples (default: {d['samples']})"
    )
    b.add_argument(
        "--seed", type=_seed, default=argparse.SUPPRESS, help=f"seed of the draws, the scenario's sweep.seed (default: {d['seed']})"
    )
    b.add_argument(
        "--q0-std",
        type=_q0_std,
        default=argparse.SUPPRESS,
        help="normal q(0) offsets x,y,theta (m, m, rad), >= 0, instead of the scenario's poses (default: the poses of [sweep.pose])",
    )
    b.add_argument(
        "--parameter-std",
        type=_std,
        default=argparse.SUPPRESS,
        help="relative (log-normal) std of the true m, I0, r, L instead of the scenario's ±20 %% (default: the scenario's draws)",
    )
    b.add_argument(
        "--estimate-std",
        type=_std,
        default=argparse.SUPPRESS,
        help="relative (log-normal) std of the initial estimates instead of the scenario's ±50 %% (default: the scenario's draws)",
    )
    b.add_argument("--t-final", type=_horizon, default=argparse.SUPPRESS, help=f"horizon in s (default: {d['t_final']})")
    b.add_argument("--rtol", type=_tolerance, default=argparse.SUPPRESS, help=f"relative tolerance (default: {d['rtol']})")
    b.add_argument("--atol", type=_tolerance, default=argparse.SUPPRESS, help=f"absolute tolerance (default: {d['atol']})")
    _cluster_options(b)
    convergence.add_require_convergence(b, "any run of the study")
    b.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return b
