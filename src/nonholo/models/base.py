"""The model interface for the class of systems (1)–(2).

A model describes ``D(q) q̈ + C(q, q̇) q̇ + G(q) = Jᵀ(q) λ + B(q) τ`` with the
constraint ``J(q) q̇ = 0`` (eqs. 1–2 of the paper).  Models are immutable: the
physical parameters are a frozen dataclass (SI units) and a variant is made
with :meth:`MechanicalModel.replace`.  Evaluating a model has no side effects.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..errors import InputError
from ..units import guess_unit

__all__ = ["MechanicalModel", "ModelKernels", "KernelModel", "validate_parameters", "zero_known_terms"]


def zero_known_terms(q, dq, dq_ref, ddq_ref, p, out):
    """Y0 = 0: the known terms of a model whose dynamics are all Y β (every hand-written model)."""
    for i in range(out.shape[0]):
        out[i] = 0.0


class ModelKernels(NamedTuple):
    """Pure functions that define a model numerically.

    Each takes float64 arrays, the parameter vector ``p`` (see
    :meth:`KernelModel.kernel_parameters`) and a preallocated output array
    ``out`` that it overwrites entirely (every entry is assigned) and returns
    nothing.  They are written in the subset of Python that numba compiles
    and allocate nothing, so the reference path (plain Python) and the
    compiled path (numba, allocation-free) run the same definition.

    Signatures and output shapes: ``mass_matrix(q, p, out (n, n))``,
    ``coriolis_matrix(q, dq, p, out (n, n))``, ``gravity(q, p, out (n,))``,
    ``input_matrix(q, p, out (n, r))``, ``constraint_matrix(q, p, out (m, n))``,
    ``constraint_drift(q, dq, p, out (m,))``, ``null_space(q, p, out (n, n − m))``,
    ``regressor(q, dq, dq_ref, ddq_ref, p, out (n, n_params))``,
    ``known_terms(q, dq, dq_ref, ddq_ref, p, out (n,))``: the part Y0 of
    ``D q̈_r + C q̇_r + G = Y β + Y0`` that the known parameters make (zero by
    default, :func:`zero_known_terms`).
    """

    mass_matrix: Callable
    coriolis_matrix: Callable
    gravity: Callable
    input_matrix: Callable
    constraint_matrix: Callable
    constraint_drift: Callable
    null_space: Callable
    regressor: Callable
    known_terms: Callable = zero_known_terms


def validate_parameters(params: Any, positive: tuple[str, ...] = ()) -> None:
    """Reject non-finite parameters and non-positive values of ``positive`` fields."""
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if not np.isfinite(value):
            raise InputError(f"parameter {f.name}={value!r} is not finite; give a finite number in SI units")
        if f.name in positive and value <= 0:
            raise InputError(f"parameter {f.name}={value!r} must be positive (SI units)")


class MechanicalModel(abc.ABC):
    """Abstract Lagrangian system with nonholonomic constraints (eqs. 1–2).

    Attributes
    ----------
    n_coords, n_constraints, n_inputs, n_params : int
        Numbers of coordinates q, constraints (rows of J), inputs τ and
        inertial parameters β (the paper's n, m, r, p, which remain
        available as ``n``, ``m``, ``r``, ``p``).
    params : dataclass
        Frozen physical parameters (SI units).
    coordinate_names : tuple of str
        Names of q, length n.
    input_names : tuple of str
        Names of τ, length r.
    parameter_names : tuple of str
        Names of the inertial parameters β (Property 2, eq. 3), length p.
    coordinate_units, input_units, parameter_units : tuple of str
        Their SI units (empty: read from the names by :func:`nonholo.units.guess_unit`); see :attr:`units`.
    """

    n: int
    m: int
    r: int
    params: Any
    name: str = "model"
    coordinate_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    parameter_names: tuple[str, ...] = ()
    coordinate_units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    parameter_units: tuple[str, ...] = ()

    # ----------------------------------------------------------------- dynamics
    @abc.abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix D(q), shape (n, n), symmetric positive definite."""

    @abc.abstractmethod
    def coriolis_matrix(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q̇), shape (n, n), defined so that Ḋ − 2C is skew (Property 1)."""

    @abc.abstractmethod
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q), shape (n,), in N or N·m."""

    @abc.abstractmethod
    def input_matrix(self, q: np.ndarray) -> np.ndarray:
        """B(q), shape (n, r)."""

    @abc.abstractmethod
    def constraint_matrix(self, q: np.ndarray) -> np.ndarray:
        """J(q), shape (m, n)."""

    @abc.abstractmethod
    def constraint_drift(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """J̇(q, q̇) q̇, shape (m,): the term of the differentiated constraint."""

    @abc.abstractmethod
    def null_space(self, q: np.ndarray) -> np.ndarray:
        """R(q), shape (n, n − m), a basis of ker J(q) (eq. 4–5: J R = 0)."""

    @abc.abstractmethod
    def regressor(self, q: np.ndarray, dq: np.ndarray, dq_ref: np.ndarray, ddq_ref: np.ndarray) -> np.ndarray:
        """Φ(q, q̇, q̇_r, q̈_r), shape (n, p) (Property 2, eq. 3 corrected).

        ``D(q) q̈_r + C(q, q̇) q̇_r + G(q) = Φ β`` for every reference velocity
        q̇_r and acceleration q̈_r; β is :meth:`parameter_vector`.
        """

    @abc.abstractmethod
    def parameter_vector(self) -> np.ndarray:
        """The true inertial parameters β, shape (p,), ordered as parameter_names."""

    def known_terms(self, q: np.ndarray, dq: np.ndarray, dq_ref: np.ndarray, ddq_ref: np.ndarray) -> np.ndarray:
        """Y0(q, q̇, q̇_r, q̈_r), shape (n,): the terms of D q̈_r + C q̇_r + G no unknown multiplies (N or N·m).

        ``D q̈_r + C q̇_r + G = Y β + Y0`` (docs/derivation.md §11); zero unless the model has known terms.
        """
        return np.zeros(self.n)

    @property
    def has_known_terms(self) -> bool:
        """Whether Y0 can be nonzero (the loop then feeds it forward in (27); ``k.KT``)."""
        return False

    # ------------------------------------------------------------ conveniences
    @property
    def units(self) -> dict:
        """``{"q": units of q, "tau": units of τ, "beta": units of β}``, each a tuple as long as the names."""
        out = {}
        for kind, names, given in (
            ("q", self.coordinate_names, self.coordinate_units),
            ("tau", self.input_names, self.input_units),
            ("beta", self.parameter_names, self.parameter_units),
        ):
            out[kind] = tuple(given) if len(given) == len(names) else tuple(guess_unit(n, kind) for n in names)
        return out

    @property
    def physical_units(self) -> dict[str, str]:
        """Units of the physical parameters (the fields of :attr:`params`), by name.

        A field declares its unit in its metadata (``field(metadata={"unit": "kg"})``; ``from_lagrangian``
        fills it from ``units=``); otherwise an inertial parameter of the same name has β's unit and any
        other is read from its name (:func:`nonholo.units.guess_unit`).
        """
        beta = dict(zip(self.parameter_names, self.units["beta"], strict=True))
        return {f.name: f.metadata.get("unit") or beta.get(f.name) or guess_unit(f.name, "beta") for f in dataclasses.fields(self.params)}

    @property
    def p(self) -> int:
        """Number of inertial parameters β (the paper's p; see :attr:`n_params`)."""
        return len(self.parameter_names)

    @property
    def n_coords(self) -> int:
        """Number of generalised coordinates q (the paper's n)."""
        return self.n

    @property
    def n_constraints(self) -> int:
        """Number of nonholonomic constraints, the rows of J (the paper's m)."""
        return self.m

    @property
    def n_inputs(self) -> int:
        """Number of inputs τ, the columns of B (the paper's r)."""
        return self.r

    @property
    def n_params(self) -> int:
        """Number of inertial parameters β of the regressor (the paper's p)."""
        return self.p

    def replace(self, **changes: float) -> MechanicalModel:
        """A copy of the model with some parameters changed (``dataclasses.replace``)."""
        valid = [f.name for f in dataclasses.fields(self.params)]
        unknown = sorted(set(changes) - set(valid))
        if unknown:
            raise InputError(f"unknown parameter(s) {unknown} for {self.name}; valid names are {valid}")
        return type(self)(dataclasses.replace(self.params, **changes))

    def force_controllable(self, q: np.ndarray) -> bool:
        """Whether λ can be assigned independently of the motion at q: rank B(q) = n.

        The motion needs ``R2ᵀ B τ = w`` (n − m equations) and the force loop a
        generalised force along Jᵀ (m more); since ``[Rᵀ; J D⁻¹]`` is
        invertible, both can be met for every w and λ_c iff B has full row
        rank n.  With fewer inputs λ is set by the motion: for the two-wheel
        robot even ``J D⁻¹ B = 0``; for an off-axle centre of mass τ changes
        λ, but only through the torques the motion already fixes.
        """
        q = np.asarray(q, dtype=float)
        B = self.input_matrix(q)
        if B.shape[1] < self.n:
            return False
        scale = max(1.0, float(np.abs(B).max(initial=0.0)))
        return bool(np.linalg.matrix_rank(B, tol=1e-9 * scale) == self.n)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


class KernelModel(MechanicalModel):
    """A model whose numerics are a :class:`ModelKernels` bundle.

    Subclasses set ``kernels`` (a ModelKernels of module-level functions) and
    implement :meth:`kernel_parameters` and :meth:`parameter_vector`.
    """

    kernels: ModelKernels

    #: The methods computed through the kernels (a subclass that redefines one is run by its method).
    KERNEL_BACKED = (
        "mass_matrix",
        "coriolis_matrix",
        "gravity",
        "input_matrix",
        "constraint_matrix",
        "constraint_drift",
        "null_space",
        "regressor",
        "known_terms",
    )

    @abc.abstractmethod
    def kernel_parameters(self) -> np.ndarray:
        """The float64 parameter vector p passed to every kernel."""

    def _kp(self) -> np.ndarray:
        p = self.__dict__.get("_kp_cache")
        if p is None:
            p = np.ascontiguousarray(self.kernel_parameters(), dtype=float)
            p.setflags(write=False)
            self.__dict__["_kp_cache"] = p
        return p

    def _call(self, kernel, shape, *args):
        out = np.empty(shape)
        kernel(*args, self._kp(), out)
        return out

    def mass_matrix(self, q):
        return self._call(self.kernels.mass_matrix, (self.n, self.n), q)

    def coriolis_matrix(self, q, dq):
        return self._call(self.kernels.coriolis_matrix, (self.n, self.n), q, dq)

    def gravity(self, q):
        return self._call(self.kernels.gravity, (self.n,), q)

    def input_matrix(self, q):
        return self._call(self.kernels.input_matrix, (self.n, self.r), q)

    def constraint_matrix(self, q):
        return self._call(self.kernels.constraint_matrix, (self.m, self.n), q)

    def constraint_drift(self, q, dq):
        return self._call(self.kernels.constraint_drift, (self.m,), q, dq)

    def null_space(self, q):
        return self._call(self.kernels.null_space, (self.n, self.n - self.m), q)

    def regressor(self, q, dq, dq_ref, ddq_ref):
        return self._call(self.kernels.regressor, (self.n, self.p), q, dq, dq_ref, ddq_ref)

    def known_terms(self, q, dq, dq_ref, ddq_ref):
        return self._call(self.kernels.known_terms, (self.n,), q, dq, dq_ref, ddq_ref)

    @property
    def has_known_terms(self) -> bool:
        return self.kernels.known_terms is not zero_known_terms
