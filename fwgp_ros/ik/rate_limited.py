"""One IK step per control period, with the published target rate-limited.

A poor early model can ask for a bad posture, but the target moves towards it at most
``max_step`` per period (the joint speed limits × the period), so it never jumps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import CGInverse, ForwardModel, IKResult

FloatArray = NDArray[np.float64]


class RateLimitedIK:
    def __init__(self, solver: CGInverse, max_step: FloatArray) -> None:
        self.solver = solver
        self.max_step = np.asarray(max_step, dtype=float)
        self.target: FloatArray | None = None

    def hold(self, q: FloatArray) -> FloatArray:
        """The target to hold: the posture found at the first call, then the last target."""
        if self.target is None:
            self.target = np.array(q, dtype=float)
        return self.target

    def step(self, model: ForwardModel, x_desired: FloatArray, q: FloatArray) -> IKResult:
        """Invert ``model`` at ``x_desired`` from the current joints ``q``; move the target."""
        result = self.solver.solve(model, x_desired, q)
        start = self.hold(q)
        self.target = start + np.clip(result.theta - start, -self.max_step, self.max_step)
        return result
