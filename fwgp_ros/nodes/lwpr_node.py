"""``lwpr_ik``: the learned differential-IK baseline (LWPR of (ẋ, θ) → θ̇, D'Souza et al. 2001;
:mod:`fwgp_ros.ik.lwpr_ik`), as a drop-in for ``ik_optimizer``: same inputs plus
``task_space/measured``, same ``joint_command`` output, lockstep behaviour and holding
(:mod:`fwgp_ros.nodes.ik_base`).

It learns from every ``joint_states`` / ``task_space/measured`` pair (matched by stamp, as the
learner does), so both streams are read reliably with a deep queue; in lockstep a state is
solved only once its measured point has been learned from. It holds until the first pair.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from fwgp_ros import builders
from fwgp_ros.nodes.ik_base import FloatArray, IkNode
from fwgp_ros.pairing import StampPairer
from fwgp_ros.ros.messages import from_stamp, stamp_key
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.lwpr_ik import PARAMS
from fwgp_ros.timing import stamp_seconds

# Every sample matters to learning: reliable, with room for a 100 ms stall at 500 Hz.
SAMPLES = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class LwprIkNode(IkNode):
    def __init__(self) -> None:
        super().__init__("lwpr_ik", PARAMS)
        p = self.p
        self.ik = builders.lwpr_ik(p, self.lower, self.upper)
        self.pairer = StampPairer(p["pair_buffer"])
        self.observed_stamp = -np.inf
        self.counts.update(bad_points=0, samples=0)
        self.subscribe(PointStamped, "task_space/measured", self.on_measured, SAMPLES)

    def state_qos(self) -> QoSProfile:
        return SAMPLES

    def on_joint_state(self, msg: JointState, stamp: float, q: FloatArray) -> None:
        try:
            qd = self.decoder.decode(msg, "velocity")
        except ValueError as exc:
            self.counts["bad_states"] += 1
            self.throttled("error", f"joint_states not learned from: {exc}", key="not_learned")
            return
        self.learn(self.pairer.add_joints(stamp_key(msg), np.concatenate((q, qd))))

    def on_measured(self, msg: PointStamped) -> None:
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not np.all(np.isfinite(x)):
            self.reject("bad_points", "task_space/measured", "NaN or Inf")
            return
        if self.from_the_future("task_space/measured", from_stamp(msg.header.stamp)):
            return
        self.learn(self.pairer.add_point(stamp_key(msg), x))
        self.maybe_trigger()

    def learn(self, pair: tuple[tuple[int, int], FloatArray, FloatArray] | None) -> None:
        if pair is None:
            return
        (sec, nanosec), joints, x = pair
        stamp = stamp_seconds(sec, nanosec)
        self.ik.observe(stamp, joints[:7], joints[7:], x)
        self.observed_stamp = stamp
        self.counts["samples"] += 1

    def inputs_ready(self) -> bool:
        return self.observed_stamp >= self.state_stamp

    def can_act(self) -> bool:
        return self.ik.x is not None

    def hold(self, q: FloatArray) -> FloatArray:
        return self.ik.hold(q)

    def target_velocity(self) -> FloatArray:
        return self.ik.velocity()

    def solve(self, x_desired: FloatArray, stamp: float, q: FloatArray) -> FloatArray:
        return self.ik.step(x_desired, q, stamp)

    def method_diagnostics(self) -> tuple[dict[str, float | int | str], list[str]]:
        problems = [] if self.ik.x is not None else ["no task_space/measured yet: holding"]
        return {**self.ik.figures(), **self.pairer.dropped}, problems


def main(args: list[str] | None = None) -> int:
    return run_node(LwprIkNode, "lwpr_ik", args)


if __name__ == "__main__":
    raise SystemExit(main())
