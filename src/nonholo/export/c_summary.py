"""The comment of the exported files: what was exported and every constant the exported law uses (and only those).

A baseline law (``[baseline]``: a Kanayama-based law, :mod:`nonholo.controllers.baselines`) lists its own gains, not
the paper's K, P and certificate it does not read; a non-adaptive law says that β̂ stays at β̂(0); the projection
bounds and leakage, the composite filter, the force loop's K_λ and λ_d and the current loop's gains are listed when
they act.
"""

from __future__ import annotations

import math

import numpy as np

from ..conditions import Conditions
from ..version import __version__

__all__ = ["summary_lines", "law_title"]


def _fmt(a) -> str:
    return np.array2string(np.asarray(a, dtype=float), precision=10).replace("\n", " ")


def _adapting(controller) -> bool:
    return controller.adapt is not False


def law_title(controller) -> str:
    """What the exported law is, in a few words (the README's title)."""
    kind = getattr(controller, "kind", None)
    if kind is not None:
        return f"the {kind} baseline controller" + (" (adaptive)" if _adapting(controller) else " (non-adaptive)")
    return "the adaptive controller" if _adapting(controller) else "the non-adaptive controller (the paper's law with fixed estimates)"


def _scope(scope: str, name: str, blocks) -> str:
    names = ", ".join(getattr(b, "name", type(b).__name__) for b in blocks) or "none"
    if scope == "case":
        return (
            f"Exported: the case {name!r} as it runs (case.export_c / nonholo export-c): its controller, its blocks "
            f"({names}) and its controller-side conditions."
        )
    return (
        f"Exported: the controller alone (controller.export_c; blocks given: {names}): not a case's blocks (a user law at "
        "the control hook is not part of the controller) nor its conditions; case.export_c(DIR) exports what a case runs."
    )


def _certificate(certificate) -> str:
    cert = getattr(certificate, "certificate", certificate)
    if cert is None or not hasattr(cert, "hinf_norm"):
        return "Certificate of K: none given (export from a case or a scenario to record it)"
    return (
        f"Certificate of K (LMI (18), nonholo.synthesis): admissible={getattr(cert, 'admissible', '?')}, "
        f"H-inf norm {cert.hinf_norm:.6g}, largest eigenvalue of the left side of (18) at P "
        f"{getattr(cert, 'lmi_residual', math.nan):.3g}, D = {getattr(cert, 'D', math.nan):g}, "
        f"T = {getattr(cert, 'T', math.nan):g}, largest T {getattr(cert, 'max_uncertainty', math.nan):.6g}"
    )


def _law(controller, certificate) -> list[str]:
    g = controller.gains
    kind = getattr(controller, "kind", None)
    if kind is not None:
        b = controller.kanayama
        return [
            f"Law: {kind} (Kanayama-based baseline, nonholo.controllers.baselines); K_x = {b.kx!r}, K_y = {b.ky!r}, "
            f"K_theta = {b.ktheta!r}, K_4 = {_fmt(b.velocity)}, heading offset phi0 = {controller.heading_offset!r}",
        ]
    return [
        "Law: the paper's cascaded law (15), (16), (27)",
        f"Certified gain K = {_fmt(np.ravel(g.K))}, k1 = {g.k1!r}",
        f"P = {_fmt(g.P)}",
        _certificate(certificate),
        f"Damping K_e = {_fmt(g.damping)}",
    ]


def _adaptation(controller) -> list[str]:
    names = controller.model.parameter_names
    lines = [f"Initial estimates beta_hat(0) = {_fmt(controller.initial_estimates)} ({', '.join(names)})"]
    if not _adapting(controller):
        return [*lines, "Adaptation: none (beta_hat stays at beta_hat(0))"]
    which = "all" if controller.adapt is True else ", ".join(controller.adapt)
    lines.append(f"Adaptation gain Gamma = {_fmt(controller.gains.adaptation)} (adapted: {which})")
    sg = controller.safeguards
    if sg is not None and (sg.projection_lower is not None or sg.projection_upper is not None):
        lo, hi = (_fmt(b) if b is not None else "none" for b in (sg.projection_lower, sg.projection_upper))
        lines.append(f"Projection bounds of beta_hat: lower {lo}, upper {hi}")
    if sg is not None and sg.leakage > 0:
        lines.append(f"Leakage sigma = {sg.leakage!r} 1/s")
    ca = getattr(controller, "composite", None)
    if ca is not None:
        lines.append(f"Composite adaptation: filter bandwidth {ca.bandwidth!r} rad/s, weight R = {_fmt(ca.weight)}")
    return lines


def _loops(controller, force_loop: bool, electric: bool) -> list[str]:
    lines = []
    if force_loop:
        lines.append(f"Force loop: K_lambda = {_fmt(controller.gains.force_gain)}, lambda_d = {controller.force_reference!r}")
    loop = controller.current_loop
    if electric and loop is not None:
        lines.append(
            f"Current loop: current gain {loop.current_gain}, adaptation {loop.adaptation}, filter time constant "
            f"{loop.filter_time_constant}, voltage limit {loop.voltage_limit} V"
        )
    return lines


def summary_lines(e: dict, controller, conditions, certificate, blocks) -> list[str]:
    """The comment lines; ``e`` holds name, scope, digest, precision, period, dropped, force_loop, electric."""
    lines = [
        "nonholo_controller — generated by nonholo export-c, do not edit.",
        f"Scenario: {e['name']}; nonholo {__version__}; precision {e['precision']}.",
        _scope(e["scope"], e["name"], blocks),
        f"Source hash (sha256 of the generated real-time module and of every translated kernel): {e['digest']}",
        *_law(controller, certificate),
        *_adaptation(controller),
        *_loops(controller, e["force_loop"], e["electric"]),
    ]
    c = conditions or Conditions()
    lines.append(f"Limits: torque_limit = {c.torque_limit}, torque_rate_limit = {c.torque_rate_limit} (per input; inf: none)")
    period = e["period"]
    lines.append(f"Sample period: {period:g} s" if period > 0 else "Sample period: none fixed (continuous design; call at any rate)")
    if e["dropped"]:
        lines.append(f"Left to the robot (they act on the plant, not in this C): {', '.join(e['dropped'])}")
    return lines
