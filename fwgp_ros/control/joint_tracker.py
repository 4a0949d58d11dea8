"""The torque controller's rule per state, ROS-free: one implementation for
``torque_controller`` and the headless runner.

Targets enter the joint reference through the speed guard (into the joint limits, their steps
within the speed limits on the controller's clock). The torque at a state tracks the reference
there, clipped into the limits; before the first target (a lockstep start, whose first target
is for the next state) the joints as they are; while commands are stale, the posture the arm
had when they went stale.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.control.computed_torque import ComputedTorque
from fwgp_ros.control.reference import JointReference
from fwgp_ros.control.speed_guard import SpeedGuard, add_guarded, within_limits

FloatArray = NDArray[np.float64]


class JointTracker:
    def __init__(self, law: ComputedTorque, reference: JointReference, guard: SpeedGuard) -> None:
        self.law, self.reference, self.guard = law, reference, guard
        self.hold_posture: FloatArray | None = None

    def add_target(self, clock: float, q: FloatArray | None, stamp: float, target: FloatArray,
                   velocity: FloatArray | None) -> tuple[bool, bool, bool]:
        """:func:`add_guarded`'s (added, limited, late); ``q`` None before any state."""
        return add_guarded(self.guard, self.reference, clock, q, stamp, target, velocity)

    def torque(self, t: float, q: FloatArray, qd: FloatArray,
               hold: bool) -> tuple[FloatArray, bool]:
        """The torque for the state stamped ``t`` and whether a joint saturated."""
        return self.law.torque(q, qd, *self.desired(t, q, hold), t)

    def desired(self, t: float, q: FloatArray,
                hold: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, q̇_d, q̈_d the torque at the state stamped ``t`` tracks; ``hold``: the commands
        are stale (the reference is dropped: a new target starts it afresh)."""
        zero = np.zeros(7)
        if hold:
            if self.hold_posture is None:
                self.hold_posture = q.copy()
                self.reference.reset()
            q_des, qd_des, qdd_des = self.hold_posture, zero, zero
        else:
            self.hold_posture = None
            if self.reference.stamp is None:
                q_des, qd_des, qdd_des = q, zero, zero
            else:
                q_des, qd_des, qdd_des = self.reference.at(t)
                within_limits(q_des, qd_des)  # extrapolation stays inside
        return q_des, qd_des, qdd_des
