"""Ctrl-C and SIGTERM as a flag: every long-running command stops its loop cleanly on either.

The flag takes no lock. Python runs a signal handler in the main thread between two bytecodes,
so a handler that calls ``threading.Event.set`` deadlocks whenever the signal lands while that
same thread holds the event's internal lock inside ``Event.wait``: a loop that waits on the
event hundreds of times a second then never exits (about half of the SIGTERMs in a tight
``wait`` loop, measured).
"""

from __future__ import annotations

import signal
import time

# Longest single sleep in ``StopFlag.wait``: a sleep resumes after a handler (PEP 475), so this
# bounds how late a stop is noticed.
WAKE_SLICE = 0.02  # s


class StopFlag:
    """Set once by a signal handler; read and waited on by the loop of the main thread."""

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float) -> bool:
        """Sleep up to ``timeout`` seconds or until set; return whether it is set."""
        deadline = time.monotonic() + timeout
        while not self._set and (left := deadline - time.monotonic()) > 0:
            time.sleep(min(left, WAKE_SLICE))
        return self._set


def stop_on_signals() -> StopFlag:
    """A flag that SIGINT or SIGTERM sets (instead of raising KeyboardInterrupt)."""
    stop = StopFlag()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop
