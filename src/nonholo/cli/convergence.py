"""``--require-convergence``: exit 3 when a run, or any run of a sweep, study or comparison, did not converge.

A script cannot tell from exit code 0 alone whether the run tracked: 0 means the command completed (the
integration reached t_final). With ``--require-convergence`` a completed command whose run did not converge
(``converged`` false in metrics.json: the position error did not stay under the tracking threshold over the final
window, :func:`nonholo.status.convergence_window`) exits :data:`EXIT_NOT_CONVERGED` instead, after writing all its
outputs, and says why in one line on stderr.
"""

from __future__ import annotations

import argparse

__all__ = ["EXIT_NOT_CONVERGED", "add_require_convergence", "case_not_converged", "batch_not_converged", "compare_not_converged"]

#: Exit code of a completed command whose run(s) did not converge, with ``--require-convergence``.
EXIT_NOT_CONVERGED = 3


def add_require_convergence(parser: argparse.ArgumentParser, what: str = "the run") -> None:
    """Add ``--require-convergence`` to a command's parser."""
    parser.add_argument(
        "--require-convergence",
        action="store_true",
        help=f"exit {EXIT_NOT_CONVERGED} (after writing the outputs) when {what} did not converge "
        "(the position error did not stay under the tracking threshold over the final window)",
    )


def _window(d: dict) -> str:
    w = d.get("convergence_window")
    return f" over the final {w:.4g} s" if isinstance(w, (int, float)) else ""


def case_not_converged(metrics: dict) -> str | None:
    """Why a single run did not converge (None if it did)."""
    if metrics.get("converged") is True:
        return None
    thr = metrics.get("tracking_threshold")
    err = metrics.get("final_position_error")
    err_text = f"{err:.3g} m" if isinstance(err, (int, float)) else "n/a"
    return (
        f"the run did not converge (tracking {metrics.get('tracking_status', 'unknown')}: the position error did not stay under "
        f"{thr if thr is not None else '?'} m{_window(metrics)}; final position error {err_text})"
    )


def batch_not_converged(summary: dict) -> str | None:
    """Why a sweep or study did not converge as a whole: how many of its runs did not (None if all did)."""
    n, conv = summary.get("n_runs") or 0, summary.get("n_converged") or 0
    if n and conv == n:
        return None
    return (
        f"{n - conv:,} of {n:,} runs did not converge ({summary.get('n_not_converged') or 0:,} not converged, "
        f"{summary.get('n_failed') or 0:,} failed; threshold {summary.get('tracking_threshold')} m{_window(summary)})"
    )


def compare_not_converged(rows, robustness=()) -> str | None:
    """Why a comparison did not converge: the controllers whose run, or any of whose mismatch draws, did not."""
    bad = [r["controller"] for r in rows if not r.get("converged")]
    bad += [
        f"{r['controller']} ({100 * (1 - r['converged_share']):.0f} % of the mismatch draws)"
        for r in robustness
        if r["converged_share"] < 1
    ]
    return None if not bad else "did not converge: " + ", ".join(bad)


def require(args, command: str, reason: str | None, say) -> int:
    """:data:`EXIT_NOT_CONVERGED` with a line on stderr when ``--require-convergence`` is on and ``reason`` is given, else 0."""
    if not getattr(args, "require_convergence", False) or reason is None:
        return 0
    say(f"nonholo {command}: not converged (--require-convergence): {reason}")
    return EXIT_NOT_CONVERGED
