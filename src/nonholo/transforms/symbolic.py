"""User-supplied chained-form transforms from sympy expressions.

:class:`SymbolicChainedTransform` takes the chained state x = Ψ(q) and the
velocity matrix R2(q) (q̇ = R2 u) — or a null-space basis R(q) with Ω1(q),
R2 = R Ω1 (Remark 2) — and generates the :class:`TransformKernels` through
the code generator of :mod:`nonholo.codegen` (Ṙ2 from the Jacobian of R2).
The chained inputs are read from the Jacobian of Ψ, ``u1 = ∇Ψ1 · q̇`` and
``u2 = ∇Ψ2 · q̇`` (exact on the constraint manifold, as for the unicycle).
The inverse Ψ⁻¹ is generated from the given expressions, or computed by a
damped Newton iteration on Ψ.

Use :func:`nonholo.transforms.check_chained_form` to confirm numerically that
the kinematics really become chained form.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .. import codegen
from ..errors import InputError, ShapeError
from .base import KernelTransform, TransformKernels

__all__ = ["SymbolicChainedTransform"]


def _symbols(label: str, value) -> list:
    import sympy

    if isinstance(value, sympy.MatrixBase):
        value = list(value)
    if not isinstance(value, (list, tuple)):
        raise InputError(f"{label} must be a list of sympy symbols, got {type(value).__name__}")
    for i, s in enumerate(value):
        if not isinstance(s, sympy.Symbol):
            raise InputError(f"{label}[{i}] = {s!r} is not a sympy Symbol")
    if len(set(value)) != len(value):
        raise InputError(f"{label} repeats a symbol; every entry must be distinct")
    return list(value)


def _exprs(label: str, value, n: int) -> list:
    import sympy

    if isinstance(value, sympy.MatrixBase):
        value = list(value)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        got = len(value) if isinstance(value, (list, tuple)) else type(value).__name__
        raise ShapeError(f"{label} must list {n} expressions (one per coordinate), got {got}")
    return [sympy.sympify(e) for e in value]


def _mat(label: str, value, shape: tuple) -> object:
    import sympy

    try:
        M = sympy.Matrix(value)
    except Exception as exc:
        raise InputError(f"{label} must be a sympy Matrix of shape {shape} ({exc})") from None
    if M.shape != shape:
        raise ShapeError(f"{label} has shape {M.shape}, expected {shape}")
    return M


class SymbolicChainedTransform(KernelTransform):
    """A chained-form transform given by sympy expressions, with generated kernels.

    Parameters
    ----------
    q : sequence of sympy.Symbol, length n ≥ 3
        The configuration symbols, in the model's order.
    chained_state : sequence of sympy.Expr, length n
        x = Ψ(q).
    velocity_matrix : sympy.Matrix, shape (n, 2), optional
        R2(q) with q̇ = R2(q) u on the constraint manifold.
    null_space : sympy.Matrix, shape (n, 2), optional
        Instead of ``velocity_matrix``: a basis R(q) of ker J (e.g.
        ``model.symbolic.null_space``); then R2 = R Ω1.
    omega1 : sympy.Matrix, shape (2, 2), optional
        Ω1(q) of v = Ω1 u; computed as (∂Ψ_{1,2}/∂q R)⁻¹ when omitted.
    inverse : sequence of sympy.Expr, length n, optional
        q = Ψ⁻¹(x) in the symbols ``chained_symbols``; without it Ψ⁻¹ is
        computed numerically by Newton's method (not numba-compilable).
    chained_symbols : sequence of sympy.Symbol, length n, optional
        The symbols of x in ``inverse``; default ``x1 … xn``.
    parameters : mapping sympy.Symbol -> float, optional
        Values of the parameters in the expressions (e.g. a wheelbase), SI.
    name : str
        Transform name.
    newton_guess : array_like, shape (n,), optional
        Starting point of the Newton inverse (default zeros).

    Raises
    ------
    InputError, ShapeError
        Wrong lengths or shapes, symbols without a value, both or neither of
        ``velocity_matrix`` and ``null_space``, a non-finite parameter.
    """

    def __init__(
        self,
        q: Sequence,
        chained_state: Sequence,
        velocity_matrix=None,
        *,
        null_space=None,
        omega1=None,
        inverse: Sequence | None = None,
        chained_symbols: Sequence | None = None,
        parameters: Mapping | None = None,
        name: str = "symbolic",
        newton_guess=None,
    ) -> None:
        qs = _symbols("q", q)
        n = len(qs)
        if n < 3:
            raise InputError(f"a chained form needs n ≥ 3 coordinates, got {n}")
        psi = _exprs("chained_state", chained_state, n)
        params, values = _parameter_values(parameters)
        R2, R, Om = _velocity_inputs(n, velocity_matrix, null_space, omega1)
        xs, inv = _inverse_inputs(n, inverse, chained_symbols, params)
        allowed = set(qs) | set(params)
        _check_free_symbols(allowed, chained_state=psi, velocity_matrix=R2, null_space=R, omega1=Om)

        self.n = n
        self.name = name
        self.coordinate_symbols = tuple(qs)
        self.parameter_symbols = tuple(params)
        self._values = np.array(values, dtype=float)
        self._values.setflags(write=False)
        key = codegen.canonical_key(
            "chained-transform",
            tuple(qs),
            tuple(psi),
            R2,
            R,
            Om,
            None if inv is None else tuple(inv),
            None if xs is None else tuple(xs),
            tuple(params),
        )
        self.key = key

        def build() -> str:
            specs, has_omega1 = _kernel_specs(qs, psi, R2, R, Om, xs, inv, allowed)
            meta = {"kind": "chained-transform", "n": n, "inverse": inv is not None, "omega1": has_omega1}
            return codegen.generate_source(key, specs, params, meta)

        mod = codegen.load_kernels("transforms", key, build)
        self._module = mod
        self._jacobian = mod.jacobian
        self._omega1 = getattr(mod, "independent_velocity_map", None)
        self._guess = _newton_guess(n, newton_guess)
        from_chained = getattr(mod, "from_chained", None) or self._python_newton_kernel()
        self.kernels = TransformKernels(
            to_chained=mod.to_chained,
            from_chained=from_chained,
            velocity_matrix=mod.velocity_matrix,
            velocity_matrix_rate=mod.velocity_matrix_rate,
            chained_input=mod.chained_input,
        )

    # ------------------------------------------------------------------
    def kernel_parameters(self) -> np.ndarray:
        """Parameter values, ordered as ``parameter_symbols``."""
        return self._values

    @property
    def has_inverse(self) -> bool:
        """Whether Ψ⁻¹ is generated from given expressions (else Newton)."""
        return hasattr(self._module, "from_chained")

    def jacobian(self, q) -> np.ndarray:
        """∂Ψ/∂q at q, shape (n, n)."""
        return self._call(self._jacobian, (self.n, self.n), q)

    def independent_velocity_map(self, q) -> np.ndarray:
        """Ω1(q), shape (2, 2) (only when built from ``null_space``)."""
        if self._omega1 is None:
            raise NotImplementedError(f"{self.name}: built from velocity_matrix=, so Ω1 is not known; build it from null_space= to get Ω1")
        return self._call(self._omega1, (2, 2), q)

    def _python_newton_kernel(self):
        """The Newton inverse as a kernel that runs in the Python path only (numba cannot compile it)."""

        def from_chained(x, p, out):
            self._newton_kernel(x, p, out)

        from_chained.__loop_python_only__ = (
            f"the chained transform {self.name!r} has no explicit inverse Ψ⁻¹ (a Newton iteration in numpy); "
            "give SymbolicChainedTransform(inverse=…) to compile it"
        )
        return from_chained

    def _newton_kernel(self, x, p, out, *, tol: float = 1e-12, max_iter: int = 60) -> None:
        n = self.n
        x = np.asarray(x, dtype=float)
        qk = self._guess.copy()
        F = np.empty(n)
        Jk = np.empty((n, n))
        self._module.to_chained(qk, p, F)
        F -= x
        scale = 1.0 + float(np.abs(x).max(initial=0.0))
        for _ in range(max_iter):
            err = float(np.abs(F).max())
            if not math.isfinite(err):
                break
            if err <= tol * scale:
                out[:] = qk
                return
            self._jacobian(qk, p, Jk)
            try:
                step = np.linalg.solve(Jk, F)
            except np.linalg.LinAlgError:
                break
            alpha = 1.0
            while alpha > 1e-6:  # backtracking: accept the first step that decreases |F|
                trial = qk - alpha * step
                Ft = np.empty(n)
                self._module.to_chained(trial, p, Ft)
                Ft -= x
                if np.all(np.isfinite(Ft)) and np.abs(Ft).max() < err:
                    qk, F = trial, Ft
                    break
                alpha *= 0.5
            else:
                break
        raise InputError(
            f"{self.name}: Newton's method could not invert Ψ at x = {np.round(x, 6).tolist()} from the guess "
            f"{self._guess.tolist()} (residual {float(np.abs(F).max()):.3g}); x may lie outside the transform's domain. "
            "Give inverse= (closed-form Ψ⁻¹) or a newton_guess= near the solution"
        )

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.key == self.key and np.array_equal(other._values, self._values)  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((self.key, self._values.tobytes()))

    def __repr__(self) -> str:
        vals = ", ".join(f"{s}={v:g}" for s, v in zip(self.parameter_symbols, self._values))
        return f"SymbolicChainedTransform(name={self.name!r}, n={self.n}{', ' + vals if vals else ''})"


# ---------------------------------------------------------------------- the inputs of SymbolicTransform
def _parameter_values(parameters) -> tuple[list, list[float]]:
    """(symbols, finite float values) of ``parameters`` ({sympy.Symbol: number}), InputError naming a bad one."""
    import sympy

    params, values = [], []
    for s, v in (parameters or {}).items():
        if not isinstance(s, sympy.Symbol):
            raise InputError(f"parameter key {s!r} is not a sympy Symbol")
        try:
            fv = float(v)
        except (TypeError, ValueError):
            raise InputError(f"parameter {s} = {v!r} is not a number") from None
        if not math.isfinite(fv):
            raise InputError(f"parameter {s} = {v!r} is not finite; give a finite value in SI units")
        params.append(s)
        values.append(fv)
    return params, values


def _velocity_inputs(n: int, velocity_matrix, null_space, omega1):
    """(R2, R, Ω1) as immutable matrices, exactly one of R2 and R given (Ω1 only with R)."""
    import sympy

    if (velocity_matrix is None) == (null_space is None):
        raise InputError("give exactly one of velocity_matrix=R2 (n×2, q̇ = R2 u) or null_space=R (n×2) with optional omega1=Ω1")
    if velocity_matrix is not None:
        if omega1 is not None:
            raise InputError("omega1 is only used with null_space=; with velocity_matrix=R2 leave it out")
        return sympy.ImmutableMatrix(_mat("velocity_matrix", velocity_matrix, (n, 2))), None, None
    R = sympy.ImmutableMatrix(_mat("null_space", null_space, (n, 2)))
    Om = None if omega1 is None else sympy.ImmutableMatrix(_mat("omega1", omega1, (2, 2)))
    return None, R, Om


def _inverse_inputs(n: int, inverse, chained_symbols, params):
    """(chained symbols x, inverse expressions q(x)), or (None, None) without an inverse."""
    import sympy

    if inverse is None:
        return None, None
    xs = _symbols("chained_symbols", chained_symbols) if chained_symbols is not None else list(sympy.symbols(f"x1:{n + 1}"))
    if len(xs) != n:
        raise ShapeError(f"chained_symbols has {len(xs)} symbols, expected {n}")
    inv = _exprs("inverse", inverse, n)
    extra = set().union(*(e.free_symbols for e in inv)) - set(xs) - set(params)
    if extra:
        raise InputError(
            f"inverse uses {sorted(map(str, extra))}, which are neither chained symbols {[str(s) for s in xs]} "
            "nor parameters; pass chained_symbols= (the symbols of x) and give parameter values"
        )
    return xs, inv


def _check_free_symbols(allowed: set, **inputs) -> None:
    """InputError naming the input that uses a symbol neither in q nor among the parameters."""
    import sympy

    for label, exprs in inputs.items():
        if exprs is None:
            continue
        extra = set().union(*(sympy.sympify(e).free_symbols for e in exprs)) - allowed
        if extra:
            raise InputError(
                f"{label} uses {sorted(map(str, extra))}, which are not in q and have no value; add them to parameters={{symbol: value}}"
            )


def _velocity_symbols(qs, taken: set) -> list:
    """A symbol ``<q>_dot`` for each coordinate, renamed (``_`` appended) where it clashes with ``taken``."""
    import sympy

    taken = {str(s) for s in taken}
    dqs = []
    for s in qs:
        nm = f"{s.name}_dot"
        while nm in taken:
            nm += "_"
        taken.add(nm)
        dqs.append(sympy.Symbol(nm))
    return dqs


def _kernel_specs(qs, psi, R2, R, Om, xs, inv, allowed) -> tuple[list, bool]:
    """The kernels of a chained transform (ψ, R2, Ṙ2, u = ∂ψ₁₂/∂q q̇, ∂ψ/∂q, the inverse, Ω1) and whether Ω1 is one."""
    import sympy

    n = len(qs)
    dqs = _velocity_symbols(qs, allowed)
    Jpsi = sympy.Matrix([[sympy.diff(p_, s) for s in qs] for p_ in psi])
    Vm, Omm = R2, Om
    if Vm is None:
        if Omm is None:
            Omm = (Jpsi[:2, :] * R).applyfunc(sympy.simplify).inv().applyfunc(sympy.simplify)
        Vm = (R * Omm).applyfunc(sympy.simplify)
    dR2 = sympy.zeros(n, 2)
    for i, s in enumerate(qs):
        dR2 += sympy.Matrix(Vm).diff(s) * dqs[i]
    dR2 = dR2.applyfunc(sympy.simplify)
    u = Jpsi[:2, :] * sympy.Matrix(dqs)
    K = codegen.KernelSpec
    specs = [
        K("to_chained", (("q", qs),), sympy.Matrix(psi), vector=True),
        K("velocity_matrix", (("q", qs),), Vm),
        K("velocity_matrix_rate", (("q", qs), ("dq", dqs)), dR2),
        K("chained_input", (("q", qs), ("dq", dqs)), u, vector=True),
        K("jacobian", (("q", qs),), Jpsi),
    ]
    if inv is not None:
        specs.append(K("from_chained", (("x", xs),), sympy.Matrix(inv), vector=True))
    if Omm is not None:
        specs.append(K("independent_velocity_map", (("q", qs),), sympy.Matrix(Omm)))
    return specs, Omm is not None


def _newton_guess(n: int, newton_guess) -> np.ndarray:
    """The starting point (n,) of the numerical inverse: zeros, or the user's finite guess."""
    if newton_guess is None:
        return np.zeros(n)
    guess = np.asarray(newton_guess, dtype=float)
    if guess.shape != (n,) or not np.all(np.isfinite(guess)):
        raise ShapeError(f"newton_guess must be {n} finite numbers, got {np.asarray(newton_guess).tolist()}")
    return guess
