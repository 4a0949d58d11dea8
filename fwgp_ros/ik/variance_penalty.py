"""Stay where the model has seen data: the GP's predictive variance as a penalty in the IK.

F(θ) = ‖x_d − μ(θ)‖² + λ·½‖θ − θ_rest‖² + β·σ²(θ). The paper's F has β = 0; then nothing stops
the inversion from trusting the GP where it only extrapolates, in the four null-space
dimensions of a 7-joint arm tracking a 3-D point, and the arm wanders (docs/algorithms.md,
"Variance penalty"). The term enters CG as one more residual, √β·σ(θ), with target 0
(evaluated by the compiled CG itself: :class:`~fwgp_ros.ik.cg_inverse.KernelModel`).
"""

from __future__ import annotations

import math

from fwgp_ros.ik.cg_inverse import GP_MEAN, GP_VARIANCE_PENALTY, KernelModel
from fwgp_ros.models.sogp import SparseOnlineGP


def inverted_model(gp: SparseOnlineGP, beta: float) -> tuple[KernelModel, int]:
    """What CG inverts for a GP and β — a snapshot: later updates of ``gp`` do not change it —
    and how many penalty residuals it appends."""
    if not (math.isfinite(beta) and beta >= 0):
        raise ValueError(f"beta must be finite and >= 0, got {beta}")
    penalties = int(beta > 0)
    model = KernelModel(
        GP_VARIANCE_PENALTY if penalties else GP_MEAN,
        gp.output_dim + penalties,
        basis=gp.basis,
        alpha=gp.alpha,
        C=gp.C,
        amplitude=gp.kernel.amplitude,
        inv_w=gp.kernel.inverse_widths(gp.input_dim).copy(),
        scale=math.sqrt(beta),
    )
    return model, penalties
