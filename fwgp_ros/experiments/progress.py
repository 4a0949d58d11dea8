"""A one-line progress bar for long headless runs (stderr; plain lines when not a terminal)."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numpy as np

from fwgp_ros.experiments import outcomes
from fwgp_ros.metrics import window_rmse

if TYPE_CHECKING:
    from fwgp_ros.experiments.closed_loop import Trace

WIDTH = 30
RECENT_ROWS = 600  # a little over 1 s at 500 Hz


class Progress:
    def __init__(self, label: str, duration: float, quiet: bool = False) -> None:
        self.label, self.duration, self.quiet = label, duration, quiet
        self.tty = sys.stderr.isatty()
        self.next_line = 0.0  # fraction at which a non-terminal gets its next line

    def update(self, t: float, trace: Trace) -> None:
        fraction = min(t / self.duration, 1.0)
        if self.quiet or (not self.tty and fraction < self.next_line):
            return
        self.next_line = fraction + 0.1
        filled = round(WIDTH * fraction)
        rtf = t / trace.wall_seconds if trace.wall_seconds > 0 else float("nan")
        n = int(np.searchsorted(trace.columns["t"].ravel(), t, side="right"))
        tt, err = outcomes.errors_of(trace, slice(max(0, n - RECENT_ROWS), n))
        recent = 1e3 * window_rmse(tt, err, t - 1.0, t)
        text = (f"{self.label} [{'#' * filled}{'.' * (WIDTH - filled)}] {t:6.1f}/"
                f"{self.duration:g} s  {rtf:4.1f}x real time  RMSE(last 1 s) {recent:6.2f} mm")
        print("\r" + text if self.tty else text, end="" if self.tty else "\n", file=sys.stderr,
              flush=True)

    def done(self, trace: Trace) -> None:
        if not self.quiet and self.tty:
            print(file=sys.stderr)
