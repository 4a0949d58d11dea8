"""``wam_markers``: the arm, the ball and the two paths as ``visualization_msgs/MarkerArray``.

Publishes ``markers`` in ``wam_base`` ``rate_hz`` times a second, stamped with the latest joint
state's stamp (so a viewer shows a replayed bag at its own time): the skeleton through the DH
frames' origins, the ball and its string (with the ball model), and trails of
``task_space/desired`` (green) and the tracked point (red, ``tracked_topic``) over the last
``trail_s`` seconds. The 500 Hz inputs are taken in one batch per tick, never through the
executor (see :mod:`fwgp_ros.ros.periodic`). Open it in RViz with ``config/fwgp.rviz`` or in
Foxglove's 3-D panel (docs/nodes/wam_markers.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.ros.messages import JointStateDecoder
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import DrainedByOwner, drain
from fwgp_ros.ros.runner import LoopingNode, run_node
from fwgp_ros.scene import Scene
from fwgp_ros.schemas.wam_markers import PARAMS
from fwgp_ros.signals import StopFlag
from fwgp_ros.timing import DeadlineClock

FRAME = "wam_base"
INPUTS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
GREY, GREEN, RED, BLUE = ((0.6, 0.6, 0.6), (0.1, 0.8, 0.2), (0.9, 0.1, 0.1), (0.2, 0.3, 0.9))


class WamMarkersNode(LoopingNode):
    def __init__(self) -> None:
        super().__init__("wam_markers")
        self.p = declare(self, PARAMS)
        self.scene = Scene(max(2, round(self.p["trail_s"] * self.p["rate_hz"])))
        self.decoder = JointStateDecoder(JOINT_NAMES)
        self.stamp = Time()
        self.rejected = 0
        self.warned_at = -1.0  # monotonic s of the last warning about bad input
        group = DrainedByOwner()
        topics = {"joint_states": JointState, "task_space/desired": PointStamped,
                  self.p["tracked_topic"]: PointStamped, "task_space/ball": PointStamped}
        self.subs = {t: self.create_subscription(kind, t, _never, INPUTS, callback_group=group)
                     for t, kind in topics.items()}
        self.pub = self.create_publisher(MarkerArray, "markers", 10)

    def take(self) -> None:
        """The newest valid message of each input updates the scene: a bad one never blanks
        what is drawn, and older ones of the same batch are not needed."""
        batches: dict[str, list[Any]] = {t: [] for t in self.subs}
        for topic, sub in self.subs.items():
            drain(sub, batches[topic].append)
        self.newest_valid(batches["joint_states"], self.set_joints)
        for topic, keep in (("task_space/desired", self.scene.desired.add),
                            (self.p["tracked_topic"], self.scene.measured.add),
                            ("task_space/ball", self.scene.set_ball)):
            self.newest_valid(batches[topic], lambda msg, keep=keep: keep(
                np.array([msg.point.x, msg.point.y, msg.point.z])))
        if self.rejected and time.monotonic() - self.warned_at >= 1.0:  # one line a second
            self.warned_at = time.monotonic()
            self.get_logger().warning(f"not drawn: {self.rejected} inputs with NaN, "
                                      "unknown joints or out of the arm's reach")
            self.rejected = 0

    def newest_valid(self, batch: list[Any], keep: Callable[[Any], bool]) -> None:
        for msg in reversed(batch):
            if keep(msg):
                return
            self.rejected += 1

    def set_joints(self, msg: JointState) -> bool:
        try:
            ok = self.scene.set_joints(self.decoder.decode(msg, "position"))
        except ValueError:
            return False
        if ok:
            self.stamp = msg.header.stamp
        return ok

    def markers(self) -> MarkerArray:
        s = self.scene
        out = MarkerArray()
        if len(s.skeleton):
            out.markers += [self.marker("arm", 0, Marker.LINE_STRIP, s.skeleton, GREY, 0.04),
                            self.marker("arm", 1, Marker.SPHERE_LIST, s.skeleton, GREY, 0.07)]
        if s.ball is not None:
            out.markers.append(self.marker("ball", 0, Marker.SPHERE_LIST, s.ball[None], BLUE, 0.04))
            if len(s.skeleton):
                out.markers.append(self.marker("ball", 1, Marker.LINE_LIST,
                                               np.stack([s.skeleton[-1], s.ball]), GREY, 0.005))
        for ns, trail, color in (("desired", s.desired, GREEN), ("tracked", s.measured, RED)):
            if len(trail.points) >= 2:
                out.markers.append(self.marker(ns, 0, Marker.LINE_STRIP, trail.array(), color,
                                               0.006))
        return out

    def marker(self, ns: str, ident: int, kind: int, points: np.ndarray,
               rgb: tuple[float, float, float], width: float) -> Marker:
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id, m.header.stamp = FRAME, self.stamp
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = width
        m.color = ColorRGBA(r=rgb[0], g=rgb[1], b=rgb[2], a=1.0)
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
        return m

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        clock = DeadlineClock(1.0 / self.p["rate_hz"])
        while not stop.wait(max(0.0, clock.remaining())):
            clock.advance()
            self.take()
            self.pub.publish(self.markers())
            executor.spin_once(timeout_sec=0.0)


def _never(_msg: Any) -> None:
    """The executor never runs these subscriptions: the loop drains them."""


def main(args: list[str] | None = None) -> int:
    return run_node(WamMarkersNode, "wam_markers", args)


if __name__ == "__main__":
    raise SystemExit(main())
