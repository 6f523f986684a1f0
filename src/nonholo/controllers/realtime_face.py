"""The discrete-time face of the cascaded controller, for a real robot or another simulator (the kernel run as Python)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..conditions import Conditions
from ..errors import InputError, check_finite, check_shape
from ..loop import realtime as loop_realtime
from .cascaded import CascadedAdaptiveController
from .delay_line import DelayLine, checked_applied, checked_delay

__all__ = ["RealTimeController", "checked_current", "new_realtime_state"]


@dataclass
class RealTimeController:
    """Discrete-time face for a real robot or another simulator.

    Call :meth:`update` at every control instant with the measured state; it
    integrates the adaptive law between calls (trapezoidal rule, exact for a
    rate that is linear in time; the rate does not depend on β̂ so the rule
    stays explicit; with leakage it is evaluated at the previous β̂, and a
    projection clips the updated β̂ into its box) and returns τ to hold until
    the next call, rate-limited and saturated by the torque limits of
    ``conditions`` (the controller-side conditions; the plant-side ones act on the
    plant and are not read here).  A ``delay`` or sensor noise in ``conditions`` is
    refused (:class:`~nonholo.InputError`): :meth:`update` returns at once and uses
    the state it is given, so it would ignore them; simulate them by giving the
    Conditions to the case.  The law is
    the kernel :func:`nonholo.loop.realtime.realtime_update`, run as Python
    (:class:`nonholo.compiled.CompiledRealTimeController` runs it compiled).

    With a current loop (``controller.current_loop``) :meth:`update` also takes
    the measured motor currents and returns the voltages to hold (V, clipped to
    the loop's voltage limit): the kernel
    :func:`nonholo.loop.realtime.realtime_update_electric` (the command filter
    and β̂_e integrated by the trapezoidal rule; docs/electric.md §7).

    On a robot with an input delay ``delay`` (s, measured; :mod:`nonholo.controllers.delay_line`) the face keeps
    the commands it sent: composite adaptation's filter is fed the torque the plant received since the previous
    call (the line's commands d later; or the caller's ``update(..., applied=τ)``), and a controller with
    ``delay_prediction`` runs the law at the state its model predicts at t + d (docs/derivation.md §16).

    ``blocks`` are a case's blocks (:mod:`nonholo.blocks`): their kernels at the control and limit hooks run in the
    update exactly as in the case's loop (the plant-side hooks, actuate, measure and plant_parameters, are the robot's
    own and are not called).  ``case.real_time()`` gives the face of what a case runs, its blocks and its
    controller-side conditions included; ``case.controller.real_time()`` is the controller alone.

    Examples
    --------
    >>> rt = case.controller.real_time()          # doctest: +SKIP
    >>> tau = rt.update(t, q, dq)                 # doctest: +SKIP
    >>> v = rt.update(t, q, dq, current=i)        # doctest: +SKIP  (electric drive)
    """

    controller: CascadedAdaptiveController
    conditions: Conditions | None = None
    delay: float | None = None
    blocks: tuple = ()
    state: np.ndarray = field(init=False, repr=False)
    lambda_command: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.controller, CascadedAdaptiveController):
            raise InputError(f"RealTimeController expects a CascadedAdaptiveController, got {type(self.controller).__name__}")
        if self.conditions is not None and not isinstance(self.conditions, Conditions):
            raise InputError(f"conditions must be a nonholo Conditions or None, got {type(self.conditions).__name__}")
        if self.conditions is not None:
            self.conditions.check_real_time("real_time(conditions=...)")
        self.delay = checked_delay(self.controller, self.delay)
        if self.controller.current_loop is not None and self.delay > 0:
            raise InputError(
                "real_time(delay=...) feeds the composite filter and the predictor; a controller with a current loop has neither: drop delay="
            )
        self.blocks = tuple(self.blocks)
        if self.conditions is None and not self.blocks:
            self._binding = self.controller.law_binding()
        else:  # a case's blocks run in the update as in the case's loop (a user law at the control hook among them)
            self._binding = self.controller.loop(conditions=self.conditions, blocks=self.blocks)
        self.reset()

    def reset(self, estimates=None, electrical_estimates=None) -> None:
        """Forget the history; restart from β̂(0) (and β̂_e(0)) or the given estimates."""
        c = self.controller
        _, k, cfg = self._binding
        self.state = new_realtime_state(k, c, estimates, electrical_estimates, cfg)
        self._line = DelayLine(k, self.delay)
        self.lambda_command = np.zeros(c.model.n_constraints)

    @property
    def estimates(self) -> np.ndarray:
        """Current β̂, shape (p,) (a copy)."""
        p = self.controller.model.n_params
        return self.state[2 + p : 2 + 2 * p].copy()

    @property
    def electrical_estimates(self) -> np.ndarray:
        """Current β̂_e = (L̂, R̂, k̂_b) per motor, shape (3 r,) (empty when torque-driven; a copy)."""
        _, k, _ = self._binding
        return self.state[k.S_BE : k.S_BE + k.PE].copy() if k.EL else np.zeros(0)

    @property
    def last_time(self) -> float | None:
        """Time of the last update, or None."""
        if not self.state[0]:
            return None
        return float(self.state[1]) - (self.delay if self.controller.delay_prediction else 0.0)  # the law's time is t + d

    def update(self, t: float, q, dq, lam=None, current=None, applied=None) -> np.ndarray:
        """Advance to time t and return the inputs to hold: τ (N·m), or with a current loop the voltages (V), shape (r,).

        Parameters
        ----------
        t : float
            Time, s; must increase from call to call.
        q, dq : array_like, shape (n,)
            Measured configuration and velocity.
        lam : array_like, shape (m,), optional
            Measured constraint force (N); used by the force loop only.
        current : array_like, shape (r,), optional
            Measured motor currents (A): required with a current loop, refused without.
        applied : array_like, shape (r,), optional
            The mean torque the plant received since the previous call (N·m; e.g. from the measured motor currents):
            composite adaptation's filter is fed it instead of the command (or, with ``delay``, the delayed commands).

        Raises
        ------
        InputError
            If t is not finite or does not increase, q, q̇ or the currents are not finite, the chained transform is
            singular at q (R2 loses rank, Assumption 3), or ``current`` is missing / given
            for the wrong kind of drive.
        ShapeError
            If q, q̇ are not of shape (n,) or the currents not of shape (r,).
        """
        c = self.controller
        n, m, r = c.model.n_coords, c.model.n_constraints, c.model.n_inputs
        q = check_finite("q", check_shape("q", q, (n,)))
        dq = check_finite("dq", check_shape("dq", dq, (n,)))
        lam_meas = np.zeros(m) if lam is None else check_finite("lam", check_shape("lam", lam, (m,)))
        cur = checked_current(c, current)
        applied = checked_applied(c, applied)
        t = float(t)
        _, k, cfg = self._binding
        out = np.empty(r)
        lam_c = np.empty(m)
        last = self.last_time
        if last is not None and not t > last:
            code = loop_realtime.RT_TIME
        elif cur is None:
            self._line.feed_filter(t, self.state, cfg, applied)
            tl, ql, dql = self._line.predicted(t, q, dq, self.state, cfg) if c.delay_prediction else (t, q, dq)
            code = loop_realtime.realtime_update(k, tl, ql, dql, lam_meas, lam is not None, self.state, cfg, out, lam_c)
        else:
            code = loop_realtime.realtime_update_electric(k, t, q, dq, cur, lam_meas, lam is not None, self.state, cfg, out, lam_c)
        if code == loop_realtime.RT_TIME:
            raise InputError(f"t is not finite or does not increase (update times must increase): got t={t} after t={last}")
        if code in (loop_realtime.RT_BAD_Q, loop_realtime.RT_BAD_DQ) and c.delay_prediction:  # q, q̇ were checked finite
            raise InputError(
                f"the real-time law could not be evaluated at t={t}: the state predicted over the delay is not finite (the "
                "controller's model at the current estimates has a singular reduced inertia R2ᵀD̂R2, e.g. estimates at or "
                "below zero, or the prediction diverged); start from physical estimates and keep them so with "
                "AdaptationSafeguards(projection_lower=...), or drop delay_prediction"
            )
        if code != loop_realtime.RT_OK:
            raise InputError(f"the real-time law could not be evaluated at t={t}: {loop_realtime.RT_MESSAGES.get(code, f'code {code}')}")
        self._line.sent(t, q, dq, out)
        self.lambda_command = lam_c
        return out


def checked_current(controller: CascadedAdaptiveController, current) -> np.ndarray | None:
    """The measured currents for a controller with a current loop (shape (r,), finite), None for a torque-driven one.

    Raises
    ------
    InputError
        ``current`` missing with a current loop, or given without one.
    """
    r = controller.model.n_inputs
    if controller.current_loop is None:
        if current is not None:
            raise InputError(
                "current= is the measured motor current of an electric drive; this controller is torque-driven (no current_loop)"
            )
        return None
    if current is None:
        raise InputError(
            f"this controller drives motors (current_loop): update(t, q, dq, current=i) needs the measured currents, shape ({r},), A"
        )
    return np.array(check_finite("current", check_shape("current", current, (r,))), dtype=float)


def new_realtime_state(k, controller: CascadedAdaptiveController, estimates=None, electrical_estimates=None, cfg=None) -> np.ndarray:
    """A fresh real-time state (length ``k.NSTATE``): β̂ = β̂(0) or ``estimates``, β̂_e = the nominal values or
    ``electrical_estimates``, the blocks' real-time states at their initial values (``cfg``'s SINIT)."""
    p = controller.model.n_params
    beta = controller.initial_estimates if estimates is None else check_finite("estimates", check_shape("estimates", estimates, (p,)))
    state = np.zeros(k.NSTATE)
    state[2 + p : 2 + 2 * p] = beta
    if k.EL:
        r = controller.model.n_inputs
        be = controller.current_loop.initial_estimates(r)
        if electrical_estimates is not None:
            be = check_finite("electrical_estimates", check_shape("electrical_estimates", electrical_estimates, (k.PE,)))
        state[k.S_BE : k.S_BE + k.PE] = be
    elif electrical_estimates is not None:
        raise InputError("electrical_estimates are the current loop's β̂_e; this controller is torque-driven")
    if cfg is not None and k.NSB:
        state[k.S_BLK : k.S_BLK + k.NSB] = cfg[k.O_SINIT : k.O_SINIT + k.NSB]
    return state
