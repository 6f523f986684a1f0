"""A closed-loop case: true plant, controller, reference and initial state."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controllers.cascaded import CascadedAdaptiveController
from ..errors import check_finite, check_shape
from ..models.base import MechanicalModel

__all__ = ["InitialState", "Case"]


@dataclass(frozen=True)
class InitialState:
    """q(0) and q̇(0), shape (n,) each (m, rad; m/s, rad/s)."""

    q: np.ndarray
    dq: np.ndarray

    @classmethod
    def build(cls, q, dq, n: int) -> "InitialState":
        q = check_finite("initial q", check_shape("initial q", q, (n,))).copy()
        dq = check_finite("initial dq", check_shape("initial dq", dq, (n,))).copy()
        q.setflags(write=False)
        dq.setflags(write=False)
        return cls(q=q, dq=dq)


@dataclass(frozen=True)
class Case:
    """Everything a simulation needs, and what it was built from.

    Attributes
    ----------
    name : str
        Scenario name.
    plant : MechanicalModel
        The true plant (its parameters are the "real" ones).
    controller : CascadedAdaptiveController
        The controller, with its own model, reference and gains.
    initial : InitialState
        Plant initial state; β̂(0) is ``controller.initial_estimates``.
    synthesis : Any
        The gain synthesis or certificate (``SynthesisResult`` or ``GainCertificate``).
    assumption : Any
        The Assumption 1 bounds (``Assumption1``).
    t_final : float
        Default horizon, s.
    info : dict
        Provenance: how the case was built (JSON-serialisable).
    """

    name: str
    plant: MechanicalModel
    controller: CascadedAdaptiveController
    initial: InitialState
    synthesis: Any
    assumption: Any
    t_final: float = 20.0
    info: dict = field(default_factory=dict)

    @property
    def reference(self):
        """The controller's reference."""
        return self.controller.reference

    @property
    def transform(self):
        """The chained-form transform."""
        return self.controller.transform
