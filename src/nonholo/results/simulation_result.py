"""The result object of one simulation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..jsonable import to_jsonable  # floats for JSON: non-finite values become None, never a silent NaN
from ..status import TRACKING_THRESHOLD, RunStatus, TrackingVerdict, convergence_window, settling_time_of, tracking_verdict
from .identification import identification_caveats, identification_metrics
from .provenance import provenance
from .record_ends import first, last, peak  # NaN (written null) for a run that recorded nothing
from .result_columns import electrical_names, metric_units_of, record_units, result_series, schema_path, series_frame, write_series_csv

__all__ = ["SimulationResult", "provenance", "SETTLING_THRESHOLD", "schema_path"]

#: Position error (m) whose last exceedance defines ``settling_time`` (the tracking threshold).
SETTLING_THRESHOLD = TRACKING_THRESHOLD


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class SimulationResult:
    """Time-major records of one closed-loop simulation.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s.
    q, dq : ndarray, shape (N, n)
        Configuration and velocity of the true plant.
    lam, lam_desired, lam_command : ndarray, shape (N, m)
        Constraint force λ (N), its reference λ_d and the command λ_c.
    tau : ndarray, shape (N, r)
        Inputs.
    beta_hat : ndarray, shape (N, p)
        Parameter estimates β̂.
    y : ndarray, shape (N, n)
        Chained tracking error x − x_d.
    xi : ndarray, shape (N, 2)
        ξ = u − u* (eq. 21).
    V : ndarray, shape (N,)
        Lyapunov function (23) with the true D3 and β̃.
    constraint_residual : ndarray, shape (N, m)
        J(q) q̇ (m/s); zero for the exact plant.
    q_desired : ndarray, shape (N, n)
        q_d(t).
    x_desired : ndarray, shape (N, n)
        Chained reference x_d(t) = Ψ(q_d(t)).
    status : RunStatus
        How the integration ended (``RunStatus.SUCCESS`` when it reached t_final).
    message : str
        What happened (including the tracking verdict when the run did not track).
    stats : dict
        Solver statistics (function evaluations, wall time, …).
    provenance : dict
        Case, parameters, options, versions, creation time.
    case_summary : dict
        Gains and synthesis figures of the case (K, P, T, D, ‖·‖∞, …).
    names : dict
        Labels of q, τ and β.
    current, current_filtered, current_reference : ndarray, shape (N, r)
        Electric drive (docs/electric.md): the motor currents i, the command filter's i_f and the law's
        reference i* = τ*/(N k_t), A; (N, 0) when torque-driven (then ``tau`` is the input).
    voltage : ndarray, shape (N, r)
        The applied motor voltages v, V (after the voltage limit); (N, 0) when torque-driven.
    electrical_estimates : ndarray, shape (N, 3 r)
        β̂_e = (L̂, R̂, k̂_b) per motor (H, Ω, V·s/rad); (N, 0) when torque-driven.
    V_e : ndarray, shape (N,)
        The extended Lyapunov function V + ½ eᵀ L e + ½ β̃_eᵀ Γ_e β̃_e (E9), e = i − i_f; equal to V when torque-driven.
    regressor : ndarray, shape (N, 2 p)
        The law's regressor Φ (2 × p, row-major) at each record, for the excitation diagnostic
        (:mod:`nonholo.results.identification`); (N, 0) when not recorded.
    lam_natural : ndarray, shape (N, m)
        λ_nat, the constraint force the recorded motion (q, q̇) imposes on the true plant with no commanded
        input, N (−m v ω for the paper's robot; the force figure overlays it); (N, 0) when not recorded.
    block_series : dict
        The case's blocks' states in z and record columns (docs/blocks.md), ``<block>.<name>`` → (N, size); their
        kind, units and labels are ``names["blocks"]``.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    lam: np.ndarray
    lam_desired: np.ndarray
    lam_command: np.ndarray
    tau: np.ndarray
    beta_hat: np.ndarray
    y: np.ndarray
    xi: np.ndarray
    V: np.ndarray
    constraint_residual: np.ndarray
    q_desired: np.ndarray
    x_desired: np.ndarray
    status: str
    message: str
    stats: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    case_summary: dict = field(default_factory=dict)
    names: dict = field(default_factory=dict)
    current: np.ndarray | None = None
    current_filtered: np.ndarray | None = None
    current_reference: np.ndarray | None = None
    voltage: np.ndarray | None = None
    electrical_estimates: np.ndarray | None = None
    V_e: np.ndarray | None = None
    regressor: np.ndarray | None = None
    lam_natural: np.ndarray | None = None
    block_series: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Electric records default to (N, 0) (torque-driven) and V_e to V."""
        n_t = np.asarray(self.t).shape[0]
        for name in ("current", "current_filtered", "current_reference", "voltage", "electrical_estimates", "regressor", "lam_natural"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros((n_t, 0)))
        if self.V_e is None:
            object.__setattr__(self, "V_e", np.asarray(self.V, dtype=float).copy())

    @property
    def electric(self) -> bool:
        """Whether the run had an electric drive (currents and voltages recorded)."""
        return self.current.shape[1] > 0

    @property
    def tracking_threshold(self) -> float:
        """The position error (m) the verdict and the settling time are measured against."""
        return float(self.stats.get("tracking_threshold") or TRACKING_THRESHOLD)

    @property
    def convergence_window(self) -> float:
        """The final window (s) over which the error must stay under the threshold (:func:`nonholo.status.convergence_window`)."""
        return convergence_window(self.t[-1]) if self.t.size else math.nan

    @property
    def settling_time(self) -> float:
        """The first recorded instant after the last one with a position error above the threshold, s (0 if never, inf if at the end)."""
        return settling_time_of(self.t, self.position_error, self.tracking_threshold)

    @property
    def verdict(self) -> TrackingVerdict:
        """Whether the run tracked: converged (reached t_final and the position error stayed at or under the threshold over
        the final :attr:`convergence_window`), not_converged, or diverged."""
        if not self.t.size:
            return TrackingVerdict.DIVERGED
        pe = float(self.position_error[-1])
        return tracking_verdict(
            RunStatus(self.status), pe, self.tracking_threshold, settling_time=self.settling_time, t_final=float(self.t[-1])
        )

    @property
    def converged(self) -> bool:
        """The run reached t_final and its position error stayed within the tracking threshold over the final window."""
        return self.verdict is TrackingVerdict.CONVERGED

    @property
    def success(self) -> bool:
        """True when the run reached t_final (see :attr:`converged` for whether it tracked)."""
        return self.status == "success"

    @property
    def position_error(self) -> np.ndarray:
        """‖(x, y) − (x_d, y_d)‖, shape (N,), m."""
        return np.hypot(self.q[:, 0] - self.q_desired[:, 0], self.q[:, 1] - self.q_desired[:, 1])

    @property
    def heading_error(self) -> np.ndarray:
        """θ − θ_d wrapped to [−π, π), shape (N,), rad."""
        return _wrap(self.q[:, 2] - self.q_desired[:, 2])

    def plot(self, kind: str = "all", *, plant=None):
        """The figures of this run, the same ones the commands write; never calls ``show()``.

        Parameters
        ----------
        kind : str
            "all", or one of: "tracking_errors" (fig02), "chained_states" (fig03_05), "estimates" (fig06_07),
            "path" (fig08), "configuration" (fig09), "force" (fig10), "lyapunov", "torques", and for an
            electric drive "currents", "voltages", "electrical_estimates"
            (:data:`nonholo.plotting.figures.RESULT_FIGURES`).
        plant : MechanicalModel, optional
            The true plant (``case.plant``), needed only for a result that does not record λ_nat
            (:attr:`lam_natural`; every simulation records it), which the force figure overlays.

        Returns
        -------
        matplotlib.figure.Figure or dict of str to Figure
            The figure of ``kind``, or ``{kind: Figure}`` for "all". Close them with ``plt.close(fig)``.

        Raises
        ------
        InputError
            ``kind`` is not a figure of this result.
        """
        from ..plotting.figures import result_figures  # plotting sits above results: imported on use

        return result_figures(self, kind, plant=plant)

    def _repr_html_(self) -> str:
        """The notebook view: status and verdicts, key metrics with units, the path (:mod:`nonholo.results.notebook`)."""
        from .notebook import result_html

        return result_html(self)

    def _control_energy(self) -> float:
        """∫τᵀτ dt: trapezoidal for continuous control, exact (left sums of the held τ) for a sampled run."""
        tt = np.sum(self.tau**2, axis=1)
        if self.stats.get("control_rate_hz"):
            return float(np.sum(tt[:-1] * np.diff(self.t)))
        return float(np.trapezoid(tt, self.t))

    def _integrals(self, pe: np.ndarray) -> dict:
        """IAE ∫‖e_p‖ dt (m·s) and RMS position error (m), trapezoidal on the records, and the control energy (N²·m²·s)."""
        if self.t.size < 2:
            return {"iae": None, "rms_position_error": None, "control_energy": None}
        span = float(self.t[-1] - self.t[0])
        return {
            "iae": to_jsonable(np.trapezoid(pe, self.t)),
            "rms_position_error": to_jsonable(np.sqrt(np.trapezoid(pe**2, self.t) / span)),
            "control_energy": to_jsonable(self._control_energy()),
        }

    def metrics(self) -> dict:
        """Summary figures; the dictionary written to metrics.json."""
        pe = self.position_error
        settling = self.settling_time
        dV = np.diff(self.V)
        cs = self.case_summary
        verdict = self.verdict
        out = {
            "status": str(self.status),
            "message": self.message,
            "converged": verdict is TrackingVerdict.CONVERGED,
            "tracking_status": verdict.value,
            "tracking_threshold": self.tracking_threshold,
            "convergence_window": to_jsonable(self.convergence_window),
            "t_final": to_jsonable(self.t[-1]) if self.t.size else None,
            "K": cs.get("K"),
            "P": cs.get("P"),
            "T": cs.get("T"),
            "D": cs.get("D"),
            "hinf_norm": cs.get("hinf_norm"),
            "k1": cs.get("k1"),
            "final_position_error": to_jsonable(last(pe)),
            "final_heading_error": to_jsonable(abs(last(self.heading_error))),
            "final_chained_error": to_jsonable(np.linalg.norm(last(self.y))),
            "settling_time": to_jsonable(settling),
            "settling_threshold": self.tracking_threshold,
            "estimates": to_jsonable(last(self.beta_hat).tolist()),
            "true_parameters": cs.get("true_parameters"),
            "true_parameters_after_payload": (cs.get("payload") or {}).get("true_parameters_after"),
            "parameter_names": list(self.names.get("beta", ())),
            "peak_torque": to_jsonable(peak(self.tau)),
            **self._integrals(pe),
            "lambda_final": to_jsonable(last(self.lam).tolist()) if self.lam.shape[1] > 1 else to_jsonable(last(self.lam)[0]),
            "lambda_desired": to_jsonable(last(self.lam_desired).tolist())
            if self.lam.shape[1] > 1
            else to_jsonable(last(self.lam_desired)[0]),
            "lambda_error_final": to_jsonable(np.linalg.norm(last(self.lam) - last(self.lam_desired))),
            "force_controllable": cs.get("force_controllable"),
            "force_gain": cs.get("force_gain"),
            "V_initial": to_jsonable(first(self.V)),
            "V_final": to_jsonable(last(self.V)),
            "V_max_increase": to_jsonable(max(0.0, float(dV.max())) if dV.size else 0.0),
            "max_constraint_residual": to_jsonable(peak(self.constraint_residual)),
            **self._electric_metrics(),
            **self.identification(),
            "wall_time_s": self.stats.get("wall_time_s"),
            "nfev": self.stats.get("nfev"),
        }
        return out

    def identification(self, window: float | None = None) -> dict:
        """The identification keys of :meth:`metrics` (:func:`nonholo.results.identification.identification_metrics`):
        estimate_errors, excitation_min_eigenvalue, information_condition_number, estimates_excited_and_settled,
        estimates_trusted, impossible_estimates, …"""
        cs = self.case_summary
        true = (cs.get("payload") or {}).get("true_parameters_after") or cs.get("true_parameters")
        kw = {} if window is None else {"window": window}
        units = (self.names.get("units") or {}).get("beta")
        return identification_metrics(
            self.t,
            self.beta_hat,
            self.regressor,
            true,
            self.names.get("beta", ()),
            adapted=cs.get("adapted_parameters"),
            units=units,
            caveats=identification_caveats(cs),
            **kw,
        )

    def _electric_metrics(self) -> dict:
        """peak_voltage (V), peak_current (A), final_current_error max_j |i_j − i*_j| (A), electrical_estimates, V_e; None when torque-driven."""
        keys = (
            "peak_voltage",
            "peak_current",
            "final_current_error",
            "electrical_estimates",
            "electrical_parameter_names",
            "true_electrical_parameters",
            "V_e_initial",
            "V_e_final",
            "V_e_max_increase",
        )
        if not self.electric or not self.t.size:
            return dict.fromkeys(keys)
        dVe = np.diff(self.V_e)
        return {
            "peak_voltage": to_jsonable(np.abs(self.voltage).max()),
            "peak_current": to_jsonable(np.abs(self.current).max()),
            "final_current_error": to_jsonable(np.abs(self.current[-1] - self.current_reference[-1]).max()),
            "electrical_estimates": to_jsonable(self.electrical_estimates[-1].tolist()),
            "electrical_parameter_names": self._electrical_names(),
            "true_electrical_parameters": self.case_summary.get("true_electrical_parameters"),
            "V_e_initial": to_jsonable(self.V_e[0]),
            "V_e_final": to_jsonable(self.V_e[-1]),
            "V_e_max_increase": to_jsonable(max(0.0, float(dVe.max())) if dVe.size else 0.0),
        }

    def _electrical_names(self) -> list[str]:
        """``L1, R1, kb1, L2, …``: the electrical estimates' labels (motor j = input j)."""
        return electrical_names(self.current.shape[1])

    @property
    def units(self) -> dict:
        """Units of the records by kind, from the model and the transform (``names["units"]``).

        Keys "q", "tau", "beta" (the plant's coordinates, inputs and parameters), "x" and "u" (the chained
        states and inputs, empty when the transform states none) and "lambda" (the constraint forces: the
        model's ``constraint_units`` when it states them, else N for each row, the unit of constraints on
        velocities in m/s as the shipped models have).  Each is a list as long as its names.
        """
        return record_units(self)

    def series(self) -> list[tuple[str, np.ndarray, str, str]]:
        """(column name, 1-D series of shape (N,), unit, description) of every recorded series, in the CSV's order.

        The one list behind :meth:`columns`, :meth:`schema`, :meth:`to_csv` and :meth:`to_pandas`; a subclass
        with records of its own extends it (``super().series() + [...]``); built by
        :func:`nonholo.results.result_columns.result_series`.
        """
        return result_series(self)

    def columns(self) -> dict[str, np.ndarray]:
        """Named 1-D columns of every recorded series (for CSV or pandas); units in :meth:`schema`."""
        return {name: a for name, a, _, _ in self.series()}

    def schema(self) -> dict[str, dict]:
        """``{column: {"unit": ..., "description": ...}}`` of :meth:`columns` (the sidecar of timeseries.csv).

        The unit is "" where a column has none (a chained state that is a pure number is "1").
        """
        return {name: {"unit": unit, "description": text} for name, _, unit, text in self.series()}

    def metric_units(self) -> dict[str, object]:
        """Units of the keys of :meth:`metrics` (a list for a per-parameter or per-row entry; "" for a pure number)."""
        return metric_units_of(self)

    def to_pandas(self):
        """The records as a pandas DataFrame (pandas must be installed), one column per :meth:`columns` entry.

        ``df.attrs["units"]`` maps each column to its unit and ``df.attrs["descriptions"]`` to what it is
        (:meth:`schema`); ``df.attrs["names"]`` holds the names and units by kind (``names``).
        """
        return series_frame(self)

    def to_csv(self, path, *, schema: bool = True) -> Path:
        """Write every series to ``path`` as CSV, atomically, and its schema beside it.

        Parameters
        ----------
        path : path-like
            The CSV file (header: the names of :meth:`columns`, unchanged).
        schema : bool
            Also write ``<stem>.schema.json`` (``timeseries.csv`` → ``timeseries.schema.json``): for each column,
            in the CSV's order, its unit and description (:meth:`schema`).

        Returns
        -------
        Path
            The CSV file.
        """
        return write_series_csv(self, path, schema=schema)

    def save(self, path) -> Path:
        """Write the whole result to one ``.npz`` file (every array bit for bit, all metadata); see :mod:`nonholo.results.store`.

        ``nonholo.load_result(path)`` reads it back; a folder ``path`` gets ``result.npz`` inside.
        """
        from .store import save_result

        return save_result(self, path)
