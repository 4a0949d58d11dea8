"""Hostile input (issue 14), each attack a test: forged stamps, poisoned models and points,
code run from a type name or from the working directory."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from test_fuzz import RELIABLE, diag_counts, learner_under_test, wait_for_counts

from fwgp_ros.bag.errors import UnknownTypeError
from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.executables import EXECUTABLES
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST, forward_kinematics
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.ros.array_blocks import LayoutError, pack
from fwgp_ros.ros.message_types import message_class
from fwgp_ros.ros.messages import from_stamp, joint_state, point_stamped, to_stamp
from fwgp_ros.ros.model_msg import model_to_msg, msg_to_model

AHEAD = 100.0  # s: how far ahead the forged stamps are
FLOOD = 1500  # commands sent as fast as the probe can
LEARNED = 200  # good pairs near the rest posture, after which the model is sure there


def plant(root: Path, package: str, module: str, body: str) -> Path:
    """An attacker's ``package/module.py`` under ``root`` that touches a marker file when it
    runs; the marker's path."""
    marker = root / "ran"
    (root / package).mkdir()
    (root / package / "__init__.py").write_text("")
    (root / package / f"{module}.py").write_text(f"open({str(marker)!r}, 'w').close()\n{body}")
    return marker


def small_model() -> SparseOnlineGP:
    gp = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7), noise_var=1e-4, eps_tol=1e-2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = THETA_REST + rng.uniform(-0.5, 0.5, 7)
        gp.update(theta, forward_kinematics(theta))
    return gp


def test_a_type_of_another_package_is_refused_and_its_module_never_imported(
    tmp_path, monkeypatch
) -> None:
    marker = plant(tmp_path, "evil_msgs", "msg", "class Pwn:\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UnknownTypeError, match="not one of"):
        message_class("evil_msgs/msg/Pwn")
    assert not marker.exists()
    with pytest.raises(UnknownTypeError):
        message_class("std_msgs/msg/__class__")
    assert message_class("std_msgs/msg/String") is String


def test_a_node_started_by_the_bringup_ignores_modules_in_its_working_directory(
    ros_env, tmp_path
) -> None:
    """``python -m`` would run ./sim_bridge/sim_node.py instead of the installed simulator."""
    marker = plant(tmp_path, "sim_bridge", "sim_node", "print('shadow', flush=True)\n")
    log = tmp_path / "pipeline.log"
    with log.open("w") as out, Pipeline(load_pipeline("sim_only"), env=ros_env, out=out,
                                        cwd=tmp_path) as pipeline:
        end = time.monotonic() + 60.0
        while time.monotonic() < end and not log.read_text() and pipeline.dead() is None:
            time.sleep(0.1)
    assert log.read_text(), "the simulator printed nothing in 60 s"
    assert not marker.exists(), log.read_text()


def test_an_oversized_or_overflowing_model_is_refused_before_use() -> None:
    gp = small_model()
    msg = model_to_msg(gp)
    assert msg_to_model(msg, 7, 3, max_size=gp.size, max_abs_mean=10.0)[0].size == gp.size
    with pytest.raises(LayoutError, match="exceeds the receiver's limit"):
        msg_to_model(msg, 7, 3, max_size=gp.size - 1)
    state = gp.state()
    state["M"] = state["M"] * 1e200  # finite, but every prediction overflows the inversion
    with pytest.raises(LayoutError, match="mean exceeds"):
        msg_to_model(pack(state), 7, 3, max_abs_mean=10.0)


def test_a_flood_of_models_costs_the_realtime_ik_one_preparation_a_period(
        ros_domain_id: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Before, every fwgp/model message was decoded and factorised on arrival (O(m³)): a flood
    of them took the IK's period. Now each is only screened on arrival (O(m²)), and only the
    newest of a period is built, checked and factorised, after the tick's target is out."""
    import rclpy

    from fwgp_ros.nodes import ik_node

    prepared: list[int] = []
    built, real_build, real = [], ik_node.model_of, ik_node.prepared
    monkeypatch.setattr(ik_node, "model_of",
                        lambda *args: built.append(1) or real_build(*args))
    monkeypatch.setattr(ik_node, "prepared",
                        lambda model, beta: prepared.append(model.size) or real(model, beta))
    gp = small_model()
    smaller = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7))
    smaller.update(THETA_REST, forward_kinematics(THETA_REST))
    rclpy.init(domain_id=ros_domain_id)
    try:
        node = ik_node.IkOptimizerNode()

        def state_and_desired(t: float) -> None:
            node.on_state(joint_state(to_stamp(t), JOINT_NAMES, THETA_REST, np.zeros(7)))
            node.on_desired(point_stamped(to_stamp(t + 0.002), "wam_base",
                                          forward_kinematics(THETA_REST + 0.01)))
        try:
            now = node.now()
            state_and_desired(now)
            for _ in range(50):
                node.on_model(model_to_msg(gp, 0.0))
            node.on_model(model_to_msg(smaller, 0.0))  # the newest is the one used
            assert prepared == [] and built == []  # nothing of O(m³) on arrival
            node.tick()  # nor before the tick's target: it holds, no model in force yet
            assert prepared == [] and node.counts["hold_ticks"] == 1
            node.after_tick()
            assert prepared == [smaller.size] and node.solver.basis_size == smaller.size
            assert len(built) == 1
            assert node.counts["models_superseded"] == 50
            state_and_desired(now + 0.002)
            node.tick()  # in force from the next tick
            assert node.counts["solves"] == 1
            node.after_tick()
            assert prepared == [smaller.size]  # nothing new: nothing prepared
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


def test_a_model_not_finite_at_the_joints_makes_the_ik_hold_until_the_next_model(
        ros_domain_id: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Before, such a model raised out of the IK's tick (a traceback, the pipeline stopped).
    Models are bounded on arrival; should one still be non-finite where the arm is, the IK
    counts it, holds the target and waits for the next model."""
    import rclpy

    from fwgp_ros.nodes import ik_node

    rclpy.init(domain_id=ros_domain_id)
    try:
        node = ik_node.IkOptimizerNode()
        try:
            node.on_model(model_to_msg(small_model(), 0.0))
            node.after_tick()
            assert node.can_act()
            q = THETA_REST + 0.01
            held = node.hold(q).copy()

            def not_finite(*_: object) -> None:
                raise ValueError("forward model is not finite at theta_current")
            monkeypatch.setattr(node.solver.ik, "step", not_finite)
            target = node.solve(forward_kinematics(q), 1.0, q)
            np.testing.assert_array_equal(target, held)
            assert not node.can_act() and node.counts["bad_models"] == 1
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


STOP_AIM = 0.01  # rad past a stop (the aim)
# x the joint speed limits the arm may reach: the controller holds the arm alone at them, up to
# what its one-period prediction misses of the physics' sub-steps (measured 1.0024 x) and, in
# the realistic world, of the arm with its model's 10 % mass errors (1.036 x, J7); the ball's
# string pulls the wrist (J6, J7) on where the wrist's torque runs out (1.49 x; 1.01 x with the
# realistic world's drive friction)
SPEED_BOUND = {("figure_eight", "ideal"): 1.005, ("figure_eight", "realistic"): 1.04,
               ("ball_slow", "ideal"): 1.5, ("ball_slow", "realistic"): 1.05}


@pytest.mark.parametrize("world_name", ["ideal", "realistic"])
@pytest.mark.parametrize("experiment", ["figure_eight", "ball_slow"])
@pytest.mark.parametrize("per_period, stamp_step", [(20, 1e-4), (1, 0.9)],
                         ids=["flood_at_10_khz", "stamps_0.9_s_apart"])
def test_joint_commands_beyond_the_stops_keep_the_arm_within_its_stops_and_speed_limits(
        experiment: str, per_period: int, stamp_step: float, world_name: str) -> None:
    """Before, joint_command at 1 kHz beyond the limits took J5 0.27 rad past its stop at 9.5x
    its speed limit, and stamps 0.9 s apart got 17.8x past the step limit. The controller's
    own core (JointTracker: speed guard, reference, computed torque) against the simulator:
    targets 1 rad beyond every stop, sides flipped every 0.1 s, with velocities of 10 rad/s.
    What the controller commands stays within the speed limits, and so does the arm, which the
    control law keeps within them; with the ball, within SPEED_BOUND (docs/security.md)."""
    from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
    from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, MAX_JOINT_SPEED
    from fwgp_ros.share import experiments_dir
    from fwgp_ros.timing import as_stamped

    exp = load_experiment(experiments_dir() / f"{experiment}.yaml")
    world = next(w for w in exp.worlds if w.name == world_name)
    e = exp.in_world(world)
    loop = build_loop(e, build_method(e, "analytic"), world)
    rng = np.random.default_rng(0)
    stamp = past_stop = commanded = speed = 0.0
    for k in range(2500):  # 5 s
        t = as_stamped(loop.sim.time)
        q, qd = loop.sim.positions, loop.sim.velocities
        if k % 50 == 0:
            upward = rng.integers(0, 2, 7).astype(bool)
        target = np.where(upward, JOINT_UPPER + 1.0, JOINT_LOWER - 1.0)
        for _ in range(per_period):
            stamp += stamp_step
            loop.tracker.add_target(t, q, stamp, target, np.where(upward, 10.0, -10.0))
        q_des, qd_des, qdd_des = loop.tracker.desired(t, q, hold=False)
        commanded = max(commanded, float((np.abs(qd_des) / MAX_JOINT_SPEED).max()))
        loop.sim.step(loop.tracker.law.torque(q, qd, q_des, qd_des, qdd_des, t)[0])
        q = loop.sim.positions
        past_stop = max(past_stop, float(np.maximum(q - JOINT_UPPER, JOINT_LOWER - q).max()))
        speed = max(speed, float((np.abs(loop.sim.velocities) / MAX_JOINT_SPEED).max()))
    assert past_stop <= STOP_AIM, past_stop
    assert commanded <= 1.0 + 1e-9, commanded
    assert speed <= SPEED_BOUND[experiment, world_name], speed
    assert speed > 0.3  # the attack did move the arm


def test_a_forged_future_pair_and_a_far_point_neither_freeze_nor_poison_the_learner(
    probe, spawn
) -> None:
    """Before: one pair stamped 100 s ahead was learned, and no model was published again; a
    plausible point 0.5 m off where the model is sure was learned too."""
    proc, states, points, models, diags = learner_under_test(probe, spawn)

    def pair(t: float, x: np.ndarray) -> None:
        states.publish(joint_state(to_stamp(t), JOINT_NAMES, THETA_REST))
        points.publish(point_stamped(to_stamp(t), "wam_base", x))

    x_rest = forward_kinematics(THETA_REST)
    pair(time.time() + AHEAD, np.full(3, 1e200))  # both attacks at once
    pair(time.time() + AHEAD + 0.002, x_rest)  # forged stamp, plausible point
    pair(time.time(), np.array([5.0, 0.0, 0.0]))  # a point out of the arm's reach
    probe.spin_for(0.1)
    n_models = len(models)
    rng = np.random.default_rng(2)
    for _ in range(LEARNED):
        theta = THETA_REST + rng.uniform(-0.1, 0.1, 7)
        t = time.time()
        states.publish(joint_state(to_stamp(t), JOINT_NAMES, theta))
        points.publish(point_stamped(to_stamp(t), "wam_base", forward_kinematics(theta)))
        probe.spin_for(0.004)
    for _ in range(5):  # plausible, but 0.5 m from where the model is now sure the point is
        pair(time.time(), x_rest + np.array([-0.5, 0.0, 0.0]))
        probe.spin_for(0.004)
    counts = wait_for_counts(probe, diags, "forward_model_learner",
                             {"future_stamps": 3, "bad_points": 2, "updates": LEARNED,
                              "outliers_refused": 5})
    assert int(counts["updates"]) == LEARNED, counts  # nothing forged was learned
    assert len(models) >= n_models + 10, "the learner stopped publishing models"
    assert proc.poll() is None and "Traceback" not in proc.log.read_text()
    status = [s for m in diags for s in m.status if "forward_model_learner" in s.name]
    assert any(s.level == DiagnosticStatus.ERROR and "future_stamps" in s.message
               for s in status), diag_counts(diags, "forward_model_learner")
    assert "ahead of this node's clock" in proc.log.read_text()


def test_a_flood_of_bad_commands_costs_one_log_line_a_second_and_no_desired_point(
    probe, spawn
) -> None:
    """Before: 1500 invalid commands gave 943 error lines, and a flood of blended holds cut
    the desired stream to 136 Hz."""
    proc = spawn("-m", EXECUTABLES["trajectory_commander"], "--ros-args",
                 "-p", "start_at_measured:=false", "-p", 'initial_command:="{shape: circle}"',
                 "-p", "diagnostics_period:=0.5")
    node = probe.node
    stamps: list[float] = []
    # A deep reader: the probe takes its queue only between bursts of commands.
    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(PointStamped, "task_space/desired",
                             lambda m: stamps.append(from_stamp(m.header.stamp)), deep)
    pub = node.create_publisher(String, "trajectory/command", RELIABLE)
    assert probe.spin_until(lambda: node.count_subscribers("trajectory/command") > 0, 20)
    assert probe.spin_until(lambda: len(stamps) > 50, 20)
    started = time.monotonic()
    n_before = len(stamps)
    for k in range(FLOOD):
        text = "{shape: spiral}" if k % 2 else "{shape: hold, blend: 120.0}"
        pub.publish(String(data=text))
        if k % 20 == 0:
            probe.spin_for(0.002)
    probe.spin_for(1.0)
    elapsed = time.monotonic() - started
    assert proc.poll() is None and "Traceback" not in proc.log.read_text()
    lines = proc.log.read_text().count("rejected trajectory command")
    assert 1 <= lines <= elapsed + 2, (lines, elapsed)
    during = np.array(stamps[n_before:])
    # The desired stream went on at its rate (before: 136 Hz, a 3.1 s gap), judged by its own
    # stamps with room for a host's stalls (up to a few 0.1 s on a loaded 2-core VM).
    rate = (during.size - 1) / (during[-1] - during[0])
    assert during.size > 100 and rate > 400.0 and np.diff(during).max() < 1.0, \
        (rate, np.diff(during).max())
