"""Side-by-side comparison of the paper's controller and the baselines under identical conditions (docs/baselines.md).

The tuning rule (one for all): the paper's controller keeps its Section IV
gains and sets the target, its control energy ∫τᵀτ dt over the scenario's
nominal run; every Kanayama-based controller's gain family (K_x, K_y, K_θ,
K_4 scaled by one factor s) is tuned by a bisection on log s until its
control energy on the same case is within 1 % of that target; the
non-adaptive paper law shares the paper's gains; the kinematic ideal uses the
gains found for ``kanayama-ct`` (it has no torque to match).  The energy, a
run-wide measure, is matched rather than the peak |τ|: every law's peak is
its first sample (t = 0), one algebraic instant, and a binding torque limit
makes any gain match it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np

from ..backends import simulate
from ..controllers.baselines import BASELINES, KanayamaGains, baseline_case
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write_text
from ..simulation.kinematic import simulate_kinematic
from ..status import TRACKING_THRESHOLD
from ..units import guess_unit, unit_text
from .compare_blocks import USER_TUNING, check_user_controllers, is_user_controller, user_case, user_controller_blocks
from .compare_conditions import (
    CONDITION_COLUMNS,
    condition_cells,
    condition_use,
    conditions_text,
)
from .compare_outputs import CompareReport, _interrupted_report, _recorded, _save, _write_record, write_comparison  # noqa: F401
from .compare_result import COLUMNS, ROBUST_COLUMNS, ComparisonInterrupted, ComparisonResult, _cell  # noqa: F401

__all__ = [
    "CONTROLLERS",
    "COLUMNS",
    "CONDITION_COLUMNS",
    "ROBUST_COLUMNS",
    "ComparisonResult",
    "compare_controllers",
    "compare_robustness",
    "write_comparison",
    "parse_controllers",
    "run_compare",
    "CompareReport",
    "condition_use",
]

#: Every controller ``nonholo compare`` knows, in table order.
CONTROLLERS = {**BASELINES, "kinematic": "Kanayama et al. (1990) on the kinematic model (perfect velocity tracking)"}

#: Tolerance of the control-energy match, relative.
MATCH_TOLERANCE = 0.01

_KANAYAMA = ("kanayama-ct", "fierro-lewis", "fukao")


def parse_controllers(text: str | None, *, allow_code: bool = False) -> tuple[str, ...]:
    """``a,b,...`` as controller names (all when None); an unknown name is refused with the valid ones.

    A name ``module:Class`` is a user controller block (:mod:`nonholo.studies.compare_blocks`), refused unless
    ``allow_code``.
    """
    if text is None:
        return tuple(CONTROLLERS)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in CONTROLLERS and not is_user_controller(n)]
    if unknown or not names:
        raise InputError(
            f"unknown controller(s) {unknown or [text]}; valid names: {', '.join(CONTROLLERS)}, or module:Class (a controller block, with --allow-code)"
        )
    check_user_controllers([n for n in names if is_user_controller(n)], allow_code)
    return names


def _quiet_case(case, name, gains=None, user=None):
    if user and name in user:
        return user_case(case, user[name])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ForceNotControllableWarning)
        return baseline_case(case, name, gains=gains)


def _energy(case, name, gains, backend) -> float:
    """∫τᵀτ dt of one run (inf when it failed)."""
    r = simulate(_quiet_case(case, name, gains), case.t_final, backend=backend)
    return float(r.metrics()["control_energy"]) if r.status.ok else math.inf


def tune_to_energy(case, name: str, target: float, *, backend: str = "compiled", base: KanayamaGains | None = None, unit: str = ""):
    """(gains, factor, note): the factor s of ``base.scaled(s)`` whose control energy is within 1 % of ``target``.

    ``unit`` is the energy's (for the note; the case's ``metric_units()["control_energy"]``).

    The bracket is found by halving or doubling s from 1 (at most 12 times),
    then bisected on log s; a target out of reach is reported, not hidden.
    """

    base = KanayamaGains() if base is None else base

    def measure(s):
        return _energy(case, name, base.scaled(s), backend)

    s0, p0 = 1.0, measure(1.0)
    step = 0.5 if p0 > target else 2.0
    s1, p1 = s0, p0
    for _ in range(12):
        s1, p1 = s0 * step, measure(s0 * step)
        if (p1 - target) * (p0 - target) <= 0:
            break
        s0, p0 = s1, p1
    else:
        return base.scaled(s1), s1, f"target {target:.4g} {unit} out of reach ({p1:.4g} at s = {s1:.3g})".replace("  ", " ")
    lo, hi = sorted((math.log(s0), math.log(s1)))
    p_lo = measure(math.exp(lo))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        p = measure(math.exp(mid))
        if abs(p - target) <= MATCH_TOLERANCE * target:
            return base.scaled(math.exp(mid)), math.exp(mid), f"energy matched: s = {math.exp(mid):.4g}"
        if (p - target) * (p_lo - target) > 0:
            lo, p_lo = mid, p
        else:
            hi = mid
    s = math.exp(0.5 * (lo + hi))
    return base.scaled(s), s, f"bisection ended at s = {s:.4g}"


def _row(name, result, gains_text, tuning) -> dict:
    m = result.metrics()
    row = {c: m.get(c) for c in COLUMNS if c != "controller"}
    row.update(controller=name, gains=gains_text, tuning=tuning, converged=bool(m.get("converged")))
    if name == "kinematic":
        row.update(peak_torque=None, control_energy=None, settling_time=_settling(result))
    return row


def _settling(result):
    pe = result.position_error
    above = np.flatnonzero(pe > TRACKING_THRESHOLD)
    if above.size == 0:
        return 0.0
    return None if above[-1] == len(pe) - 1 else float(result.t[above[-1] + 1])


def _gains_text(name, case, kg: KanayamaGains | None) -> str:
    if kg is None:
        g = case.controller.gains
        return f"k1 = {g.k1:g}, K = {np.round(g.K.ravel(), 4).tolist()}, K_e = diag{np.diag(g.damping).tolist()}, Γ = diag{np.diag(g.adaptation).tolist()}"
    K4 = np.diag(np.asarray(kg.velocity)).tolist()
    text = f"K_x = {kg.kx:.4g}, K_y = {kg.ky:.4g}, K_θ = {kg.ktheta:.4g}, K_4 = diag{[round(v, 4) for v in K4]}"
    return text + (f", Γ = diag{np.diag(case.controller.gains.adaptation).tolist()}" if name == "fukao" else "")


def compare_controllers(case, names=None, *, backend: str = "compiled", progress=None, user=None) -> ComparisonResult:
    """Run every controller of ``names`` on ``case`` (its plant, reference, initial state and conditions).

    Parameters
    ----------
    case : Case
        A paper-family case (unicycle kinematics for the Kanayama-based controllers).
    names : sequence of str, optional
        Controllers (default :data:`CONTROLLERS`).
    backend : {"compiled", "scipy"}
    progress : callable (done, total, name), optional
    user : mapping of str to Block, optional
        User controller blocks by row name (any name); a ``module:Class`` among ``names`` and not in it is imported
        and built with its default options (the caller's own code).
    """
    names = tuple(CONTROLLERS) if names is None else tuple(names)
    user = dict(user or {})
    others = [n for n in names if n not in user]
    if others or not names:
        parse_controllers(",".join(others), allow_code=True)
    user.update(user_controller_blocks(others))
    paper_run = simulate(case, case.t_final, backend=backend)
    target = float(paper_run.metrics()["control_energy"])
    units = {c: paper_run.metric_units().get(c, "") for c in COLUMNS if c != "controller"}
    energy = unit_text(units["control_energy"])
    rows, runs, tuned = [], {}, {}
    try:
        for i, name in enumerate(names):
            if progress is not None:
                progress(i, len(names), name)
            kg, tuning = None, "the paper's Section IV gains (they set the target)"
            if name in _KANAYAMA or name == "kinematic":
                key = "kanayama-ct" if name == "kinematic" else name
                if key not in tuned:
                    tuned[key] = tune_to_energy(case, key, target, backend=backend, unit=energy)
                kg, _, tuning = tuned[key]
                if name == "kinematic":
                    tuning = "the gains tuned for kanayama-ct (no torque to match)"
            if name == "paper-nonadaptive":
                tuning = "the paper's gains, Γ⁻¹ = 0"
            if name in user:
                tuning = USER_TUNING
            if name == "paper":
                run = paper_run
            elif name == "kinematic":
                run = simulate_kinematic(case, case.t_final, gains=kg)
            else:
                run = simulate(_quiet_case(case, name, kg, user), case.t_final, backend=backend)
            runs[name] = run
            gains_text = repr(user[name]) if name in user else _gains_text(name, case, kg)
            rows.append({**_row(name, run, gains_text, tuning), **condition_cells(condition_use(name, case, run))})
    except KeyboardInterrupt:  # keep the controllers that finished (ComparisonInterrupted.result)
        partial = ComparisonResult(
            rows=tuple(rows),
            runs=runs,
            rule="interrupted",
            target_energy=target,
            gains={},
            units=units,
            conditions=conditions_text(case.conditions),
        )
        raise ComparisonInterrupted(partial) from None
    if progress is not None:
        progress(len(names), len(names), "")
    rule = (
        "each controller's gains are scaled by one factor until its control energy ∫τᵀτ dt on the nominal case is within "
        f"{100 * MATCH_TOLERANCE:g} % of the paper controller's with its Section IV gains ({target:.4g} {energy}); "
        "see docs/baselines.md"
    )
    gains = {name: tuned["kanayama-ct" if name == "kinematic" else name][0] for name in names if name in _KANAYAMA or name == "kinematic"}
    return ComparisonResult(
        rows=tuple(rows), runs=runs, rule=rule, target_energy=target, gains=gains, units=units, conditions=conditions_text(case.conditions)
    )


def mismatch_parameters(plant) -> list[str]:
    """The plant's inertial parameters the mismatch study varies (m, I0, … : the fields in kg or kg·m²)."""
    names = [f.name for f in dataclasses.fields(plant.params)] if dataclasses.is_dataclass(plant.params) else []
    picked = [n for n in names if guess_unit(n, "beta") in ("kg", "kg·m²")]
    if not picked:
        raise InputError(
            f"the mismatch study varies the masses and inertias of the plant; {plant.name!r} has parameters {names}, none in kg or kg·m²"
        )
    return picked


#: The mismatch study's draws: each mass and inertia × U[1 − s, 1 + s], q(0) + N(0, σ²) per coordinate.
MISMATCH_SPREAD = 0.5
_POSE_STD = (0.3, 0.3, 0.2)


def _mismatch_text(case) -> str:
    """What the mismatch study draws, with the plant's names and units (the robustness figure's title)."""
    plant = case.plant
    names = mismatch_parameters(plant)
    q_units = plant.units["q"]
    pose = ", ".join(f"{s:g} {u}".strip() for s, u in zip(_POSE_STD, q_units))
    return f"true {', '.join(names)} × U[{1 - MISMATCH_SPREAD:g}, {1 + MISMATCH_SPREAD:g}] (±{100 * MISMATCH_SPREAD:g} %), q(0) + N(0, σ = ({pose}))"


def _draws(case, n: int, seed: int):
    """(true plant kernel parameters (n, ·), initial poses (n, 3)): each mass and inertia × U[1 − s, 1 + s]; q(0) + N(0, σ²)."""
    rng = np.random.default_rng(seed)
    plant = case.plant
    names = mismatch_parameters(plant)
    factors = rng.uniform(1.0 - MISMATCH_SPREAD, 1.0 + MISMATCH_SPREAD, size=(n, len(names)))
    pp = np.array(
        [
            plant.replace(**{k: getattr(plant.params, k) * f for k, f in zip(names, row, strict=True)}).kernel_parameters()
            for row in factors
        ],
        dtype=float,
    )
    q0 = np.asarray(case.initial.q) + rng.normal(0.0, 1.0, size=(n, 3)) * np.array(_POSE_STD)
    return pp, q0


def compare_robustness(
    case, names, n: int, *, seed: int = 0, gains: dict | None = None, user=None, cases: dict | None = None
) -> list[dict]:
    """Share of converged runs and final-error quantiles per controller over n draws of the true masses and inertias (±50 %) and q(0).

    The draws are the same for every controller; the kinematic ideal has no
    parameters to mismatch and is left out.  Every run sees the case's conditions (the batch engine runs them), so
    each row's :data:`CONDITION_COLUMNS` name them all.  Besides :data:`ROBUST_COLUMNS`, each row holds ``_errors`` (the
    final position errors, m), ``_threshold`` (the batch's tracking threshold, m) and ``_mismatch`` (what was
    drawn), for :func:`nonholo.plotting.comparison.plot_robustness`.  ``cases`` (name → case) gives a controller's own
    case instead (``nonholo compare --tune``: its tuned gains).
    """
    from ..compiled.batch import run_batch

    pp, q0 = _draws(case, n, seed)
    what = _mismatch_text(case)
    out = []
    for name in names:
        if name == "kinematic":
            continue
        bc = (cases or {}).get(name) or _quiet_case(case, name, (gains or {}).get(name), user)
        b = run_batch(bc, plant_parameters=pp, q0=q0)
        pe = np.asarray(b.metrics["final_position_error"], dtype=float)
        ok = np.isfinite(pe)
        conv = b.converged  # stayed under the threshold over the final window (nonholo.status.convergence_window)
        out.append(
            {
                "controller": name,
                "runs": n,
                "converged_share": float(conv.mean()),
                "median_final_error": float(np.median(pe[ok])) if ok.any() else math.nan,
                "p95_final_error": float(np.percentile(pe[ok], 95)) if ok.any() else math.nan,
                "failed": int((~ok).sum()),
                "_errors": pe,
                "_threshold": float(b.tracking_threshold),
                "_mismatch": what,
                **condition_cells(condition_use(name, case)),
            }
        )
    return out


def robustness_line(robust: list[dict], mismatch: int, seed: int, names) -> str:
    """The summary's line of the mismatch study."""
    rows = "; ".join(
        f"{r['controller']} {100 * r['converged_share']:.0f} % converged, median {r['median_final_error']:.3g} m" for r in robust
    )
    left = "; kinematic left out (it has no masses or inertias to draw)" if "kinematic" in names else ""
    return f"mismatch study ({mismatch} draws, seed {seed}): {rows}{left}"


def run_compare(
    scenario, out_dir, *, controllers=None, mismatch: int = 0, seed: int = 0, progress=None, allow_code: bool = False
) -> CompareReport:
    """``nonholo compare``: the comparison of a loaded scenario (and, with ``mismatch`` > 0, the mismatch study).

    Parameters
    ----------
    scenario : nonholo.scenarios.Scenario
        A paper-family scenario.
    out_dir : path
        Output folder (created).
    controllers : sequence of str, optional
        Default: every controller of :data:`CONTROLLERS`.
    mismatch : int
        Draws of the mismatch study (0: none).
    seed : int
        Seed of the draws.
    allow_code : bool
        Allow user controller blocks ``module:Class`` among ``controllers`` (imported from the current folder, then
        the scenario's, then sys.path).
    """
    if scenario.family != "paper":
        raise InputError(
            f"nonholo compare needs a paper-family scenario (unicycle kinematics); {scenario.name!r} is of the {scenario.family!r} family"
        )
    names = parse_controllers(None if controllers is None else ",".join(controllers), allow_code=allow_code)
    folders = [Path.cwd()] + ([Path(scenario.file).parent] if scenario.file is not None else [])
    user = user_controller_blocks(names, folders)
    if mismatch:
        mismatch_parameters(scenario.case.plant)  # refuse before any run
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    backend = "compiled"
    try:
        result = compare_controllers(scenario.case, names, backend=backend, progress=progress, user=user)
    except ComparisonInterrupted as exc:
        raise ComparisonInterrupted(exc.result, _interrupted_report(out, scenario.name, names, exc.result)) from None
    robust = compare_robustness(scenario.case, names, int(mismatch), seed=seed, gains=result.gains, user=user) if mismatch else []
    files = write_comparison(out, result, robust)
    lines = [f"nonholo compare {scenario.name}: {len(names)} controllers, {result.rule}", result.table_md().split("\n\n")[1]]
    if robust:
        lines.append(robustness_line(robust, mismatch, seed, names))
    summary = "\n".join(lines)
    files.append(atomic_write_text(out / "summary.txt", summary + "\n"))
    files += _write_record(out, scenario.name, result, robust, summary, files, scenario.case)
    return CompareReport(out_dir=out, files=tuple(files), comparison=result, robustness=tuple(robust), summary=summary)
