"""Plots of simulation results (matplotlib; never imported by the numerical core)."""

from .figures import (
    PAPER_FIGURES,
    plot_batch_histograms,
    plot_chained_states,
    plot_configuration,
    plot_estimates,
    plot_force,
    plot_force_error_law,
    plot_lyapunov,
    plot_path,
    plot_torques,
    plot_tracking_errors,
)

__all__ = [
    "PAPER_FIGURES",
    "plot_chained_states",
    "plot_configuration",
    "plot_estimates",
    "plot_force",
    "plot_batch_histograms",
    "plot_force_error_law",
    "plot_lyapunov",
    "plot_path",
    "plot_torques",
    "plot_tracking_errors",
]
