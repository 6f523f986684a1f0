"""References designed in chained coordinates from a flat output.

For the chained form (9) of dimension n, x1 and xn are flat outputs.  With
x1d(t) = V t + s0 and xn = f(x1) along a path y = f(x):

    x_{n−k}d = f^{(k)}(x1d)  (k = 0 … n−2),     u1d = V,
    u2d = V f^{(n−1)}(x1d),                     u̇1d = 0,   u̇2d = V² f^{(n)}(x1d),

which satisfies ẋ2 = u2, ẋi = x_{i−1} u1 exactly.  u1d = V ≠ 0 is constant,
so Assumption 1 holds with D = V for any 0 < T < |V|.  The configuration
follows from the transform: q_d = Ψ⁻¹(x_d), q̇_d = R2(q_d) u_d.

The path derivatives are derived with sympy and generated as kernels
(:class:`ChainedReferenceKernels`) by :mod:`nonholo.codegen`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np

from .. import codegen
from ..errors import InputError
from ..transforms.base import ChainedTransform
from .base import Reference, ReferenceSample, check_reference_number

__all__ = ["ChainedReference", "ChainedReferenceKernels"]


class ChainedReferenceKernels(NamedTuple):
    """Pure, allocation-free, numba-compilable kernels of a chained reference.

    ``chained_state(t, p, out (n,))`` writes x_d(t), ``chained_input(t, p, out (2,))``
    u_d(t) and ``chained_input_rate(t, p, out (2,))`` u̇_d(t); p = (V, s0, path parameters…).
    """

    chained_state: Callable
    chained_input: Callable
    chained_input_rate: Callable


class ChainedReference(Reference):
    """x1d = V t + s0 and xnd = f(x1d): a reference with u1d = V away from zero.

    Parameters
    ----------
    transform : ChainedTransform
        Chained form of the system (n ≥ 3); supplies q_d = Ψ⁻¹(x_d).
    path : sympy.Expr
        f(s), the last chained coordinate as a function of the first (for
        the car: the lateral position y as a function of x), at least n times
        differentiable.
    variable : sympy.Symbol
        The symbol s of ``path``.
    speed : float
        V = u1d, nonzero (m/s for the car).
    start : float
        s0 = x1d(0).
    parameters : mapping sympy.Symbol -> float, optional
        Values of the other symbols of ``path``.
    name : str
        Reference name.

    Raises
    ------
    InputError
        A zero or non-finite speed, path symbols without a value, a
        transform of dimension < 3.
    """

    def __init__(
        self,
        transform: ChainedTransform,
        path,
        *,
        variable,
        speed: float = 1.0,
        start: float = 0.0,
        parameters: Mapping | None = None,
        name: str = "chained",
    ) -> None:
        import sympy

        if not isinstance(transform, ChainedTransform):
            raise InputError(f"transform must be a nonholo ChainedTransform, got {type(transform).__name__}")
        n = int(transform.n)
        if n < 3:
            raise InputError(f"a chained reference needs n ≥ 3, the transform has n = {n}")
        for label, v in (("speed", speed), ("start", start)):
            check_reference_number(label, v)
        if speed == 0:
            raise InputError("speed=0 makes u1d = 0, which violates Assumption 1 (u1d must stay away from zero); give V ≠ 0")
        if not isinstance(variable, sympy.Symbol):
            raise InputError(f"variable must be the sympy Symbol of the path, got {variable!r}")
        f = sympy.sympify(path)
        params, values = [], []
        for s, v in (parameters or {}).items():
            if not isinstance(s, sympy.Symbol):
                raise InputError(f"parameter key {s!r} is not a sympy Symbol")
            if isinstance(v, sympy.Expr) and v.is_number and v.is_real:
                v = float(v)  # sympy.pi, sympy.Rational(1, 2), ...
            fv = check_reference_number(f"path parameter {s}", v)
            params.append(s)
            values.append(fv)
        extra = f.free_symbols - {variable} - set(params)
        if extra:
            raise InputError(f"path uses {sorted(map(str, extra))}, which have no value; add them to parameters={{symbol: value}}")
        self.transform = transform
        self.name = name
        self.speed, self.start = float(speed), float(start)
        self.path = f
        self.variable = variable
        self.parameter_symbols = tuple(params)
        self._p = np.array([self.speed, self.start, *values], dtype=float)
        self._p.setflags(write=False)
        key = codegen.canonical_key("chained-reference", n, f, variable, tuple(params))

        def build() -> str:
            t, V, s0 = sympy.symbols("t V s0")
            taken = {str(s) for s in f.free_symbols}
            for sym in (t, V, s0):
                if str(sym) in taken:
                    raise InputError(f"the path may not use the symbol name {sym}; rename it")
            derivs = [f]
            for _ in range(n):
                derivs.append(sympy.diff(derivs[-1], variable))
            at = {variable: V * t + s0}
            d = [sympy.simplify(e).xreplace(at) for e in derivs]
            x = [V * t + s0] + [d[n - k] for k in range(2, n + 1)]
            K = codegen.KernelSpec
            specs = [
                K("chained_state", (("t", t),), sympy.Matrix(x), vector=True),
                K("chained_input", (("t", t),), sympy.Matrix([V, V * d[n - 1]]), vector=True),
                K("chained_input_rate", (("t", t),), sympy.Matrix([0, V**2 * d[n]]), vector=True),
            ]
            return codegen.generate_source(key, specs, [V, s0, *params], {"kind": "chained-reference", "n": n})

        mod = codegen.load_kernels("references", key, build)
        self.kernels = ChainedReferenceKernels(mod.chained_state, mod.chained_input, mod.chained_input_rate)
        self._n = n

    # ------------------------------------------------------------ builders
    @classmethod
    def sine(
        cls,
        transform: ChainedTransform,
        *,
        amplitude: float = 0.5,
        wavenumber: float = 0.5,
        phase: float = 0.0,
        offset: float = 0.0,
        speed: float = 1.0,
        start: float = 0.0,
    ) -> ChainedReference:
        """f(s) = offset + amplitude · sin(wavenumber · s + phase) (m, rad/m, rad)."""
        import sympy

        for label, v in (("amplitude", amplitude), ("wavenumber", wavenumber), ("phase", phase), ("offset", offset)):
            check_reference_number(label, v)
        s, A, k, ph, c = sympy.symbols("s A k phase offset")
        return cls(
            transform,
            c + A * sympy.sin(k * s + ph),
            variable=s,
            speed=speed,
            start=start,
            parameters={A: amplitude, k: wavenumber, ph: phase, c: offset},
            name="sine",
        )

    @classmethod
    def lane_change(
        cls,
        transform: ChainedTransform,
        *,
        width: float = 1.0,
        length: float = 2.0,
        position: float = 8.0,
        offset: float = 0.0,
        speed: float = 1.0,
        start: float = 0.0,
    ) -> ChainedReference:
        """A smooth lane change f(s) = offset + (width/2)(1 + tanh((s − position)/length)) (m).

        ``length`` sets the steepness (the change takes about 4·length in s).
        """
        import sympy

        for label, v in (("width", width), ("length", length), ("position", position), ("offset", offset)):
            check_reference_number(label, v)
        if not length > 0:
            raise InputError(f"length={length!r} must be a positive distance (m)")
        s, w, ln, s1, c = sympy.symbols("s w ell_lc s1 offset")
        return cls(
            transform,
            c + w / 2 * (1 + sympy.tanh((s - s1) / ln)),
            variable=s,
            speed=speed,
            start=start,
            parameters={w: width, ln: length, s1: position, c: offset},
            name="lane-change",
        )

    # ------------------------------------------------------------- queries
    def kernel_parameters(self) -> np.ndarray:
        """p = (V, s0, path parameters in order)."""
        return self._p

    def chained(self, t: float):
        """(x_d, u_d, u̇_d) at time t from the generated kernels; the controller's hot path."""
        k = self.kernels
        x, u, du = np.empty(self._n), np.empty(2), np.empty(2)
        k.chained_state(float(t), self._p, x)
        k.chained_input(float(t), self._p, u)
        k.chained_input_rate(float(t), self._p, du)
        return x, u, du

    def sample(self, t: float) -> ReferenceSample:
        """The reference at time t, with q_d = Ψ⁻¹(x_d) and q̇_d = R2(q_d) u_d."""
        x, u, du = self.chained(t)
        q = self.transform.from_chained(x)
        dq = self.transform.velocity(q, u)
        return ReferenceSample(t=float(t), q=q, dq=dq, x=x, u=u, du=du)

    def acceleration(self, t: float) -> np.ndarray:
        """q̈_d = R2(q_d) u̇_d + Ṙ2(q_d, q̇_d) u_d, shape (n,)."""
        s = self.sample(t)
        tr = self.transform
        return tr.velocity_matrix(s.q) @ s.du + tr.velocity_matrix_rate(s.q, s.dq) @ s.u

    def __repr__(self) -> str:
        return f"ChainedReference(name={self.name!r}, path={self.path}, speed={self.speed:g}, start={self.start:g})"
