"""Plots of simulation results (matplotlib; never imported by the numerical core).

The names below are loaded on first use, so that ``nonholo.plotting.output`` (the figure formats the
command line reads) can be imported without matplotlib.

* :mod:`~nonholo.plotting.figures`: the figures of one result (:data:`RESULT_FIGURES`, :func:`result_figures`,
  the same as ``SimulationResult.plot``), of the electric drive and of a force-gain sweep;
* :mod:`~nonholo.plotting.sweep`: figures of many runs (a batch's or a sweep's histograms, error envelopes,
  success share);
* :mod:`~nonholo.plotting.comparison`: overlays of ``nonholo compare``; :mod:`~nonholo.plotting.mujoco`: the
  MuJoCo run beside the ideal one;
* :mod:`~nonholo.plotting.style`: styles (desired dashed and on top), labels and units from the result,
  the case subtitle; :mod:`~nonholo.plotting.output`: :func:`save_figure` and ``--format`` (png, svg, pdf);
* :mod:`~nonholo.plotting.animation`: :func:`animate_result` (GIF, or MP4 with ``nonholo[video]``) of the robot,
  its desired point and trail — ``nonholo animate``.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "PAPER_FIGURES": "figures",
    "RESULT_FIGURES": "figures",
    "result_figures": "figures",
    "figure_kinds": "figures",
    "natural_force": "figures",
    "plot_chained_states": "figures",
    "plot_configuration": "figures",
    "plot_estimates": "figures",
    "plot_force": "figures",
    "plot_batch_histograms": "sweep",
    "plot_error_envelopes": "sweep",
    "plot_success_share": "sweep",
    "plot_force_error_law": "figures",
    "plot_lyapunov": "figures",
    "plot_path": "figures",
    "plot_torques": "figures",
    "plot_tracking_errors": "figures",
    "plot_identification": "identification",
    "save_figure": "output",
    "figure_formats": "output",
    "parse_formats": "output",
    "FIGURE_FORMATS": "output",
    "animate_result": "animation",
    "RobotAnimation": "animation",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
