"""Realistic operating conditions of a closed loop: a digital controller, sensors, actuators, friction, payload.

Every condition is off by default (the paper's ideal loop) and reproducible
from ``seed``.  They split by where they act:

* **digital controller** (need ``control_rate``): the law runs at
  ``control_rate`` Hz under a zero-order hold, its input is applied
  ``delay`` s after the sample it was computed from, it sees q and q̇ with
  Gaussian noise of standard deviation ``noise_q_std``/``noise_dq_std``
  (drawn per sample from ``seed``), and its command slews by at most
  ``torque_rate_limit`` N·m/s (a per-sample slew of ρ h);
* **actuator and plant** (continuous or sampled): the applied input is
  clipped to ±``torque_limit``; the wheels see viscous plus smooth Coulomb
  friction τ_f = f_v ω + f_c tanh(ω/ω_s) on the input speeds ω = Bᵀ(q) q̇
  (the speeds power-conjugate to τ); an input ``disturbance`` adds to τ;
  a ``payload`` steps the true plant parameters at a given time.

The recorded τ and ``peak_torque`` are the torques the actuators apply
(after the rate limit and the saturation), without friction and disturbance.
The packed blocks these objects write are read by the kernels of
:mod:`nonholo.loop.conditions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, check_number, check_numbers

__all__ = [
    "Conditions",
    "CONDITION_NAMES",
    "ConditionUse",
    "InputDisturbance",
    "Payload",
    "DISTURBANCE_KINDS",
    "DISTURBANCE_COMPONENTS",
    "disturbance_phases",
]

#: Fastest digital controller, Hz: above it a sampled loop is continuous control (use control_rate = None).
MAX_CONTROL_RATE = 1e7

#: The conditions :meth:`Conditions.active` names (the scenario's keys; ``friction`` is its viscous or Coulomb part).
CONDITION_NAMES = (
    "control_rate",
    "delay",
    "noise_q_std",
    "noise_dq_std",
    "torque_limit",
    "torque_rate_limit",
    "friction",
    "disturbance",
    "payload",
)

#: The kinds of :class:`InputDisturbance`.
DISTURBANCE_KINDS = ("constant", "sinusoid", "noise")

#: Sinusoids of the band-limited ("noise") input disturbance, per input.
DISTURBANCE_COMPONENTS = 16


def disturbance_phases(seed: int, size: int) -> np.ndarray:
    """The random phases (rad) of the band-limited disturbance for ``seed``: the one draw every run and batch uses."""
    return np.random.default_rng([int(seed), 1]).uniform(0.0, 2 * math.pi, size)


@dataclass(frozen=True)
class InputDisturbance:
    """An additive input disturbance d(t) on τ (N·m per input).

    ``kind``:

    * ``"constant"``: d = amplitude;
    * ``"sinusoid"``: d = amplitude · sin(2π frequency t + phase);
    * ``"noise"``: seeded band-limited noise of standard deviation
      ``amplitude``: a sum of :data:`DISTURBANCE_COMPONENTS` sinusoids at
      frequencies bandwidth·i/K (i = 1 … K) with random phases drawn from the
      conditions' ``seed`` (smooth, so adaptive integrators can follow it).

    Attributes
    ----------
    kind : {"constant", "sinusoid", "noise"}
    amplitude : float or sequence of float
        N·m; one for every input or one per input.
    frequency : float
        Hz (sinusoid).
    phase : float
        rad (sinusoid).
    bandwidth : float
        Hz (noise): the highest frequency.
    """

    kind: str = "constant"
    amplitude: float | tuple = 0.0
    frequency: float = 1.0
    phase: float = 0.0
    bandwidth: float = 5.0

    def __post_init__(self) -> None:
        if self.kind not in DISTURBANCE_KINDS:
            raise InputError(f"InputDisturbance.kind={self.kind!r}; expected one of {list(DISTURBANCE_KINDS)}")
        object.__setattr__(
            self, "amplitude", check_numbers("InputDisturbance", "amplitude", self.amplitude, nonnegative=self.kind != "constant")
        )
        check_number("InputDisturbance.frequency", self.frequency, positive=True)
        check_number("InputDisturbance.phase", self.phase)
        check_number("InputDisturbance.bandwidth", self.bandwidth, positive=True)


@dataclass(frozen=True)
class Payload:
    """A payload picked up at ``time``: the named true plant parameters step by ``add`` (SI units of each).

    Example: ``Payload(time=10.0, add={"m": 0.3, "I0": 0.05})`` (kg, kg·m²).
    The controller is not told; its adaptation has to recover.
    """

    time: float
    add: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_number("Payload.time", self.time, nonnegative=True)
        if not isinstance(self.add, dict) or not self.add:
            raise InputError(f"Payload.add={self.add!r} must name at least one plant parameter and its increment, e.g. {{'m': 0.3}}")
        for key, value in self.add.items():
            if not isinstance(key, str):
                raise InputError(f"Payload.add key {key!r} must be a plant parameter name (a string)")
            check_number(f"Payload.add[{key!r}]", value)
        object.__setattr__(self, "add", dict(self.add))

    def plant_after(self, plant):
        """The true plant after the pick-up (``plant.replace`` with the increments)."""
        params = plant.params
        names = [f for f in getattr(params, "__dataclass_fields__", {})]
        unknown = [key for key in self.add if key not in names]
        if unknown:
            raise InputError(f"Payload.add names {unknown}, which are not parameters of the plant {plant.name!r}; valid: {names}")
        return plant.replace(**{key: getattr(params, key) + value for key, value in self.add.items()})


@dataclass(frozen=True)
class Conditions:
    """Realistic conditions of a run (see the module docstring); each off by default.

    Attributes
    ----------
    control_rate : float or None
        Hz; None: continuous control.  Needed by ``delay``, the sensor noise
        and ``torque_rate_limit``.
    control_substeps : int
        Classical Runge–Kutta steps of the plant per control period.
    delay : float
        s, computation plus transport delay of the digital controller.
    torque_limit : float or sequence
        N·m per input, symmetric saturation (inf: none).
    torque_rate_limit : float or sequence
        N·m/s per input (inf: none).
    noise_q_std, noise_dq_std : float or sequence
        Per coordinate (m or rad; m/s or rad/s).
    friction_viscous : float or sequence
        N·m·s/rad per input.
    friction_coulomb : float or sequence
        N·m per input.
    friction_velocity : float
        rad/s, ω_s of the smooth Coulomb model f_c tanh(ω/ω_s).
    disturbance : InputDisturbance or None
    payload : Payload or None
    seed : int
        Seed of the sensor noise and of the noise disturbance.
    """

    control_rate: float | None = None
    control_substeps: int = 1
    delay: float = 0.0
    torque_limit: float | tuple = math.inf
    torque_rate_limit: float | tuple = math.inf
    noise_q_std: float | tuple = 0.0
    noise_dq_std: float | tuple = 0.0
    friction_viscous: float | tuple = 0.0
    friction_coulomb: float | tuple = 0.0
    friction_velocity: float = 0.01
    disturbance: InputDisturbance | None = None
    payload: Payload | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        c = "Conditions"
        if self.control_rate is not None:
            check_number(f"{c}.control_rate", self.control_rate, positive=True)
            if self.control_rate > MAX_CONTROL_RATE:
                raise InputError(
                    f"{c}.control_rate={self.control_rate!r} Hz is above {MAX_CONTROL_RATE:g} Hz: that is continuous control; "
                    "give control_rate = None"
                )
        check_number(f"{c}.control_substeps", self.control_substeps, positive=True, integer=True)
        check_number(f"{c}.delay", self.delay, nonnegative=True)
        for name in ("torque_limit", "torque_rate_limit"):
            object.__setattr__(self, name, check_numbers(c, name, getattr(self, name), positive=True, allow_inf=True))
        for name in ("noise_q_std", "noise_dq_std", "friction_viscous", "friction_coulomb"):
            object.__setattr__(self, name, check_numbers(c, name, getattr(self, name), nonnegative=True))
        check_number(f"{c}.friction_velocity", self.friction_velocity, positive=True)
        if self.disturbance is not None and not isinstance(self.disturbance, InputDisturbance):
            raise InputError(f"{c}.disturbance must be an InputDisturbance or None, got {type(self.disturbance).__name__}")
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise InputError(f"{c}.payload must be a Payload or None, got {type(self.payload).__name__}")
        check_number(f"{c}.seed", self.seed, nonnegative=True, integer=True)
        if self.seed >= 2**53:
            raise InputError(f"{c}.seed={self.seed} must be < 2**53 (it travels as a float64)")
        if self.control_rate is None:
            needs = [name for name in ("delay", "noise", "torque_rate_limit") if self._digital_on(name)]
            if needs:
                raise InputError(
                    f"{c}: {', '.join(needs)} act on a digital controller and need control_rate (Hz); "
                    "give control_rate, e.g. 100.0, or turn them off"
                )

    def _digital_on(self, name: str) -> bool:
        if name == "delay":
            return self.delay > 0
        if name == "noise":
            return self.has_noise
        return any(math.isfinite(v) for v in self.torque_rate_limit)

    @property
    def has_noise(self) -> bool:
        """Whether the controller sees noisy q or q̇."""
        return any(v > 0 for v in self.noise_q_std + self.noise_dq_std)

    @property
    def sampled(self) -> bool:
        """Whether the controller is digital (``control_rate`` given)."""
        return self.control_rate is not None

    @property
    def plant_side(self) -> bool:
        """Whether any actuator or plant condition the loop's own code handles is on (limits, friction, payload)."""
        return (
            any(math.isfinite(v) for v in self.torque_limit + self.torque_rate_limit)
            or any(v > 0 for v in self.friction_viscous + self.friction_coulomb)
            or self.payload is not None
        )

    @property
    def in_loop(self) -> bool:
        """Whether a condition other than the input disturbance is on: the loop's condition blocks
        (:mod:`nonholo.loop.condition_blocks`) are then there, whatever their values."""
        return self.sampled or self.plant_side or self.has_noise

    @property
    def ideal(self) -> bool:
        """No condition is on (the paper's loop)."""
        return not (self.in_loop or self.disturbance is not None)

    def active(self) -> tuple[str, ...]:
        """The names (of :data:`CONDITION_NAMES`) of the conditions that are on, in that order."""
        on = {
            "control_rate": self.sampled,
            "delay": self.delay > 0,
            "noise_q_std": any(v > 0 for v in self.noise_q_std),
            "noise_dq_std": any(v > 0 for v in self.noise_dq_std),
            "torque_limit": any(math.isfinite(v) for v in self.torque_limit),
            "torque_rate_limit": any(math.isfinite(v) for v in self.torque_rate_limit),
            "friction": any(v > 0 for v in self.friction_viscous + self.friction_coulomb),
            "disturbance": self.disturbance is not None,
            "payload": self.payload is not None,
        }
        return tuple(name for name in CONDITION_NAMES if on[name])

    def controller_side(self) -> Conditions:
        """The controller-side part: the torque and rate limits and the control period (the controller's output stage).

        The rest acts on the plant; on a robot the delay, the noise, the friction and a payload are the robot's own.
        """
        return Conditions(control_rate=self.control_rate, torque_limit=self.torque_limit, torque_rate_limit=self.torque_rate_limit)

    def check_real_time(self, where: str) -> None:
        """Refuse the conditions a real-time face would not apply: the delay and the sensor noise.

        ``update()`` returns its inputs at once and works on the state it is given, so a delay or noise there
        would be ignored silently; the torque and rate limits (the output stage) are applied.
        """
        given = [f"delay = {self.delay:g} s"] if self.delay > 0 else []
        given += [f"{n} = {getattr(self, n)}" for n in ("noise_q_std", "noise_dq_std") if any(v > 0 for v in getattr(self, n))]
        if given:
            raise InputError(
                f"{where} applies only the torque_limit and torque_rate_limit of its conditions; {', '.join(given)} would be "
                "ignored (update() returns the inputs at once and uses the state it is given: on a real robot the delay and "
                "the noise are the robot's own). To simulate them, give these Conditions to the case (nonholo.simulate applies "
                "the delay line and the measurement noise); here pass Conditions(torque_limit=..., torque_rate_limit=...)"
                + (
                    ""
                    if self.delay == 0
                    else " and give the robot's measured delay as real_time(delay=d) (the Python face's "
                    "composite filter and delay_prediction use it)"
                )
            )

    def to_dict(self) -> dict:
        """A JSON-friendly description (provenance and the resolved scenario)."""
        from dataclasses import asdict

        return asdict(self)

    def delay_steps(self, period: float) -> tuple[int, float]:
        """``delay`` as (whole control periods, the remaining part of a period in s) for the period h = ``period``."""
        if self.delay == 0:
            return 0, 0.0
        lag = math.floor(self.delay / period + 1e-9)
        phase = self.delay - lag * period
        if phase < 1e-9 * period:
            phase = 0.0
        return int(lag), float(phase)


#: The ideal loop.
IDEAL = Conditions()


@dataclass(frozen=True)
class ConditionUse:
    """Which of a run's conditions a controller ran under and which could not act on it.

    Attributes
    ----------
    applied : tuple of str
        The conditions it ran under (names of :data:`CONDITION_NAMES`, a partly applied one followed by how, in
        parentheses).
    not_applied : tuple of (str, str)
        (name, why it cannot act on this controller) for every condition of the run it did not run under.
    """

    applied: tuple = ()
    not_applied: tuple = ()

    @classmethod
    def all_of(cls, conditions: Conditions) -> ConditionUse:
        """Every condition that is on applies (a torque-level controller in the closed loop)."""
        return cls(applied=conditions.active())

    @property
    def comparable(self) -> bool:
        """Whether it ran under every condition of the run (its numbers stand beside the others' like for like)."""
        return not self.not_applied

    @property
    def reason(self) -> str:
        """Why it is not comparable ('' when it is)."""
        if not self.not_applied:
            return ""
        return "not run under " + "; ".join(f"{name} ({why})" for name, why in self.not_applied)
