"""FWGP as one :class:`~fwgp_ros.ik.base.IKMethod`: the learner and the IK optimizer of the
pipeline in one object, for the headless loop.

It is the same composition the two nodes make over ``fwgp/model``: the sparse online GP
learns every observed (θ, x) pair its :class:`OutlierGate` lets through; every
``publish_period`` of sample time a snapshot of it is "published" — the model CG inverts,
derived from the GP's arrays; the IK node derives the same, bit for bit, from the message,
since the state round-trips exactly — the inversion uses the model in force at the state's
stamp (:class:`DelayedModels`, as the IK node does in lockstep), and the target is
rate-limited (:class:`RateLimitedIK`). The target aims at the desired point as the IK node's
:class:`TargetCorrection` corrects it, learnt from the measured points it observes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import KernelModel
from fwgp_ros.ik.delayed_model import DelayedModels
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.ik.target_correction import TargetCorrection
from fwgp_ros.ik.variance_penalty import inverted_model
from fwgp_ros.kinematics.wam_dh import plausible_joints, plausible_point
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.timing import elapsed

FloatArray = NDArray[np.float64]
Prepared = tuple[int, KernelModel, int]  # basis size, what CG inverts, penalty residuals


class FwgpIK:
    def __init__(
        self,
        gp: SparseOnlineGP,
        gate: OutlierGate,
        ik: RateLimitedIK,
        variance_penalty: float,
        publish_period: float,
        model_delay: float,
        correction: TargetCorrection,
    ) -> None:
        self.gp = gp
        self.gate = gate
        self.ik = ik
        self.beta = variance_penalty
        self.correction = correction
        self.publish_period = publish_period
        self.delayed: DelayedModels[Prepared] = DelayedModels(model_delay)
        self.in_force: Prepared | None = None
        self.published = -np.inf
        self.state_stamp = -np.inf
        self.rejected_updates = 0
        self.last_evals = 0
        self._publish(-1.0)  # the untrained model, as the learner publishes at start

    def _publish(self, stamp: float) -> None:
        self.delayed.add(stamp, (self.gp.size, *inverted_model(self.gp, self.beta)))

    def observe(self, t: float, q: FloatArray, qd: FloatArray, x: FloatArray) -> None:
        self.state_stamp = t
        point_plausible = plausible_point(x)
        if self.correction.enabled and point_plausible:  # as the IK node takes it
            self.correction.measured(t, x)
        try:
            if not (plausible_joints(q) and point_plausible):  # as the learner node refuses
                raise ValueError("joints outside their limits or point out of reach")
            if not self.gate.learn(self.gp, q, x):
                return
        except ValueError:
            self.rejected_updates += 1
            return
        if elapsed(t, self.published, self.publish_period):
            self._publish(t)
            self.published = t

    def hold(self, q: FloatArray) -> FloatArray:
        return self.ik.hold(q)

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        if self.correction.enabled:
            self.correction.desired(t, x_desired)
            x_desired = self.correction.corrected(x_desired)
        taken = self.delayed.take(self.state_stamp)
        if taken is not None:
            self.in_force = taken
        if self.in_force is None or self.in_force[0] == 0:
            self.last_evals = 0
            return self.ik.hold(q)
        _, forward, penalties = self.in_force
        result = self.ik.step(forward, x_desired, q, penalties)
        self.last_evals = result.n_evals
        return self.ik.hold(q)

    def velocity(self) -> None:
        return None  # the controller's estimate: the model's own rate was worse (algorithms.md)

    def figures(self) -> dict[str, float]:
        size = 0 if self.in_force is None else self.in_force[0]
        return {"basis_size": self.gp.size, "basis_in_force": size,
                "basis_added": self.gp.n_added, "ik_evals": self.last_evals,
                "excited_steps": self.ik.excited_steps, "rejected_updates": self.rejected_updates,
                "outliers_refused": self.gate.refused,
                **(self.correction.figures() if self.correction.enabled else {})}
