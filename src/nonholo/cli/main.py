"""The ``nonholo`` command line."""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "build_parser"]

BUILTIN_MODELS = {
    "wheeled": "two-wheel robot of Section IV, q = (x, y, theta), tau = wheel torques (r = 2, lambda not assignable)",
    "wheeled-full": "the same robot with a third input along J^T (r = 3, lambda assignable)",
    "wheeled-lagrangian": "the paper's robot derived by from_lagrangian (matches 'wheeled' to 1e-12), beta = (m, I0)",
    "wheeled-offset": "two-wheel robot with its centre of mass d ahead of the axle (from_lagrangian), beta = (m, m d, I_c + m d^2)",
    "car": "car-like robot, q = (x, y, theta, phi), rear drive force + steering torque, 2 constraints, 4-D chained form (from_lagrangian)",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nonholo", description="Motion/force tracking control of nonholonomic mechanical systems.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("paper", help="reproduce Section IV of the paper into an output folder")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--t-final", type=float, default=20.0, help="horizon in s (default 20)")
    p.add_argument("--gain", default="lmi", help="'lmi' (solve (19)), 'paper' (printed K) or 'k1,k2'")
    p.add_argument("--objective", default="min_gain", choices=["min_gain", "feasibility", "max_decay"], help="LMI objective")
    p.add_argument("--actuation", default="wheels", choices=["wheels", "full"], help="two wheel torques, or with an input along J^T")
    p.add_argument("--force-gain", type=float, default=None, help="force feedback gain K_lambda (default 0.36)")
    p.add_argument("--rtol", type=float, default=1e-8, help="relative tolerance of the integrator")
    p.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance of the integrator")
    p.add_argument(
        "--backend", default="scipy", choices=["scipy", "compiled"], help="simulation backend (compiled: numba, cached after the first run)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    c = sub.add_parser("car", help="simulate the car-like robot (4-D chained form) into an output folder")
    c.add_argument("--out", required=True, help="output folder (created)")
    c.add_argument("--t-final", type=float, default=20.0, help="horizon in s (default 20)")
    c.add_argument("--path", default="sine", choices=["sine", "lane-change"], help="reference path y = f(x)")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")

    b = sub.add_parser("study", help="robustness study: many perturbed runs of the paper case on the batch engine")
    b.add_argument("--out", required=True, help="output folder (created)")
    b.add_argument("--runs", type=int, default=10_000, help="number of runs (default 10000)")
    b.add_argument("--seed", type=int, default=0, help="seed of the perturbations")
    b.add_argument("--q0-std", default="0.5,0.5,0.3", help="std of the q(0) offsets x,y,theta (m, m, rad)")
    b.add_argument("--parameter-std", type=float, default=0.3, help="relative (log-normal) std of m, I0, r, L")
    b.add_argument("--estimate-std", type=float, default=0.3, help="relative (log-normal) std of the initial estimates")
    b.add_argument("--t-final", type=float, default=20.0, help="horizon in s (default 20)")
    b.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    b.add_argument("--atol", type=float, default=1e-9, help="absolute tolerance (default 1e-9)")

    sub.add_parser("models", help="list the built-in models")
    return parser


def _announce_compiling() -> None:
    """Say on stderr, before it starts, that a first use compiles (nonholo.compiled logs it)."""
    import logging

    log = logging.getLogger("nonholo.compiled")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("  %(message)s"))
        log.addHandler(handler)
        log.propagate = False


def _progress(t: float, t_final: float) -> None:
    sys.stderr.write(f"\r  simulating: t = {t:6.2f} / {t_final:g} s")
    if t >= t_final:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _cmd_paper(args) -> int:
    from ..simulation.options import SolverOptions
    from ..studies.paper import reproduce_paper

    overrides = {"actuation": args.actuation, "objective": args.objective}
    if args.gain in ("lmi", "paper"):
        overrides["gain"] = args.gain
    else:
        try:
            overrides["gain"] = [float(v) for v in args.gain.split(",")]
        except ValueError:
            sys.stderr.write(f"nonholo paper: --gain {args.gain!r} is not 'lmi', 'paper' or two numbers 'k1,k2'\n")
            return 2
    if args.force_gain is not None:
        overrides["force_gain"] = args.force_gain
    return _run_case_report(
        "paper",
        lambda: reproduce_paper(
            args.out,
            t_final=args.t_final,
            solver=SolverOptions(rtol=args.rtol, atol=args.atol),
            progress=None if args.quiet else _progress,
            backend=args.backend,
            **overrides,
        ),
    )


def _cmd_car(args) -> int:
    from ..studies.car import run_car

    return _run_case_report(
        "car", lambda: run_car(args.out, t_final=args.t_final, path=args.path, progress=None if args.quiet else _progress)
    )


def _run_case_report(command: str, run) -> int:
    """Run a study that writes a folder; 2 on bad input, 1 if the simulation failed."""
    from ..errors import NonholoError

    try:
        report = run()
    except NonholoError as exc:
        sys.stderr.write(f"nonholo {command}: error: {exc}\n")
        return 2
    print(report.summary)
    print(f"  wrote {len(report.files)} files to {report.out_dir}")
    return 0 if report.status == "success" else 1  # RunStatus compares equal to its value


def _cmd_models(args) -> int:
    width = max(len(name) for name in BUILTIN_MODELS)
    for name, text in BUILTIN_MODELS.items():
        print(f"{name:{width}s}  {text}")
    return 0


def _cmd_study(args) -> int:
    from ..errors import NonholoError
    from ..simulation.options import SolverOptions
    from ..studies.robustness import robustness_study

    try:
        q0_std = [float(v) for v in args.q0_std.split(",")]
    except ValueError:
        sys.stderr.write(f"nonholo study: --q0-std {args.q0_std!r} is not a comma-separated list of numbers\n")
        return 2
    sys.stderr.write(f"  compiling (first use only) and running {args.runs} simulations...\n")
    try:
        report = robustness_study(
            args.out,
            n_runs=args.runs,
            seed=args.seed,
            q0_std=q0_std,
            parameter_std=args.parameter_std,
            estimate_std=args.estimate_std,
            t_final=args.t_final,
            solver=SolverOptions(rtol=args.rtol, atol=args.atol),
        )
    except NonholoError as exc:
        sys.stderr.write(f"nonholo study: error: {exc}\n")
        return 2
    print(report.text)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``nonholo`` console script."""
    args = build_parser().parse_args(argv)
    _announce_compiling()
    try:
        return {"paper": _cmd_paper, "car": _cmd_car, "study": _cmd_study, "models": _cmd_models}[args.command](args)
    except BrokenPipeError:  # output piped into e.g. `head`: the files are written, stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
