"""The representative run of a command of many runs, as the "Case" and "Gains and certificate" sections of its report.

``nonholo compare`` shows the paper controller's run, ``nonholo sweep`` and ``nonholo study`` the base scenario's
nominal run (the folder's ``result.npz``): :func:`run_metrics` gives such a run's metrics.json dictionary as the
case reports read it (:func:`nonholo.report.case_overview_sections`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from ..results import RESULT_FILE

__all__ = ["run_metrics", "saved_run_metrics"]


def run_metrics(case, result) -> dict:
    """``result.metrics()`` with the case's synthesis (the LMI certificate), its gain source, the units and the provenance.

    Parameters
    ----------
    case : Case
        The simulated case (its ``synthesis`` gives the certificate).
    result : SimulationResult
        Its run (simulated now or loaded from a result file).

    Returns
    -------
    dict
        What :func:`nonholo.report.case_overview_sections` reads.
    """
    metrics = result.metrics()
    metrics["synthesis"] = case.synthesis.to_dict()
    metrics["gain_source"] = case.info.get("gain_source")
    metrics["units"] = result.metric_units()
    metrics["provenance"] = result.provenance
    return metrics


def saved_run_metrics(out_dir, case, files: Iterable) -> dict | None:
    """:func:`run_metrics` of the ``result.npz`` in ``out_dir``, when this command wrote it (it is among ``files``); else None.

    A ``result.npz`` left in a reused folder by an earlier command is not read.
    """
    from ..results.store import load_result

    path = Path(out_dir) / RESULT_FILE
    if path not in {Path(f) for f in files}:
        return None
    return run_metrics(case, load_result(path))
