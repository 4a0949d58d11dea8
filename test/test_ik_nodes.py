"""The IK nodes as processes, fed by a kinematic arm in the probe: each publishes finite
``joint_command`` targets in ``wam_j1``…``wam_j7`` order within the joint limits, and a
SIGTERM ends it with exit code 0. Each runs with its section of config/figure_eight.yaml;
``ik_optimizer`` (no model yet, so holding) checks the shared base; it and the controller say
so while no state comes. Bad parameters: test_node_params.py."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    THETA_REST,
    forward_kinematics,
)
from fwgp_ros.ros.messages import joint_state, point_stamped, to_stamp

CONFIG = Path(__file__).resolve().parent.parent / "config" / "figure_eight.yaml"
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
PERIOD = 0.004  # s of stamp time per sample the probe sends


def drive(probe, seconds: float) -> list[JointState]:
    """Run an ideal arm (it is wherever the last command put it) towards a point 3 cm off the
    rest posture's flange, publishing its state, its flange and the desired point, a sample
    each time the node has sent a command (or after 0.5 s without one)."""
    node = probe.node
    states = node.create_publisher(JointState, "joint_states", 10)
    measured = node.create_publisher(PointStamped, "task_space/measured", 10)
    desired = node.create_publisher(PointStamped, "task_space/desired", 10)
    commands: list[JointState] = []
    node.create_subscription(JointState, "joint_command", commands.append, RELIABLE)
    start = forward_kinematics(THETA_REST)
    q, q_prev = THETA_REST.copy(), THETA_REST.copy()
    for k in range(round(seconds / PERIOD)):
        t = 1.0 + k * PERIOD
        if commands:
            q_prev, q = q, np.array(commands[-1].position)
        stamp = to_stamp(t)
        states.publish(joint_state(stamp, JOINT_NAMES, q, (q - q_prev) / PERIOD))
        measured.publish(point_stamped(stamp, "wam_base", forward_kinematics(q)))
        ramp = min(1.0, k * PERIOD / 1.0)
        desired.publish(point_stamped(stamp, "wam_base", start + ramp * np.array([0, 0.03, 0])))
        # paced by the node's commands, not by wall time: a node a loaded machine starves
        # would see samples far apart in stamp time, each a restart of its ẋ_d from rest
        sent = len(commands)
        probe.spin_until(lambda sent=sent: len(commands) > sent, 0.5)  # type: ignore[misc]
    return commands


@pytest.mark.parametrize("executable", ["analytic_ik", "lwpr_ik", "ik_optimizer"])
def test_ik_node_publishes_finite_targets_and_stops_on_sigterm(probe, spawn,
                                                               executable: str) -> None:
    proc = spawn("-m", EXECUTABLES[executable], "--ros-args", "--params-file", str(CONFIG))
    assert probe.spin_until(lambda: probe.node.count_subscribers("joint_states") > 0, 20)
    commands = drive(probe, 3.0)
    assert proc.poll() is None, proc.log.read_text()
    assert len(commands) > 100
    targets = np.array([m.position for m in commands])
    for msg in commands:
        assert list(msg.name) == list(JOINT_NAMES)
    assert np.all(np.isfinite(targets))
    assert np.all((targets >= JOINT_LOWER) & (targets <= JOINT_UPPER))
    reached = forward_kinematics(targets[-1]) - forward_kinematics(THETA_REST)
    if executable == "analytic_ik":
        np.testing.assert_allclose(reached, [0, 0.03, 0], atol=2e-3)
    if executable == "ik_optimizer":  # without a model it holds the posture it found
        np.testing.assert_allclose(targets, np.tile(THETA_REST, (len(targets), 1)))
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0
    assert "Traceback" not in proc.log.read_text()


@pytest.mark.parametrize("executable", ["ik_optimizer", "torque_controller"])
def test_a_node_that_hears_no_joint_states_says_so(probe, spawn, executable: str) -> None:
    """Not a silent wait: the line a user sees when the simulator is missing (or unmatched)."""
    proc = spawn("-m", EXECUTABLES[executable], "--ros-args", "--params-file", str(CONFIG))
    said = "waiting for the first joint_states (0 publishers matched)"
    assert probe.spin_until(lambda: said in proc.log.read_text(), 30), proc.log.read_text()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def test_ik_optimizer_inverts_a_model_and_keeps_it_when_a_bad_one_arrives(probe, spawn) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from fwgp_ros.models.sogp import SparseOnlineGP
    from fwgp_ros.ros.model_msg import model_to_msg

    gp = SparseOnlineGP(7, 3, max_size=None)
    rng = np.random.default_rng(0)
    for _ in range(400):  # the forward kinematics around the rest posture
        theta = THETA_REST + rng.uniform(-0.15, 0.15, 7)
        gp.update(theta, forward_kinematics(theta))
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    models = probe.node.create_publisher(Float64MultiArray, "fwgp/model", latched)
    models.publish(model_to_msg(gp))
    diags: list[DiagnosticArray] = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    proc = spawn("-m", EXECUTABLES["ik_optimizer"], "--ros-args", "--params-file", str(CONFIG),
                 "-p", "diagnostics_period:=0.5")
    assert probe.spin_until(lambda: probe.node.count_subscribers("fwgp/model") > 0, 20)
    probe.spin_for(1.0)  # the latched good model reaches the late-joining IK first
    bad = model_to_msg(gp)
    bad.data = bad.data[:-5]  # layout and data disagree
    models.publish(bad)
    commands = drive(probe, 3.0)
    assert proc.poll() is None, proc.log.read_text()
    reached = forward_kinematics(np.array(commands[-1].position)) - forward_kinematics(THETA_REST)
    # the good model still steers (holding would leave it 30 mm off; the GP is coarse here)
    np.testing.assert_allclose(reached, [0, 0.03, 0], atol=0.01)
    assert probe.spin_until(lambda: any(
        kv.key == "bad_models" and int(kv.value) >= 1
        for d in diags for s in d.status if "ik_optimizer" in s.name for kv in s.values), 5)
    assert "ignored fwgp/model" in proc.log.read_text()
    # The window the bad model came in is ERROR, the rejection named (docs/architecture.md).
    from diagnostic_msgs.msg import DiagnosticStatus

    assert any(s.level == DiagnosticStatus.ERROR and "1 bad_models" in s.message
               for d in diags for s in d.status if "ik_optimizer" in s.name)


def test_the_lockstep_lead_is_the_commanders_lookahead_whatever_the_arrival_order(
    ros_domain_id,
) -> None:
    """The lead the IK reads from the stamps: before time starts from the repeated initial
    state and point (any lookahead: 4 ms here); restarted into a running loop from the
    period's grid, whichever stream is ahead (the default lookahead of one period)."""
    import rclpy

    from fwgp_ros.nodes.analytic_node import AnalyticIkNode

    start = forward_kinematics(THETA_REST)

    def state(t: float) -> JointState:
        return joint_state(to_stamp(t), JOINT_NAMES, THETA_REST, np.zeros(7))

    def point(t: float, lookahead: float) -> PointStamped:
        return point_stamped(to_stamp(t + lookahead), "wam_base", start)

    rclpy.init(args=["--ros-args", "-p", "use_sim_time:=true"], domain_id=ros_domain_id)
    nodes = []
    try:
        before_start = AnalyticIkNode()
        nodes.append(before_start)
        for _ in range(2):  # the simulator republishes t = 0, the commander its point
            before_start.on_state(state(0.0))
            assert before_start.lead is None
            before_start.on_desired(point(0.0, 0.004))
        assert before_start.lead == pytest.approx(0.004)

        t = [10.0 + 0.002 * k for k in range(4)]
        for order in ([state(t[0]), state(t[1]), point(t[1], 0.002)],  # the state ahead
                      [state(t[0]), state(t[1]), state(t[2]), point(t[0], 0.002)],  # two ahead
                      [state(t[0]), state(t[1]), point(t[2], 0.002)]):  # the point ahead
            joining = AnalyticIkNode()
            nodes.append(joining)
            for msg in order:
                (joining.on_state if isinstance(msg, JointState) else joining.on_desired)(msg)
            assert joining.lead == pytest.approx(0.002, abs=1e-9)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown()
