"""One vocabulary for how a run ended, shared by the scipy and compiled backends and the batch engine.

:class:`RunStatus` is a ``str`` enumeration (``RunStatus.SUCCESS == "success"``)
whose members carry an integer code (used inside the compiled core and in
batch status arrays), a message and a suggested fix.
"""

from __future__ import annotations

import enum
import math

__all__ = [
    "RunStatus",
    "TrackingVerdict",
    "TRACKING_THRESHOLD",
    "CONVERGENCE_WINDOW_FRACTION",
    "convergence_window",
    "tracking_verdict",
    "settling_time_of",
]


class RunStatus(str, enum.Enum):
    """How a simulation run ended.

    Attributes of each member: ``code`` (int, the compiled core's status),
    ``summary`` (what happened) and ``fix`` (what to try).
    """

    SUCCESS = ("success", 0, "integration reached t_final", "")
    NONFINITE = (
        "nonfinite",
        1,
        "the closed loop produced a non-finite value",
        "check the gains and initial state; a singular transform or a diverging estimate gives inf/NaN",
    )
    STEP_TOO_SMALL = (
        "step_too_small",
        2,
        "the required step size fell below the spacing of floating-point numbers",
        "the closed loop is stiff or discontinuous here: loosen rtol/atol or use a sampled controller",
    )
    TOO_MANY_STEPS = ("too_many_steps", 3, "the integrator exceeded max_steps", "raise SolverOptions.max_steps or loosen the tolerances")
    DIVERGED = (
        "diverged",
        4,
        "the state exceeded the divergence bound",
        "the loop is unstable for these gains or conditions; lower the gains or raise RecordOptions.divergence_bound",
    )
    CONTROLLER_FAILED = (
        "controller_failed",
        5,
        "the controller could not evaluate its law",
        "the measured state is not finite or the update times do not increase",
    )
    SOLVER_FAILED = (
        "solver_failed",
        6,
        "the scipy integrator stopped",
        "see the solver's message; try another method or looser tolerances",
    )
    SINGULAR = (
        "singular",
        7,
        "a linear system of the loop was singular",
        "the chained transform or the mass matrix is singular here (Assumption 3)",
    )
    INTERRUPTED = ("interrupted", 8, "the run was interrupted", "rerun; finished work was kept")

    def __new__(cls, value: str, code: int, summary: str, fix: str):
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.code = code
        obj.summary = summary
        obj.fix = fix
        return obj

    def __str__(self) -> str:
        return self.value

    @classmethod
    def from_code(cls, code: int) -> RunStatus:
        """The member with integer ``code``."""
        member = _BY_CODE.get(int(code))
        if member is None:
            raise ValueError(f"unknown run status code {code!r}")
        return member

    @property
    def ok(self) -> bool:
        """True for SUCCESS."""
        return self is RunStatus.SUCCESS

    def describe(self, t: float | None = None, detail: str = "") -> str:
        """A one-line message: what happened, when, and the fix."""
        when = f" at t = {t:.6g} s" if t is not None and self is not RunStatus.SUCCESS else ""
        text = self.summary + when + (f": {detail}" if detail else "")
        return text + (f" ({self.fix})" if self.fix else "")


#: The members by integer code (:meth:`RunStatus.from_code`, once per run).
_BY_CODE = {member.code: member for member in RunStatus}

#: Position error (m) under which a run is judged to track (also the settling-time threshold).
TRACKING_THRESHOLD = 0.02

#: Share of the horizon, at its end, over which a converged run's position error must stay under the threshold:
#: the last quarter (5 s of the paper's 20 s). See :func:`convergence_window`.
CONVERGENCE_WINDOW_FRACTION = 0.25


def convergence_window(t_final: float) -> float:
    """The final window (s) over which a converged run's position error must stay under the threshold.

    A run is *converged* only if its position error was at or under the threshold at every observed
    instant of ``[t_final − window, t_final]``: the last instant above it (the settling time's last
    exceedance) lies before ``t_final − window``. A verdict on the last sample alone would call a run
    converged whose error swings through the threshold and happens to dip at t_final.

    Parameters
    ----------
    t_final : float
        The horizon, s (runs start at t = 0).

    Returns
    -------
    float
        :data:`CONVERGENCE_WINDOW_FRACTION` · t_final, s.
    """
    return CONVERGENCE_WINDOW_FRACTION * float(t_final)


class TrackingVerdict(str, enum.Enum):
    """Whether a run tracked: ``converged``, ``not_converged``, ``diverged``.

    ``converged`` means the run reached t_final and its position error stayed at or under the threshold
    over the final window (:func:`convergence_window`): its settling time (the first observed instant
    after the last one above the threshold) is at most ``t_final − window``. ``diverged`` means the
    integrator did not reach t_final (any failure status) or the final state is not finite.
    """

    CONVERGED = "converged"
    NOT_CONVERGED = "not_converged"
    DIVERGED = "diverged"

    def __str__(self) -> str:
        return self.value

    @property
    def code(self) -> int:
        """0 converged, 1 not converged, 2 diverged (for batch arrays)."""
        return {"converged": 0, "not_converged": 1, "diverged": 2}[self.value]

    @classmethod
    def from_code(cls, code: int) -> TrackingVerdict:
        return {0: cls.CONVERGED, 1: cls.NOT_CONVERGED, 2: cls.DIVERGED}[int(code)]


def tracking_verdict(
    status: RunStatus,
    final_position_error: float,
    threshold: float = TRACKING_THRESHOLD,
    *,
    settling_time: float,
    t_final: float,
) -> TrackingVerdict:
    """The verdict of a run from its integrator status, final position error (m) and settling time (s).

    Parameters
    ----------
    status : RunStatus
        How the integration ended.
    final_position_error : float
        Position error at t_final, m.
    threshold : float
        The tracking threshold, m (the settling time must be measured against it).
    settling_time : float
        The first observed instant after the last one with a position error above ``threshold``, s
        (0 if never above, inf if above at the end).
    t_final : float
        The horizon, s: the run converged only if ``settling_time <= t_final − convergence_window(t_final)``.
    """
    if not RunStatus(status).ok or not math.isfinite(final_position_error):
        return TrackingVerdict.DIVERGED
    settled = settling_time <= float(t_final) - convergence_window(t_final)  # False for NaN / inf
    return TrackingVerdict.CONVERGED if final_position_error <= threshold and settled else TrackingVerdict.NOT_CONVERGED


def settling_time_of(t, error, threshold: float = TRACKING_THRESHOLD) -> float:
    """The first instant of ``t`` after the last one with ``error`` above ``threshold`` (NaN counts as above), s.

    0 if the error never exceeds the threshold, inf if it does at the last instant.
    """
    import numpy as np

    t, e = np.asarray(t, dtype=float), np.asarray(error, dtype=float)
    above = np.nonzero(~(e <= threshold))[0]
    if above.size == 0:
        return 0.0
    if above[-1] == e.size - 1:
        return math.inf
    return float(t[above[-1] + 1])
