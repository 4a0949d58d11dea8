"""``wam_sim`` as a separate process in lockstep mode, driven by a small test controller."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST
from fwgp_ros.ros.messages import from_stamp
from sim_bridge.mjcf import TORQUE_LIMITS
from sim_bridge.wam import WamSim

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def diag_values(msgs: list[DiagnosticArray]) -> dict[str, str]:
    return {kv.key: kv.value for kv in msgs[-1].status[0].values}


def test_lockstep_sim_streams_rejects_bad_commands_and_stops_on_sigterm(probe, spawn) -> None:
    proc = spawn("-m", "sim_bridge.sim_node", "--ros-args", "-p", "mode:=lockstep",
                 "-p", "model:=ball", "-p", "diagnostics_period:=0.2")
    states: list[JointState] = []
    measured: list[PointStamped] = []
    ee: list[PointStamped] = []
    ball: list[PointStamped] = []
    clocks: list[Clock] = []
    diags: list[DiagnosticArray] = []
    node = probe.node
    pub = node.create_publisher(Float64MultiArray, "effort_controller/commands", 10)
    model = WamSim("ball")

    def on_state(msg: JointState) -> None:
        states.append(msg)
        model.data.qpos[:7] = msg.position
        pub.publish(Float64MultiArray(data=model.gravity_torque().tolist()))

    node.create_subscription(JointState, "joint_states", on_state, RELIABLE)
    node.create_subscription(PointStamped, "task_space/measured", measured.append, RELIABLE)
    node.create_subscription(PointStamped, "task_space/end_effector", ee.append, RELIABLE)
    node.create_subscription(PointStamped, "task_space/ball", ball.append, RELIABLE)
    node.create_subscription(Clock, "/clock", clocks.append, RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)

    assert probe.spin_until(lambda: len(states) >= 300, timeout=20), proc.poll()
    # The arm held under gravity compensation stays at rest.
    np.testing.assert_allclose(states[-1].position, THETA_REST, atol=1e-3)
    # Bad commands: wrong length, NaN, Inf, and one far above the torque limits.
    for data in ([1.0, 2.0, 3.0], [float("nan")] * 7, [float("inf")] + [0.0] * 6, [1e4] * 7):
        pub.publish(Float64MultiArray(data=data))
    n_before = len(states)
    assert probe.spin_until(lambda: len(states) >= n_before + 300, timeout=20)
    assert proc.poll() is None, "wam_sim died on a bad command"
    n_diag = len(diags)
    assert probe.spin_until(lambda: len(diags) >= n_diag + 2, timeout=5)

    stamps = np.array([from_stamp(m.header.stamp) for m in states])
    repeated = int(np.sum(stamps == 0.0)) - 1  # the initial state, again until a command comes
    assert repeated >= 0 and np.all(stamps[: repeated + 1] == 0.0)
    steps = np.diff(stamps[repeated:])
    np.testing.assert_allclose(steps, 0.002, atol=1e-6)  # one state per 2 ms of sim time
    for msg in states:
        assert list(msg.name) == list(JOINT_NAMES)
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 7
        assert np.all(np.abs(msg.effort) <= np.array(TORQUE_LIMITS) + 1e-9)
    for stream in (measured, ee, ball):
        assert {m.header.frame_id for m in stream} == {"wam_base"}
    clock_times = np.array([from_stamp(c.clock) for c in clocks])
    # /clock: state stamps (a clock the probe took before the state of its tick: left out)
    assert set(np.round(clock_times[clock_times <= stamps[-1]], 6)) <= set(np.round(stamps, 6))
    np.testing.assert_allclose(np.diff(clock_times), 0.01, atol=1e-6)  # every clock_period
    # Without noise the measured point is the flange, stamped like the state it belongs to.
    # Each subscription matches when discovery gets to it: compare the stamps both received.
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m.point for m in ee}
    both = [m for m in measured if (m.header.stamp.sec, m.header.stamp.nanosec) in by_stamp]
    assert len(both) >= 300, (len(both), len(measured), len(ee))
    for m in both:
        p = by_stamp[(m.header.stamp.sec, m.header.stamp.nanosec)]
        assert (m.point.x, m.point.y, m.point.z) == (p.x, p.y, p.z)
    values = diag_values(diags)
    assert values["mode"] == "lockstep"
    assert int(values["commands_rejected"]) == 3
    assert int(values["commands_clamped"]) == 1

    started = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=2) == 0
    assert time.monotonic() - started < 2


def test_sim_holds_without_commands_and_resets(probe, spawn) -> None:
    proc = spawn("-m", "sim_bridge.sim_node", "--ros-args", "-p", "diagnostics_period:=0.2",
                 "-p", "command_timeout:=0.05")
    states: list[JointState] = []
    diags: list[DiagnosticArray] = []
    probe.node.create_subscription(JointState, "joint_states", states.append, RELIABLE)
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    assert probe.spin_until(lambda: len(diags) >= 3, timeout=20), proc.poll()
    values = diag_values(diags)
    assert values["mode"] == "realtime"
    assert int(values["hold_periods"]) > 0
    assert "holding" in diags[-1].status[0].message
    np.testing.assert_allclose(states[-1].position, THETA_REST, atol=1e-3)

    # Push the arm away with a constant torque, then reset it.
    pub = probe.node.create_publisher(Float64MultiArray, "effort_controller/commands", 10)
    for _ in range(100):
        pub.publish(Float64MultiArray(data=[20.0, 0, 0, 0, 0, 0, 0]))
        probe.spin_for(0.01)
    assert abs(states[-1].position[0]) > 0.01
    client = probe.node.create_client(Trigger, "wam_sim/reset")
    assert client.wait_for_service(timeout_sec=5)
    future = client.call_async(Trigger.Request())
    assert probe.spin_until(future.done, timeout=5)
    assert future.result().success
    n = len(states)
    assert probe.spin_until(lambda: len(states) > n + 10, timeout=5)
    np.testing.assert_allclose(states[-1].position, THETA_REST, atol=1e-3)
    stamps = [from_stamp(m.header.stamp) for m in states]
    assert np.all(np.diff(stamps) > 0), "stamps ran backwards on reset"


def test_viewer_without_a_display_says_so_in_one_line_and_the_sim_runs_on(
    probe, spawn, ros_env
) -> None:
    """MuJoCo aborts the process when GLFW cannot start: the simulator must probe first."""
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        ros_env.pop(name, None)  # the dict spawn starts processes with
    proc = spawn("-m", "sim_bridge.sim_node", "--ros-args", "-p", "viewer:=true")
    states: list[JointState] = []
    probe.node.create_subscription(JointState, "joint_states", states.append, RELIABLE)
    assert probe.spin_until(lambda: len(states) >= 200, timeout=20), proc.poll()
    assert proc.poll() is None
    lines = [line for line in proc.log.read_text().splitlines() if "viewer" in line]
    assert len(lines) == 1 and "no display" in lines[0] and "running without it" in lines[0]


def test_viewer_on_a_display_draws_the_arm_and_the_loop_keeps_its_rate(
    probe, spawn, ros_env, tmp_path
) -> None:
    """On a virtual display (Xvfb, Mesa's GL): the window opens and shows the arm, and the
    loop's 500 Hz is judged by the simulator's own stamps, not by wall time."""
    import shutil
    import subprocess

    from PIL import ImageGrab

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb not installed (./fwgp installs it with the EGL packages)")
    display = f":{200 + int(ros_env['ROS_DOMAIN_ID'])}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        ros_env["DISPLAY"] = display
        proc = spawn("-m", "sim_bridge.sim_node", "--ros-args", "-p", "viewer:=true")
        states: list[JointState] = []
        probe.node.create_subscription(JointState, "joint_states", states.append, RELIABLE)
        assert probe.spin_until(lambda: len(states) >= 1500, timeout=40), proc.poll()
        assert proc.poll() is None
        assert "running without it" not in proc.log.read_text()
        stamps = np.array([from_stamp(m.header.stamp) for m in states[-1000:]])
        assert np.median(np.diff(stamps)) == pytest.approx(0.002, rel=0.05)  # 500 Hz
        shot = np.asarray(ImageGrab.grab(xdisplay=display), dtype=float)
        assert shot.std() > 20.0  # a window with the arm and the viewer's panels, not black
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)


def test_a_republished_state_keeps_its_measurement_noise() -> None:
    """Lockstep republishes the first state until the loop closes, as often as its processes
    take to start: a draw per publication made a noisy run depend on that; one per state
    makes it repeatable. The simulator node and the headless runner draw from this one core."""
    from sim_bridge.measurement_noise import MeasurementNoise

    noise = MeasurementNoise(seed=0)
    first = noise.of_state(0.0, 0.001).copy()
    np.testing.assert_array_equal(noise.of_state(0.0, 0.001), first)
    assert 0.0 < np.abs(first).max() < 0.01
    assert not np.array_equal(noise.of_state(0.002, 0.001), first)
    np.testing.assert_array_equal(MeasurementNoise(seed=0).of_state(7.0, 0.001), first)


def test_the_measurement_noise_in_blocks_is_one_normal_draw_a_state() -> None:
    """Drawn in blocks for speed, the noise is the sequence one ``rng.normal`` a state gave, to
    the bit, also across a live change of its std."""
    from sim_bridge.measurement_noise import MeasurementNoise

    noise, rng = MeasurementNoise(5), np.random.default_rng(5)
    for k in range(1201):  # past two blocks
        std = 0.001 if k < 700 else 0.003
        np.testing.assert_array_equal(noise.of_state(k * 0.002, std), rng.normal(0.0, std, 3))
