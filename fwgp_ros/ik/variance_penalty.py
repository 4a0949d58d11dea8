"""Stay where the model has seen data: the GP's predictive variance as a penalty in the IK.

F(θ) = ‖x_d − μ(θ)‖² + λ·½‖θ − θ_rest‖² + β·σ²(θ). The paper's F has β = 0; then nothing stops
the inversion from trusting the GP where it only extrapolates, in the four null-space
dimensions of a 7-joint arm tracking a 3-D point, and the arm wanders (README, "Variance
penalty"). The term enters CG as one more residual, √β·σ(θ), with target 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import ForwardModel
from fwgp_ros.models.sogp import SparseOnlineGP

FloatArray = NDArray[np.float64]


def inverted_model(gp: SparseOnlineGP, beta: float) -> tuple[ForwardModel, int]:
    """What CG inverts for a GP and β, and how many penalty residuals it appends."""
    if beta > 0:
        return VariancePenalized(gp, beta), 1
    return gp.mean_and_jacobian, 0


class VariancePenalized:
    """The forward model μ(θ) with √β·σ(θ) appended (the :class:`ForwardModel` protocol)."""

    def __init__(self, gp: SparseOnlineGP, beta: float) -> None:
        if not (math.isfinite(beta) and beta > 0):
            raise ValueError(f"beta must be finite and > 0, got {beta}")
        self.gp = gp
        self.scale = math.sqrt(beta)

    def __call__(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        mu, jac, var, dvar = self.gp.predict_with_gradients(theta)
        sigma = math.sqrt(max(var, 1e-12))
        x = np.empty(mu.shape[0] + 1)
        x[:-1], x[-1] = mu, self.scale * sigma
        J = np.empty((jac.shape[0] + 1, jac.shape[1]))
        J[:-1], J[-1] = jac, (0.5 * self.scale / sigma) * dvar
        return x, J
