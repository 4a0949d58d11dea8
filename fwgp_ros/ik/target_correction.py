"""A repetitive correction of the desired point, learnt where the path goes.

A model of x = g(θ) that is right on average can still miss a repeated path the same way every
time: on the fast ball circle the GP's lever, learnt from the orbit's tangential motion, is
not the one the flange's radius has, and the ball circles too wide for minutes
(docs/ball.md). As iterative learning control does, the IK then aims at x_d + c(x_d), where
c is learnt from the errors seen at that point of the path on earlier passes: the error
x_d − x, averaged over one visit of a ``cell``-sized cube around x_d, moves c of that cube by
``gain`` times it. Keyed by where the desired point is rather than by a phase, it needs no
period and serves any path that comes back. A visit whose mean error exceeds ``gate`` (the
arm not yet on the path, a swing) teaches nothing, and c stays within ``limit`` metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
MAX_CELLS = 10_000  # a path covers hundreds; more are not learnt (hostile desired points)

Cell = tuple[int, int, int]


class TargetCorrection:
    """The correction per cell, learnt from measured points, each given with the desired
    point in force at its stamp; measured stamps that go back (a restarted source) drop the
    visit in progress, and the offsets learnt stay (they belong to the path, not to a time)."""

    def __init__(self, gain: float, cell: float, gate: float, limit: float) -> None:
        if not (gain >= 0 and cell > 0 and gate > 0 and limit > 0):
            raise ValueError(f"gain {gain} must be >= 0; cell {cell}, gate {gate} and limit "
                             f"{limit} > 0")
        self.gain, self.cell, self.gate, self.limit = gain, cell, gate, limit
        self.offsets: dict[Cell, FloatArray] = {}
        self.visit: Cell | None = None
        self.visit_sum = np.zeros(3)
        self.visit_n = 0
        self.measured_stamp = -np.inf
        self.visits_learnt = 0
        self.visits_gated = 0

    @property
    def enabled(self) -> bool:
        return self.gain > 0

    def key(self, x: FloatArray) -> Cell:
        """The cube of edge ``cell`` that holds ``x``: where a correction is kept."""
        i, j, k = np.floor(x / self.cell).astype(int)
        return int(i), int(j), int(k)

    def measured(self, stamp: float, x: FloatArray, paired: FloatArray | None) -> None:
        """The tracked point measured at ``stamp`` and the point desired for that time
        (:meth:`fwgp_ros.timing.StampedHistory.value_at`; None if none is): its error joins
        the current visit."""
        if stamp <= self.measured_stamp:  # a new timeline: the visit in progress is not one
            self.visit, self.visit_sum, self.visit_n = None, np.zeros(3), 0
        self.measured_stamp = stamp
        if paired is None:
            return
        key = self.key(paired)
        if key != self.visit:
            self._end_visit()
            self.visit = key
        self.visit_sum += paired - x
        self.visit_n += 1

    def _end_visit(self) -> None:
        if self.visit is None or self.visit_n == 0:
            return
        error = self.visit_sum / self.visit_n
        self.visit_sum = np.zeros(3)
        self.visit_n = 0
        if np.linalg.norm(error) > self.gate:
            self.visits_gated += 1
            return
        offset = self.offsets.get(self.visit)
        if offset is None:
            if len(self.offsets) >= MAX_CELLS:
                return
            offset = np.zeros(3)
        offset = offset + self.gain * error
        norm = float(np.linalg.norm(offset))
        if norm > self.limit:
            offset *= self.limit / norm
        self.offsets[self.visit] = offset
        self.visits_learnt += 1

    def corrected(self, x: FloatArray) -> FloatArray:
        """Where the IK aims for the desired point ``x``."""
        offset = self.offsets.get(self.key(x))
        return x if offset is None else x + offset

    def figures(self) -> dict[str, float | int]:
        """For the IK's diagnostics: how much it has learnt, and how much it refused."""
        largest = max((float(np.linalg.norm(o)) for o in self.offsets.values()), default=0.0)
        return {"correction_cells": len(self.offsets), "correction_max_m": largest,
                "correction_visits": self.visits_learnt, "correction_gated": self.visits_gated}
