"""Ctrl-C and SIGTERM as a flag: every long-running command stops its loop cleanly on either."""

from __future__ import annotations

import signal
import threading


def stop_on_signals() -> threading.Event:
    """An event that SIGINT or SIGTERM sets (instead of raising KeyboardInterrupt)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop
