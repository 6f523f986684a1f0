"""A Ctrl-C during ``nonholo tune`` cannot be lost (the latch of nonholo.studies.tune_loop).

Python's handler raises KeyboardInterrupt wherever the main thread is; inside a finaliser or a weakref callback
(SQLAlchemy's ``InstanceState._cleanup`` during a trial's write) Python prints it and drops it, and the study ran
on to its end.  The latch raises it again at the trial loop's next safe point.
"""

from __future__ import annotations

import signal
import warnings

import pytest

from nonholo.studies.tune_loop import SigintLatch


class _Dropper:
    """An object whose finaliser gets the Ctrl-C, as SQLAlchemy's cleanup callback did."""

    def __del__(self):
        signal.raise_signal(signal.SIGINT)


def _drop_in_a_finaliser():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pytest reports the ignored exception as a warning
        d = _Dropper()
        del d


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_ctrl_c_dropped_in_a_finaliser_is_raised_at_the_next_check():
    with SigintLatch() as latch:
        latch.check()  # nothing yet
        _drop_in_a_finaliser()  # Python drops the KeyboardInterrupt raised there
        with pytest.raises(KeyboardInterrupt):
            latch.check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Python's handler is back


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_without_the_latch_the_same_ctrl_c_is_lost():
    """The failure the latch exists for: with Python's handler alone, the loop would go on."""
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    _drop_in_a_finaliser()
    went_on = True
    assert went_on


def test_a_ctrl_c_in_the_loop_itself_is_raised_at_once():
    with SigintLatch() as latch, pytest.raises(KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)
    assert latch.hit


def test_a_callers_own_handler_is_left_alone():
    calls = []
    previous = signal.signal(signal.SIGINT, lambda s, f: calls.append(s))
    try:
        with SigintLatch() as latch:
            signal.raise_signal(signal.SIGINT)
            latch.check()  # the caller's handler took it: nothing latched
        assert calls == [signal.SIGINT] and not latch.hit
    finally:
        signal.signal(signal.SIGINT, previous)
