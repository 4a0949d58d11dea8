"""``trajectory/path``: a nav_msgs/Path command, end to end through the commander process."""

from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path as NavPath
from std_msgs.msg import String
from test_fuzz import LATCHED, RELIABLE

from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.ros.messages import from_stamp, to_stamp

START = [0.55, 0.0, 0.25]
POSES = np.array([START, [0.55, 0.1, 0.25], [0.55, 0.1, 0.35]])


def path_msg(frame: str) -> NavPath:
    msg = NavPath()
    msg.header.frame_id = frame
    for k, p in enumerate(POSES):
        pose = PoseStamped()
        pose.header.stamp = to_stamp(100.0 + 1.5 * k)  # only the differences count
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p
        msg.poses.append(pose)
    return msg


def test_a_nav_path_is_followed_at_its_stamps_and_one_in_another_frame_refused(
    probe, spawn
) -> None:
    proc = spawn("-m", EXECUTABLES["trajectory_commander"], "--ros-args",
                 "-p", "start_at_measured:=false", "-p", f"start_point:={START}")
    node = probe.node
    status: list[dict] = []  # type: ignore[type-arg]
    desired: list[tuple[float, np.ndarray]] = []
    node.create_subscription(String, "trajectory/status",
                             lambda m: status.append(json.loads(m.data)), LATCHED)
    node.create_subscription(PointStamped, "task_space/desired", lambda m: desired.append(
        (from_stamp(m.header.stamp), np.array([m.point.x, m.point.y, m.point.z]))), RELIABLE)
    pub = node.create_publisher(NavPath, "trajectory/path", RELIABLE)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0 and bool(desired), 20)
    pub.publish(path_msg("map"))
    assert probe.spin_until(lambda: bool(status) and status[-1]["state"] == "rejected", 10), status
    assert "must be in wam_base" in status[-1]["reason"]
    pub.publish(path_msg("wam_base"))
    assert probe.spin_until(lambda: status[-1]["state"] == "accepted", 10), status
    active = status[-1]["active"]
    assert active["shape"] == "path" and active["poses"] == 3 and active["duration_s"] == 3.0
    accepted_at = desired[-1][0]
    # By the stamps: from 3 s after acceptance (a 1 s blend, then the 3 s path) it holds the end.
    assert probe.spin_until(lambda: desired[-1][0] > accepted_at + 4.0, 30)
    after = [x for t, x in desired if t > accepted_at + 3.2]
    np.testing.assert_allclose(after, [POSES[-1]] * len(after), atol=1e-9)
    assert proc.poll() is None and "Traceback" not in proc.log.read_text()
