"""The closed loop as separate processes, sim in lockstep (results independent of CPU speed)."""

from __future__ import annotations

import json
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from transports import over_udp

from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER
from fwgp_ros.metrics import tracking_errors, window_rmse
from fwgp_ros.ros.messages import from_stamp, reporting_node
from sim_bridge.mjcf import TORQUE_LIMITS

ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
STOP_COMPLIANCE = 0.03  # rad a joint may sink into its limit (MuJoCo's default soft limit)
EIGHT_PERIOD = 10.0  # s, config/figure_eight.yaml
PIPELINE_WALL_S = 90.0  # s: bound on a realtime run that waits for every node's reports
LEARN_S = 20.0  # s of sim on the eight from an untrained model (lockstep runs at ~0.5x on CI)
STAR_S = 4.0  # s of sim on the star after the switch
RMSE_BOUND = 0.03  # m over the second eight (the bound)


class Recorder:
    """What the test sees of the running pipeline."""

    def __init__(self, probe) -> None:  # type: ignore[no-untyped-def]
        self.desired: list[tuple[float, ...]] = []
        self.actual: list[tuple[float, ...]] = []
        self.q: list[list[float]] = []
        self.effort: list[list[float]] = []
        self.commands: list[list[float]] = []
        self.status: list[dict] = []  # type: ignore[type-arg]
        self.targets: list[float] = []  # joint_command stamps
        self.learner: list[dict[str, str]] = []
        self.learner_time = -1.0  # the learner's clock at its latest report (sim time here)
        node = probe.node
        node.create_subscription(PointStamped, "task_space/desired",
                                 lambda m: self.desired.append(_row(m)), ALL)
        node.create_subscription(PointStamped, "task_space/end_effector",
                                 lambda m: self.actual.append(_row(m)), ALL)
        node.create_subscription(JointState, "joint_states", self.on_state, ALL)
        node.create_subscription(Float64MultiArray, "effort_controller/commands",
                                 lambda m: self.commands.append(list(m.data)), ALL)
        node.create_subscription(JointState, "joint_command",
                                 lambda m: self.targets.append(from_stamp(m.header.stamp)), ALL)
        node.create_subscription(String, "trajectory/status",
                                 lambda m: self.status.append(json.loads(m.data)), LATCHED)
        node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, 100)
        self.command_pub = node.create_publisher(String, "trajectory/command", 10)

    def on_state(self, msg: JointState) -> None:
        self.q.append(list(msg.position))
        self.effort.append(list(msg.effort))

    def on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "forward_model_learner" in status.name:
                self.learner.append({kv.key: kv.value for kv in status.values})
                self.learner_time = from_stamp(msg.header.stamp)

    def sim_time(self) -> float:
        return self.actual[-1][0] if self.actual else 0.0

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        d, a = np.array(self.desired), np.array(self.actual)
        return tracking_errors(d[:, 0], d[:, 1:], a[:, 0], a[:, 1:])


def _row(msg: PointStamped) -> tuple[float, ...]:
    return from_stamp(msg.header.stamp), msg.point.x, msg.point.y, msg.point.z


@contextmanager
def figure_eight_pipeline(env: dict[str, str], tmp_path: Path) -> Iterator[Pipeline]:
    bag = f"output:={tmp_path / 'bag'}"
    specs = load_pipeline("figure_eight", lockstep=True, overrides={"mcap_recorder": [bag]})
    with open("/dev/null", "w") as sink, Pipeline(specs, env=env, out=sink) as running:
        yield running


@pytest.fixture
def pipeline(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Pipeline]:
    with figure_eight_pipeline(ros_env, tmp_path) as running:
        yield running


def run_until(  # type: ignore[no-untyped-def]
    probe, rec: Recorder, pipeline: Pipeline, sim_time: float, killed: tuple[str, ...] = ()
) -> None:
    def died() -> dict[str, int]:
        return {n: c for n, c in pipeline.exited().items() if n not in killed}

    reached = probe.spin_until(lambda: rec.sim_time() >= sim_time or bool(died()), 400)
    assert not died(), f"nodes died: {died()}"
    assert reached, f"lockstep reached only {rec.sim_time():.2f} s of {sim_time} s"


def test_learns_the_figure_eight_then_switches_to_the_star(probe, pipeline) -> None:
    rec = Recorder(probe)
    run_until(probe, rec, pipeline, LEARN_S)
    t, err = rec.errors()
    last_eight = window_rmse(t, err, LEARN_S - EIGHT_PERIOD, LEARN_S)
    print(f"RMSE over the last eight of {LEARN_S:.0f} s: {1e3 * last_eight:.2f} mm")
    assert last_eight < RMSE_BOUND
    assert probe.spin_until(lambda: rec.learner_time >= LEARN_S, 60), \
        f"no learner report from after {LEARN_S:g} s (last {rec.learner_time})"
    basis = int(rec.learner[-1]["basis_size"])
    assert 5 <= basis <= 40
    added_before = int(rec.learner[-1]["basis_added"])  # still on the eight

    # The star, a little off the eight's centre: a new task over partly new postures.
    rec.command_pub.publish(String(data="{shape: star, center: [0.5, 0.1, 0.3]}"))
    switch = rec.sim_time()
    run_until(probe, rec, pipeline, switch + STAR_S)
    assert rec.status[-1]["state"] == "accepted" and rec.status[-1]["active"]["shape"] == "star"
    d = np.array(rec.desired)
    # Until the loop is closed the first desired point is sent again with each repeated state
    # (for nodes that joined late): the same sample, so one of each stamp.
    _, first = np.unique(d[:, 0], return_index=True)
    assert np.array_equal(d[first[np.searchsorted(d[first, 0], d[:, 0])], 1:], d[:, 1:])
    d = d[np.sort(first)]
    speed = np.linalg.norm(np.diff(d[:, 1:], axis=0), axis=1) / np.diff(d[:, 0])
    # Neither path moves faster than 0.42 m/s; a blend adds at most its crossfade.
    assert speed.max() < 0.6
    # Judged by the learner's own report from after the star, not by the last one to arrive:
    # a niced learner on a loaded machine may not have reported since the switch.
    assert probe.spin_until(lambda: rec.learner_time >= switch + STAR_S, 60), \
        f"no learner report from after {switch + STAR_S:.1f} s (last {rec.learner_time})"
    added = int(rec.learner[-1]["basis_added"])
    print(f"basis points added: {added_before} by the switch, {added} after {STAR_S:g} s of star")
    assert added > added_before, "the star added no basis point"

    q = np.array(rec.q)
    beyond = np.maximum(JOINT_LOWER - q, q - JOINT_UPPER).max(axis=0)
    print(f"deepest excursion past a joint limit per joint [rad]: {np.round(beyond, 4)}")
    # MuJoCo's joint limits are soft constraints, like a real stop's compliance: a joint that
    # reaches its stop at speed v sinks in by about v × 0.02 s (measured up to 0.013 rad here).
    assert np.all(beyond <= STOP_COMPLIANCE), "a joint was driven through its limit"
    limits = np.array(TORQUE_LIMITS) + 1e-9
    assert np.all(np.abs(np.array(rec.effort)) <= limits)
    assert np.all(np.abs(np.array(rec.commands)) <= limits)


def test_bad_command_is_rejected_and_killing_the_ik_makes_the_arm_hold(probe, ros_env,
                                                                      tmp_path) -> None:
    # over UDP: the IK is SIGKILLed while the rest run on (transports.py)
    with figure_eight_pipeline(over_udp(ros_env), tmp_path) as pipeline:
        rec = Recorder(probe)
        run_until(probe, rec, pipeline, 3.0)
        rec.command_pub.publish(String(data="{shape: spiral, turns: 3}"))
        assert probe.spin_until(lambda: rec.status and rec.status[-1]["state"] == "rejected", 10)
        assert "unknown shape" in rec.status[-1]["reason"]
        assert rec.status[-1]["active"]["shape"] == "figure_eight"  # the motion goes on
        moving_from = rec.sim_time()
        run_until(probe, rec, pipeline, moving_from + 1.0)
        d = np.array(rec.desired)
        assert np.ptp(d[d[:, 0] > moving_from, 1:], axis=0).max() > 0.05

        pipeline.procs["ik_optimizer"].send_signal(signal.SIGKILL)
        run_until(probe, rec, pipeline, rec.sim_time() + 1.0, killed=("ik_optimizer",))
        # from the IK's last target, by its stamp: the probe's view of the sim at the kill can
        # lag (over UDP by enough that the hold had not yet settled 0.5 s after it)
        killed = max(rec.targets)
        run_until(probe, rec, pipeline, killed + 1.0, killed=("ik_optimizer",))
        a = np.array(rec.actual)
        after = a[a[:, 0] >= killed + 0.5]
        speed = np.linalg.norm(np.diff(after[:, 1:], axis=0), axis=1) / np.diff(after[:, 0])
        print(f"end-effector speed 0.5–1 s after killing the IK: max {1e3 * speed.max():.3f} mm/s")
        assert speed.max() < 1e-3
        held = np.abs(np.array(rec.effort[-len(after):]))
        assert np.all(held < 0.9 * np.array(TORQUE_LIMITS)), "the hold saturates a joint"


def test_realtime_pipeline_runs_every_node_until_each_reports_three_times(
    probe, ros_env, tmp_path: Path
) -> None:
    """Behaviour only (CI machines are slow and noisy): every node loops and reports."""
    specs = load_pipeline("figure_eight",
                          overrides={"mcap_recorder": [f"output:={tmp_path / 'bag'}"]})
    seen: dict[str, list[dict[str, str]]] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = reporting_node(status)
            seen.setdefault(name, []).append({kv.key: kv.value for kv in status.values})

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    names = {s.executable for s in specs}
    fed = ("wam_sim", "forward_model_learner", "ik_optimizer", "torque_controller")

    def aged(name: str) -> bool:  # its latest report is of a window in which it took inputs
        return bool(seen.get(name)) and "input_age_p50_ms" in seen[name][-1]

    with open("/dev/null", "w") as sink, Pipeline(specs, env=ros_env, out=sink) as running:
        # Judged by counts, not a fixed 10 s: a loaded machine starts the nodes slowly (and a
        # node's first windows may pass before its source runs).
        probe.spin_until(lambda: running.dead() is not None or (all(
            len(seen.get(n, [])) >= 3 for n in names) and all(map(aged, fed))),
            PIPELINE_WALL_S)
        assert running.dead() is None, f"a node died: {running.dead()}"
    assert set(seen) >= names
    for name in names:
        assert len(seen[name]) >= 3, f"{name} published {len(seen[name])} diagnostics"
        assert float(seen[name][-1].get("ticks", seen[name][-1].get("messages", 0))) > 0
    for name in fed:
        assert aged(name), f"{name} does not report its input's age"
