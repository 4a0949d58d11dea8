"""One IK step per control period, with the published target rate-limited.

A poor early model can ask for a bad posture, but the target moves towards it at most
``max_step`` per period (the joint speed limits × the period), so it never jumps.

An untrained GP has a stationary point exactly at its only basis point, the posture the arm
rests in: started there, CG cannot move and the arm would never gather a second sample. When
an inversion ends where it started with the target still farther than ``restart_residual``,
it is retried once from a start perturbed by N(0, ``restart_sigma``²) per joint (seeded, so
runs repeat). A real arm's sensor noise does the same job; the simulator has none.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import CGInverse, ForwardModel, IKResult

FloatArray = NDArray[np.float64]


class RateLimitedIK:
    def __init__(
        self,
        solver: CGInverse,
        max_step: FloatArray,
        restart_residual: float = 0.01,
        restart_sigma: float = 0.05,
        seed: int = 0,
        trust_radius: float = math.inf,
    ) -> None:
        self.solver = solver
        self.max_step = np.asarray(max_step, dtype=float)
        self.restart_residual = restart_residual
        self.restart_sigma = restart_sigma
        self.trust_radius = trust_radius
        self.rng = np.random.default_rng(seed)
        self.target: FloatArray | None = None
        self.restarts = 0

    def hold(self, q: FloatArray) -> FloatArray:
        """The target to hold: the posture found at the first call, then the last target."""
        if self.target is None:
            self.target = np.array(q, dtype=float)
        return self.target

    def step(
        self, model: ForwardModel, x_desired: FloatArray, q: FloatArray, penalties: int = 0
    ) -> IKResult:
        """Invert ``model`` at ``x_desired`` from the current joints ``q``; move the target."""
        result = self.solver.solve(model, x_desired, q, penalties, self.trust_radius)
        stuck = np.abs(result.theta - q).max() < 1e-9
        if stuck and result.residual > self.restart_residual and self.restart_sigma > 0:
            self.restarts += 1
            start = q + self.rng.normal(0.0, self.restart_sigma, q.shape)
            retry = self.solver.solve(model, x_desired, start, penalties, self.trust_radius)
            result = IKResult(retry.theta, result.n_evals + retry.n_evals, retry.residual,
                              retry.converged, result.iterations + retry.iterations)
        start = self.hold(q)
        self.target = start + np.minimum(np.maximum(result.theta - start, -self.max_step),
                                         self.max_step)  # np.clip's result, without its overhead
        return result
