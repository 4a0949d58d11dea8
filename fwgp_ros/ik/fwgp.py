"""FWGP as one :class:`~fwgp_ros.ik.base.IKMethod` for the headless loop: the learner's and
the IK optimizer's cores, scheduled as the two nodes run them over ``fwgp/model``.

Each observed (θ, x) pair goes to :class:`OnlineLearner`; when it says a snapshot is due, the
snapshot is "published": the model CG inverts, derived from the GP's arrays (the IK node
derives the same, bit for bit, from the message, since the state round-trips exactly), queued
to come in force at its stamp in :class:`FwgpSolver`, as the IK node does in lockstep. The
measured points teach the solver's target correction, each with the desired point in force
at its stamp, as the IK node pairs them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.fwgp_solver import FwgpSolver, prepared
from fwgp_ros.kinematics.wam_dh import plausible_point
from fwgp_ros.models.online_learner import UNTRAINED_STAMP, Learnt, OnlineLearner
from fwgp_ros.timing import StampedHistory

FloatArray = NDArray[np.float64]


class FwgpIK:
    def __init__(self, learner: OnlineLearner, solver: FwgpSolver, variance_penalty: float) -> None:
        self.learner = learner
        self.solver = solver
        self.beta = variance_penalty
        self.recent_desired: StampedHistory[FloatArray] = StampedHistory()  # as the IK node
        self.state_stamp = -np.inf
        self.last_evals = 0
        self.bad_models = 0  # not finite where the arm was: held until the next, as the node
        self._publish(UNTRAINED_STAMP)  # the untrained model, as the learner publishes at start

    def _publish(self, stamp: float) -> None:
        self.solver.add_model(stamp, prepared(self.learner.gp, self.beta), by_stamp=True)

    def observe(self, t: float, q: FloatArray, qd: FloatArray, x: FloatArray) -> None:
        self.state_stamp = t
        if self.solver.correction.enabled and plausible_point(x):  # as the IK node takes it
            self.solver.correction.measured(t, x, self.recent_desired.value_at(t))
        if self.learner.learn(t, q, x) is Learnt.SNAPSHOT_DUE:
            self._publish(t)

    def hold(self, q: FloatArray) -> FloatArray:
        return self.solver.hold(q)

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        if self.solver.correction.enabled:
            self.recent_desired.add(t, x_desired)
        self.solver.take_model(self.state_stamp)
        self.last_evals = 0
        if not self.solver.can_act():
            return self.solver.hold(q)
        try:
            self.last_evals = self.solver.solve(x_desired, q).n_evals
        except ValueError:
            self.bad_models += 1
        return self.solver.hold(q)

    def velocity(self) -> None:
        return None  # the controller's estimate: the model's own rate was worse (algorithms.md)

    def figures(self) -> dict[str, float]:
        gp, correction = self.learner.gp, self.solver.correction
        return {"basis_size": gp.size, "basis_in_force": self.solver.basis_size,
                "basis_added": gp.n_added, "ik_evals": self.last_evals,
                "excited_steps": self.solver.ik.excited_steps,
                "rejected_updates": self.learner.rejected, "bad_models": self.bad_models,
                "outliers_refused": self.learner.gate.refused,
                **(correction.figures() if correction.enabled else {})}
