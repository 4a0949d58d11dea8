"""Message faults (issue 8) against every subscriber of the loop, each node a process: NaN/Inf,
empty, too short, unknown or reordered joint names, stamps duplicated, out of order or far off,
malformed and unknown commands, targets 10 m away, models with a bad layout. Each node must stay
alive, say what it ignored and why (its log, its /diagnostics counters) and keep its output
safe. Already covered elsewhere and not repeated here: the simulator's bad effort commands
(test_sim_node.py), a truncated model message at the IK (test_ik_nodes.py), the commander core's
command validation (test_trajectories.py) and the model layout checks (test_plumbing.py).
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path as NavPath
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    THETA_REST,
    forward_kinematics,
)
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.ros.messages import from_stamp, joint_state, point_stamped, to_stamp
from fwgp_ros.ros.model_msg import model_to_msg
from sim_bridge.mjcf import TORQUE_LIMITS

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
PERIOD = 0.004  # s between the probe's samples
SETTLE = 0.02  # s after each bad message: a realtime node takes its depth-1 streams each 2 ms
NAN, INF = float("nan"), float("inf")


def bad_states(t: float) -> list[tuple[str, JointState]]:
    """(what, message) for every malformed joint_states; stamps near ``t``."""
    q = THETA_REST.copy()
    names = list(JOINT_NAMES)
    cases = [
        ("NaN position", joint_state(to_stamp(t), names, np.where(np.arange(7) == 3, NAN, q))),
        ("Inf velocity", joint_state(to_stamp(t), names, q, np.full(7, INF))),
        ("empty", JointState()),
        ("too short", joint_state(to_stamp(t), names, q[:6])),
        ("too long", joint_state(to_stamp(t), names, np.append(q, 0.0))),
        ("unknown names", joint_state(to_stamp(t), [f"j{i}" for i in range(7)], q)),
        ("repeated names", joint_state(to_stamp(t), names[:6] + names[:1], q)),
    ]
    return cases


def diag_counts(diags: list[DiagnosticArray], node: str) -> dict[str, str]:
    for msg in reversed(diags):
        for status in msg.status:
            if node in status.name:
                return {kv.key: kv.value for kv in status.values}
    return {}


def wait_for_counts(probe, diags: list[DiagnosticArray], node: str,  # type: ignore[no-untyped-def]
                    want: dict[str, int]) -> dict[str, str]:
    def done() -> bool:
        counts = diag_counts(diags, node)
        return all(int(counts.get(k, -1)) >= v for k, v in want.items())

    probe.spin_until(done, 10)
    counts = diag_counts(diags, node)
    assert done(), f"{node} counted {counts}, expected at least {want}"
    return counts


def test_controller_ignores_bad_states_and_commands_and_its_torques_stay_bounded(
    probe, spawn
) -> None:
    proc = spawn("-m", EXECUTABLES["torque_controller"], "--ros-args",
                 "-p", "diagnostics_period:=0.3")
    node = probe.node
    states = node.create_publisher(JointState, "joint_states", 10)
    commands = node.create_publisher(JointState, "joint_command", 10)
    torques: list[list[float]] = []
    diags: list[DiagnosticArray] = []
    node.create_subscription(Float64MultiArray, "effort_controller/commands",
                             lambda m: torques.append(list(m.data)), RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert probe.spin_until(lambda: node.count_subscribers("joint_states") > 0, 20)
    reordered = list(reversed(JOINT_NAMES))
    # Realtime: a state is as old as its wall-time stamp, so the good ones are stamped now.

    def good() -> float:
        stamp = time.time()
        states.publish(joint_state(to_stamp(stamp), JOINT_NAMES, THETA_REST, np.zeros(7)))
        commands.publish(joint_state(to_stamp(stamp), JOINT_NAMES, THETA_REST))
        return stamp

    for _ in range(100):
        good()
        probe.spin_for(PERIOD)
    assert torques, proc.log.read_text()
    n_good = len(torques)
    for i, (_what, msg) in enumerate(bad_states(time.time())):
        states.publish(msg)
        commands.publish(msg)
        # Each bad state counted before the next message, which would otherwise replace it
        # in the controller's depth-1 state queue when a loaded machine delays its loop.
        wait_for_counts(probe, diags, "torque_controller", {"bad_states": i + 1})
        good()
        probe.spin_for(PERIOD)
    # (A command's velocity is read too, fed forward: the Inf-velocity one is refused.)
    # Reordered names are read by name: the same posture, so the same (gravity) torque.
    states.publish(joint_state(to_stamp(time.time()), reordered, THETA_REST[::-1],
                               np.zeros(7)))
    # Targets far outside the joint limits, and a step no joint can make in one period.
    for target in (np.full(7, 10.0), JOINT_UPPER, JOINT_LOWER):
        stamp = to_stamp(time.time())
        states.publish(joint_state(stamp, JOINT_NAMES, THETA_REST, np.zeros(7)))
        commands.publish(joint_state(stamp, JOINT_NAMES, target))
        probe.spin_for(SETTLE)
    # Duplicated and old stamps carry nothing new and change nothing.
    last = good()
    for old in (last, last, last - 0.2):
        states.publish(joint_state(to_stamp(old), JOINT_NAMES, THETA_REST + 0.3, np.zeros(7)))
        probe.spin_for(SETTLE)
    for _ in range(50):
        good()
        probe.spin_for(PERIOD)
    # One state and command stamped 1000 s ahead (dropped as from the future), then one 1000 s
    # behind (in realtime a state that old is dropped, not taken for a restarted source): the
    # normal ones after must still count.
    # Each is counted before the next, which would replace it in the depth-1 state queue.
    for offset, want in ((1000.0, {"future_stamps": 2}), (-1000.0, {"old_states": 1})):
        far = to_stamp(time.time() + offset)
        states.publish(joint_state(far, JOINT_NAMES, THETA_REST, np.zeros(7)))
        commands.publish(joint_state(far, JOINT_NAMES, THETA_REST))
        wait_for_counts(probe, diags, "torque_controller", want)
    n_before = len(torques)
    for _ in range(50):
        good()
        probe.spin_for(PERIOD)
    assert probe.spin_until(lambda: len(torques) >= n_before + 25, 10), \
        "normal states after a far-ahead stamp were dropped"
    counts = wait_for_counts(probe, diags, "torque_controller",
                             {"bad_states": 7, "bad_commands": 7, "limited_commands": 3,
                              "future_stamps": 2, "old_states": 1})
    assert int(counts.get("stamp_restarts", 0)) == 0, counts  # dropped, not a restart
    assert proc.poll() is None, proc.log.read_text()
    tau = np.array(torques)
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= np.array(TORQUE_LIMITS) + 1e-9)
    # Back on good inputs at the rest posture, the torque is the good one again (up to the
    # reference filters still settling from the limited steps).
    np.testing.assert_allclose(tau[-1], tau[n_good - 1], atol=0.05)
    log = proc.log.read_text()  # reject() logs once a second: the first of each second
    assert "ignored joint_states" in log and "limited" in log and "Traceback" not in log
    # Once the stream is stale, a state delivered 0.5 s after its stamp buys no torque, in the
    # controller's own count over the report that counted it and the one after; a fresh one does.
    since = len(diags)  # only reports made after the last good state count

    def stopped_commanding() -> bool:
        """Two reports in a row, both after the last good state, with the same torque count:
        the controller is stale now."""
        reports = [d for d in (diag_counts([m], "torque_controller") for m in diags[since:])
                   if d][-2:]
        return len(reports) == 2 and reports[0]["torques_sent"] == reports[1]["torques_sent"]

    assert probe.spin_until(stopped_commanding, 10)
    stale = diag_counts(diags, "torque_controller")
    late = {"old_states": int(stale["old_states"]) + 1}
    states.publish(joint_state(to_stamp(time.time() - 0.5), JOINT_NAMES, THETA_REST,
                               np.zeros(7)))
    counted = wait_for_counts(probe, diags, "torque_controller", late)
    n_reports = len(diags)
    probe.spin_until(lambda: len(diags) > n_reports, 10)
    after = diag_counts(diags, "torque_controller")
    assert after["torques_sent"] == counted["torques_sent"] == stale["torques_sent"], \
        "a late state bought torques"
    good()
    wait_for_counts(probe, diags, "torque_controller",
                    {"torques_sent": int(stale["torques_sent"]) + 1})
    assert proc.poll() is None, proc.log.read_text()
    print(f"\ncontroller: {counts['bad_states']} bad states, {counts['bad_commands']} bad "
          f"commands, {counts['limited_commands']} limited commands; |tau| max "
          f"{np.abs(tau).max(axis=0).round(2).tolist()}")


def test_commander_rejects_every_malformed_command_with_a_reason_and_keeps_moving(
    probe, spawn
) -> None:
    proc = spawn("-m", EXECUTABLES["trajectory_commander"], "--ros-args",
                 "-p", "start_at_measured:=false", "-p", 'initial_command:="{shape: circle}"',
                 "-p", "max_command_rate:=1000.0")  # each command parsed (no rate limit)
    node = probe.node
    status: list[dict] = []  # type: ignore[type-arg]
    desired: list[PointStamped] = []
    node.create_subscription(String, "trajectory/status",
                             lambda m: status.append(json.loads(m.data)), LATCHED)
    node.create_subscription(PointStamped, "task_space/desired", desired.append, RELIABLE)
    pub = node.create_publisher(String, "trajectory/command", 10)
    assert probe.spin_until(lambda: node.count_subscribers("trajectory/command") > 0, 20)
    assert probe.spin_until(lambda: bool(status) and status[-1]["state"] == "accepted", 10)
    bad = [
        ("{shape: [", "YAML"),
        ('{"shape": "circle", "radius": ', "JSON"),
        ("", "empty"),
        ("[1, 2, 3]", "not a mapping"),
        ("42", "a number"),
        ("{shape: spiral}", "unknown shape"),
        ("{radius: 0.2}", "no shape"),
        ("{shape: circle, radius: .nan}", "NaN"),
        ("{shape: circle, radius: .inf}", "Inf"),
        ("{shape: circle, wobble: 3}", "unknown key"),
        ("{shape: point, target: [10.0, 0.0, 0.0]}", "10 m away"),
        ("{shape: point, target: [0.5, 0.1]}", "too short"),
        ("{shape: circle, center: [0.5, 0.0, 0.1, 7.0]}", "too long"),
        ("{shape: circle, radius: 9.5}", "outside the workspace"),
        ("x" * 100_000, "100 kB of junk"),
    ]
    for text, what in bad:
        n = len(status)
        pub.publish(String(data=text))
        assert probe.spin_until(lambda n=n: len(status) > n, 5), f"no status for {what}"
        assert status[-1]["state"] == "rejected", (what, status[-1])
        assert status[-1]["reason"], what
        assert status[-1]["active"]["shape"] == "circle", what
    assert proc.poll() is None, proc.log.read_text()
    n = len(desired)
    assert probe.spin_until(lambda: len(desired) > n + 100, 10)
    xyz = np.array([[m.point.x, m.point.y, m.point.z] for m in desired[-100:]])
    assert np.all(np.isfinite(xyz)) and np.ptp(xyz, axis=0).max() > 1e-3  # the circle goes on
    log = proc.log.read_text()
    assert log.count("rejected trajectory command") >= 1  # once a second at most: test_hostile
    assert "Traceback" not in log


def test_the_commander_starts_only_at_a_measured_point_inside_the_workspace(
    probe, spawn
) -> None:
    """Realtime, start_at_measured: a forged first point below the base, or beyond the arm's
    reach, would have become the held desired point; it is refused and counted, and the first
    point inside the workspace is where the commander starts."""
    proc = spawn("-m", EXECUTABLES["trajectory_commander"], "--ros-args",
                 "-p", "diagnostics_period:=0.3")
    node = probe.node
    desired: list[PointStamped] = []
    diags: list[DiagnosticArray] = []
    node.create_subscription(PointStamped, "task_space/desired", desired.append, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    measured = node.create_publisher(PointStamped, "task_space/measured", 10)
    assert probe.spin_until(lambda: node.count_subscribers("task_space/measured") > 0, 20)
    # Each sent until counted: the commander's best-effort reader may match late.
    for n, x in enumerate(([0.3, 0.0, -0.5], [2.0, 0.0, 0.2], [NAN, 0.0, 0.2]), 1):
        def counted(x=x, n=n) -> bool:  # type: ignore[no-untyped-def]
            measured.publish(point_stamped(to_stamp(time.time()), "wam_base", np.array(x)))
            probe.spin_for(0.1)
            return int(diag_counts(diags, "trajectory_commander").get("bad_points", 0)) >= n
        assert probe.spin_until(counted, 20), diag_counts(diags, "trajectory_commander")
    assert not desired
    good = np.array([0.55, 0.05, 0.2])

    def started() -> bool:
        measured.publish(point_stamped(to_stamp(time.time()), "wam_base", good))
        probe.spin_for(0.05)
        return len(desired) > 10
    assert probe.spin_until(started, 20)
    held = np.array([[m.point.x, m.point.y, m.point.z] for m in desired])
    np.testing.assert_allclose(held, np.tile(good, (len(held), 1)), atol=1e-12)
    assert proc.poll() is None, proc.log.read_text()


def test_ik_ignores_bad_states_desired_points_and_models_and_stays_in_the_limits(
    probe, spawn
) -> None:
    gp = SparseOnlineGP(7, 3, max_size=None)
    rng = np.random.default_rng(0)
    for _ in range(200):
        theta = THETA_REST + rng.uniform(-0.15, 0.15, 7)
        gp.update(theta, forward_kinematics(theta))
    node = probe.node
    models = node.create_publisher(Float64MultiArray, "fwgp/model", LATCHED)
    models.publish(model_to_msg(gp))
    proc = spawn("-m", EXECUTABLES["ik_optimizer"], "--ros-args", "-p", "diagnostics_period:=0.1")
    states = node.create_publisher(JointState, "joint_states", 10)
    desired = node.create_publisher(PointStamped, "task_space/desired", 10)
    targets: list[JointState] = []
    diags: list[DiagnosticArray] = []
    node.create_subscription(JointState, "joint_command", targets.append, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert probe.spin_until(lambda: node.count_subscribers("fwgp/model") > 0, 20)
    probe.spin_for(1.0)  # the latched model reaches the late-joining IK
    x_rest = forward_kinematics(THETA_REST)
    t = 1.0

    def bad_models() -> list[Float64MultiArray]:
        nan = model_to_msg(gp)
        nan.data[0] = NAN
        wrong_dim = model_to_msg(SparseOnlineGP(5, 3))
        unlabelled = model_to_msg(gp)
        unlabelled.layout.dim[0].label = ""
        lying = model_to_msg(gp)
        lying.layout.dim.append(MultiArrayDimension(label="extra", size=10**6, stride=10**6))
        return [Float64MultiArray(), nan, wrong_dim, unlabelled, lying]

    for n, msg in enumerate(bad_models(), 1):
        models.publish(msg)  # latched, depth 1: the next only once the IK has counted this one
        wait_for_counts(probe, diags, "ik_optimizer", {"bad_models": n})
    k = 0
    # Each bad input is counted before the next, which would replace it in the IK's depth-1
    # queues when a loaded machine delays its loop.
    n_bad = 0
    for what, msg in bad_states(t):
        states.publish(msg)
        if what != "Inf velocity":  # positions only are read: Inf velocity is fine
            n_bad += 1
            wait_for_counts(probe, diags, "ik_optimizer", {"bad_states": n_bad})
    far = x_rest + np.array([10.0, 0.0, 0.0])  # beyond any reach: refused as bad_desired
    unreachable = np.array([1.1, 0.0, 0.0])  # within the tracked points' reach, past the arm's
    points = [np.full(3, NAN), np.array([INF, 0.0, 0.0]), far]
    for _ in range(300):
        k += 1
        stamp = to_stamp(t + k * PERIOD)
        q = np.array(targets[-1].position) if targets else THETA_REST
        states.publish(joint_state(stamp, JOINT_NAMES, q))
        x = points[k % 3] if k < 30 else unreachable  # then a target out of reach, for a while
        desired.publish(point_stamped(stamp, "wam_base", x))
        if k < 30:
            wait_for_counts(probe, diags, "ik_optimizer", {"bad_desired": k})
        else:
            probe.spin_for(PERIOD)
    # One state and one desired point stamped 1000 s ahead, then the normal streams again: the
    # IK must start over from them (a restarted source), not drop them as old.
    ahead = to_stamp(t + k * PERIOD + 1000.0)
    states.publish(joint_state(ahead, JOINT_NAMES, np.array(targets[-1].position)))
    desired.publish(point_stamped(ahead, "wam_base", x_rest))
    probe.spin_for(SETTLE)
    # The state stream starts over first, and the IK ticks before the desired one does: the
    # target it makes then carries the old desired point's stamp, far ahead of the new states.
    n_targets = len(targets)
    k += 1
    states.publish(joint_state(to_stamp(t + k * PERIOD), JOINT_NAMES,
                               np.array(targets[-1].position)))
    assert probe.spin_until(lambda: len(targets) > n_targets, 10)
    for _ in range(50):
        k += 1
        stamp = to_stamp(t + k * PERIOD)
        states.publish(joint_state(stamp, JOINT_NAMES, np.array(targets[-1].position)))
        desired.publish(point_stamped(stamp, "wam_base", x_rest))
        probe.spin_for(PERIOD)
    assert probe.spin_until(
        lambda: abs(from_stamp(targets[-1].header.stamp) - (t + k * PERIOD)) < 0.1, 10), \
        "the IK stopped serving the normal streams after a stamp far ahead"
    counts = wait_for_counts(probe, diags, "ik_optimizer",
                             {"bad_states": 6, "bad_desired": 29, "bad_models": 5,
                              "stamp_restarts": 2})
    assert proc.poll() is None, proc.log.read_text()
    assert targets
    q = np.array([m.position for m in targets])
    assert np.all(np.isfinite(q))
    assert np.all((q >= JOINT_LOWER) & (q <= JOINT_UPPER))
    assert int(counts["basis_size"]) == gp.size  # the good model stayed in force
    # reject() logs at most once a second from its one call site, whatever the topic: the
    # log names the first ignored input of each second, the counters hold every one.
    log = proc.log.read_text()
    assert "ignored " in log and "Traceback" not in log
    print(f"\nIK: {counts['bad_states']} bad states, {counts['bad_desired']} bad desired, "
          f"{counts['bad_models']} bad models ignored; unreachable target: flange "
          f"{np.round(forward_kinematics(q[-1]), 3).tolist()} m, joints inside the limits")


def test_a_burst_of_junk_models_after_a_good_one_does_not_displace_it(probe, spawn) -> None:
    """Realtime: a good model, then junk models from another publisher before the IK's next
    tick (the IK stopped meanwhile, so all of them are queued when it resumes): each is checked
    on arrival, so the good one comes in force; before, the newest message won unread."""
    def trained(n: int) -> SparseOnlineGP:
        gp = SparseOnlineGP(7, 3, max_size=None)
        rng = np.random.default_rng(n)
        for _ in range(n):
            theta = THETA_REST + rng.uniform(-0.15, 0.15, 7)
            gp.update(theta, forward_kinematics(theta))
        return gp

    first, good = trained(5), trained(40)
    assert first.size != good.size
    node = probe.node
    burst = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
    models = node.create_publisher(Float64MultiArray, "fwgp/model", burst)
    models.publish(model_to_msg(first))
    diags: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    proc = spawn("-m", EXECUTABLES["ik_optimizer"], "--ros-args", "-p", "diagnostics_period:=0.3")
    wait_for_counts(probe, diags, "ik_optimizer", {"basis_size": first.size})
    proc.send_signal(signal.SIGSTOP)
    try:
        models.publish(model_to_msg(good))
        junk = model_to_msg(good)
        junk.data[0] = NAN
        for _ in range(20):
            models.publish(junk)
    finally:
        proc.send_signal(signal.SIGCONT)
    counts = wait_for_counts(probe, diags, "ik_optimizer", {"bad_models": 20})
    n_reports = len(diags)
    probe.spin_until(lambda: len(diags) > n_reports, 10)  # a report after the last junk
    counts = diag_counts(diags, "ik_optimizer")
    assert int(counts["basis_size"]) == good.size, counts
    assert proc.poll() is None, proc.log.read_text()


def learner_under_test(probe, spawn):  # type: ignore[no-untyped-def]
    """A learner process publishing every model, with the probe's publishers of its inputs
    and lists collecting its models and diagnostics."""
    proc = spawn("-m", EXECUTABLES["forward_model_learner"], "--ros-args",
                 "-p", "diagnostics_period:=0.3", "-p", "model_publish_period:=0.0")
    node = probe.node
    states = node.create_publisher(JointState, "joint_states", 50)
    points = node.create_publisher(PointStamped, "task_space/measured", 50)
    models: list[Float64MultiArray] = []
    diags: list[DiagnosticArray] = []
    node.create_subscription(Float64MultiArray, "fwgp/model", models.append, LATCHED)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert probe.spin_until(lambda: node.count_subscribers("joint_states") > 0, 20)
    probe.spin_for(0.5)
    return proc, states, points, models, diags


def test_learner_ignores_bad_samples_pairs_only_equal_stamps_and_publishes_finite_models(
    probe, spawn
) -> None:
    proc, states, points, models, diags = learner_under_test(probe, spawn)
    t = 1.0
    beyond = THETA_REST.copy()
    beyond[3] = JOINT_UPPER[3] + 0.5
    for _what, msg in [*bad_states(t), ("beyond the limits",
                                         joint_state(to_stamp(t), JOINT_NAMES, beyond))]:
        states.publish(msg)  # (the learner reads positions only: Inf velocity is fine)
    for x in (np.full(3, NAN), np.array([0.0, INF, 0.0])):
        points.publish(point_stamped(to_stamp(t), "wam_base", x))
    rng = np.random.default_rng(1)
    sent = 0
    for k in range(1, 101):
        stamp = to_stamp(t + k * PERIOD)
        theta = THETA_REST + rng.uniform(-0.1, 0.1, 7)
        states.publish(joint_state(stamp, JOINT_NAMES[::-1], theta[::-1]))  # reordered names
        points.publish(point_stamped(stamp, "wam_base", forward_kinematics(theta)))
        sent += 1
        if k % 10 == 0:  # a duplicate, an old stamp, a far jump ahead, all in one stream
            states.publish(joint_state(stamp, JOINT_NAMES, theta))
            old = to_stamp(t + (k - 5) * PERIOD)
            points.publish(point_stamped(old, "wam_base", forward_kinematics(theta)))
        probe.spin_for(PERIOD)
    counts = wait_for_counts(probe, diags, "forward_model_learner",
                             {"bad_states": 7, "bad_points": 2, "updates": sent - 5})
    assert proc.poll() is None, proc.log.read_text()
    dropped = {k: int(v) for k, v in counts.items() if k.startswith("pairs_dropped")}
    assert sum(dropped.values()) >= 10
    assert int(counts["updates"]) <= sent
    assert models and all(np.all(np.isfinite(m.data)) for m in models)
    log = proc.log.read_text()
    assert "ignored joint_states" in log and "Traceback" not in log
    print(f"\nlearner: {counts['bad_states']} bad states, {counts['bad_points']} bad points, "
          f"{counts['updates']} updates of {sent} good pairs, dropped {dropped}")


MALFORMED_CDR = b"\x00\x01\x00\x00" + b"\xff" * 40  # a CDR header, then a length past the end
LOOP_INPUTS = {
    "wam_sim": [("effort_controller/commands", Float64MultiArray)],
    "torque_controller": [("joint_states", JointState), ("joint_command", JointState)],
    "ik_optimizer": [("joint_states", JointState), ("task_space/desired", PointStamped),
                     ("fwgp/model", Float64MultiArray)],
    "forward_model_learner": [("joint_states", JointState), ("task_space/measured", PointStamped)],
    "trajectory_commander": [("trajectory/command", String), ("trajectory/path", NavPath)],
}


@pytest.mark.parametrize("executable", list(LOOP_INPUTS))
def test_malformed_cdr_on_every_loop_input_is_counted_and_logged(
    probe, spawn, executable: str
) -> None:
    """Bytes that are no CDR of the topic's type (as any publisher on the domain can send)
    are counted as ``malformed`` and logged, not dropped unseen below rclpy."""
    proc = spawn("-m", EXECUTABLES[executable], "--ros-args", "-p", "diagnostics_period:=0.3")
    node = probe.node
    diags: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    inputs = LOOP_INPUTS[executable]
    publishers = [node.create_publisher(kind, topic, LATCHED) for topic, kind in inputs]
    assert probe.spin_until(
        lambda: all(node.count_subscribers(topic) > 0 for topic, _ in inputs), 20)
    # rclpy publishes bytes as they are. A best-effort reader not yet matched on its side
    # misses a message, so each is sent again until counted (the count is "at least").
    for n, publisher in enumerate(publishers, 1):
        def counted(publisher=publisher, n=n) -> bool:  # type: ignore[no-untyped-def]
            publisher.publish(MALFORMED_CDR)
            probe.spin_for(0.1)
            return int(diag_counts(diags, executable).get("malformed", 0)) >= n
        assert probe.spin_until(counted, 20), diag_counts(diags, executable)
    assert proc.poll() is None, proc.log.read_text()
    log = proc.log.read_text()
    assert "bytes that are no" in log and "Traceback" not in log, log
