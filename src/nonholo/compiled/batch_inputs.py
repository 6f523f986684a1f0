"""The inputs of a batch: per-run initial states and packed parameters (gains, named blocks, seeds), and :func:`perturb`."""

from __future__ import annotations

import warnings

import numpy as np

from ..conditions import disturbance_phases
from ..controllers.cascaded import ControllerGains
from ..errors import InputError, ShapeError
from .core import CompiledCase, compile_case
from .packed_rows import PackedRows
from .values import CODE_NAMES, VALUE_NAMES, resolve_values, value_code


def _rows(name: str, value, n_runs: int | None, width: int | None, allow_scalar: bool = False) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if allow_scalar and a.ndim == 0:
        return a
    if width is None:
        if a.ndim != 1:
            raise ShapeError(f"{name} must have shape (N,), got {a.shape}")
    elif a.ndim != 2 or a.shape[1] != width:
        raise ShapeError(f"{name} must have shape (N, {width}), got {a.shape}")
    if n_runs is not None and a.shape[0] != n_runs:
        raise ShapeError(f"{name} has {a.shape[0]} rows but the batch has {n_runs} runs")
    if not np.all(np.isfinite(a)):
        bad = np.unique(np.argwhere(~np.isfinite(a))[:, 0]).tolist()
        raise InputError(f"{name} has non-finite entries in run(s) {bad[:10]}; every entry must be a finite number")
    return a


_GAIN_KEYS = ("k1", "K", "P", "damping", "adaptation", "force_gain")
_GAIN_NDIM = {"k1": 0, "K": 1, "P": 2, "damping": 2, "adaptation": 2, "force_gain": 2}


def _gain_of_run(name: str, value, i: int, n_runs: int):
    """The value of gain ``name`` for run i: per-run arrays have one more leading axis of length N."""
    a = np.asarray(value, dtype=float)
    if a.ndim > _GAIN_NDIM[name] and a.shape[0] == n_runs and not (name == "K" and a.ndim == 1):
        return a[i]
    if name == "K" and a.ndim == 2 and a.shape[0] == n_runs:
        return a[i]
    return a


def apply_gains(cc: CompiledCase, CFG: np.ndarray, gains: dict, n_runs: int) -> None:
    """Per-run gains into the packed rows, each validated and packed by ``ControllerGains.build`` / ``packed()``."""
    unknown = sorted(set(gains) - set(_GAIN_KEYS))
    if unknown:
        raise InputError(f"unknown gain(s) {unknown}; valid keys are {list(_GAIN_KEYS)}")
    base = cc.case.controller.gains
    st = cc.structure
    lay = cc.layout
    defaults = {
        "k1": base.k1,
        "K": base.K,
        "P": base.P,
        "damping": base.damping,
        "adaptation": base.adaptation,
        "force_gain": base.force_gain,
    }
    for i in range(n_runs):
        values = {**defaults, **{k: _gain_of_run(k, v, i, n_runs) for k, v in gains.items()}}
        try:
            g = ControllerGains.build(**values, n=st.n, p=st.p, m=st.m, interconnection=base.interconnection)
        except InputError as exc:
            raise type(exc)(f"gains of run {i}: {exc}") from None
        for block, v in g.packed().items():
            o, size = lay.cfg[block]
            CFG[i, o : o + size] = np.asarray(v, dtype=float).ravel()


def _n_runs(n_runs, *arrays) -> int:
    sizes = {int(np.shape(a)[0]) for a in arrays if a is not None and np.ndim(a) >= 1}
    if n_runs is not None:
        if int(n_runs) != n_runs or n_runs < 1:
            raise InputError(f"n_runs={n_runs!r} must be a positive integer")
        sizes.add(int(n_runs))
    if not sizes:
        raise InputError("give n_runs or per-run arrays (initial_states, q0, dq0, plant_parameters, initial_estimates, gains)")
    if len(sizes) > 1:
        raise ShapeError(f"the per-run inputs disagree on the number of runs: {sorted(sizes)}")
    return sizes.pop()


def _batch_inputs(cc, n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, gains):
    """The per-run initial states Z0 (N, 2n + p) and packed parameters CFG (N, ·), checked."""
    gains = {} if gains is None else dict(gains)
    n, p = cc.structure.n, cc.structure.p
    per_run_ndim = {"k1": 1, "K": 2, "P": 3, "damping": 3, "adaptation": 3, "force_gain": 3}
    g_arrays = [v for key, v in gains.items() if np.ndim(v) == per_run_ndim.get(key, -1)]
    N = _n_runs(n_runs, initial_states, q0, dq0, plant_parameters, initial_estimates, *g_arrays)
    Z0 = np.tile(cc.z0, (N, 1))
    if initial_states is not None:
        if q0 is not None or dq0 is not None:
            raise InputError("give either initial_states or q0 / dq0, not both")
        Z0[:, : 2 * n] = _rows("initial_states", initial_states, N, 2 * n)
    if q0 is not None:
        Z0[:, :n] = _rows("q0", q0, N, n)
    if dq0 is not None:
        Z0[:, n : 2 * n] = _rows("dq0", dq0, N, n)
    CFG = PackedRows(cc.cfg, N)  # the shared row once, the varied columns per run
    if initial_estimates is not None:
        Z0[:, 2 * n : 2 * n + p] = _rows("initial_estimates", initial_estimates, N, p)
        _per_run_estimates(cc, CFG, Z0[:, 2 * n : 2 * n + p])
    if plant_parameters is not None:
        o, size = cc.layout.cfg["PP"]
        after = cc.layout.cfg.get(VALUE_NAMES["conditions.payload.plant_parameters"])  # the payload block's (conditions on)
        step = None if after is None else cc.cfg[after[0] : after[0] + size] - cc.cfg[o : o + size]  # the payload's change
        CFG[:, o : o + size] = _rows("plant_parameters", plant_parameters, N, size)
        if step is not None:
            CFG[:, after[0] : after[0] + size] = CFG[:, o : o + size] + step
    if gains:
        apply_gains(cc, CFG, gains, N)
    return Z0, CFG


def _per_run_estimates(cc, CFG, B0) -> None:
    """Each run's β̂(0) is its leakage centre (SGB) and must lie in the projection box (SGL, SGU)."""
    o, p = cc.layout.cfg["SGB"]
    CFG[:, o : o + p] = B0
    lo = cc.cfg[cc.layout.cfg["SGL"][0] : cc.layout.cfg["SGL"][0] + p]
    hi = cc.cfg[cc.layout.cfg["SGU"][0] : cc.layout.cfg["SGU"][0] + p]
    outside = np.flatnonzero(np.any((B0 < lo) | (B0 > hi), axis=1))
    if outside.size:
        raise InputError(
            f"initial_estimates of run(s) {outside[:10].tolist()} lie outside the projection box [{lo.tolist()}, {hi.tolist()}] "
            "of the case's AdaptationSafeguards; start inside it or widen the bounds"
        )


def batch_values(cc, values, blocks) -> dict:
    """``run_batch``'s ``values`` (option names) and deprecated ``blocks`` (codes), keyed by ``Layout.cfg`` key."""
    layout = cc.layout.cfg
    out = resolve_values(values, layout, "run_batch(values=)", stacklevel=5)
    if blocks is None:
        return out
    warnings.warn(
        "run_batch(blocks=) is deprecated and will be removed in the next release; use values= with option names "
        "(nonholo.compiled.values.VALUE_NAMES, e.g. values={'conditions.torque_limit': ...})",
        DeprecationWarning,
        stacklevel=3,
    )
    if not isinstance(blocks, dict):
        raise InputError(f"blocks must be a dict of block name to per-run values, got {type(blocks).__name__}")
    for name, v in blocks.items():
        code = name if name in layout else value_code(name, layout, "run_batch(blocks=)")
        if code in out:
            raise InputError(f"run_batch: {name!r} in blocks= names a value values= already gives; give it once")
        out[code] = v
    return out


def _apply_blocks(cc, CFG: np.ndarray, blocks: dict) -> None:
    """Per-run packed values (keyed by ``Layout.cfg`` key, from :func:`batch_values`) into the packed rows."""
    if not blocks:
        return
    layout = cc.layout.cfg
    if VALUE_NAMES["conditions.seed"] in blocks:
        raise InputError("conditions.seed (SEED) is set by seeds=, not values=")
    N = CFG.shape[0]
    for name, value in blocks.items():
        o, size = layout[name]
        a = np.asarray(value, dtype=float)
        label = CODE_NAMES.get(name, name)
        if a.ndim == 1 and a.shape[0] == N:
            a = np.repeat(a[:, None], size, axis=1)  # one number per run, the same in every slot
        if a.shape != (N, size):
            raise ShapeError(f"values[{label!r}] must have shape ({N}, {size}) or ({N},), got {np.shape(value)}")
        if np.isnan(a).any():
            bad = np.unique(np.argwhere(np.isnan(a))[:, 0]).tolist()
            raise InputError(f"values[{label!r}] has NaN entries in run(s) {bad[:10]}")
        CFG[:, o : o + size] = a


def run_seed(seed: int, index) -> np.ndarray:
    """The default noise seed of run ``index`` of a batch seeded ``seed``: a SplitMix64 hash of both, < 2⁵³.

    Hashing (rather than ``seed + index``) keeps batches with different seeds apart: run k + 1 of seed 0
    is not run k of seed 1.
    """
    mask = np.uint64(0xFFFFFFFFFFFFFFFF)
    with np.errstate(over="ignore"):
        z = (np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.asarray(index, dtype=np.uint64) + np.uint64(1)) & mask
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.int64)


def _batch_seeds(cc, CFG, seeds) -> None:
    """The noise seed of each run (``seeds`` (N,), or :func:`run_seed` of the case's seed and the run index) and the
    phases of a band-limited disturbance drawn from it, so that a batch run is the single run with its seed."""
    N = CFG.shape[0]
    if seeds is None:
        s = run_seed(cc.case.conditions.seed, np.arange(N))
    else:
        s = np.asarray(seeds)
        if s.shape != (N,) or not np.issubdtype(s.dtype, np.integer) or np.any(s < 0) or np.any(s >= 2**53):
            raise InputError(f"seeds must be {N} integers in [0, 2**53), one per run; got shape {s.shape} and dtype {s.dtype}")
    seed = VALUE_NAMES["conditions.seed"]  # the measurement noise's (a case with conditions on has it)
    if seed in cc.layout.cfg:
        CFG[:, cc.layout.cfg[seed][0]] = s.astype(float)
    d = cc.case.conditions.disturbance
    if d is not None and d.kind == "noise":
        od, size = cc.layout.cfg[VALUE_NAMES["conditions.disturbance.noise_phases"]]
        CFG[:, od : od + size] = np.array([disturbance_phases(int(v), size) for v in s])


def _std(name: str, value, size: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    a = np.broadcast_to(a, (size,)) if a.ndim == 0 else a
    if a.shape != (size,):
        raise ShapeError(f"{name} must be a scalar or have shape ({size},), got {a.shape}")
    if not np.all(np.isfinite(a) & (a >= 0)):
        raise InputError(f"{name} must be finite and non-negative standard deviations")
    return a


def perturb(
    case,
    n_runs: int,
    *,
    seed: int | None = None,
    seeds=None,
    q0=0.0,
    dq0=0.0,
    plant_parameters=0.0,
    initial_estimates=0.0,
) -> dict:
    """Random variations of a case for :func:`run_batch`, reproducible from a seed.

    Parameters
    ----------
    case : Case or CompiledCase
        The nominal case.
    n_runs : int
        Number of runs N.
    seed : int, optional
        Seed of one ``numpy.random.default_rng`` drawing all runs.
    seeds : array_like of int (N,), optional
        One seed per run instead: run i is drawn from ``default_rng(seeds[i])``
        alone, so it does not depend on the other runs.
    q0, dq0 : float or array_like (n,)
        Standard deviations of normal offsets added to q(0) (m, rad) and q̇(0).
    plant_parameters : float or array_like (len(kernel_parameters),)
        Relative standard deviations σ of the plant's kernel parameters:
        each is multiplied by exp(σ ξ), ξ standard normal (signs are kept).
    initial_estimates : float or array_like (p,)
        Relative standard deviations of β̂(0), likewise.

    Returns
    -------
    dict
        Keyword arguments for :func:`run_batch`: ``initial_states`` (N, 2n)
        and, where a spread was given, ``plant_parameters`` and
        ``initial_estimates``.
    """
    cc = compile_case(case, warm=())
    if int(n_runs) != n_runs or n_runs < 1:
        raise InputError(f"n_runs={n_runs!r} must be a positive integer")
    N = int(n_runs)
    n, p = cc.structure.n, cc.structure.p
    o, L = cc.layout.cfg["PP"]
    kp = cc.cfg[o : o + L]
    s_q, s_dq = _std("q0", q0, n), _std("dq0", dq0, n)
    s_pp, s_b = _std("plant_parameters", plant_parameters, L), _std("initial_estimates", initial_estimates, p)
    if seeds is not None:
        seeds = np.asarray(seeds)
        if seeds.shape != (N,):
            raise ShapeError(f"seeds must have shape ({N},), got {seeds.shape}")
        xi = np.empty((N, 2 * n + L + p))
        for i, s in enumerate(seeds):
            xi[i] = np.random.default_rng(int(s)).standard_normal(2 * n + L + p)
    else:
        xi = np.random.default_rng(seed).standard_normal((N, 2 * n + L + p))
    q = cc.z0[:n] + s_q * xi[:, :n]
    dq = cc.z0[n : 2 * n] + s_dq * xi[:, n : 2 * n]
    out = {"initial_states": np.hstack([q, dq])}
    if not np.all(np.isfinite(out["initial_states"])):
        raise InputError("the q0 / dq0 standard deviations are so large that some initial states are not finite numbers")
    if np.any(s_pp > 0):
        out["plant_parameters"] = _scaled("plant_parameters", kp, s_pp, xi[:, 2 * n : 2 * n + L])
    if np.any(s_b > 0):
        out["initial_estimates"] = _scaled("initial_estimates", cc.z0[2 * n : 2 * n + p], s_b, xi[:, 2 * n + L :])
    return out


def _scaled(name: str, nominal: np.ndarray, sigma: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """nominal · exp(σ ξ), refused if a non-zero nominal value would become 0 or inf (exp under- or overflows)."""
    with np.errstate(over="ignore", under="ignore"):
        v = nominal * np.exp(sigma * xi)
    bad = ((v == 0) | ~np.isfinite(v)) & (nominal != 0)
    if np.any(bad):
        runs = np.unique(np.nonzero(bad)[0])
        cols = sorted(set(np.nonzero(bad)[1].tolist()))
        raise InputError(
            f"{name}: the relative standard deviation(s) {sigma[cols].tolist()} of entries {cols} are so large that "
            f"exp(σ ξ) under- or overflows: {runs.size} run(s) (e.g. run {int(runs[0])}) would get a value of 0 or inf; "
            "use a spread of a few units at most (σ = 1 already spans a factor e² ≈ 7.4 at 2σ)"
        )
    return v
