"""A model whose unknown parameters are extended by the input friction coefficients (docs/derivation.md §13).

Friction on input i, τ_f,i = F_v,i ω_i + F_c,i tanh(ω_i/ω_s) on the input speeds ω = Bᵀ(q) q̇, enters the
dynamics (1) as ``D q̈ + C q̇ + G = Jᵀλ + B (τ − τ_f)``.  It is linear in (F_v, F_c), so moving it to the left,

    D q̈_r + C q̇_r + G + B τ_f = Y β + Y_v F_v + Y_c F_c,   Y_v = B diag(ω),  Y_c = B diag(tanh(ω/ω_s)),

and β_ext = (β, F_v, F_c) is the unknown vector of the same class (Property 2 with 2r more columns that do not
depend on q̇_r, q̈_r).  :class:`FrictionAdaptiveModel` is that model: its dynamics are the base model's, its
:meth:`regressor` the extended one.  The loop computes the friction columns itself (structure flag ``k.FA``,
:func:`nonholo.loop.law.friction_columns`) from the base's kernels, so every backend runs it unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, check_number
from .base import MechanicalModel

__all__ = ["FrictionAdaptiveModel", "friction_parameter_names", "friction_units"]


def friction_parameter_names(input_names) -> tuple:
    """``("F_v_<input>", …, "F_c_<input>", …)``: the names of the 2r friction coefficients, viscous first."""
    return tuple(f"F_v_{n}" for n in input_names) + tuple(f"F_c_{n}" for n in input_names)


def friction_units(input_units) -> tuple:
    """Units of the friction coefficients: τ's unit per (rad/s) for F_v (N·m·s/rad, or N·s/m for a force), τ's for F_c."""
    viscous = []
    for u in input_units:
        viscous.append({"N·m": "N·m·s/rad", "N": "N·s/m"}.get(u, f"{u}·s" if u else ""))
    return tuple(viscous) + tuple(input_units)


class FrictionAdaptiveModel(MechanicalModel):
    """``base`` with β extended by a viscous and a Coulomb friction coefficient per input.

    Parameters
    ----------
    base : MechanicalModel
        Any model of the class (its dynamics, constraints and inputs are this model's).
    friction_velocity : float
        ω_s > 0 of the smooth Coulomb term tanh(ω/ω_s), rad/s (m/s for a force input).
    viscous, coulomb : float or sequence of float
        The true F_v (N·m·s/rad) and F_c (N·m) per input, for :meth:`parameter_vector` (β̃ in V and the
        estimate errors); the plant's friction itself is a condition (:class:`nonholo.Conditions`).

    Raises
    ------
    InputError
        ``friction_velocity`` not a positive number, a negative coefficient, or an input with no speed
        (a column of B along Jᵀ: its ω = Bᵀ q̇ is zero on every admissible motion, so its friction cannot act
        or be identified).
    """

    #: Read by the loop's assembly (:mod:`nonholo.loop.assemble`, a lower layer that does not import models).
    adapts_friction = True

    def __init__(self, base: MechanicalModel, friction_velocity: float, viscous=0.0, coulomb=0.0) -> None:
        if not isinstance(base, MechanicalModel):
            raise InputError(f"FrictionAdaptiveModel needs a nonholo model as base, got {type(base).__name__}")
        if isinstance(base, FrictionAdaptiveModel):
            raise InputError("the model already adapts its friction (FrictionAdaptiveModel); give its base model")
        self.base = base
        self.friction_velocity = check_number("friction_velocity", friction_velocity, positive=True)
        r = base.n_inputs
        self.viscous = _per_input("viscous", viscous, r)
        self.coulomb = _per_input("coulomb", coulomb, r)
        self.n, self.m, self.r = base.n, base.m, base.r
        self.params = base.params
        self.name = f"{base.name}+friction"
        self.coordinate_names = base.coordinate_names
        self.input_names = base.input_names
        self.parameter_names = tuple(base.parameter_names) + friction_parameter_names(base.input_names)
        self.coordinate_units = base.units["q"]
        self.input_units = base.units["tau"]
        self.parameter_units = tuple(base.units["beta"]) + friction_units(base.units["tau"])

    @property
    def base_params(self) -> int:
        """p of the base model: the friction coefficients are β[p:p + r] (viscous) and β[p + r:] (Coulomb)."""
        return self.base.n_params

    def mass_matrix(self, q):
        return self.base.mass_matrix(q)

    def coriolis_matrix(self, q, dq):
        return self.base.coriolis_matrix(q, dq)

    def gravity(self, q):
        return self.base.gravity(q)

    def input_matrix(self, q):
        return self.base.input_matrix(q)

    def constraint_matrix(self, q):
        return self.base.constraint_matrix(q)

    def constraint_drift(self, q, dq):
        return self.base.constraint_drift(q, dq)

    def null_space(self, q):
        return self.base.null_space(q)

    def known_terms(self, q, dq, dq_ref, ddq_ref):
        return self.base.known_terms(q, dq, dq_ref, ddq_ref)

    @property
    def has_known_terms(self) -> bool:
        return self.base.has_known_terms

    def kernel_parameters(self) -> np.ndarray:
        """The base model's kernel parameters (the loop runs the base's kernels; empty for a model without)."""
        kp = getattr(self.base, "kernel_parameters", None)
        return np.asarray(kp(), dtype=float) if callable(kp) else np.zeros(0)

    def input_speeds(self, q, dq) -> np.ndarray:
        """ω = Bᵀ(q) q̇, shape (r,) (rad/s for a wheel)."""
        return self.base.input_matrix(np.asarray(q, float)).T @ np.asarray(dq, float)

    def regressor(self, q, dq, dq_ref, ddq_ref) -> np.ndarray:
        """(Y, B diag(ω), B diag(tanh(ω/ω_s))), shape (n, p + 2r): D q̈_r + C q̇_r + G + B τ_f = Y_ext β_ext."""
        q = np.asarray(q, float)
        B = self.base.input_matrix(q)
        w = B.T @ np.asarray(dq, float)
        return np.hstack([self.base.regressor(q, dq, dq_ref, ddq_ref), B * w, B * np.tanh(w / self.friction_velocity)])

    def parameter_vector(self) -> np.ndarray:
        """(β of the base, F_v, F_c), shape (p + 2r,)."""
        return np.concatenate([np.asarray(self.base.parameter_vector(), float), self.viscous, self.coulomb])

    def with_friction(self, viscous, coulomb) -> FrictionAdaptiveModel:
        """The same model with other true friction coefficients (the conditions of a run)."""
        return FrictionAdaptiveModel(self.base, self.friction_velocity, viscous, coulomb)

    def replace(self, **changes: float) -> FrictionAdaptiveModel:
        """The base model with some parameters changed, its friction kept (a payload, a sweep of m, …)."""
        return FrictionAdaptiveModel(self.base.replace(**changes), self.friction_velocity, self.viscous, self.coulomb)

    def check_input_speeds(self, q) -> None:
        """Refuse an input whose speed is zero on every admissible motion (Rᵀ B_j = 0 at q: it acts along Jᵀ).

        Raises
        ------
        InputError
            Naming the input and the fix.
        """
        q = np.asarray(q, float)
        B, R = self.base.input_matrix(q), self.base.null_space(q)
        scale = max(1.0, float(np.abs(B).max(initial=0.0)))
        for j, name in enumerate(self.input_names):
            if float(np.abs(R.T @ B[:, j]).max(initial=0.0)) <= 1e-9 * scale:
                raise InputError(
                    f"adapt_friction: input {name!r} of the model {self.base.name!r} has no input velocity (ω = Bᵀ q̇ is zero on "
                    "every admissible motion: it acts along Jᵀ), so its friction can neither act nor be adapted; "
                    "use a model whose inputs all move (e.g. actuation='wheels') or adapt_friction=False"
                )

    def __repr__(self) -> str:
        return f"FrictionAdaptiveModel({self.base!r}, friction_velocity={self.friction_velocity:g})"


def _per_input(name: str, value, r: int) -> np.ndarray:
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * r
    if len(items) == 1:
        items = items * r
    if len(items) != r:
        raise InputError(f"FrictionAdaptiveModel {name}= has {len(items)} values; give one or {r} (one per input)")
    out = np.array([check_number(f"FrictionAdaptiveModel {name}[{i}]", v, nonnegative=True) for i, v in enumerate(items)])
    if not all(math.isfinite(v) for v in out):
        raise InputError(f"FrictionAdaptiveModel {name}={out.tolist()} must be finite")
    return out
