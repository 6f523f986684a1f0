"""Electrically driven robots: the motors of a plant and the controller's current loop (docs/electric.md).

One brushed DC motor drives each input j of the model, through a gearbox of
ratio N_j:

    L_j di_j/dt = v_j − R_j i_j − k_b,j N_j ω_j,      τ_j = N_j k_t,j i_j,      ω = Bᵀ(q) q̇     (E1)

(ω are the input speeds, power-conjugate to τ: τᵀω = (Bτ)ᵀq̇; for the
paper's robot the wheel speeds).  :class:`MotorParameters` holds one
motor's constants, :class:`ElectricDrive` the true motors of a plant (a
:class:`~nonholo.Case`'s ``drive``) and :class:`CurrentLoop` the
controller's voltage law: its nominal motors (k_t and N known; L, R, k_b
the initial estimates of the adapted parameters), its current gain K_i,
the adaptation weights Γ_e, the command filter's time constant T_f and
the supply limit of its output stage.  Both pack their own blocks of the
loop's ``cfg`` (read by :mod:`nonholo.loop.electric`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError, ShapeError, check_number, check_numbers, expand_numbers

__all__ = [
    "MotorParameters",
    "ElectricDrive",
    "CurrentLoop",
    "DEFAULT_MOTOR",
    "DEFAULT_ELECTRICAL_ADAPTATION",
    "ELECTRICAL_PARAMETERS",
    "FILTER_PER_ELECTRICAL_TIME",
    "FILTER_TIME_MAX",
    "nominal_motor",
    "RK4_STABILITY_LIMIT",
    "check_substep",
]

#: The classical Runge–Kutta method is stable on a decaying mode e^{−t/τ} for steps h ≤ 2.785 τ (the real-axis end of
#: its stability region): the sampled loop's substeps must keep h_sub ≤ this many L/R of the fastest motor.
RK4_STABILITY_LIMIT = 2.785

#: The electrical parameters the current loop adapts, per motor, in the order of the estimates β̂_e.
ELECTRICAL_PARAMETERS = ("inductance", "resistance", "back_emf_constant")

#: Default command-filter time constant T_f as a multiple of the slowest nominal electrical time constant L/R …
FILTER_PER_ELECTRICAL_TIME = 4.0

#: … and at most this, s (1/50 of the paper loop's mechanical time constant of about 0.1 s; docs/electric.md §5).
FILTER_TIME_MAX = 2.0e-3

#: Default Γ_e per motor for (L, R, k_b), in A²/H, A²·s/Ω and A·rad²/(V·s) (½ Γ_e β̃_e² is in J like ½ L e²): the
#: adaptation's slow pole Γ_e⁻¹ φ²/K_i is about 55 rad/s for k_b on the paper's circle, 0.3 rad/s for R at 1 A, ~0 for L
#: (docs/electric.md §5).
DEFAULT_ELECTRICAL_ADAPTATION = (1.0e5, 1.0, 3.0e3)


@dataclass(frozen=True)
class MotorParameters:
    """One brushed DC motor with its gearbox, SI units.

    Attributes
    ----------
    inductance : float
        Armature inductance L, H (> 0).
    resistance : float
        Armature resistance R, Ω (> 0).
    torque_constant : float
        k_t, N·m/A at the motor shaft (> 0).
    back_emf_constant : float
        k_b, V·s/rad at the motor shaft (> 0; equal to k_t in SI for an ideal motor).
    gear_ratio : float
        N > 0, motor speed / input speed (dimensionless); the input torque is N k_t i.

    Raises
    ------
    InputError
        When a value is not a positive finite number (the field is named).
    """

    inductance: float
    resistance: float
    torque_constant: float
    back_emf_constant: float
    gear_ratio: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = check_number(f"MotorParameters.{f.name}", getattr(self, f.name), positive=True)
            object.__setattr__(self, f.name, value)

    @property
    def electrical_time_constant(self) -> float:
        """L/R, s."""
        return self.inductance / self.resistance

    @property
    def torque_per_ampere(self) -> float:
        """N k_t, the input torque per ampere (N·m/A)."""
        return self.gear_ratio * self.torque_constant

    def estimates(self) -> np.ndarray:
        """(L, R, k_b): the adapted parameters (H, Ω, V·s/rad), shape (3,)."""
        return np.array([getattr(self, name) for name in ELECTRICAL_PARAMETERS])

    def to_dict(self) -> dict:
        """The fields, for provenance."""
        return dataclasses.asdict(self)


#: The default motor of the paper-scale robot (m = 0.5 kg, r = 0.05 m): a 12 V brushed DC gearmotor of the class of
#: the Pololu 37D 18.75:1 (datasheet: 10 000 rpm and 0.15 A free-run, 5.5 A stall at 12 V for the bare motor,
#: 530 rpm at the output): R = 12 V / 5.5 A ≈ 2.2 Ω, k_b = (12 − 2.2·0.15) V / 1047 rad/s ≈ 0.011 V·s/rad (k_t = k_b,
#: the ideal motor), N = 18.75, so N k_t ≈ 0.21 N·m/A (2.3 A for the 0.465 N·m peak of the paper's run) and the
#: output's free-run speed at 12 V is 58 rad/s, above the 44 rad/s the outer wheel needs on the paper's circle.  L is
#: not on the datasheet: 1 mH is typical of this size (L/R ≈ 0.45 ms; docs/electric.md §6).
DEFAULT_MOTOR = MotorParameters(inductance=1.0e-3, resistance=2.2, torque_constant=0.011, back_emf_constant=0.011, gear_ratio=18.75)


def nominal_motor(motor: MotorParameters) -> MotorParameters:
    """The controller's default nominal motor for a true ``motor``: datasheet-like values off by +25 % in L, −20 % in R, +10 % in k_b.

    k_t and N are kept (the current loop assumes them known); the offsets model a warm winding (R above its
    cold datasheet value) and tolerances, so that the adaptation has something to do.
    """
    return dataclasses.replace(
        motor, inductance=1.25 * motor.inductance, resistance=0.8 * motor.resistance, back_emf_constant=1.1 * motor.back_emf_constant
    )


def _motors(owner: str, motors, r: int | None = None) -> tuple:
    """One MotorParameters or a sequence of them, as a tuple (one for all inputs, or one per input)."""
    items = (motors,) if isinstance(motors, MotorParameters) else motors
    if not isinstance(items, (list, tuple)) or not items or not all(isinstance(m, MotorParameters) for m in items):
        raise InputError(f"{owner}.motors must be a MotorParameters or a sequence of them (one per input), got {motors!r}")
    items = tuple(items)
    if r is not None:
        if len(items) == 1:
            return items * r
        if len(items) != r:
            raise ShapeError(f"{owner} has {len(items)} motors but the model has r = {r} inputs; give one motor for all or {r}")
    return items


@dataclass(frozen=True)
class ElectricDrive:
    """The true motors of a plant (the ``drive`` of a :class:`~nonholo.Case`).

    Attributes
    ----------
    motors : MotorParameters or sequence of MotorParameters
        One motor for every input, or one per input (the true values the plant runs on).
    initial_current : float or sequence of float
        i(0), A, one for all or one per input.
    """

    motors: MotorParameters | tuple
    initial_current: float | tuple = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "motors", _motors("ElectricDrive", self.motors))
        object.__setattr__(self, "initial_current", check_numbers("ElectricDrive", "initial_current", self.initial_current))

    def motors_for(self, r: int) -> tuple:
        """The r motors (sizes checked)."""
        return _motors("ElectricDrive", self.motors, r)

    def initial_currents(self, r: int) -> np.ndarray:
        """i(0), shape (r,), A."""
        return expand_numbers("ElectricDrive", "initial_current", self.initial_current, r, "inputs")

    def true_estimates(self, r: int) -> np.ndarray:
        """The true (L, R, k_b) of every motor, shape (3 r,)."""
        return np.concatenate([m.estimates() for m in self.motors_for(r)])

    def packed(self, r: int) -> dict:
        """The block ``EM``: (L, R, k_t, k_b, N) per motor, shape (5 r,)."""
        return {
            "EM": np.array([[m.inductance, m.resistance, m.torque_constant, m.back_emf_constant, m.gear_ratio] for m in self.motors_for(r)])
        }

    def to_dict(self) -> dict:
        """A JSON-friendly description (provenance)."""
        return {"motors": [m.to_dict() for m in self.motors], "initial_current": list(self.initial_current)}


@dataclass(frozen=True)
class CurrentLoop:
    """The controller's voltage law: one more backstepping step from the torque law (27) to motor voltages.

    i* = τ*/(N k_t) is passed through the command filter T_f i̇_f = i* − i_f, and

        v = L̂ i̇_f + R̂ i + k̂_b N ω − K_i (i − i_f),   dβ̂_e/dt = −Γ_e⁻¹ φ_eᵀ (i − i_f)

    per motor, with φ_e = (i̇_f, i, N ω) and β̂_e = (L̂, R̂, k̂_b) (docs/electric.md, (E6), (E7)); v is clipped to
    ±``voltage_limit``.

    Attributes
    ----------
    motors : MotorParameters or sequence of MotorParameters
        The nominal motors: k_t and N are taken as known, (L, R, k_b) are β̂_e(0).
    current_gain : float, sequence of float or None
        K_i, V/A (> 0), one for all or one per motor; None: chosen by the controller, twice the least gain
        with which V_e decreases (:func:`nonholo.controllers.current.current_gain_bound`).
    adaptation : sequence of float
        Γ_e (> 0): three numbers (for L, R, k_b, the same on every motor) or 3 r; the rates are Γ_e⁻¹.
    filter_time_constant : float or None
        T_f, s (> 0); None: :data:`FILTER_PER_ELECTRICAL_TIME` times the largest nominal L/R, at most
        :data:`FILTER_TIME_MAX`.
    voltage_limit : float or sequence of float
        V (> 0, inf: none), the supply of the output stage, one for all or one per motor.
    adapt : bool
        False freezes β̂_e at the nominal values (Γ_e⁻¹ = 0).
    """

    motors: MotorParameters | tuple
    current_gain: float | tuple | None = None
    adaptation: tuple = DEFAULT_ELECTRICAL_ADAPTATION
    filter_time_constant: float | None = None
    voltage_limit: float | tuple = math.inf
    adapt: bool = True

    def __post_init__(self) -> None:
        c = "CurrentLoop"
        object.__setattr__(self, "motors", _motors(c, self.motors))
        if self.current_gain is not None:
            object.__setattr__(self, "current_gain", check_numbers(c, "current_gain", self.current_gain, positive=True))
        object.__setattr__(self, "adaptation", check_numbers(c, "adaptation", self.adaptation, positive=True))
        if len(self.adaptation) % 3:
            raise ShapeError(f"{c}.adaptation has {len(self.adaptation)} values; give 3 (Γ_e for L, R, k_b) or 3 per motor")
        if self.filter_time_constant is not None:
            object.__setattr__(
                self, "filter_time_constant", check_number(f"{c}.filter_time_constant", self.filter_time_constant, positive=True)
            )
        object.__setattr__(self, "voltage_limit", check_numbers(c, "voltage_limit", self.voltage_limit, positive=True, allow_inf=True))
        if not isinstance(self.adapt, (bool, np.bool_)):
            raise InputError(f"{c}.adapt={self.adapt!r} must be True or False")

    def motors_for(self, r: int) -> tuple:
        """The r nominal motors (sizes checked)."""
        return _motors("CurrentLoop", self.motors, r)

    def initial_estimates(self, r: int) -> np.ndarray:
        """β̂_e(0) = the nominal (L, R, k_b) per motor, shape (3 r,)."""
        return np.concatenate([m.estimates() for m in self.motors_for(r)])

    def torque_per_ampere(self, r: int) -> np.ndarray:
        """N k_t per motor (N·m/A), shape (r,): i* = τ*/(N k_t)."""
        return np.array([m.torque_per_ampere for m in self.motors_for(r)])

    def filter_time(self, r: int) -> float:
        """T_f, s."""
        if self.filter_time_constant is not None:
            return float(self.filter_time_constant)
        return min(FILTER_TIME_MAX, FILTER_PER_ELECTRICAL_TIME * max(m.electrical_time_constant for m in self.motors_for(r)))

    def gains(self, r: int) -> np.ndarray:
        """K_i per motor, V/A, shape (r,).

        Raises
        ------
        InputError
            When the gain was left to the controller and this loop is not one a controller resolved.
        """
        if self.current_gain is None:
            raise InputError("CurrentLoop.current_gain=None is chosen by the controller; use controller.current_loop")
        return expand_numbers("CurrentLoop", "current_gain", self.current_gain, r, "motors")

    def adaptation_weights(self, r: int) -> np.ndarray:
        """Γ_e, the diagonal, shape (3 r,)."""
        g = np.asarray(self.adaptation, dtype=float)
        if g.size == 3:
            return np.tile(g, r)
        if g.size != 3 * r:
            raise ShapeError(f"CurrentLoop.adaptation has {g.size} values but r = {r} motors need 3 or {3 * r}")
        return g

    def packed(self, r: int) -> dict:
        """The blocks ``EN`` ((N k_t, N) per motor), ``EK`` (K_i), ``EGI``/``EG`` (Γ_e⁻¹, Γ_e), ``ETF`` (T_f), ``EVL`` (limit)."""
        nominal = self.motors_for(r)
        gamma = self.adaptation_weights(r)
        return {
            "EN": np.array([[m.torque_per_ampere, m.gear_ratio] for m in nominal]),
            "EK": self.gains(r),
            "EGI": (1.0 / gamma) if self.adapt else np.zeros_like(gamma),
            "EG": gamma,
            "ETF": self.filter_time(r),
            "EVL": expand_numbers("CurrentLoop", "voltage_limit", self.voltage_limit, r, "motors"),
        }

    def to_dict(self) -> dict:
        """A JSON-friendly description (provenance)."""
        return {
            "motors": [m.to_dict() for m in self.motors],
            "current_gain": None if self.current_gain is None else list(self.current_gain),
            "adaptation": list(self.adaptation),
            "filter_time_constant": self.filter_time_constant,
            "voltage_limit": [None if math.isinf(v) else v for v in self.voltage_limit],
            "adapt": bool(self.adapt),
        }


def check_substep(drive: ElectricDrive, r: int, rate: float, substeps: int) -> None:
    """Refuse a sampled loop whose RK4 substep is unstable on a motor's electrical pole −R/L (before running).

    The substep h = 1/(rate · substeps) integrates L di/dt = v − R i − k_b N ω; beyond
    :data:`RK4_STABILITY_LIMIT` · L/R the current grows each substep whatever the gains (it reached 1.2e9 A at the
    first sample at 200 Hz with 2 substeps on the default motor, L/R = 0.455 ms).

    Raises
    ------
    InputError
        With the substep, the smallest L/R (and which motor), and the fewest substeps that are stable at ``rate``.
    """
    taus = [m.electrical_time_constant for m in drive.motors_for(r)]
    j = int(np.argmin(taus))
    tau, h = taus[j], 1.0 / (rate * substeps)
    if h <= RK4_STABILITY_LIMIT * tau:
        return
    need = math.ceil(1.0 / (rate * RK4_STABILITY_LIMIT * tau) * (1 + 1e-12))
    raise InputError(
        f"the sampled loop at {rate:g} Hz with {substeps} substep{'s' if substeps != 1 else ''} integrates the motor "
        f"currents in steps of {1e3 * h:.3g} ms = {h / tau:.3g} L/R (L/R = {1e3 * tau:.3g} ms, motor {j + 1}): the "
        f"Runge–Kutta substeps are unstable beyond {RK4_STABILITY_LIMIT} L/R and the current would diverge whatever the "
        f"gains; use at least {need} substeps at {rate:g} Hz (ZeroOrderHold(rate={rate:g}, substeps={need}) or "
        f"conditions.control_substeps = {need}), or a rate of at least {math.ceil(1.0 / (substeps * RK4_STABILITY_LIMIT * tau)):d} Hz"
    )
