"""What the ``nonholo`` command line says on stderr while it works: progress lines and messages."""

from __future__ import annotations

import math
import sys
import time


class _Progress:
    """Progress on stderr: a live line (carriage returns) on a terminal, at most about ten plain lines otherwise."""

    def __init__(self, label: str, quiet: bool = False, stream=None):
        self.label, self.quiet = label, quiet
        self.stream = sys.stderr if stream is None else stream
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self.started = False
        self.value = None
        self.t_start = time.perf_counter()
        self._next_fraction = 0.0
        self._last_draw = -math.inf
        self._open_line = False
        self._finished = False

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def _report(self, fraction: float, text: str, final: bool) -> None:
        if self.quiet or self._finished:
            return
        self._finished = final
        if self.tty:
            now = time.perf_counter()
            if final or now - self._last_draw >= 0.1:
                self._last_draw = now
                self._write(f"\r  {text}\x1b[K" + ("\n" if final else ""))
                self._open_line = not final
        elif final or fraction >= self._next_fraction:
            self._write(f"  {text}\n")
            self._next_fraction = math.floor(fraction * 10 + 1e-9) / 10 + 0.1

    def time(self, t: float, t_final: float) -> None:
        """Callback of a simulation: t of t_final s."""
        self.started, self.value = True, t
        frac = t / t_final if t_final > 0 else 1.0
        self._report(frac, f"{self.label}: t = {t:6.2f} / {t_final:g} s", final=t >= t_final)

    def runs(self, done: int, total: int) -> None:
        """Callback of a batch: runs done of total."""
        now = time.perf_counter()
        if not self.started:  # the speed is measured from the first report (after loading or compiling)
            self._first = (now, done)
        self.started, self.value = True, done
        t1, d1 = self._first
        text = f"{self.label}: {done:,} / {total:,} runs ({100 * done / total:.0f} %)"
        if now > t1 and done > d1:
            rate = (done - d1) / (now - t1)
            text += f", {rate:,.0f} runs/s" + (f", about {(total - done) / rate:.0f} s left" if done < total else "")
        self._report(done / total, text, final=done >= total)

    def end_line(self) -> None:
        """End a live line (before another message)."""
        if self._open_line:
            self._write("\n")
            self._open_line = False


def _announce_compiling() -> None:
    """Say on stderr, before it starts, that a first use compiles (nonholo.compiled logs it)."""
    import logging

    log = logging.getLogger("nonholo.compiled")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("  %(message)s"))
        log.addHandler(handler)
        log.propagate = False


def _say(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()
