"""Force-loop study: final force error against K_λ beside the (I + K_λ)⁻¹ law."""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..backends import simulate
from ..cases.paper import paper_case
from ..errors import ForceNotControllableWarning, InputError
from ..files import atomic_write_text
from ..simulation.options import SolverOptions

__all__ = ["ForceGainSweep", "force_gain_sweep", "natural_force"]

DEFAULT_GAINS = (0.0, 0.36, 1.0, 3.0, 10.0, 30.0)


def natural_force(case, q, dq) -> np.ndarray:
    """λ the motion alone imposes at (q, q̇) on the true plant (no force along Jᵀ), shape (m,)."""
    from ..simulation.plant import constrained_dynamics

    return constrained_dynamics(case.plant, q, dq, np.zeros(case.plant.n_inputs))[1]


@dataclass(frozen=True)
class ForceGainSweep:
    """Final force error for several K_λ, simulated and predicted.

    Attributes
    ----------
    gains : ndarray (k,)
        Scalar K_λ values.
    error_simulated : ndarray (k,)
        λ(t_f) − λ_d(t_f), N.
    error_predicted : ndarray (k,)
        (1 + K_λ)⁻¹ λ_nat(t_f), with λ_nat the force the motion imposes, N.
    lambda_natural : ndarray (k,)
        λ_nat(t_f), N.
    final_position_error : ndarray (k,)
        Motion tracking at t_f for each gain, m (unaffected by the force loop).
    result : SimulationResult or None
        The run of the first gain: the case the figure's subtitle names and the force's unit.
    """

    gains: np.ndarray
    error_simulated: np.ndarray
    error_predicted: np.ndarray
    lambda_natural: np.ndarray
    final_position_error: np.ndarray
    t_final: float
    result: object = field(default=None, repr=False, compare=False)

    @property
    def relative_deviation(self) -> np.ndarray:
        """|simulated − predicted| / |predicted|."""
        return np.abs(self.error_simulated - self.error_predicted) / np.maximum(np.abs(self.error_predicted), 1e-300)

    def to_dict(self) -> dict:
        return {
            "t_final": self.t_final,
            "force_gain": self.gains.tolist(),
            "lambda_error_simulated": self.error_simulated.tolist(),
            "lambda_error_predicted": self.error_predicted.tolist(),
            "lambda_natural": self.lambda_natural.tolist(),
            "relative_deviation": self.relative_deviation.tolist(),
            "final_position_error": self.final_position_error.tolist(),
        }

    def to_csv(self, path) -> None:
        """Write the table atomically."""
        buf = io.StringIO()
        buf.write("force_gain,lambda_error_simulated,lambda_error_predicted,relative_deviation,lambda_natural,final_position_error\n")
        for row in zip(
            self.gains, self.error_simulated, self.error_predicted, self.relative_deviation, self.lambda_natural, self.final_position_error
        ):
            buf.write(",".join(f"{v:.10g}" for v in row) + "\n")
        atomic_write_text(path, buf.getvalue())

    def table(self) -> str:
        """A plain-text table."""
        lines = ["  K_lambda   error sim [N]   (1+K)^-1 lam_nat [N]   rel. dev.   pos. error [m]"]
        for k, es, ep, rd, pe in zip(
            self.gains, self.error_simulated, self.error_predicted, self.relative_deviation, self.final_position_error
        ):
            lines.append(f"  {k:8.3g}   {es:13.6f}   {ep:20.6f}   {rd:9.2e}   {pe:14.3e}")
        return "\n".join(lines)


def force_gain_sweep(
    gains=DEFAULT_GAINS,
    *,
    t_final: float = 20.0,
    solver: SolverOptions = SolverOptions(),
    backend: str = "scipy",
    build=None,
    **overrides,
) -> ForceGainSweep:
    """Simulate the fully actuated paper case for each K_λ and compare with the law.

    Parameters
    ----------
    gains : sequence of float
        K_λ values (> −1).
    t_final : float
        Horizon, s.
    backend : {"scipy", "compiled"}
        Simulation backend.
    build : callable (K_λ) -> Case, optional
        Builds the case of one gain (e.g. a scenario's :meth:`~nonholo.scenarios.Scenario.rebuild`);
        by default :func:`nonholo.paper_case` with ``overrides``.
    **overrides
        Further :func:`nonholo.paper_case` options (``actuation`` defaults to "full"), without ``build``.
    """
    gains = np.asarray(gains, dtype=float).ravel()
    if gains.size == 0 or np.any(gains <= -1) or not np.all(np.isfinite(gains)):
        raise InputError(f"force gains {gains.tolist()} must be finite and > −1")
    overrides.setdefault("actuation", "full")
    if overrides.get("force_feedforward"):
        raise InputError("force_gain_sweep compares against (I + K_λ)⁻¹ λ_nat, which holds without feed-forward; drop force_feedforward")
    sim, pred, nat, pos, first = [], [], [], [], None
    for k in gains:
        with warnings.catch_warnings():
            warnings.simplefilter("error", ForceNotControllableWarning)
            case = paper_case(force_gain=float(k), t_final=t_final, **overrides) if build is None else build(float(k))
        res = simulate(case, t_final, solver=solver, backend=backend)
        first = res if first is None else first
        lam_nat = natural_force(case, res.q[-1], res.dq[-1])
        sim.append(float(res.lam[-1, 0] - res.lam_desired[-1, 0]))
        pred.append(float(lam_nat[0] / (1.0 + k)))
        nat.append(float(lam_nat[0]))
        pos.append(float(res.position_error[-1]))
    return ForceGainSweep(
        gains=gains,
        error_simulated=np.array(sim),
        error_predicted=np.array(pred),
        lambda_natural=np.array(nat),
        final_position_error=np.array(pos),
        t_final=float(t_final),
        result=first,
    )
