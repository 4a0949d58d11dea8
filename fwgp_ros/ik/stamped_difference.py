"""Velocity of a stamped point stream by finite differences over the stamps.

Differencing over the samples' own stamps, not their arrival times, makes the estimate immune
to delivery jitter; a skipped sample just gives a longer interval. A repeated or older stamp
is ignored (None); the first sample, or one after a gap longer than
``max_gap``, restarts from rest, since a difference across a gap is no velocity.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class StampedDifference:
    def __init__(self, max_gap: float) -> None:
        if not max_gap > 0:
            raise ValueError(f"max_gap must be > 0, got {max_gap}")
        self.max_gap = max_gap
        self.stamp: float | None = None
        self.point = np.zeros(0)
        self.velocity = np.zeros(0)

    def update(self, t: float, x: FloatArray) -> float | None:
        """Take the sample (t, x); return the interval dt [s] it closes: None for an ignored
        (not newer) sample, 0.0 for a (re)start, else > 0.

        After a call with dt > 0, :attr:`velocity` is (x − x_prev)/dt, the mean velocity over
        the interval; ``x − velocity·dt`` recovers the previous point."""
        if self.stamp is not None and t <= self.stamp:
            return None
        x = np.array(x, dtype=float)
        dt = 0.0 if self.stamp is None else t - self.stamp
        if self.stamp is None or dt > self.max_gap:
            dt = 0.0
            self.velocity = np.zeros_like(x)
        else:
            self.velocity = (x - self.point) / dt
        self.stamp, self.point = t, x
        return dt
