"""The learner's rule per sample, ROS-free: one implementation for ``forward_model_learner``
and the headless runner.

A plausible sample goes into the mean over a window of sample time (:class:`SampleAverage`;
a window of 0 passes it on), which passes the outlier gate into the sparse online GP; a
snapshot of the model is due every ``publish_period`` of sample time, and at once when the
samples' stamps go back (their source restarted: its time starts anew).
"""

from __future__ import annotations

from enum import Enum

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.kinematics.wam_dh import plausible_joints, plausible_point
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.models.sample_average import SampleAverage
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.timing import elapsed

FloatArray = NDArray[np.float64]
UNTRAINED_STAMP = -1.0  # the stamp of the model published before any sample


class Learnt(Enum):
    REJECTED = "rejected"  # not a sample of the arm, or the update refused it (numerically)
    REFUSED = "refused"  # an outlier against the model
    AVERAGING = "averaging"  # into the mean, whose window is not full yet: nothing learnt
    LEARNT = "learnt"
    SNAPSHOT_DUE = "snapshot due"  # the model is to be published (learnt, or the mean filling)


class OnlineLearner:
    def __init__(self, gp: SparseOnlineGP, gate: OutlierGate, publish_period: float,
                 average: SampleAverage | None = None) -> None:
        self.gp = gp
        self.gate = gate
        self.average = average or SampleAverage(0.0)
        self.publish_period = publish_period
        self.published = -np.inf  # sample stamp of the last snapshot due
        self.sample_stamp = UNTRAINED_STAMP  # of the newest sample taken: the model's stamp
        self.updates = 0
        self.rejected = 0
        self.last_error = ""

    def learn(self, stamp: float, theta: FloatArray, x: FloatArray) -> Learnt:
        try:
            if not (plausible_joints(theta) and plausible_point(x)):
                raise ValueError("joints outside their limits or point out of reach")
            mean = self.average.add(stamp, theta, x)
            if mean is not None and not self.gate.learn(self.gp, *mean):
                return Learnt.REFUSED
        except ValueError as exc:
            self.rejected += 1
            self.last_error = str(exc)
            return Learnt.REJECTED
        self.updates += mean is not None
        # the model as of this sample, also while the mean fills: a lockstep IK waits for
        # the snapshot of every publish_period of sample time
        self.sample_stamp = stamp
        if elapsed(stamp, self.published, self.publish_period) or stamp < self.published:
            self.published = stamp
            return Learnt.SNAPSHOT_DUE
        return Learnt.LEARNT if mean is not None else Learnt.AVERAGING
