"""The draws of a sweep (counter-based, see :mod:`nonholo.scenarios.sweep`): :class:`Variable`, :class:`Pose`,
:class:`SweepSpec`."""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr, ndtri

# ------------------------------------------------------------------ the draws
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser on a uint64 array (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _path_key(seed: int, path: str) -> np.ndarray:
    h = int.from_bytes(hashlib.sha256(path.encode("utf-8")).digest()[:8], "little")
    return _mix(_mix(np.array([seed], dtype=np.uint64) + _GOLDEN) ^ np.array([h], dtype=np.uint64))


#: The smallest and largest uniform number :func:`uniforms` gives.
_U_MIN, _U_MAX = 0.5 * 2.0**-52, (2.0**52 - 0.5) * 2.0**-52


def uniforms(seed: int, path: str, samples: np.ndarray) -> np.ndarray:
    """Uniform numbers in [2⁻⁵³, 1 − 2⁻⁵³] (52 bits), one per sample index: a SplitMix64 hash of (seed, key path, sample)."""
    s = np.asarray(samples, dtype=np.uint64)
    z = _mix(_path_key(int(seed), path) + (s + np.uint64(1)) * _GOLDEN)
    return ((z >> np.uint64(12)).astype(np.float64) + 0.5) * 2.0**-52


@dataclass(frozen=True)
class Variable:
    """One varied key.

    Attributes
    ----------
    path : str
        The key path (``plant.m``, ``initial.q0[2]``, ``sweep.pose.angle``): the column of the results table.
    kind : {"grid", "uniform", "normal", "lognormal"}
    values : tuple of float
        ``grid``: the values; ``uniform``: (low, high); ``normal``: (mean, std); ``lognormal``: (median, std of the log).
    low, high : float
        Bounds of a normal or log-normal draw (±inf, or 0 below a log-normal: none); the draw is truncated to them.
    relative : bool
        The drawn number multiplies ``base``.
    base : float
        The key's value in the base scenario.
    integer : bool
        An integer key (a uniform draw is rounded down to an integer in [low, high]).
    target : str
        Where it goes (:class:`PerRun` ``target``, or ``pose``).
    size : int
        Entries of the key (0 for a key that is one number).
    """

    path: str
    kind: str
    values: tuple
    low: float = -math.inf
    high: float = math.inf
    relative: bool = False
    base: float = 0.0
    integer: bool = False
    target: str = ""
    size: int = 0

    @property
    def random(self) -> bool:
        """Drawn at random (not a grid)."""
        return self.kind != "grid"

    def at(self, u: np.ndarray) -> np.ndarray:
        """The value at uniform numbers ``u`` (the inverse distribution function; also its quantiles)."""
        u = np.asarray(u, dtype=float)
        a, b = self.values[0], self.values[1] if len(self.values) > 1 else 0.0
        if self.kind == "uniform":
            x = np.floor(a + u * (b - a + 1)).clip(a, b) if self.integer else a + u * (b - a)
        elif self.kind == "normal":
            x = _truncated(u, a, b, self.low, self.high)
        else:
            lo = math.log(self.low) if self.low > 0 else -math.inf
            hi = math.log(self.high) if math.isfinite(self.high) else math.inf
            x = np.exp(_truncated(u, math.log(a), b, lo, hi))
        return x * self.base if self.relative else x

    def grid_values(self) -> np.ndarray:
        """The values of a grid key (times ``base`` when relative)."""
        v = np.asarray(self.values, dtype=float)
        return v * self.base if self.relative else v

    def support(self) -> tuple[float, float]:
        """The smallest and largest value a run can get (the draws at the extreme uniform numbers)."""
        if self.kind == "grid":
            v = self.grid_values()
            return float(v.min()), float(v.max())
        with np.errstate(over="ignore", under="ignore"):
            ends = self.at(np.array([_U_MIN, _U_MAX]))
        return float(ends.min()), float(ends.max())

    def describe(self) -> str:
        """In words (summaries)."""
        rel = " × base" if self.relative else ""
        if self.kind == "grid":
            return f"grid {list(self.values)}{rel}"
        names = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "log-std")}[self.kind]
        bounds = "".join(f", {k} {v:g}" for k, v in (("low", self.low), ("high", self.high)) if math.isfinite(v) and self.kind != "uniform")
        return f"{self.kind} ({names[0]} {self.values[0]:g}, {names[1]} {self.values[1]:g}{bounds}){rel}"


def _truncated(u: np.ndarray, mean: float, std: float, low: float, high: float) -> np.ndarray:
    """The normal N(mean, std²) truncated to [low, high] at probabilities u (inverse CDF: one draw per u)."""
    pa = float(ndtr((low - mean) / std)) if math.isfinite(low) else 0.0
    pb = float(ndtr((high - mean) / std)) if math.isfinite(high) else 1.0
    x = mean + std * ndtri(pa + u * (pb - pa))
    return np.clip(x, low, high)


@dataclass(frozen=True)
class Pose:
    """``[sweep.pose]``: the initial pose around the reference circle (centre, radius and start angle of the reference)."""

    radius: Variable | float
    angle: Variable | float
    heading: Variable | float
    center: tuple[float, float]

    def q0(self, values: dict, size: int) -> np.ndarray:
        """(x, y, θ) of ``size`` runs from their drawn ``values`` (by key path)."""

        def get(name):
            v = getattr(self, name)
            return values[v.path] if isinstance(v, Variable) else np.full(size, float(v))

        rho, phi, dh = get("radius"), get("angle"), get("heading")
        return np.column_stack([self.center[0] + rho * np.cos(phi), self.center[1] + rho * np.sin(phi), phi + dh])


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep varies: the variables, the number of runs, the seed and the chunking.

    Attributes
    ----------
    variables : tuple of Variable
        In the order of the file (the pose's drawn keys last).
    samples : int
        Random draws per grid point.
    seed : int
    chunk : int
        Runs per chunk.
    envelope_runs : int
        Runs simulated alone for the error envelopes.
    pose : Pose or None
    base_seed : int
        The base scenario's noise seed: run i gets ``base_seed + sample`` unless ``conditions.seed`` varies.
    """

    variables: tuple[Variable, ...]
    samples: int
    seed: int
    chunk: int
    envelope_runs: int
    pose: Pose | None = None
    base_seed: int = 0
    grid_shape: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "grid_shape", tuple(len(v.values) for v in self.grid))

    @property
    def grid(self) -> tuple[Variable, ...]:
        """The grid keys."""
        return tuple(v for v in self.variables if not v.random)

    @property
    def grid_points(self) -> int:
        """Points of the grid (1 without grid keys)."""
        return int(np.prod(self.grid_shape, dtype=np.int64)) if self.grid_shape else 1

    @property
    def n_runs(self) -> int:
        """Grid points × samples."""
        return self.grid_points * self.samples

    @property
    def n_chunks(self) -> int:
        return -(-self.n_runs // self.chunk)

    def chunk_range(self, index: int) -> tuple[int, int]:
        """Runs [start, stop) of chunk ``index``."""
        return index * self.chunk, min(self.n_runs, (index + 1) * self.chunk)

    def draws(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """The inputs of runs [start, stop): ``run``, ``grid_point``, ``sample``, every variable by its path, and
        ``initial.q0[i]`` from the pose (deterministic: see the module docstring)."""
        run = np.arange(start, stop, dtype=np.int64)
        g, s = run // self.samples, run % self.samples
        out: dict[str, np.ndarray] = {"run": run, "grid_point": g, "sample": s}
        index = np.unravel_index(g, self.grid_shape) if self.grid_shape else ()
        grid_pos = {v.path: i for i, v in enumerate(self.grid)}
        for v in self.variables:
            x = v.grid_values()[index[grid_pos[v.path]]] if not v.random else v.at(uniforms(self.seed, v.path, s))
            out[v.path] = x.astype(np.int64) if v.integer else x
        if self.pose is not None:
            q = self.pose.q0(out, run.size)
            for i in range(3):
                out[f"initial.q0[{i}]"] = q[:, i]
        if "conditions.seed" not in out:
            out["conditions.seed"] = self.base_seed + s
        return out

    def inputs(self) -> tuple[str, ...]:
        """The input columns of :meth:`draws` after ``run``, ``grid_point``, ``sample``."""
        names = [v.path for v in self.variables]
        if self.pose is not None:
            names += [f"initial.q0[{i}]" for i in range(3)]
        if "conditions.seed" not in names:
            names.append("conditions.seed")
        return tuple(names)

    def to_dict(self) -> dict:
        """A JSON-friendly description (manifest, summary)."""
        return {
            "n_runs": self.n_runs,
            "grid_points": self.grid_points,
            "samples": self.samples,
            "seed": self.seed,
            "chunk": self.chunk,
            "envelope_runs": self.envelope_runs,
            "variables": {v.path: v.describe() for v in self.variables},
        }
