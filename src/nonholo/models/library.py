"""Built-in models derived with :func:`~nonholo.models.lagrangian.from_lagrangian`.

* :func:`lagrangian_wheeled_robot` — the paper's robot (Section IV) rebuilt
  from its Lagrangian; it matches :class:`~nonholo.models.WheeledRobot`.
* :func:`offset_wheeled_robot` — the same robot with its centre of mass a
  distance d ahead of the axle along the heading; β = (m, m d, I_c + m d²).
* :func:`car_robot` — a car-like robot (rear-wheel drive, front steering),
  q = (x, y, θ, φ), two nonholonomic constraints.

Each function returns a new model with the given true parameter values (SI);
the symbolic derivation and code generation run once per process (and once
per machine, through the on-disk cache).
"""

from __future__ import annotations

from ..errors import InputError
from .lagrangian import LagrangianModel, from_lagrangian

__all__ = ["lagrangian_wheeled_robot", "offset_wheeled_robot", "car_robot", "CAR_PARAMETERS", "OFFSET_PARAMETERS"]


def lagrangian_wheeled_robot(m: float = 0.5, I0: float = 0.5, r: float = 0.05, L: float = 0.2) -> LagrangianModel:
    """The paper's two-wheel robot from T = ½ m (ẋ² + ẏ²) + ½ I0 θ̇²; β = (m, I0).

    ``J = [cos θ, sin θ, 0]`` and ``B = (1/r) [[−sin θ, −sin θ], [cos θ, cos θ], [L, −L]]``
    (eq. 29 as corrected); units kg, kg·m², m, m.
    """
    import sympy as sp

    x, y, th, dx, dy, dth, ms, I0s, rs, Ls = sp.symbols("x y theta dx dy dtheta m I0 r L")
    s, c = sp.sin(th), sp.cos(th)
    return from_lagrangian(
        q=[x, y, th],
        dq=[dx, dy, dth],
        kinetic_energy=(ms * (dx**2 + dy**2) + I0s * dth**2) / 2,
        constraints=sp.Matrix([[c, s, 0]]),
        input_matrix=sp.Matrix([[-s, -s], [c, c], [Ls, -Ls]]) / rs,
        parameters={ms: m, I0s: I0, rs: r, Ls: L},
        unknown=[ms, I0s],
        name="wheeled-lagrangian",
        input_names=("tau_right", "tau_left"),
    )


#: The inertial parameters of :func:`offset_wheeled_robot`, any non-empty subset of which may be unknown.
OFFSET_PARAMETERS = ("m", "m_d", "I_a")


def offset_wheeled_robot(
    m: float = 0.5, d: float = 0.1, I_c: float = 0.495, r: float = 0.05, L: float = 0.2, unknown=OFFSET_PARAMETERS
) -> LagrangianModel:
    """The two-wheel robot with its centre of mass a distance d ahead of the axle.

    q = (x, y, θ) is the axle centre, the heading (−sin θ, cos θ) as in the
    paper; the centre of mass is at (x − d sin θ, y + d cos θ), so

        T = ½ m (ẋ_c² + ẏ_c²) + ½ I_c θ̇²
          = ½ m (ẋ² + ẏ²) − m d θ̇ (ẋ cos θ + ẏ sin θ) + ½ (I_c + m d²) θ̇².

    T is linear in β = (m, m_d, I_a) with m_d = m d (kg·m) and
    I_a = I_c + m d² (kg·m², inertia about the axle centre), which are the
    unknowns.  The defaults give I_a = 0.5, the paper's I0.

    ``unknown`` chooses which of ``("m", "m_d", "I_a")`` the controller adapts; the others are known and their
    terms form Y0 (e.g. ``unknown=("m", "I_a")``: the first moment m d is known, docs/derivation.md §11).
    """
    import sympy as sp

    x, y, th, dx, dy, dth = sp.symbols("x y theta dx dy dtheta")
    ms, mds, Ias, rs, Ls = sp.symbols("m m_d I_a r L")
    s, c = sp.sin(th), sp.cos(th)
    symbols = {"m": ms, "m_d": mds, "I_a": Ias}
    if isinstance(unknown, str) or not unknown or any(u not in symbols for u in unknown) or len(set(unknown)) != len(tuple(unknown)):
        raise InputError(
            f"offset_wheeled_robot: unknown={unknown!r}; expected a non-empty tuple of distinct names from {list(OFFSET_PARAMETERS)}"
        )
    T = ms * (dx**2 + dy**2) / 2 - mds * dth * (dx * c + dy * s) + Ias * dth**2 / 2
    return from_lagrangian(
        q=[x, y, th],
        dq=[dx, dy, dth],
        kinetic_energy=T,
        constraints=sp.Matrix([[c, s, 0]]),
        input_matrix=sp.Matrix([[-s, -s], [c, c], [Ls, -Ls]]) / rs,
        parameters={ms: m, mds: m * d, Ias: I_c + m * d * d, rs: r, Ls: L},
        unknown=[symbols[u] for u in OFFSET_PARAMETERS if u in unknown],
        name="wheeled-offset"
        if tuple(unknown) == OFFSET_PARAMETERS
        else "wheeled-offset-known-" + "-".join(sorted(set(OFFSET_PARAMETERS) - set(unknown))),
        input_names=("tau_right", "tau_left"),
    )


#: Default physical parameters of :func:`car_robot` (SI units).
CAR_PARAMETERS = {"m": 1.0, "a": 0.1, "I_c": 0.05, "I_phi": 0.01, "ell": 0.5}


def car_robot(m: float = 1.0, a: float = 0.1, I_c: float = 0.05, I_phi: float = 0.01, ell: float = 0.5) -> LagrangianModel:
    """Car-like robot: rear-wheel drive, front-wheel steering, q = (x, y, θ, φ).

    (x, y) is the midpoint of the rear axle, θ the heading, φ the steering
    angle, ℓ (``ell``) the wheelbase.  The centre of mass lies a distance
    ``a`` ahead of the rear axle, x_c = x + a cos θ, y_c = y + a sin θ.  The
    steered wheel (with the steering mechanism) turns with the body: its yaw
    angle in the plane is θ + φ, so its rotational energy is ½ I_φ (θ̇ + φ̇)²,
    and

        T = ½ m (ẋ_c² + ẏ_c²) + ½ I_c θ̇² + ½ I_φ (θ̇ + φ̇)²
          = ½ m (ẋ² + ẏ²) + m a θ̇ (ẏ cos θ − ẋ sin θ) + ½ (I_c + m a²) θ̇² + ½ I_φ (θ̇ + φ̇)²,

    linear in β = (m, m_a, I_r, I_phi) with m_a = m a and I_r = I_c + m a².
    m is the total mass (the front wheel's mass included; it moves with the
    body), I_c the yaw inertia of everything except the steered wheel's own
    rotation, about the centre of mass, and I_φ the yaw inertia of the
    steered wheel and steering mechanism about the steering axis.  Hence
    D[θ, θ] = I_r + I_φ, D[θ, φ] = D[φ, φ] = I_φ: I_φ couples the heading and
    the steering, and I_r and I_φ stay separately identifiable (I_φ alone
    sets D[φ, φ]).  Constraints (no lateral slip of either wheel):

        ẋ sin θ − ẏ cos θ = 0,
        ẋ sin(θ + φ) − ẏ cos(θ + φ) − ℓ θ̇ cos φ = 0.

    Inputs: a driving force F (N) along the rear-wheel heading and a
    steering torque τ_φ (N·m) between body and steered wheel:
    B = [[cos θ, 0], [sin θ, 0], [0, 0], [0, 1]] (the reaction −τ_φ on the
    body and +τ_φ on the wheel do work τ_φ φ̇).

    m_a enters D and C but not the reduced dynamics R2ᵀ(D q̈ + C q̇) along
    admissible motions (its column of the reduced regressor R2ᵀY vanishes), so
    an adaptive controller leaves its estimate at β̂(0); it only shapes the
    constraint forces λ.
    """
    import sympy as sp

    x, y, th, ph, dx, dy, dth, dph = sp.symbols("x y theta phi dx dy dtheta dphi")
    ms, mas, Irs, Ips, ells = sp.symbols("m m_a I_r I_phi ell")
    s, c = sp.sin(th), sp.cos(th)
    T = ms * (dx**2 + dy**2) / 2 + mas * dth * (dy * c - dx * s) + Irs * dth**2 / 2 + Ips * (dth + dph) ** 2 / 2
    J = sp.Matrix([[s, -c, 0, 0], [sp.sin(th + ph), -sp.cos(th + ph), -ells * sp.cos(ph), 0]])
    B = sp.Matrix([[c, 0], [s, 0], [0, 0], [0, 1]])
    return from_lagrangian(
        q=[x, y, th, ph],
        dq=[dx, dy, dth, dph],
        kinetic_energy=T,
        constraints=J,
        input_matrix=B,
        parameters={ms: m, mas: m * a, Irs: I_c + m * a * a, Ips: I_phi, ells: ell},
        unknown=[ms, mas, Irs, Ips],
        name="car",
        input_names=("f_drive", "tau_steer"),
    )
