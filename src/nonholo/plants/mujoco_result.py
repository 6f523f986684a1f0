"""The result of a MuJoCo run: a :class:`~nonholo.results.SimulationResult` with the contact measurements."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..results.simulation_result import SimulationResult

__all__ = ["MujocoResult", "SLIP_THRESHOLD"]

#: Slip speed (m/s, longitudinal at a wheel or lateral at the axle centre) above which a sample counts as slipping;
#: MuJoCo's soft contacts creep at about a_lat · 1 ms below it (docs/mujoco.md).
SLIP_THRESHOLD = 0.05


def _f(x):
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass(frozen=True)
class MujocoResult(SimulationResult):
    """A :class:`SimulationResult` of :meth:`MujocoPlant.run <nonholo.plants.MujocoPlant.run>`.

    The inherited fields hold what the ideal simulator records, measured in MuJoCo: ``q``, ``dq`` of the axle
    centre, ``tau`` the held wheel torques, ``beta_hat`` the controller's estimates; ``y``, ``xi``, ``V``,
    ``q_desired``, ``x_desired`` evaluated by the same recorder kernel as the ideal simulator's (V with the
    effective parameters as the true ones); ``lam`` is the **measured** lateral contact force (the sum of the
    floor's forces on the robot along Jᵀ = (cos θ, sin θ), N, positive to the robot's right) and
    ``constraint_residual`` is J q̇, the **measured** lateral slip speed of the axle centre (m/s).

    Attributes
    ----------
    lam_model : ndarray, shape (N, 1)
        λ of the ideal-constraint model at the measured motion and torques (−m v ω for the paper's robot), N.
    wheel_slip : ndarray, shape (N, 2)
        Longitudinal slip of the right and left wheel, m/s: rim speed r ω·(ẑ × f) (ω the wheel's angular velocity
        in the world) minus the ground speed of its centre along the heading f; positive when it spins faster
        than it travels.
    wheel_normal, wheel_traction : ndarray, shape (N, 2)
        Vertical force and horizontal force magnitude of the floor on each wheel (right, left), N.
    lift : ndarray, shape (N,)
        Height of the axle centre above its rest height, m.
    """

    lam_model: np.ndarray | None = None
    wheel_slip: np.ndarray | None = None
    wheel_normal: np.ndarray | None = None
    wheel_traction: np.ndarray | None = None
    lift: np.ndarray | None = None

    @property
    def slipping(self) -> np.ndarray:
        """Samples where a wheel slips or the axle centre slides sideways by more than :data:`SLIP_THRESHOLD`, shape (N,)."""
        lateral = np.abs(self.constraint_residual).max(axis=1) if self.t.size else np.zeros(0)
        return (np.abs(self.wheel_slip).max(axis=1) > SLIP_THRESHOLD) | (lateral > SLIP_THRESHOLD)

    def _slip_metrics(self) -> dict:
        s = self.slipping
        dt = np.diff(self.t, append=self.t[-1]) if self.t.size else np.zeros(0)
        ratio = self.wheel_traction / np.maximum(self.wheel_normal, 1e-9)
        late = self.t >= 0.5 * self.t[-1] if self.t.size else np.zeros(0, bool)
        err = (self.lam - self.lam_model)[:, 0]
        return {
            "max_wheel_slip": _f(np.abs(self.wheel_slip).max()),
            "max_lateral_slip": _f(np.abs(self.constraint_residual).max()),
            "final_lateral_slip": _f(self.constraint_residual[-1, 0]),
            "slip_time": _f(np.sum(dt[s])),
            "last_slip_time": _f(self.t[s][-1]) if s.any() else None,
            "slip_threshold": SLIP_THRESHOLD,
            "max_traction_ratio": _f(np.max(np.where(self.wheel_normal > 1e-6, ratio, 0.0))),
            "min_wheel_normal": _f(self.wheel_normal.min()),
            "max_lift": _f(np.abs(self.lift).max()),
            "lambda_model_final": _f(self.lam_model[-1, 0]),
            "lambda_vs_model_final": _f(err[-1]),
            "lambda_vs_model_rms_second_half": _f(np.sqrt(np.mean(err[late] ** 2))),
        }

    def metrics(self) -> dict:
        """:meth:`SimulationResult.metrics` plus the contact measurements (``max_wheel_slip``, ``slip_time``, λ against the model, …)."""
        out = super().metrics()
        out["plant"] = "mujoco"
        if self.t.size:
            out.update(self._slip_metrics())
        return out

    def series(self) -> list[tuple[str, np.ndarray, str, str]]:
        """:meth:`SimulationResult.series` plus ``lambda_model``, the wheels' slip, normal and traction forces, and ``lift``."""
        force = self.units["lambda"][0]
        rows = [("lambda_model", self.lam_model[:, 0], force, "lambda of the ideal-constraint model at the measured motion")]
        for k, side in enumerate(("right", "left")):
            rows.append((f"slip_{side}", self.wheel_slip[:, k], "m/s", f"longitudinal slip of the {side} wheel"))
            rows.append((f"normal_{side}", self.wheel_normal[:, k], "N", f"vertical floor force on the {side} wheel"))
            rows.append((f"traction_{side}", self.wheel_traction[:, k], "N", f"horizontal floor force on the {side} wheel"))
        rows.append(("lift", self.lift, "m", "height of the axle centre above its rest height"))
        return super().series() + rows

    def metric_units(self) -> dict[str, object]:
        """:meth:`SimulationResult.metric_units` plus the units of the contact measurements."""
        force = self.units["lambda"][0]
        slip = {k: "m/s" for k in ("max_wheel_slip", "max_lateral_slip", "final_lateral_slip", "slip_threshold")}
        forces = {k: force for k in ("lambda_model_final", "lambda_vs_model_final", "lambda_vs_model_rms_second_half")}
        other = {"slip_time": "s", "last_slip_time": "s", "max_traction_ratio": "", "min_wheel_normal": "N", "max_lift": "m"}
        return {**super().metric_units(), **slip, **forces, **other}
