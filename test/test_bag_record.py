"""``mcap_recorder`` as a process: lossless 500 Hz recording of every pipeline message type,
QoS that matches reliable, best-effort and latched publishers, discovery of late topics, clean
finish on SIGTERM, and recovery after SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String
from test_bag_core import PIPELINE_TYPES, sample

from fwgp_ros.bag.errors import MissingMetadataError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.ros import qos
from fwgp_ros.ros.message_types import message_class

RECORDER = "fwgp_ros.nodes.recorder_node"
STREAMS = {  # pipeline topic -> type, one topic per message type
    "joint_states": "sensor_msgs/msg/JointState",
    "task_space/measured": "geometry_msgs/msg/PointStamped",
    "trajectory/command": "std_msgs/msg/String",
    "effort_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
RUN_S = 10.0  # s of 500 Hz streams, two 0.5 s stalls of the recorder among them
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
STORE = get_typestore(Stores.ROS2_JAZZY)
assert set(STREAMS.values()) == set(PIPELINE_TYPES)


class Streams:
    """The test's publishers: each message carries its index, so the bag can be checked."""

    def __init__(self, node, topics: dict[str, str],
                 profile: QoSProfile = qos.STREAM_PUB) -> None:
        self.pubs = {t: node.create_publisher(message_class(ty), t, profile)
                     for t, ty in topics.items()}
        self.types = topics
        self.sent = 0
        self.stop = threading.Event()

    def matched(self) -> bool:
        return all(p.get_subscription_count() > 0 for p in self.pubs.values())

    def publish(self, duration: float, rate: float = 500.0) -> int:
        """Publish every stream at ``rate`` on absolute deadlines; return messages per stream."""
        start = time.monotonic()
        while not self.stop.is_set() and (i := self.sent) < duration * rate:
            delay = start + i / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for topic, pub in self.pubs.items():
                pub.publish(sample(self.types[topic], i))
            self.sent += 1
        return self.sent

    def in_background(self, duration: float) -> threading.Thread:
        thread = threading.Thread(target=self.publish, args=(duration,), daemon=True)
        thread.start()
        return thread


def index_of(type_name: str, msg) -> int:
    """The index ``sample`` encoded in a message decoded by rosbags."""
    if type_name.endswith("JointState"):
        return int(msg.position[0])
    if type_name.endswith("PointStamped"):
        return msg.header.stamp.sec
    if type_name.endswith("String"):
        return int(msg.data.split()[-1])
    if type_name.endswith("Float64MultiArray"):
        return round(msg.data[0] / 0.5)
    if type_name.endswith("Clock"):
        return msg.clock.sec
    return int(msg.status[0].message)


def recorded_indices(folder: Path) -> dict[str, list[int]]:
    """Per topic, the indices of the test's messages in the bag, read with rosbags."""
    out: dict[str, list[int]] = {}
    with Reader(folder) as bag:
        for conn, _t, raw in bag.messages():
            msg = STORE.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == "/diagnostics" and "mcap_recorder" in msg.status[0].name:
                continue  # the recorder's own diagnostics
            out.setdefault(conn.topic, []).append(index_of(conn.msgtype, msg))
    return out


def start_recorder(spawn, folder: Path, *ros_args: str) -> subprocess.Popen[str]:
    return spawn("-m", RECORDER, "--ros-args", "-p", f"output:={folder}", *ros_args)


def stop(proc: subprocess.Popen[str], sig: int = signal.SIGTERM) -> int:
    proc.send_signal(sig)
    return proc.wait(timeout=15)


def stall(proc: subprocess.Popen[str], after: float, seconds: float) -> threading.Thread:
    """SIGSTOP ``proc`` for ``seconds``, ``after`` s from now: a recorder starved of the CPU."""
    def run() -> None:
        time.sleep(after)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(seconds)
        proc.send_signal(signal.SIGCONT)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_records_10_s_of_every_pipeline_type_at_500_hz_without_loss(probe, spawn,
                                                                    tmp_path) -> None:
    """With the pipeline's own publisher QoS, through two 0.5 s stalls of the recorder (with
    writers keeping 10 samples, as they once did, each stall lost ~170 per topic)."""
    latched = probe.node.create_publisher(String, "trajectory/status", qos.LATCHED)
    latched.publish(String(data="latched 0"))  # published before the recorder started
    folder = tmp_path / "bag"
    proc = start_recorder(spawn, folder, "-p", "compression:=zstd")
    streams = Streams(probe.node, STREAMS)
    best_effort = Streams(probe.node, {"task_space/ball": "geometry_msgs/msg/PointStamped"},
                          BEST_EFFORT)
    assert probe.spin_until(lambda: streams.matched() and best_effort.matched(), 20), \
        proc.log.read_text()
    thread = best_effort.in_background(RUN_S)
    stalls = [stall(proc, 3.0, 0.5), stall(proc, 6.5, 0.5)]
    sent = streams.publish(RUN_S)
    thread.join(timeout=30)
    for s in stalls:
        s.join(timeout=30)
    time.sleep(1.0)
    assert stop(proc) == 0, proc.log.read_text()
    assert sent == round(500 * RUN_S)

    got = recorded_indices(folder)
    for topic in STREAMS:
        name = topic if topic.startswith("/") else f"/{topic}"
        assert got[name] == list(range(sent)), f"{name}: {len(got[name])} of {sent}"
    # Best effort is matched (a reliable subscription would get nothing); its loss is allowed
    # by its QoS: what came while the recorder was stopped (1 s of the run), little else.
    assert len(got["/task_space/ball"]) >= (0.995 - 1.0 / RUN_S) * best_effort.sent
    assert got["/task_space/ball"] == sorted(set(got["/task_space/ball"]))
    with Reader(folder) as bag:
        conns = {c.topic: c for c in bag.connections}
        assert conns["/trajectory/status"].msgcount == 1  # latched: received on joining
        for topic, type_name in STREAMS.items():
            assert conns[topic if topic.startswith("/") else f"/{topic}"].msgtype == type_name
        ball_qos = conns["/task_space/ball"].ext.offered_qos_profiles
        assert [q.reliability.name for q in ball_qos] == ["BEST_EFFORT"]
        assert conns["/trajectory/status"].ext.offered_qos_profiles[0].durability.name == \
            "TRANSIENT_LOCAL"


def test_discovers_late_topics_in_its_namespace_or_records_a_given_list(probe, spawn,
                                                                       tmp_path) -> None:
    ns = "/robot"
    everything = start_recorder(spawn, tmp_path / "all", "-r", f"__ns:={ns}")
    listed = start_recorder(spawn, tmp_path / "listed", "-r", f"__ns:={ns}",
                            "-p", "topics:=[joint_states]")
    early = Streams(probe.node, {f"{ns}/joint_states": "sensor_msgs/msg/JointState",
                                 "/other/joint_states": "sensor_msgs/msg/JointState"})
    assert probe.spin_until(
        lambda: early.pubs[f"{ns}/joint_states"].get_subscription_count() >= 2, 20)
    early.publish(0.2, rate=250.0)
    late = Streams(probe.node, {f"{ns}/task_space/measured": "geometry_msgs/msg/PointStamped"})
    assert probe.spin_until(late.matched, 20), everything.log.read_text()
    late.publish(0.2, rate=250.0)
    time.sleep(0.5)
    assert stop(everything) == 0 and stop(listed) == 0
    got = recorded_indices(tmp_path / "all")
    assert got[f"{ns}/joint_states"] == list(range(50))
    assert got[f"{ns}/task_space/measured"] == list(range(50))
    assert "/other/joint_states" not in got
    assert "/diagnostics" in BagReader(tmp_path / "all").topics  # global: recorded too
    assert set(recorded_indices(tmp_path / "listed")) == {f"{ns}/joint_states"}


def complete_chunk_messages(path: Path) -> int:
    count = 0
    with path.open("rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    count += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except Exception:  # the torn tail
            pass
    return count


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_stopped_or_killed_recorder_leaves_a_bag(probe, spawn, tmp_path, sig) -> None:
    folder = tmp_path / "bag"
    proc = start_recorder(spawn, folder, "-p", "chunk_size:=16384")
    topics = {"joint_states": STREAMS["joint_states"],
              "task_space/measured": STREAMS["task_space/measured"]}
    streams = Streams(probe.node, topics)
    assert probe.spin_until(streams.matched, 20), proc.log.read_text()
    thread = streams.in_background(30.0)
    time.sleep(3.0)
    code = stop(proc, sig)
    streams.stop.set()
    thread.join(timeout=5)
    if sig == signal.SIGTERM:
        assert code == 0, proc.log.read_text()
    else:
        assert code == -signal.SIGKILL
        with pytest.raises(MissingMetadataError):
            BagReader(folder)
        mcap = next(folder.glob("*.mcap"))
        complete = complete_chunk_messages(mcap)
        done = subprocess.run([sys.executable, "-m", "fwgp_ros.bag.recovery", str(folder)],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert BagReader(folder).message_count == complete
    got = recorded_indices(folder)
    for topic in ("/joint_states", "/task_space/measured"):
        first = got[topic][0]
        assert got[topic] == list(range(first, first + len(got[topic])))  # no gaps
        assert len(got[topic]) > 500  # > 1 s of 500 Hz
    assert max(len(v) for v in got.values()) <= streams.sent


def test_recorder_refuses_an_existing_bag_folder(spawn, tmp_path) -> None:
    folder = tmp_path / "exists"
    folder.mkdir()
    proc = start_recorder(spawn, folder)
    assert proc.wait(timeout=20) == 2
    log = proc.log.read_text()
    assert "already exists" in log and "Traceback" not in log
    assert len(log.strip().splitlines()) == 1, log


def test_cdr_of_the_test_samples_decodes_in_rosbags() -> None:
    for type_name in PIPELINE_TYPES:
        msg = STORE.deserialize_cdr(serialize_message(sample(type_name, 3)), type_name)
        assert index_of(type_name, msg) == 3


def test_a_flood_of_topics_is_recorded_up_to_max_topics_and_logged_once_a_second(
        probe, spawn, tmp_path) -> None:
    """Anyone on the domain can create topics: the recorder takes at most ``max_topics`` of
    them (its global /diagnostics among them), skips the rest with one log line a second, and
    records what it took."""
    started = time.monotonic()
    rec = start_recorder(spawn, tmp_path / "bag", "-r", "__ns:=/flood", "-p", "max_topics:=4",
                         "-p", "discovery_period:=0.1")
    names = {f"/flood/t{i:02d}": "sensor_msgs/msg/JointState" for i in range(40)}
    streams = Streams(probe.node, names)
    assert probe.spin_until(
        lambda: sum(p.get_subscription_count() > 0 for p in streams.pubs.values()) >= 3, 20)
    probe.spin_for(1.0)  # several discoveries: the other 37 are seen and skipped
    streams.publish(0.2, rate=50.0)
    time.sleep(0.5)
    assert stop(rec) == 0
    ran = time.monotonic() - started
    got = recorded_indices(tmp_path / "bag")
    recorded = [t for t in got if t.startswith("/flood/t")]
    topics = BagReader(tmp_path / "bag").topics
    assert len(topics) == 4, topics  # the flood's first topics, and /diagnostics if it came first
    assert len(recorded) >= 3 and all(got[t] == list(range(10)) for t in recorded), got
    log = rec.log.read_text()
    assert 1 <= log.count("not recording /flood/t") <= ran + 1, log  # of 37 skipped
    assert "Traceback" not in log
