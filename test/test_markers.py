"""``wam_markers``: what a viewer draws is the arm's own posture, in ``wam_base``, at the joint
state's stamp; bad input is skipped, not drawn."""

from __future__ import annotations

import json
import re

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST, forward_kinematics, frame_origins
from fwgp_ros.ros.messages import joint_state, point_stamped, to_stamp
from fwgp_ros.scene import Scene
from fwgp_ros.share import config_dir

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def test_the_skeleton_ends_at_the_flange_and_bad_input_is_not_drawn() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = THETA_REST + rng.uniform(-0.5, 0.5, 7)
        origins = frame_origins(q)
        assert origins.shape == (8, 3) and np.allclose(origins[0], 0.0)
        np.testing.assert_allclose(origins[-1], forward_kinematics(q), atol=1e-12)
    scene = Scene(trail_length=3)
    assert scene.set_joints(THETA_REST)
    assert not scene.set_joints(np.full(7, np.nan)) and not scene.set_joints(THETA_REST + 3.0)
    np.testing.assert_allclose(scene.skeleton[-1], forward_kinematics(THETA_REST))
    for x in ([0.5, 0.0, 0.2], [np.inf, 0.0, 0.0], [50.0, 0.0, 0.0], [0.6, 0.0, 0.2],
              [0.5, 0.1, 0.2], [0.5, 0.2, 0.2]):
        scene.desired.add(np.array(x))
    np.testing.assert_array_equal(scene.desired.array(), [[0.6, 0, 0.2], [0.5, 0.1, 0.2],
                                                           [0.5, 0.2, 0.2]])  # the last 3
    assert not scene.set_ball(np.array([np.nan, 0.0, 0.0])) and scene.ball is None


def test_node_draws_the_posture_it_receives_by_joint_name(probe, spawn) -> None:
    proc = spawn("-m", "fwgp_ros.nodes.markers_node", "--ros-args", "-p", "rate_hz:=20.0")
    node = probe.node
    got: list[MarkerArray] = []
    node.create_subscription(MarkerArray, "markers", got.append, 10)
    states = node.create_publisher(JointState, "joint_states", RELIABLE)
    desired = node.create_publisher(PointStamped, "task_space/desired", RELIABLE)
    ball = node.create_publisher(PointStamped, "task_space/ball", RELIABLE)
    q = THETA_REST + np.array([0.3, -0.2, 0.1, 0.2, -0.1, 0.3, 0.0])
    order = [6, 2, 0, 5, 1, 4, 3]  # another order than ours: matched by name
    k = 0

    def publish() -> None:
        nonlocal k
        k += 1
        states.publish(joint_state(to_stamp(7.0 + 0.002 * k), [JOINT_NAMES[i] for i in order],
                                   q[order]))
        bad = joint_state(to_stamp(99.0), JOINT_NAMES, np.full(7, np.nan))  # skipped
        states.publish(bad)
        near = np.array([0.5, 0.0, 0.2 + 0.01 * (k % 10)])  # within reach however many calls
        desired.publish(point_stamped(to_stamp(7.0), "wam_base", near))
        ball.publish(point_stamped(to_stamp(7.0), "wam_base", forward_kinematics(q) - [0, 0, 0.2]))

    def drawn() -> bool:
        publish()
        return any(len({m.ns for m in a.markers} & {"arm", "ball", "desired"}) == 3 for a in got)

    assert probe.spin_until(drawn, 30), (proc.poll(), {m.ns for a in got for m in a.markers})
    final = next(a for a in reversed(got) if {m.ns for m in a.markers} >= {"arm", "desired"})
    arm = next(m for m in final.markers if m.ns == "arm" and m.type == m.LINE_STRIP)
    assert {m.header.frame_id for m in final.markers} == {"wam_base"}
    assert 7.0 < arm.header.stamp.sec + 1e-9 * arm.header.stamp.nanosec < 9.0
    tip = arm.points[-1]
    np.testing.assert_allclose([tip.x, tip.y, tip.z], forward_kinematics(q), atol=1e-9)
    assert proc.poll() is None


def test_the_foxglove_layout_shows_the_markers_in_wam_base_and_names_only_real_topics() -> None:
    layout = json.loads((config_dir() / "fwgp.foxglove.json").read_text())
    panels = layout["configById"]
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert three_d["followTf"] == "wam_base" and three_d["topics"]["/markers"]["visible"]
    named = set(re.findall(r'"(/[a-z_/]+)', json.dumps(panels)))
    published = {"/markers", "/task_space/desired", "/task_space/measured", "/trajectory/status",
                 "/diagnostics"}
    assert named <= published, named - published

    def leaves(node: object) -> set[str]:
        return {node} if isinstance(node, str) else leaves(node["first"]) | leaves(node["second"])

    assert leaves(layout["layout"]) == set(panels)  # every panel is placed, none is missing
