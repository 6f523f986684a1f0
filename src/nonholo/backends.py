"""The one place where a simulation chooses its backend.

``backend="scipy"`` integrates with scipy's solver classes and
``backend="compiled"`` with the compiled integrators; both evaluate the same
loop kernels, the scipy backend through an executor that runs them compiled
(the default, when every stage has compilable kernels) or as Python
(``execution="python"``, or automatically for a stage written with numpy
methods or a λ_d given as a Python function).
"""

from __future__ import annotations

import warnings

from .compiled.core import CompiledCase, compile_case, simulate_compiled
from .errors import InputError, NonholoWarning, SimulationError
from .loop.assemble import loop_structure, python_only_reasons
from .motors import check_substep
from .results.simulation_result import SimulationResult
from .sensors import ForceSensor
from .simulation.case import Case
from .simulation.checks import check_case
from .simulation.executor import PythonExecutor
from .simulation.options import ProgressOptions, RecordOptions, SolverOptions, ZeroOrderHold
from .simulation.scipy_backend import check_record_fits, finite_horizon, simulate_scipy

__all__ = ["BACKENDS", "EXECUTIONS", "simulate", "executor_for"]

BACKENDS = ("scipy", "compiled")

#: Most plant steps of one sampled run (rate × substeps × t_final).
MAX_SAMPLED_STEPS = 1e10
EXECUTIONS = ("auto", "compiled", "python")


def _check_options(solver, sampling, record, force_sensor, progress) -> ProgressOptions:
    for name, value, kind in (("solver", solver, SolverOptions), ("record", record, RecordOptions)):
        if not isinstance(value, kind):
            raise InputError(f"{name} must be a nonholo {kind.__name__}, got {type(value).__name__}")
    if sampling is not None and not isinstance(sampling, ZeroOrderHold):
        raise InputError(f"sampling must be a nonholo ZeroOrderHold or None, got {type(sampling).__name__}")
    if force_sensor is not None and not (
        hasattr(getattr(force_sensor, "kernels", None), "offset") and callable(getattr(force_sensor, "kernel_parameters", None))
    ):
        raise InputError(
            f"force_sensor must be a force-sensor stage (e.g. nonholo.ForceSensor: kernels.offset and "
            f"kernel_parameters()) or None, got {type(force_sensor).__name__}"
        )
    if progress is None or isinstance(progress, ProgressOptions):
        return progress or ProgressOptions()
    if callable(progress):
        return ProgressOptions(callback=progress)
    raise InputError(f"progress must be a callable (t, t_final) or a ProgressOptions, got {type(progress).__name__}")


def _check_horizon(case: Case, t_final: float) -> None:
    """The case was checked on its horizon; check it again on a longer one."""
    if t_final > case.t_final * (1 + 1e-12):
        check_case(case, t_final)


def _warn_sampled_force_loop(case: Case) -> None:
    """With the λ of the previous sample, λ_c[k] = c − K_λ λ_c[k−1] + …: stable only if ρ(K_λ) < 1."""
    import numpy as np

    ctrl = case.controller
    if ctrl.force_controllable:
        rho = float(np.abs(np.linalg.eigvals(ctrl.gains.force_gain)).max())
        if rho >= 1.0:
            warnings.warn(
                f"sampled-data force loop with K_λ of spectral radius {rho:.3g} >= 1: with the λ of the previous "
                "sample the force command obeys λ_c[k] = … − K_λ λ_c[k−1] and oscillates with growing amplitude; "
                "use K_λ < 1 for sampled control or continuous simulation (sampling=None)",
                NonholoWarning,
                stacklevel=4,
            )


def _sampling_of(case: Case, sampling: ZeroOrderHold | None) -> ZeroOrderHold | None:
    """The sampling of a run: the one given, or the case's digital controller (``conditions.control_rate``)."""
    cond = case.conditions
    if not cond.sampled:
        return sampling
    own = ZeroOrderHold(rate=cond.control_rate, substeps=cond.control_substeps)
    if sampling is not None and sampling != own:
        raise InputError(
            f"sampling={sampling!r} differs from the case's digital controller (conditions.control_rate = "
            f"{cond.control_rate:g} Hz, control_substeps = {cond.control_substeps}); give one of them"
        )
    return own


def executor_for(case: Case, force_sensor: ForceSensor | None = None, execution: str = "auto"):
    """The executor of the scipy backend: the compiled core when possible (``auto``), else the Python kernels."""
    if execution not in EXECUTIONS:
        raise InputError(f"execution={execution!r}; expected one of {list(EXECUTIONS)}")
    sensor = ForceSensor() if force_sensor is None else force_sensor
    if execution == "python":
        return PythonExecutor(case, sensor)
    if execution == "auto" and python_only_reasons(loop_structure(case.plant, case.controller, sensor, case.conditions, case.blocks)):
        return PythonExecutor(case, sensor)
    return compile_case(case, force_sensor=sensor, warm=())


def simulate(
    case: Case,
    t_final: float | None = None,
    *,
    solver: SolverOptions = SolverOptions(),
    sampling: ZeroOrderHold | None = None,
    record: RecordOptions = RecordOptions(),
    force_sensor: ForceSensor | None = None,
    progress=None,
    backend: str = "scipy",
    execution: str = "auto",
    on_failure: str = "return",
) -> SimulationResult:
    """Simulate the closed loop of ``case`` on [0, t_final].

    Parameters
    ----------
    case : Case
        Plant, controller and initial state (e.g. :func:`nonholo.paper_case`).
    t_final : float, optional
        Horizon, s; defaults to ``case.t_final``.
    solver : SolverOptions
        Adaptive integrator for continuous-time control (ignored by sampled runs).
    sampling : ZeroOrderHold, optional
        Sampled-data control at a fixed rate through the real-time law; the
        default (None) integrates the controller's adaptive state with the plant.
    record : RecordOptions
        Output sampling and divergence bound.
    force_sensor : ForceSensor, optional
        Bias and noise of the measured λ fed to the force loop (ideal if None).
    progress : callable (t, t_final) or ProgressOptions, optional
        Progress reports.
    backend : {"scipy", "compiled"}
        Which integrators run: scipy's solver classes, or the compiled RK45 /
        DOP853 / RK23 (and the compiled sampled loop).  The first compiled use
        of a model structure compiles for several seconds; later processes
        load it from the cache.
    execution : {"auto", "compiled", "python"}
        How the scipy backend evaluates the loop kernels.
    on_failure : {"return", "raise"}
        A failed run returns its partial result (status says why), or raises
        :class:`~nonholo.errors.SimulationError` carrying it as ``.result``.

    Returns
    -------
    SimulationResult
        Time-major records with status and message; a failed run keeps the samples it reached.
    """
    if not isinstance(case, (Case, CompiledCase)):
        raise InputError(f"simulate expects a nonholo Case (e.g. nonholo.paper_case()), got {type(case).__name__}")
    if backend not in BACKENDS:
        raise InputError(f"backend={backend!r}; expected one of {list(BACKENDS)}")
    if on_failure not in ("return", "raise"):
        raise InputError(f"on_failure={on_failure!r}; expected 'return' or 'raise'")
    base = case.case if isinstance(case, CompiledCase) else case
    t_final = finite_horizon(base.t_final if t_final is None else t_final)
    progress = _check_options(solver, sampling, record, force_sensor, progress)
    sampling = _sampling_of(base, sampling)
    _check_horizon(base, t_final)
    n, p = base.plant.n_coords, base.plant.n_params
    electric = 8 * base.plant.n_inputs + 1 if base.drive is not None else 0  # i, i_f, β̂_e, v, i*, V_e
    check_record_fits(t_final, record, 2 * n + p + 6 * n + 4 * base.plant.n_constraints + base.plant.n_inputs + p + 3 + electric)
    if sampling is not None:
        steps = t_final * sampling.rate * sampling.substeps
        if steps > MAX_SAMPLED_STEPS:
            raise InputError(
                f"sampling at {sampling.rate:g} Hz with {sampling.substeps} substeps over {t_final:g} s is {steps:.3g} plant "
                f"steps (more than {MAX_SAMPLED_STEPS:.0e}); lower the rate or the horizon"
            )
    if sampling is not None:
        _warn_sampled_force_loop(base)
        if base.drive is not None:
            check_substep(base.drive, base.plant.n_inputs, sampling.rate, sampling.substeps)
    if backend == "compiled" and execution == "python":
        raise InputError(
            "execution='python' runs the kernels as Python under scipy's integrators; use "
            "backend='scipy' with it (the compiled backend always runs compiled code)"
        )
    if backend == "compiled":
        result = simulate_compiled(
            case, t_final, solver=solver, sampling=sampling, record=record, force_sensor=force_sensor, progress=progress
        )
    else:
        executor = case if isinstance(case, CompiledCase) and force_sensor is None else executor_for(base, force_sensor, execution)
        result = simulate_scipy(
            base, executor, t_final, solver=solver, sampling=sampling, record=record, force_sensor=force_sensor, progress=progress
        )
    if on_failure == "raise" and not result.status.ok:
        raise SimulationError(f"simulation of {base.name!r} failed: {result.message}", result=result)
    return result
