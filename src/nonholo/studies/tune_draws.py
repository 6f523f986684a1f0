"""The runs of every tuning trial: the nominal run first, then M draws of the scenario's ``[sweep]`` or ``--mismatch``.

A scenario with a ``[sweep]`` table is tuned on its distribution: the draws
are the sweep's runs (:meth:`nonholo.scenarios.sweep.SweepSpec.draws`, with
the study's seed), mapped onto :func:`~nonholo.compiled.run_batch`'s inputs
by the sweep's own :class:`~nonholo.studies.sweep_runs.RunMapper`.  Without
one, they are ``nonholo compare --mismatch``'s: masses and inertias ×
U[0.5, 1.5], q(0) + N(0, σ²).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..compiled.batch_inputs import run_seed
from ..errors import InputError
from .compare import _draws, _mismatch_text, mismatch_parameters

__all__ = ["Draws", "make_draws"]


@dataclass(frozen=True)
class Draws:
    """The runs of every trial: row 0 the nominal case, rows 1..M the draws.

    Attributes
    ----------
    inputs : dict
        :func:`~nonholo.compiled.run_batch` keyword arguments of the M + 1 runs (``n_runs``, and per run any of
        ``q0``, ``plant_parameters``, ``initial_estimates``, ``seeds``, ``values``).
    seed : int
    description : str
        What is drawn, in words (metrics.json, report.html).
    source : {"mismatch", "sweep"}
    """

    inputs: dict
    seed: int
    description: str
    source: str = "mismatch"

    @property
    def n_runs(self) -> int:
        return int(self.inputs["n_runs"])

    @property
    def n_draws(self) -> int:
        return self.n_runs - 1

    @property
    def q0(self):
        """The runs' q(0) (None: the case's for every run)."""
        return self.inputs.get("q0")

    @property
    def plant_parameters(self):
        """The runs' true kernel parameters (None: the case's for every run)."""
        return self.inputs.get("plant_parameters")


def _check_n(n) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"--draws {n!r}: give a positive whole number of draws per trial")
    return int(n)


def make_draws(case, n: int, seed: int, scenario=None) -> Draws:
    """The nominal run and ``n`` draws: of ``scenario``'s ``[sweep]`` when it has one, else of ``--mismatch``."""
    n = _check_n(n)
    spec = getattr(scenario, "sweep", None)
    if spec is not None:
        return _sweep_draws(scenario, spec, n, int(seed))
    mismatch_parameters(case.plant)
    pp, q0 = _draws(case, n, int(seed))
    pp = np.vstack([case.plant.kernel_parameters()[None, :], pp])
    q0 = np.vstack([np.asarray(case.initial.q, dtype=float)[None, :], q0])
    seeds = np.concatenate([[case.conditions.seed], run_seed(case.conditions.seed, np.arange(1, n + 1))]).astype(np.int64)
    inputs = {"n_runs": n + 1, "plant_parameters": pp, "q0": q0, "seeds": seeds}  # the nominal run: the scenario's noise seed
    return Draws(inputs, int(seed), _mismatch_text(case))


def _runs(spec, n: int) -> list[int]:
    """Which of the sweep's runs are the n draws: the first n samples, or n runs spread over a grid's points."""
    if not spec.grid:
        if n > spec.samples:
            raise InputError(f"--draws {n}: the scenario's [sweep] draws {spec.samples} samples; give --draws {spec.samples} or fewer")
        return list(range(n))
    if n > spec.n_runs:
        raise InputError(f"--draws {n}: the scenario's [sweep] has {spec.n_runs} runs; give --draws {spec.n_runs} or fewer")
    return sorted({int(round(x)) for x in np.linspace(0, spec.n_runs - 1, n)})


def _nominal(spec, case) -> dict:
    """The nominal run as a sweep row: every varied key at its base value, q(0) the case's."""
    row = {"run": np.array([0]), "grid_point": np.array([0]), "sample": np.array([0])}
    for v in spec.variables:
        row[v.path] = np.array([int(v.base) if v.integer else float(v.base)])
    if spec.pose is not None:
        for i, q in enumerate(np.asarray(case.initial.q, dtype=float)):
            row[f"initial.q0[{i}]"] = np.array([q])
    row.setdefault("conditions.seed", np.array([spec.base_seed], dtype=np.int64))
    return row


def _sweep_draws(scenario, spec, n: int, seed: int) -> Draws:
    from .sweep_runs import RunMapper

    gains = [v.path for v in spec.variables if v.target == "gains"]
    if gains:
        raise InputError(
            f"the scenario's [sweep] varies {', '.join(gains)}, which each tuning trial sets; "
            f"remove {'them' if len(gains) > 1 else 'it'} from [sweep.vary] to tune on its other draws"
        )
    spec = dataclasses.replace(spec, seed=seed)
    picked = _runs(spec, n)
    parts = [_nominal(spec, scenario.case), *(spec.draws(i, i + 1) for i in picked)]
    rows = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}
    rows["run"] = np.arange(len(parts))
    inputs = RunMapper(scenario, spec, {}).inputs(rows)
    what = "; ".join(f"{v.path}: {v.describe()}" for v in spec.variables)
    return Draws(inputs, seed, f"the scenario's [sweep] ({len(picked)} of its runs): {what}", source="sweep")
