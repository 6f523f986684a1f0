"""The compiled real-time controller: :class:`nonholo.controllers.RealTimeController` in numba."""

from __future__ import annotations

import numpy as np

from ..controllers.cascaded import CascadedAdaptiveController
from ..controllers.realtime_face import RealTimeController, checked_current, new_realtime_state
from ..errors import InputError, check_finite, check_shape
from ..loop.assemble import loop_structure, pack_parameters
from ..loop.binding import PythonBinding
from ..loop.realtime import RT_BAD_DQ, RT_BAD_Q, RT_MESSAGES, RT_TIME
from ..sensors import ForceSensor
from ..simulation.case import Case
from .codegen import load_core
from .core import CompiledCase, compile_case

__all__ = ["CompiledRealTimeController"]


class CompiledRealTimeController:
    """Discrete-time face of the controller, compiled: same semantics as ``RealTimeController``.

    Call :meth:`update` at every control instant with the measured state; the
    adaptive law is integrated between calls by the trapezoidal rule and τ
    (to hold until the next call) is returned.  With the force loop active
    the measured constraint force λ (or λ_d when not given) enters
    ``λ_c = λ_d − K_λ (λ − λ_d)``.  With a current loop (an electric drive)
    :meth:`update` takes the measured currents and returns the voltages.
    One call costs a few microseconds.

    Parameters
    ----------
    case_or_controller : Case, CompiledCase, CascadedAdaptiveController or RealTimeController
        The controller to run: a case's with its blocks and torque limits (a case with a delay or sensor noise is
        refused: give ``case.real_time()``, which keeps the controller side), a controller alone, or a Python face's
        controller with that face's limits and blocks (``CompiledRealTimeController(case.real_time())``).

    Raises
    ------
    InputError
        If a stage of the controller has no compilable kernels (the reason is named).

    Examples
    --------
    >>> rt = CompiledRealTimeController(nonholo.paper_case())   # doctest: +SKIP
    >>> tau = rt.update(0.0, q, dq)                              # doctest: +SKIP
    """

    def __init__(self, case_or_controller) -> None:
        obj = case_or_controller
        if isinstance(obj, (Case, CompiledCase)):
            (obj.case if isinstance(obj, CompiledCase) else obj).conditions.check_real_time("CompiledRealTimeController(case)")
            cc = compile_case(obj, warm=())
            self.controller = cc.case.controller
            self._conditions, self._blocks = cc.case.conditions, cc.case.blocks
            self._module = cc.module
            self._cfg = np.array(cc.cfg, dtype=np.float64, order="C")  # writable: one numba signature
            st = cc.structure
            checked = True
        else:
            conditions, blocks = None, ()
            if isinstance(obj, RealTimeController):  # the face's limits and blocks come with it
                if obj.delay:
                    raise InputError(
                        f"this RealTimeController has delay = {obj.delay:g} s, which its delay line feeds to the composite "
                        "filter; the compiled face keeps no delay line yet: run that face as it is, or build it without delay="
                    )
                conditions, blocks, obj = obj.conditions, obj.blocks, obj.controller
            if not isinstance(obj, CascadedAdaptiveController):
                raise InputError(
                    "CompiledRealTimeController expects a Case, a CascadedAdaptiveController or a RealTimeController, "
                    f"got {type(case_or_controller).__name__}"
                )
            ctrl = obj
            self._conditions, self._blocks = conditions, blocks
            st = loop_structure(ctrl.model, ctrl, ForceSensor(), conditions, blocks)
            self.controller = ctrl
            self._module = load_core(st).module
            self._cfg = pack_parameters(st, ctrl.model, ctrl, ForceSensor(), 0.0, conditions, None, blocks)
            checked = False
        c = self.controller
        self._n, self._m, self._p, self._r = c.model.n_coords, c.model.n_constraints, c.model.n_params, c.model.n_inputs
        self._k = PythonBinding.of(st)  # sizes and state offsets
        self._electric = bool(st.electric)
        if st.prediction:
            raise InputError(
                "delay_prediction runs in the Python real-time face, case.controller.real_time(delay=d); the compiled "
                "face does not keep a delay line yet: use that face or drop delay_prediction"
            )
        self._update = self._module.realtime_update_electric if self._electric else self._module.realtime_update
        self._state = np.zeros(self._k.NSTATE)
        self._tau = np.zeros(self._r)
        self._lam_c = np.zeros(self._m)
        self._lam0 = np.zeros(self._m)
        self._shape = (self._n,)
        self.reset()
        self._warm()
        if not checked:
            self._check()

    # ------------------------------------------------------------- internals
    def _call(self, t, q, dq, cur, lamv, has, state, out, lam_c) -> int:
        if self._electric:
            return int(self._update(t, q, dq, cur, lamv, has, state, self._cfg, out, lam_c))
        return int(self._update(t, q, dq, lamv, has, state, self._cfg, out, lam_c))

    def _warm(self) -> None:
        st = self._state.copy()
        z = np.zeros(self._n)
        self._call(0.0, z, z.copy(), np.zeros(self._r), self._lam0, False, st, np.zeros(self._r), np.zeros(self._m))

    def _check(self) -> None:
        """Compare two updates with the Python RealTimeController (the same kernel, interpreted)."""
        c = self.controller
        ref = RealTimeController(c, conditions=self._conditions, blocks=self._blocks)
        s0, s1 = c.reference.sample(0.0), c.reference.sample(0.05)
        pts = ((0.0, s0.q + 0.03, s0.dq * 1.05), (0.05, s1.q - 0.02, s1.dq * 0.97))
        cur = np.full(self._r, 0.1) if self._electric else None
        saved = self._state.copy()
        try:
            for t, q, dq in pts:
                a = self.update(t, q, dq, current=cur)
                b = ref.update(t, q, dq, current=cur)
                if not np.allclose(a, b, rtol=1e-7, atol=1e-9 * max(1.0, float(np.abs(b).max()))):
                    raise InputError(
                        f"the compiled controller disagrees with RealTimeController (τ = {a.tolist()} vs {b.tolist()}); "
                        "a model, transform or reference whose methods are not computed by its kernels cannot be compiled"
                    )
        finally:
            self._state[:] = saved

    def _fail(self, code: int, t: float, q, dq) -> None:
        if code == RT_BAD_Q:
            check_finite("q", q)
        if code == RT_BAD_DQ:
            check_finite("dq", dq)
        if code == RT_TIME:
            raise InputError(f"t is not finite or does not increase (update times must increase): got t={t} after t={self._state[1]}")
        raise InputError(f"compiled controller update failed: {RT_MESSAGES.get(code, f'code {code}')}")

    # ---------------------------------------------------------------- public
    def reset(self, estimates=None, electrical_estimates=None) -> None:
        """Forget the history; restart from β̂(0) (and β̂_e(0)) or the given estimates."""
        self._lam_c[:] = 0.0
        self._state[:] = new_realtime_state(self._k, self.controller, estimates, electrical_estimates, self._cfg)

    @property
    def estimates(self) -> np.ndarray:
        """Current β̂, shape (p,) (a copy)."""
        return self._state[2 + self._p : 2 + 2 * self._p].copy()

    @property
    def electrical_estimates(self) -> np.ndarray:
        """Current β̂_e = (L̂, R̂, k̂_b) per motor, shape (3 r,) (empty when torque-driven; a copy)."""
        k = self._k
        return self._state[k.S_BE : k.S_BE + k.PE].copy() if self._electric else np.zeros(0)

    @property
    def lambda_command(self) -> np.ndarray:
        """λ_c of the last update (zeros without the force loop), shape (m,) (a copy)."""
        return self._lam_c.copy()

    @property
    def last_time(self) -> float | None:
        """Time of the last update, or None after a reset."""
        return float(self._state[1]) if self._state[0] else None

    def update(self, t: float, q, dq, lam=None, current=None) -> np.ndarray:
        """Advance to time t and return τ (N·m), or with a current loop the voltages (V), shape (r,).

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

        Raises
        ------
        InputError
            If t is not finite or does not increase, q, q̇ or the currents are not finite, the chained transform is
            singular at q (R2 loses rank, Assumption 3), or ``current`` is missing / given
            for the wrong kind of drive.
        ShapeError
            If q, q̇ are not of shape (n,), the currents not of shape (r,).
        """
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        if q.shape != self._shape:
            check_shape("q", q, self._shape)
        if dq.shape != self._shape:
            check_shape("dq", dq, self._shape)
        if lam is None:
            lamv, has = self._lam0, False
        else:
            lamv, has = np.array(check_finite("lam", check_shape("lam", lam, (self._m,))), dtype=np.float64), True
        if not (q.flags.c_contiguous and q.flags.writeable):
            q = np.array(q, order="C")
        if not (dq.flags.c_contiguous and dq.flags.writeable):
            dq = np.array(dq, order="C")
        cur = checked_current(self.controller, current)
        t = float(t)
        code = self._call(t, q, dq, cur, lamv, has, self._state, self._tau, self._lam_c)
        if code:
            self._fail(code, t, q, dq)
        return self._tau.copy()
