"""From a Lagrangian to a tracking result for your own robot (see docs/own_robot.md).

The robot: a two-wheel robot whose centre of mass sits a distance d ahead of
the wheel axle, driving on a plane tilted by a small angle α (gravity pulls
along −y).  Its mass m, first moment m·d and inertia about the axle are
unknown to the controller; it must follow a circle of radius 2 m.

Run:  python examples/own_robot.py      (about 15 s the first time, 5 s once cached; asserts convergence)
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import sympy as sp

import nonholo

# 1. Symbols: coordinates, velocities, parameters --------------------------------
x, y, th = sp.symbols("x y theta")  # axle centre (m), heading (rad)
dx, dy, dth = sp.symbols("dx dy dtheta")
m, m_d, I_a = sp.symbols("m m_d I_a")  # unknown: kg, kg·m, kg·m²
r, L, g_s = sp.symbols("r L g_s")  # known: wheel radius, half axle, g·sin(α)

# centre of mass ahead of the axle along the heading (−sin θ, cos θ)
xc, yc = x - (m_d / m) * sp.sin(th), y + (m_d / m) * sp.cos(th)
dxc, dyc = sp.diff(xc, th) * dth + dx, sp.diff(yc, th) * dth + dy
# write T so that it is linear in (m, m_d, I_a): ½ m |v_c|² + ½ (I_a − m d²) θ̇²
T = sp.expand(m * (dxc**2 + dyc**2) / 2 + (I_a - m_d**2 / m) * dth**2 / 2)
V = g_s * (m * y + m_d * sp.cos(th))  # height of the centre of mass × g sin α × m

# 2. The model, derived once (then cached on disk) ---------------------------------
d_true, m_true, I_c = 0.08, 0.6, 0.45
model = nonholo.from_lagrangian(
    q=[x, y, th],
    dq=[dx, dy, dth],
    kinetic_energy=T,
    potential_energy=V,
    constraints=sp.Matrix([[sp.cos(th), sp.sin(th), 0]]),  # no sliding along the axle
    input_matrix=sp.Matrix([[-sp.sin(th), -sp.sin(th)], [sp.cos(th), sp.cos(th)], [L, -L]]) / r,
    parameters={m: m_true, m_d: m_true * d_true, I_a: I_c + m_true * d_true**2, r: 0.05, L: 0.2, g_s: 9.81 * math.sin(math.radians(3.0))},
    unknown=[m, m_d, I_a],
    name="my-robot",
    input_names=("tau_right", "tau_left"),
)
print(f"{model.name}: β = {model.parameter_names} = {model.parameter_vector()}")
print("D(q) =", model.symbolic.mass_matrix)
print("G(q) =", model.symbolic.gravity.T)

# 3. A chained form of the kinematics, with its own generated kernels -------------
x1, x2, x3 = sp.symbols("x1:4")
transform = nonholo.SymbolicChainedTransform(
    [x, y, th],
    [th, -x * sp.sin(th) + y * sp.cos(th), x * sp.cos(th) + y * sp.sin(th)],
    null_space=model.symbolic.null_space,  # R2 = R Ω1, Ω1 = (∂Ψ₁,₂/∂q R)⁻¹ computed
    inverse=[x3 * sp.cos(x1) - x2 * sp.sin(x1), x3 * sp.sin(x1) + x2 * sp.cos(x1), x1],
    chained_symbols=[x1, x2, x3],
    name="my-unicycle",
)

# 4. Confirm numerically that the kinematics become chained form (and J R2 = 0) ---
check = nonholo.check_chained_form(transform, model, box=3.0)
print(check.message)
assert check.ok, check.message

# 5. A reference with u1d away from zero, and Assumption 1 ------------------------
reference = nonholo.CircleReference(transform, radius=2.0, angular_rate=1.0)
t_final = 20.0
assumption = nonholo.check_assumption1(reference, t_final)
print(f"Assumption 1: D = {assumption.D:g}, T = {assumption.T:g}")

# 6. The kinematic gain from LMI (19), certified --------------------------------
synthesis = nonholo.synthesize_gain(transform.n, assumption.D, assumption.T)
print(f"K = {synthesis.K.ravel()}, ||·||∞ = {synthesis.certificate.hinf_norm:.4f}, admissible = {synthesis.certificate.admissible}")

# 7. Gains, controller (the generic one), case ------------------------------------
gains = nonholo.ControllerGains.build(
    k1=0.3,
    K=synthesis.K,
    P=synthesis.P,
    damping=5.0,
    adaptation=0.1,
    force_gain=0.0,
    n=model.n_coords,  # the paper's n, p, m
    p=model.n_params,
    m=model.n_constraints,
)
beta0 = model.parameter_vector() * np.array([1.4, 0.6, 0.8])  # β̂(0), 20–40 % off
with warnings.catch_warnings():
    warnings.simplefilter("ignore", nonholo.ForceNotControllableWarning)  # no force objective here
    controller = nonholo.CascadedAdaptiveController(model, transform, reference, gains, beta0)
q0 = reference.sample(0.0).q + np.array([0.3, 0.0, 0.2])  # 0.3 m and 0.2 rad off
case = nonholo.Case(
    name="my-robot",
    plant=model,
    controller=controller,
    initial=nonholo.InitialState.build(q0, np.zeros(3), model.n_coords),
    synthesis=synthesis,
    assumption=assumption,
    t_final=t_final,
)

# 8. Simulate the true constrained plant and read the metrics --------------------
result = nonholo.simulate(case)
metrics = result.metrics()
print(
    f"status {metrics['status']}: final position error {metrics['final_position_error']:.2e} m, "
    f"heading error {metrics['final_heading_error']:.2e} rad, settling time {metrics['settling_time']} s"
)
print(
    f"estimates {dict(zip(metrics['parameter_names'], np.round(metrics['estimates'], 4).tolist()))}, "
    f"true {dict(zip(model.parameter_names, np.round(model.parameter_vector(), 4).tolist()))}"
)
assert result.success, result.message
assert metrics["final_position_error"] < 0.02, metrics["final_position_error"]
assert np.diff(result.V).max() <= 1e-9 * result.V[0], "V increased"
