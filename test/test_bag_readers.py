"""Every bag we write reads in both independent readers, rosbags and mcap_ros2 (what Foxglove
and ``mcap`` use), message by message; and :func:`fwgp_ros.ros.cdr.serialize`, which writes the
bags the headless runner makes, gives exactly the bytes Fast DDS puts on the wire.

Why: the runner's bags were written with rclpy's ``serialize_message``, whose JointState with
empty velocity and effort (``joint_command``) is 8 bytes too long, and rosbags refused it."""

from __future__ import annotations

import array
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Path as NavPath
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Image, Imu, JointState
from std_msgs.msg import Bool, ByteMultiArray, Char, Empty, Float64MultiArray
from test_bag_core import PIPELINE_TYPES, sample

from fwgp_ros.experiments import experiment
from fwgp_ros.ros.cdr import serialize
from fwgp_ros.ros.message_types import message_class

STORE = get_typestore(Stores.ROS2_JAZZY)
# The WARNs of a node waiting for its first inputs (docs/architecture.md, Diagnostics).
STARTUP_WAITS = {"no recent effort command: holding", "no model yet: holding",
                 "no joint_states yet: not commanding",
                 "no recent task_space/desired: holding", "no samples yet",
                 "waiting for the start point"}


def edge_cases() -> list[tuple[str, Any]]:
    """Messages whose alignment is easy to get wrong: empty float64 sequences after a 4-byte
    offset (joint_command), odd-length byte runs before a uint32, fixed arrays, nesting."""
    command = JointState(name=[f"wam_j{k}" for k in range(1, 8)], position=[0.25] * 7)
    path = NavPath()
    path.header.frame_id = "wam_base"
    path.poses = [PoseStamped(), PoseStamped()]
    path.poses[1].pose.position.x = 1.5
    image = Image(height=1, width=3, encoding="mono8", step=3,
                  data=array.array("B", [1, 2, 3]))
    imu = Imu()
    imu.orientation_covariance = np.arange(9.0)
    status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name="a", message="odd")
    return [
        ("sensor_msgs/msg/JointState", command),
        ("sensor_msgs/msg/JointState", JointState()),
        ("std_msgs/msg/Float64MultiArray", Float64MultiArray()),
        ("nav_msgs/msg/Path", path),
        ("sensor_msgs/msg/Image", image),
        ("sensor_msgs/msg/Imu", imu),
        ("diagnostic_msgs/msg/DiagnosticStatus", status),
        ("std_msgs/msg/ByteMultiArray", ByteMultiArray(data=[b"\x01", b"\xff", b"\x07"])),
        ("std_msgs/msg/Char", Char(data=ord("z"))),
        ("std_msgs/msg/Bool", Bool(data=True)),
        ("std_msgs/msg/Empty", Empty()),
    ]


CASES = [(t, sample(t, 3)) for t in PIPELINE_TYPES] + edge_cases()


def test_serialize_gives_the_bytes_fast_dds_sends(probe) -> None:
    """The reference is the middleware itself: each message published and taken raw."""
    for k, (type_name, msg) in enumerate(CASES):
        cls = message_class(type_name)
        got: list[bytes] = []
        probe.node.create_subscription(cls, f"cdr_{k}", got.append, 10, raw=True)
        pub = probe.node.create_publisher(cls, f"cdr_{k}", 10)
        assert probe.spin_until(lambda p=pub: p.get_subscription_count() > 0, 10)
        pub.publish(msg)
        assert probe.spin_until(lambda g=got: bool(g), 10), type_name
        assert serialize(msg) == bytes(got[0]), type_name


@pytest.mark.parametrize(("type_name", "msg"), CASES, ids=[f"{t}-{i}" for i, (t, _) in
                                                          enumerate(CASES)])
def test_serialize_is_what_rosbags_writes_and_every_reader_decodes(type_name, msg) -> None:
    data = serialize(msg)
    assert serialize(msg) == data  # no uninitialised padding: the same bytes every time
    decoded = STORE.deserialize_cdr(data, type_name)
    assert STORE.serialize_cdr(decoded, type_name) == data  # rosbags' own encoder agrees
    assert deserialize_message(data, message_class(type_name)) == msg


def read_with_both(folder: Path) -> dict[str, int]:
    """Messages per topic, after decoding every one with rosbags and with mcap_ros2."""
    counts: dict[str, int] = {}
    with Reader(folder) as bag:
        for conn, _t, raw in bag.messages():
            STORE.deserialize_cdr(raw, conn.msgtype)  # raises on any mismatch
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
        assert {c.topic: c.msgcount for c in bag.connections if c.msgcount} == counts
    decoded: dict[str, int] = {}
    for path in sorted(folder.glob("*.mcap")):
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, ros_msg in reader.iter_decoded_messages():
                assert ros_msg is not None
                decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
    assert decoded == counts
    return counts


def test_every_topic_of_a_runner_bag_reads_in_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    assert experiment.main(["figure_eight", "--duration", "1", "--world", "ideal",
                            "--quiet", "-o", str(tmp_path)]) == 0
    folders = sorted(p.parent for p in (tmp_path / "figure_eight").glob("*/metadata.yaml"))
    assert folders
    for folder in folders:
        counts = read_with_both(folder)
        assert counts["/joint_command"] > 400, folder.name  # 1 s at 500 Hz


def test_every_topic_of_a_demo_bag_reads_in_rosbags_and_mcap_ros2(spawn, tmp_path) -> None:
    """The recorder's bag of the lockstep pipeline: the bytes as they crossed the wire."""
    bag = tmp_path / "demo_bag"
    proc = spawn("-m", "fwgp_ros.demo", "--lockstep", "--duration", "2", "--window", "1",
                 "--bag", str(bag))
    assert proc.wait(timeout=240) == 0, proc.log.read_text()[-3000:]
    counts = read_with_both(bag)
    for topic in ("/joint_states", "/joint_command", "/task_space/desired",
                  "/effort_controller/commands", "/diagnostics", "/clock"):
        assert counts.get(topic, 0) > 0, (topic, counts, proc.log.read_text()[-3000:])
    # A healthy lockstep run: no ERROR, and a WARN only while a node waits for its first
    # inputs at startup (docs/architecture.md, Diagnostics), never after the node's first OK;
    # lockstep has no deadline misses.
    with Reader(bag) as reader:
        diagnostics = [c for c in reader.connections if c.topic == "/diagnostics"]
        statuses = [s for c, _t, raw in reader.messages(connections=diagnostics)
                    for s in STORE.deserialize_cdr(raw, c.msgtype).status]
    assert statuses
    assert all(s.level < DiagnosticStatus.ERROR[0] for s in statuses), \
        [s.message for s in statuses if s.level]
    seen_ok: set[str] = set()
    for s in statuses:
        if s.level == DiagnosticStatus.OK[0]:
            seen_ok.add(s.name)
            continue
        assert s.name not in seen_ok, f"{s.name} warned after its first OK: {s.message}"
        assert set(s.message.split("; ")) <= STARTUP_WAITS, (s.name, s.message)
