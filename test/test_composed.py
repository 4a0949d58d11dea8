"""The composed loop (``fwgp_loop``: simulator, commander, IK and controller in one process).
In lockstep: every topic still published with its type and publisher, tracking, external
inputs (the learner's models, a user's command), and two runs with the same seed that publish
the same bytes. In realtime: every node's diagnostics, a namespace, a clean SIGTERM."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.metrics import tracking_errors, window_rmse
from fwgp_ros.ros.messages import from_stamp
from fwgp_ros.share import config_dir

ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RUN_S = 3.0  # s of sim per run
RMSE_BOUND = 0.01  # m over 1–3 s with the trained model (measured 2.7 mm)
# Topic → (type, publishing node): what the separate processes publish (docs/architecture.md).
TOPICS = {
    "/joint_states": ("sensor_msgs/msg/JointState", "wam_sim"),
    "/task_space/measured": ("geometry_msgs/msg/PointStamped", "wam_sim"),
    "/task_space/end_effector": ("geometry_msgs/msg/PointStamped", "wam_sim"),
    "/clock": ("rosgraph_msgs/msg/Clock", "wam_sim"),
    "/task_space/desired": ("geometry_msgs/msg/PointStamped", "trajectory_commander"),
    "/trajectory/status": ("std_msgs/msg/String", "trajectory_commander"),
    "/joint_command": ("sensor_msgs/msg/JointState", "ik_optimizer"),
    "/effort_controller/commands": ("std_msgs/msg/Float64MultiArray", "torque_controller"),
    "/fwgp/model": ("std_msgs/msg/Float64MultiArray", "forward_model_learner"),
}
# Topic → its subscribers in this test: a node of the loop takes what its peers publish from
# them (no DDS subscription, nothing twice), and DDS only for what comes from outside.
SUBSCRIBERS = {
    "/joint_states": {"forward_model_learner", "test_probe"},
    "/task_space/measured": {"forward_model_learner"},
    "/task_space/desired": {"test_probe"},
    "/joint_command": {"test_probe"},
    "/effort_controller/commands": {"test_probe"},
    "/fwgp/model": {"ik_optimizer"},
    "/trajectory/command": {"trajectory_commander"},
    "/trajectory/path": {"trajectory_commander"},
}
# A wait that expires on a loaded machine would change the run: none may here.
PATIENT = {n: ["lockstep_timeout:=5.0"] for n in ("wam_sim", "ik_optimizer", "torque_controller")}


class Payloads:
    """The serialized messages of the loop's topics, as the probe took them off DDS."""

    def __init__(self, probe) -> None:  # type: ignore[no-untyped-def]
        self.states: dict[float, bytes] = {}
        self.targets: dict[float, bytes] = {}
        self.desired: dict[float, bytes] = {}
        self.torques: list[bytes] = []
        self.repeats_differ: list[float] = []  # stamps sent twice with different bytes
        self.status: list[dict] = []  # type: ignore[type-arg]
        node = probe.node
        self.subs = [node.create_subscription(kind, topic, self._keep(kind, into), ALL, raw=True)
                     for topic, kind, into in (("joint_states", JointState, self.states),
                                               ("joint_command", JointState, self.targets),
                                               ("task_space/desired", PointStamped, self.desired))]
        self.subs.append(node.create_subscription(Float64MultiArray, "effort_controller/commands",
                                                  self.torques.append, ALL, raw=True))
        node.create_subscription(String, "trajectory/status",
                                 lambda m: self.status.append(json.loads(m.data)), LATCHED)

    def _keep(self, kind: type, into: dict[float, bytes]):  # type: ignore[no-untyped-def]
        def keep(raw: bytes) -> None:
            stamp = from_stamp(deserialize_message(raw, kind).header.stamp)
            if into.setdefault(stamp, raw) != raw:
                self.repeats_differ.append(stamp)
        return keep

    def matched(self) -> bool:
        """Every payload topic's publisher is matched: nothing it sends from now on is lost."""
        return all(sub.get_publisher_count() > 0 for sub in self.subs)

    def sim_time(self) -> float:
        return max(self.states, default=-1.0)

    def steps(self) -> int:
        """States up to RUN_S after the first: each was made by one torque."""
        return sum(0.0 < s <= RUN_S for s in self.states)

    def complete(self) -> bool:
        """Every state, target and torque up to RUN_S (the topics arrive independently)."""
        return (self.sim_time() >= RUN_S and max(self.targets, default=0.0) >= RUN_S
                and len(self.torques) >= self.steps())

    def points(self, payloads: dict[float, bytes]) -> np.ndarray:
        msgs = [deserialize_message(payloads[s], PointStamped) for s in sorted(payloads)]
        return np.array([[from_stamp(m.header.stamp), m.point.x, m.point.y, m.point.z]
                         for m in msgs])


def run_composed(probe, ros_env, tmp_path: Path, trained_model: Path,  # type: ignore[no-untyped-def]
                 then_command: bool = False) -> Payloads:
    """RUN_S s of the composed figure eight in lockstep, the learner from ``trained_model``.
    The learner starts once the probe has the first state: until its first model no sim time
    passes (the simulator republishes its first state), so the probe sees every state."""
    seen = Payloads(probe)
    ee: dict[float, bytes] = {}
    probe.node.create_subscription(PointStamped, "task_space/end_effector",
                                   lambda raw: ee.setdefault(from_stamp(deserialize_message(
                                       raw, PointStamped).header.stamp), raw), ALL, raw=True)
    overrides = {**PATIENT, "forward_model_learner": [f"initial_model:={trained_model}"]}
    specs = load_pipeline("figure_eight", lockstep=True, overrides=overrides, composed=True)
    loop = [s for s in specs if s.executable == "fwgp_loop"]
    learner = [s for s in specs if s.executable == "forward_model_learner"]
    assert [s.executable for s in specs] == ["fwgp_loop", "forward_model_learner",
                                             "mcap_recorder"]
    with (open(tmp_path / "loop.log", "w") as log,
          Pipeline(loop, env=ros_env, out=log) as running):
        assert probe.spin_until(lambda: (0.0 in seen.states and seen.matched())
                                or bool(running.exited()), 120), (
            f"no first state, exited {running.exited()}")
        with Pipeline(learner, env=ros_env, out=log) as learning:
            probe.spin_until(lambda: bool(running.exited() or learning.exited())
                             or seen.complete(), 300)
            assert not (running.exited() or learning.exited()), (
                f"exited: {running.exited()} {learning.exited()}")
            assert seen.complete(), f"lockstep reached {seen.sim_time():.3f} s"
            topics = dict(probe.node.get_topic_names_and_types())
            for topic, (kind, node) in TOPICS.items():
                assert topics.get(topic) == [kind], f"{topic}: {topics.get(topic)}"
                publishers = probe.node.get_publishers_info_by_topic(topic)
                assert [p.node_name for p in publishers] == [node], topic
            for topic, nodes in SUBSCRIBERS.items():
                subscribers = probe.node.get_subscriptions_info_by_topic(topic)
                assert {s.node_name for s in subscribers} == nodes, topic
            if then_command:  # a user's command reaches the commander inside the loop
                command = probe.node.create_publisher(String, "trajectory/command", 10)
                probe.spin_until(lambda: command.get_subscription_count() > 0, 10)
                before = len(seen.status)
                command.publish(String(data="{shape: star}"))
                assert probe.spin_until(lambda: len(seen.status) > before, 30), seen.status
                assert seen.status[-1]["state"] == "accepted", seen.status[-1]
                assert seen.status[-1]["active"]["shape"] == "star"
    assert "Traceback" not in (tmp_path / "loop.log").read_text()
    d, a = seen.points(seen.desired), seen.points(ee)
    t, err = tracking_errors(d[:, 0], d[:, 1:], a[:, 0], a[:, 1:])
    tracked = window_rmse(t, err, 1.0, RUN_S)
    print(f"RMSE 1–{RUN_S:g} s: {1e3 * tracked:.2f} mm")
    assert tracked < RMSE_BOUND
    return seen


def test_the_composed_lockstep_loop_publishes_every_topic_tracks_and_repeats_byte_for_byte(
    probe, ros_env, tmp_path: Path, trained_model: Path
) -> None:
    runs = []
    for k in range(2):
        (tmp_path / str(k)).mkdir()
        runs.append(run_composed(probe, ros_env, tmp_path / str(k), trained_model,
                                 then_command=k == 1))
        for sub in list(probe.node.subscriptions):  # the next run subscribes afresh
            probe.node.destroy_subscription(sub)
    first, second = runs
    assert not first.repeats_differ and not second.repeats_differ
    stamps = [s for s in sorted(first.states) if s <= RUN_S]
    assert len(stamps) > RUN_S * 500  # every state, from the first
    for name in ("states", "targets", "desired"):
        a, b = getattr(first, name), getattr(second, name)
        common = [s for s in sorted(a) if s <= RUN_S]
        assert common and all(a[s] == b.get(s) for s in common), f"{name} differ"
    # one torque per state after the first: the k-th torque made the (k+1)-th state
    assert first.steps() == second.steps() == len(stamps) - 1
    assert first.torques[:first.steps()] == second.torques[:first.steps()]


def call(probe, kind: type, name: str, request: object):  # type: ignore[no-untyped-def]
    client = probe.node.create_client(kind, name)
    assert client.wait_for_service(timeout_sec=10), name
    future = client.call_async(request)
    assert probe.spin_until(future.done, timeout=10), name
    return future.result()


def test_a_bad_parameter_of_a_composed_node_is_named(spawn) -> None:  # type: ignore[no-untyped-def]
    proc = spawn("-m", "fwgp_ros.ros.composed", "--param", "torque_controller:rate_hz=0.0")
    assert proc.wait(timeout=60) == 2
    log = proc.log.read_text()  # type: ignore[attr-defined]
    assert "torque_controller: parameter 'rate_hz'" in log, log
    assert "Traceback" not in log


def test_the_realtime_composed_loop_reports_every_node_in_a_namespace_and_stops_on_sigterm(
    probe, spawn
) -> None:  # type: ignore[no-untyped-def]
    """Behaviour only (CI machines are slow and noisy): each node of the process publishes its
    own loop figures, the topics are in the namespace, and SIGTERM ends the process cleanly."""
    seen: dict[str, list[dict[str, str]]] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            seen.setdefault(status.name.split(":")[0], []).append(
                {kv.key: kv.value for kv in status.values})

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    proc = spawn("-m", "fwgp_ros.ros.composed", "--nodes",
                 "wam_sim,analytic_ik,torque_controller,trajectory_commander", "--ros-args",
                 "-r", "__ns:=/robot2", "--params-file", str(config_dir() / "figure_eight.yaml"))
    names = [f"/robot2/{n}" for n in ("wam_sim", "analytic_ik", "torque_controller",
                                      "trajectory_commander")]
    probe.spin_until(lambda: proc.poll() is not None or all(
        len(seen.get(n, [])) >= 3 for n in names), 90)
    assert proc.poll() is None, proc.log.read_text()  # type: ignore[attr-defined]
    for name in names:
        assert len(seen.get(name, [])) >= 3, f"{name}: {len(seen.get(name, []))} reports"
        last = seen[name][-1]
        assert last["mode"] == "realtime" and float(last["ticks"]) > 0
    for name in ("wam_sim", "analytic_ik", "torque_controller"):
        assert "input_age_p50_ms" in seen[f"/robot2/{name}"][-1], name
    assert np.isfinite(float(seen["/robot2/torque_controller"][-1]["state_to_torque_p50_ms"]))
    topics = dict(probe.node.get_topic_names_and_types())
    assert {"/robot2/joint_states", "/robot2/joint_command", "/robot2/task_space/desired",
            "/robot2/effort_controller/commands"} <= set(topics)
    # every node's services and parameters are served: a reset, a live gain, a refused value
    assert call(probe, Trigger, "/robot2/wam_sim/reset", Trigger.Request()).success
    kp = Parameter("kp", value=[500.0] * 7).to_parameter_msg()
    bad = Parameter("kp", value=[-1.0] * 7).to_parameter_msg()
    results = call(probe, SetParameters, "/robot2/torque_controller/set_parameters",
                   SetParameters.Request(parameters=[kp, bad])).results
    assert [r.successful for r in results] == [True, False], results
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0
    assert "Traceback" not in proc.log.read_text()  # type: ignore[attr-defined]


def test_the_realtime_composed_loop_takes_a_model_and_a_command_from_outside(
    probe, spawn, trained_model: Path
) -> None:  # type: ignore[no-untyped-def]
    """The inputs that can wait (``off_path``) are taken at the end of a pass and the model is
    prepared after the torque (``after_tick``): both must still happen. A model published from
    outside comes in force in the IK, and a user's command reaches the commander."""
    from fwgp_ros.models.model_io import load_model
    from fwgp_ros.ros import qos
    from fwgp_ros.ros.model_msg import model_to_msg

    gp = load_model(trained_model)
    basis: list[float] = []
    status: list[dict] = []  # type: ignore[type-arg]

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.split(":")[0] == "/robot3/ik_optimizer":
                basis.extend(float(kv.value) for kv in st.values if kv.key == "basis_size")

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    probe.node.create_subscription(String, "/robot3/trajectory/status",
                                   lambda m: status.append(json.loads(m.data)), LATCHED)
    model = probe.node.create_publisher(Float64MultiArray, "/robot3/fwgp/model", qos.MODEL_SUB)
    command = probe.node.create_publisher(String, "/robot3/trajectory/command", 10)
    proc = spawn("-m", "fwgp_ros.ros.composed", "--ros-args", "-r", "__ns:=/robot3",
                 "--params-file", str(config_dir() / "figure_eight.yaml"))
    probe.spin_until(lambda: proc.poll() is not None or (
        model.get_subscription_count() > 0 and command.get_subscription_count() > 0), 90)
    assert proc.poll() is None, proc.log.read_text()  # type: ignore[attr-defined]
    now = probe.node.get_clock().now().nanoseconds * 1e-9
    model.publish(model_to_msg(gp, now))
    sent: list[float] = []

    def commanded() -> bool:
        """Sent once a second until the commander has it (a volatile topic: a message sent
        before the commander's end of the match is complete is lost)."""
        if any(s.get("active", {}).get("shape") == "circle" for s in status):
            return True
        if not sent or time.monotonic() - sent[-1] > 1.0:
            command.publish(String(data="{shape: circle}"))
            sent.append(time.monotonic())
        return False

    assert probe.spin_until(lambda: proc.poll() is not None or (
        commanded() and gp.size in basis), 60), (gp.size, basis[-3:], status[-1:])
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0
    assert "Traceback" not in proc.log.read_text()  # type: ignore[attr-defined]


def test_the_lockstep_ik_reads_its_lead_from_the_commanders_stamps(probe, spawn) -> None:  # type: ignore[no-untyped-def]
    """A commander with a lookahead of two periods: the IK solves each state for the point
    4 ms after it and stamps its target so, with no parameter set to match (before, a lead
    parameter had to equal the commander's lookahead, or every start waited out a timeout)."""
    states: list[float] = []
    targets: list[float] = []
    probe.node.create_subscription(
        JointState, "joint_states", lambda m: states.append(from_stamp(m.header.stamp)), ALL)
    probe.node.create_subscription(
        JointState, "joint_command", lambda m: targets.append(from_stamp(m.header.stamp)), ALL)
    proc = spawn("-m", "fwgp_ros.ros.composed", "--lockstep", "--nodes",
                 "wam_sim,trajectory_commander,analytic_ik,torque_controller",
                 "--param", "trajectory_commander:lookahead=0.004",
                 "--ros-args", "--params-file", str(config_dir() / "figure_eight.yaml"))
    # by counts: the probe may match the targets' writer after the loop has run a while
    probe.spin_until(lambda: proc.poll() is not None or (
        max(states, default=0.0) >= 0.5 and len(targets) > 200), 90)
    log = proc.log.read_text()  # type: ignore[attr-defined]
    assert proc.poll() is None, log
    assert max(states) >= 0.5, f"sim time stuck at {max(states)} s"
    assert "lockstep: desired points come 0.0040 s after their states" in log, log
    # every target is stamped 4 ms after a state: those of the states the probe got (it may
    # have matched either writer a little later than the other)
    solved_for = np.round(np.array(targets) - 0.004, 6)
    solved_for = solved_for[solved_for >= min(states)]
    assert len(solved_for) > 100
    assert set(solved_for) <= set(np.round(states, 6))
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0


def test_a_composed_lockstep_loop_that_cannot_step_paces_its_idle_passes(probe, spawn) -> None:  # type: ignore[no-untyped-def]
    """No commander: time cannot start, and the loop republishes the initial state at most
    every 10 ms (of wall time, so a slow machine only sends fewer), not as fast as the CPU
    allows; the IK says what it waits for."""
    import time

    states: list[float] = []
    probe.node.create_subscription(
        JointState, "joint_states", lambda m: states.append(from_stamp(m.header.stamp)), ALL)
    proc = spawn("-m", "fwgp_ros.ros.composed", "--lockstep", "--nodes",
                 "wam_sim,analytic_ik,torque_controller",
                 "--ros-args", "--params-file", str(config_dir() / "figure_eight.yaml"))
    assert probe.spin_until(lambda: proc.poll() is not None or bool(states), 60)
    started = time.monotonic()
    probe.spin_for(3.0)
    elapsed = time.monotonic() - started
    log = proc.log.read_text()  # type: ignore[attr-defined]
    assert proc.poll() is None, log
    assert set(states) == {0.0}, "time started without a commander"
    assert len(states) <= 1 + (elapsed + 0.5) / 0.01, f"{len(states)} states in {elapsed:.1f} s"
    assert "lockstep: waiting for every input before time starts" in log, log
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0
