"""``bag_replay`` as a process: order and timing of the original, rate factor, loop, topic
selection, remapping, /clock, and a clean exit at the end or on a bad bag."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from test_bag_core import sample

from fwgp_ros.bag.metadata import offer
from fwgp_ros.bag.writer import BagWriter
from fwgp_ros.ros.messages import from_stamp

REPLAY = "fwgp_ros.nodes.replay_node"
ALL = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
T0 = 1_700_000_000_000_000_000
N = 1000  # per topic


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """2 s of two 500 Hz streams with jitter and one 100 ms gap; returns (folder, log times)."""
    folder = tmp_path_factory.mktemp("replay") / "bag"
    writer = BagWriter(folder)
    js = writer.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                          [offer("reliable", "volatile")])
    pt = writer.add_topic("/task_space/desired", "geometry_msgs/msg/PointStamped",
                          [offer("reliable", "volatile")])
    rng = np.random.default_rng(5)
    t = T0 + np.cumsum(rng.uniform(1.0e6, 3.0e6, N)).astype(np.int64)
    t[N // 2:] += 100_000_000
    for i, ns in enumerate(t):
        writer.write(js, serialize_message(sample("sensor_msgs/msg/JointState", i)), int(ns), 0)
        writer.write(pt, serialize_message(sample("geometry_msgs/msg/PointStamped", i)),
                     int(ns) + 300_000, 0)
    writer.close()
    return folder, t


class Arrivals:
    """What reaches the test, with the DDS reception time of each message."""

    def __init__(self, node, topics: dict[str, type]) -> None:
        self.got: dict[str, list[tuple[int, int]]] = {t: [] for t in topics}
        for topic, cls in topics.items():
            node.create_subscription(cls, topic, self._callback(topic), ALL)

    def _callback(self, topic: str):
        def on(msg, info) -> None:
            index = (int(msg.position[0]) if isinstance(msg, JointState)
                     else msg.header.stamp.sec if isinstance(msg, PointStamped)
                     else from_stamp(msg.clock))
            self.got[topic].append((index, info["received_timestamp"]))
        return on

    def count(self, topic: str) -> int:
        return len(self.got[topic])


def replay(spawn, folder: Path, *params: str):
    # The writers keep every message of a pass: a test process stalled by a loaded machine
    # then catches up, as a reliable reader should, instead of losing what the default
    # keep-last 100 overwrote (seen in CI at 4x rate: 25 messages lost).
    args = ["-p", f"bag:={folder}", "-p", "wait_for_subscribers:=10.0", "-p", "delay:=0.5",
            "-p", f"queue_depth:={2 * N}"]
    for p in params:
        args += ["-p", p]
    return spawn("-m", REPLAY, "--ros-args", *args)


def test_replay_keeps_order_and_timing_and_exits_at_the_end(probe, spawn, bag) -> None:
    folder, t = bag
    seen = Arrivals(probe.node, {"/joint_states": JointState, "/task_space/desired": PointStamped,
                                 "/clock": Clock})
    proc = replay(spawn, folder, "publish_clock:=true", "clock_rate_hz:=50.0")
    assert probe.spin_until(lambda: proc.poll() is not None, 30), proc.log.read_text()
    assert proc.returncode == 0, proc.log.read_text()
    probe.spin_for(0.3)
    log = proc.log.read_text()
    assert "finished" in log and "Traceback" not in log
    for topic in ("/joint_states", "/task_space/desired"):
        indices, received = zip(*seen.got[topic])
        assert list(indices) == list(range(N)), topic
        # On schedule, judged so that a loaded machine's jitter cannot fail it: the lateness
        # of each message behind the least late one stays small (a replay that dropped the
        # 100 ms gap, or slept per message and drifted, is late by 0.1 s to seconds), and
        # arrival keeps the recorded pace (slope 1).
        offsets = np.array(received) - (t + (300_000 if topic != "/joint_states" else 0))
        late = offsets - offsets.min()
        assert np.median(late) <= 20e6, f"{topic}: median lateness {np.median(late)} ns"
        slope = float(np.polyfit(t - t[0], np.array(received) - received[0], 1)[0])
        assert slope == pytest.approx(1.0, abs=0.01), topic
    # Across topics too: each point arrives after the state logged 0.3 ms before it.
    js = np.array([r for _, r in seen.got["/joint_states"]])
    pt = np.array([r for _, r in seen.got["/task_space/desired"]])
    assert np.mean(pt > js) > 0.95
    clock = np.array([c for c, _ in seen.got["/clock"]])
    assert len(clock) > 20 and np.all(np.diff(clock) >= 0)
    assert 1e-9 * t[0] <= clock[0] and clock[-1] <= 1e-9 * t[-1] + 1e-3


def test_rate_two_halves_the_duration_and_remaps(probe, spawn, bag) -> None:
    folder, t = bag
    seen = Arrivals(probe.node, {"/replayed/joint_states": JointState,
                                 "/joint_states": JointState})
    proc = replay(spawn, folder, "rate:=2.0", "topics:=[/joint_states]",
                  "remap:=['/joint_states:=/replayed/joint_states']")
    assert probe.spin_until(lambda: proc.poll() is not None, 30) and proc.returncode == 0, \
        proc.log.read_text()
    probe.spin_for(0.3)
    assert seen.count("/joint_states") == 0
    received = np.array([r for _, r in seen.got["/replayed/joint_states"]])
    assert len(received) == N
    # The slope of arrival against recorded time: one message delayed by a stall of the VM
    # (up to ~70 ms here) must not count as the whole playback running slow.
    ratio = float(np.polyfit(t - t[0], received - received[0], 1)[0])
    assert ratio == pytest.approx(0.5, abs=0.02)


def test_loop_plays_again_until_stopped(probe, spawn, bag) -> None:
    folder, _ = bag
    seen = Arrivals(probe.node, {"/task_space/desired": PointStamped,
                                 "/joint_states": JointState})
    proc = replay(spawn, folder, "loop:=true", "rate:=4.0", "topics:=[/task_space/desired]")
    assert probe.spin_until(lambda: seen.count("/task_space/desired") >= 2 * N + 10, 30), \
        proc.log.read_text()
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 0
    indices = [i for i, _ in seen.got["/task_space/desired"]]
    assert indices[: 2 * N] == list(range(N)) * 2
    assert seen.count("/joint_states") == 0


def test_bad_bags_and_options_stop_with_one_line(spawn, bag, tmp_path) -> None:
    folder, _ = bag
    (tmp_path / "empty").mkdir()
    for params in ([f"bag:={tmp_path / 'missing'}"], [f"bag:={tmp_path / 'empty'}"],
                   [f"bag:={folder}", "topics:=[/nope]"], [f"bag:={folder}", "rate:=0.0"],
                   [f"bag:={folder}", "start_offset:=99.0"]):
        proc = spawn("-m", REPLAY, "--ros-args", *[a for p in params for a in ("-p", p)])
        assert proc.wait(timeout=20) == 2, params
        log = proc.log.read_text()
        assert "Traceback" not in log and len(log.strip().splitlines()) == 1, log
