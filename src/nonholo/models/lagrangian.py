"""Models of the class (1)–(2) derived from a Lagrangian with sympy.

:func:`from_lagrangian` takes the kinetic and potential energy, the
constraint matrix J(q) and the input matrix B(q) as sympy expressions and
returns a :class:`LagrangianModel` — a :class:`~nonholo.models.KernelModel`
with the same interface as the hand-written robot:

* ``D(q) = ∂²T/∂q̇²`` (T must be a quadratic form in q̇),
* ``C(q, q̇)`` from the Christoffel symbols of the first kind,
  ``C_kj = Σ_i ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) q̇_i``, so that
  ``Ḋ − 2C`` is skew (Property 1),
* ``G(q) = ∂V/∂q``, ``J``, ``J̇ q̇ = Σ_i (∂J/∂q_i) q̇_i q̇``, ``B``,
* a basis ``R(q)`` of ker J (given, or built by Cramer's rule on the best
  conditioned pivot columns, common factors removed, checked ``J R = 0``),
* the regressor ``Y(q, q̇, q̇_r, q̈_r)`` and the known terms
  ``Y0(q, q̇, q̇_r, q̈_r)`` with ``D q̈_r + C q̇_r + G = Y β + Y0``
  (Property 2, eq. 3 corrected; docs/derivation.md §11), β the ``unknown``
  parameters in order and Y0 the terms no unknown multiplies (made of the
  known parameters, those in ``parameters`` and not in ``unknown``);
  dynamics that are not linear in β are refused, naming the offending term.

The numeric code is generated once (see :mod:`nonholo.codegen`) and cached
on disk and in-process.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from .. import codegen
from ..errors import InputError
from ..units import guess_unit
from .base import KernelModel, ModelKernels, validate_parameters, zero_known_terms
from .lagrangian_checks import (
    _check_coordinates,
    _check_expressions,
    _check_finite_at_values,
    _check_free_symbols,
    _check_parameters,
    _check_units,
    _check_unknown,
    _class_name,
    _input_names,
    _unit_attributes,
)
from .lagrangian_derive import _SYMBOLIC_FIELDS, LagrangianSymbolic, _build_source, _derive

__all__ = ["from_lagrangian", "LagrangianModel", "LagrangianSymbolic"]

_KERNEL_NAMES = ModelKernels._fields
#: Version of the generated kernel set (part of the cache key: 2 added ``known_terms``).
KERNEL_SET_VERSION = 2
#: Random configurations (q ∈ [−1, 1]^n, seed 0) at which D > 0 is checked.
PD_SAMPLES = 16


# ------------------------------------------------------------------ model
class LagrangianModel(KernelModel):
    """Base class of the models made by :func:`from_lagrangian`.

    Each call of :func:`from_lagrangian` with a new structure creates a
    subclass carrying the generated kernels, its frozen parameter dataclass
    ``Parameters`` (one float field per parameter symbol, SI units) and the
    default values.  Instances are immutable; :meth:`replace` changes values.

    Parameters
    ----------
    params : Parameters, optional
        Parameter values; defaults to the values given to :func:`from_lagrangian`.

    Attributes
    ----------
    Parameters : type
        The generated frozen dataclass.
    parameter_names : tuple of str
        The unknown parameters β (what the controller adapts).
    all_parameter_names : tuple of str
        Every parameter, in the order of :meth:`kernel_parameters`.
    """

    Parameters: type
    all_parameter_names: tuple[str, ...] = ()
    _defaults: ClassVar[dict] = {}
    _unknown_index: tuple[int, ...] = ()
    _module: Any = None
    _spec: ClassVar[dict] = {}

    def __init__(self, params=None) -> None:
        cls = type(self)
        if cls is LagrangianModel:
            raise TypeError("LagrangianModel is a base class; build a model with nonholo.from_lagrangian(...)")
        self.params = params if params is not None else cls.Parameters(**cls._defaults)
        if not isinstance(self.params, cls.Parameters):
            raise TypeError(f"params must be {cls.Parameters.__name__}, got {type(self.params).__name__}")
        self._check_positive_definite()

    def _check_positive_definite(self) -> None:
        rng = np.random.default_rng(0)
        for q in rng.uniform(-1.0, 1.0, (PD_SAMPLES, self.n)):
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # huge parameter values: refused just below
                    D = self.mass_matrix(q)
            except OverflowError:
                D = np.full((self.n, self.n), np.inf)
            if not np.all(np.isfinite(D)):
                raise InputError(
                    f"{self.name}: the mass matrix D(q) is not finite at q = {np.round(q, 4).tolist()} with {self.params}; "
                    "give finite parameter values of physical size"
                )
            ev = np.linalg.eigvalsh(0.5 * D + 0.5 * D.T)  # halves first: D + Dᵀ may overflow
            if ev[0] <= 1e-10 * max(1.0, abs(ev[-1])):
                raise InputError(
                    f"{self.name}: the mass matrix D(q) = ∂²T/∂q̇² is not positive definite at q = {np.round(q, 4).tolist()} "
                    f"with {self.params} (eigenvalues {[float(format(e, '.6g')) for e in ev]}); D is singular or indefinite. Every "
                    "velocity must carry kinetic energy: check that T has a term for each coordinate and that masses "
                    "and inertias are positive"
                )

    def kernel_parameters(self) -> np.ndarray:
        """All parameter values, ordered as ``all_parameter_names``."""
        return np.array([getattr(self.params, f) for f in self.all_parameter_names], dtype=float)

    def parameter_vector(self) -> np.ndarray:
        """The true values of the unknown parameters β, ordered as ``parameter_names``."""
        return self._kp()[list(self._unknown_index)].copy()

    @property
    def symbolic(self) -> LagrangianSymbolic:
        """The sympy expressions the kernels were generated from."""
        cls = type(self)
        cached = cls.__dict__.get("_symbolic_cache")
        if cached is None:
            import sympy

            meta = codegen.metadata(cls._module)["symbolic"]
            values = {}
            for k in _SYMBOLIC_FIELDS:
                v = sympy.sympify(meta[k])
                values[k] = sympy.Matrix(v) if isinstance(v, sympy.MatrixBase) else v
            cached = LagrangianSymbolic(**values)
            cls._symbolic_cache = cached
        return cached

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params == self.params  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self), self.params))

    def __reduce__(self):
        cls = type(self)
        return (_rebuild, (cls._spec, dataclasses.asdict(self.params)))


def _rebuild(spec: dict, values: dict) -> LagrangianModel:
    spec = dict(spec)
    params = spec.pop("parameters")
    return from_lagrangian(parameters={s: values[str(s)] for s in params}, **spec)


_CLASSES: dict = {}


def _parameters_class(cname: str, name: str, fields: Sequence[str], units: Mapping | None = None) -> type:
    """The frozen dataclass ``<cname>Parameters`` with one float field per parameter, validated on creation.

    Each field's unit is in its metadata (``"unit"``): the one given in ``units``, else read from the name.
    """
    units = dict(units or {})

    def __post_init__(self) -> None:
        validate_parameters(self)

    Parameters = dataclasses.make_dataclass(
        f"{cname}Parameters",
        [(f, float, dataclasses.field(metadata={"unit": units.get(f) or guess_unit(f, "beta")})) for f in fields],
        frozen=True,
        namespace={"__post_init__": __post_init__, "__doc__": f"Parameters of the {name} model (SI units): {', '.join(fields)}."},
    )
    Parameters.__module__ = __name__
    return Parameters


def _model_class(key: str, module, meta: dict, name: str, input_names: tuple, defaults: dict, spec: dict, units=()) -> type:
    """The subclass of :class:`LagrangianModel` for this structure, name, defaults and units (made once, then reused)."""
    ck = (key, name, input_names, tuple(defaults.items()), tuple(units))
    cls = _CLASSES.get(ck)
    if cls is not None:
        return cls
    fields = meta["parameter_fields"]
    cname = _class_name(name)
    Parameters = _parameters_class(cname, name, fields, dict(units))
    kernels = ModelKernels(**{k: getattr(module, k) for k in _KERNEL_NAMES})
    if not meta["known_terms"]:
        kernels = kernels._replace(known_terms=zero_known_terms)  # Y0 ≡ 0: the loop folds the known-term code away
    unknown = meta["unknown"]
    attrs = {
        "__doc__": (
            f"{name}: model generated by nonholo.from_lagrangian; q = ({', '.join(meta['coordinate_names'])}), β = ({', '.join(unknown)})."
        ),
        "__module__": __name__,
        "n": meta["n"],
        "m": meta["m"],
        "r": meta["r"],
        "name": name,
        "coordinate_names": tuple(meta["coordinate_names"]),
        "input_names": input_names,
        "parameter_names": tuple(unknown),
        "all_parameter_names": tuple(fields),
        **_unit_attributes(dict(units), tuple(meta["coordinate_names"]), input_names, tuple(unknown)),
        "kernels": kernels,
        "Parameters": Parameters,
        "_defaults": dict(defaults),
        "_unknown_index": tuple(fields.index(u) for u in unknown),
        "_module": module,
        "_spec": spec,
        "key": key,
    }
    cls = type(f"{cname}Model", (LagrangianModel,), attrs)
    _CLASSES[ck] = cls
    return cls


# -------------------------------------------------------------- public API
def from_lagrangian(
    *,
    q: Sequence,
    dq: Sequence,
    kinetic_energy,
    constraints,
    input_matrix,
    parameters: Mapping,
    unknown: Sequence,
    potential_energy=0,
    null_space=None,
    name: str = "lagrangian",
    input_names: Sequence[str] | None = None,
    units: Mapping[str, str] | None = None,
) -> LagrangianModel:
    """A model of the class (1)–(2) from its Lagrangian (sympy).

    Parameters
    ----------
    q, dq : sequence of sympy.Symbol, length n
        Generalised coordinates and their velocities (distinct symbols).
    kinetic_energy : sympy.Expr
        T(q, q̇) = ½ q̇ᵀ D(q) q̇, in J; may involve parameter symbols.
    constraints : sympy.Matrix, shape (m, n), 1 ≤ m < n
        J(q) of the constraint J(q) q̇ = 0 (one row per constraint).
    input_matrix : sympy.Matrix, shape (n, r)
        B(q): the generalised force of the inputs τ is B τ.
    parameters : mapping sympy.Symbol -> float
        Every parameter symbol with its true value (SI units); the order is
        that of :meth:`LagrangianModel.kernel_parameters`.
    unknown : sequence of sympy.Symbol
        The parameters β the controller adapts (a subset of ``parameters``);
        D q̈_r + C q̇_r + G must be affine in them: ``Y β + Y0`` with Y0
        (:meth:`~nonholo.models.MechanicalModel.known_terms`) the terms of the
        known parameters, which the controller feeds forward.
    potential_energy : sympy.Expr, default 0
        V(q), in J.
    null_space : sympy.Matrix, shape (n, n − m), optional
        A basis R(q) of ker J; computed symbolically when omitted.
    name : str
        Model name (reports, class name).
    input_names : sequence of str, optional
        Names of τ; default ``tau_1 … tau_r``.
    units : mapping str -> str, optional
        SI units by coordinate, input or parameter name, known or unknown (e.g.
        ``{"phi": "rad", "f_drive": "N", "R": "Ω"}``); the others are read from the
        names (:func:`nonholo.units.guess_unit`).  Figures, tables and reports show them
        (:attr:`~nonholo.models.MechanicalModel.physical_units`).

    Returns
    -------
    LagrangianModel
        With ``parameter_names`` (unknowns), ``coordinate_names``,
        ``input_names``, ``name``, ``kernel_parameters()``,
        ``parameter_vector()``, ``replace(**values)`` and ``symbolic``.

    Raises
    ------
    InputError
        Ill-posed input: q/dq of different lengths or not symbols, symbols
        without a value (listed), non-finite values, unknown parameters not
        in ``parameters``, T not quadratic in q̇, dynamics not linear in the
        unknowns (the term is named),
        D not positive definite at random states, a null space with J R ≠ 0.
    ShapeError
        ``constraints`` not m × n with 1 ≤ m < n, ``input_matrix`` not n × r,
        ``null_space`` not n × (n − m).

    Examples
    --------
    >>> x, y, th, dx, dy, dth, m, I0 = sympy.symbols("x y theta dx dy dtheta m I0")  # doctest: +SKIP
    >>> model = from_lagrangian(q=[x, y, th], dq=[dx, dy, dth],               # doctest: +SKIP
    ...     kinetic_energy=(m * (dx**2 + dy**2) + I0 * dth**2) / 2,
    ...     constraints=sympy.Matrix([[sympy.cos(th), sympy.sin(th), 0]]),
    ...     input_matrix=B, parameters={m: 0.5, I0: 0.5}, unknown=[m, I0])
    """
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"name must be a non-empty string (the model name), got {name!r}")
    qs, dqs = _check_coordinates(q, dq)
    params, values = _check_parameters(parameters, qs, dqs)
    unk = _check_unknown(unknown, values)
    T, V, J, B, R_user = _check_expressions(kinetic_energy, potential_energy, constraints, input_matrix, null_space, len(qs))
    _check_free_symbols(qs, dqs, params, unk, T=T, V=V, J=J, B=B, R=R_user)
    _check_finite_at_values(values, T=T, V=V, J=J, B=B, R=R_user)
    input_names = _input_names(input_names, B.shape[1])
    unit_items = _check_units(units, [str(x) for x in qs], input_names, [str(s) for s in params])
    return _make_model(qs, dqs, T, V, J, B, R_user, params, values, unk, name, input_names, unit_items)


# ------------------------------------------------------- generation, class
def _make_model(qs, dqs, T, V, J, B, R_user, params, values, unk, name, input_names, units=()) -> LagrangianModel:
    """Load (or derive and generate) the kernels of the checked structure and instantiate its class."""
    import sympy

    Jm = sympy.ImmutableMatrix(J)
    Bm = sympy.ImmutableMatrix(B)
    Rm = None if R_user is None else sympy.ImmutableMatrix(R_user)
    key = codegen.canonical_key("lagrangian", KERNEL_SET_VERSION, tuple(qs), tuple(dqs), T, V, Jm, Bm, tuple(params), tuple(unk), Rm)

    def build() -> str:
        R = None if R_user is None else sympy.Matrix(R_user)
        sym = _derive(qs, dqs, T, V, sympy.Matrix(J), sympy.Matrix(B), params, unk, R, values)
        return _build_source(key, sym)

    module = codegen.load_kernels("lagrangian", key, build)
    meta = codegen.metadata(module)
    spec = {
        "q": tuple(qs),
        "dq": tuple(dqs),
        "kinetic_energy": T,
        "potential_energy": V,
        "constraints": Jm,
        "input_matrix": Bm,
        "parameters": tuple(params),
        "unknown": tuple(unk),
        "null_space": Rm,
        "name": name,
        "input_names": input_names,
    }
    defaults = {str(s): values[s] for s in params}
    cls = _model_class(key, module, meta, name, input_names, defaults, spec, units)
    return cls()
