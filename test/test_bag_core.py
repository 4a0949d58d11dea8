"""Bags without a ROS graph: definitions, writer → rosbags, reader errors, recovery, replay
schedule, and the command-line tools on bad input."""

from __future__ import annotations

import itertools
import os
import re
import shutil
import stat
import struct
from pathlib import Path

import numpy as np
import pytest
from cli_runs import run_python
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from fwgp_ros.bag import definitions, recovery
from fwgp_ros.bag.errors import (
    BagError,
    CorruptBagError,
    EmptyBagError,
    MissingMetadataError,
    TruncatedBagError,
    UnknownTypeError,
)
from fwgp_ros.bag.metadata import offer
from fwgp_ros.bag.reader import BagMessage, BagReader
from fwgp_ros.bag.recovery import damaged_chunks, mcap_file, recover
from fwgp_ros.bag.replay import Playback, ReplayError, ReplayOptions, parse_remaps
from fwgp_ros.bag.writer import BagWriter
from fwgp_ros.ros.cdr import serialize
from fwgp_ros.ros.message_types import decode

PIPELINE_TYPES = [
    "sensor_msgs/msg/JointState", "geometry_msgs/msg/PointStamped", "std_msgs/msg/String",
    "std_msgs/msg/Float64MultiArray", "rosgraph_msgs/msg/Clock",
    "diagnostic_msgs/msg/DiagnosticArray",
]
RELIABLE = [offer("reliable", "volatile")]
T0 = 1_700_000_000_000_000_000


def sample(type_name: str, i: int) -> object:
    """A message of each pipeline type whose every field depends on i."""
    if type_name.endswith("JointState"):
        msg = JointState(name=[f"wam_j{k}" for k in range(1, 8)])
        msg.header.stamp.sec, msg.header.stamp.nanosec = i, 2 * i
        msg.position, msg.velocity, msg.effort = ([float(i + k) for k in range(7)],) * 3
        return msg
    if type_name.endswith("PointStamped"):
        msg = PointStamped()
        msg.header.frame_id = "wam_base"
        msg.header.stamp.sec = i
        msg.point.x, msg.point.y, msg.point.z = i * 0.1, -i * 0.2, i * 0.3
        return msg
    if type_name.endswith("String"):
        return String(data=f"message {i}")
    if type_name.endswith("Float64MultiArray"):
        return Float64MultiArray(data=[i * 0.5, -1.0, 2.0 ** -i])
    if type_name.endswith("Clock"):
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = i, 1000 * i
        return clock
    status = DiagnosticStatus(name="node: loop", level=DiagnosticStatus.WARN, message=str(i),
                              values=[KeyValue(key="rate_hz", value=f"{i}")])
    return DiagnosticArray(status=[status])


def write_bag(folder: Path, n: int = 200, chunk_size: int = 4096, compression: str = "zstd",
              close: bool = True) -> BagWriter:
    writer = BagWriter(folder, compression, chunk_size)
    channels = {t: writer.add_topic(f"/topic_{k}", t, RELIABLE)
                for k, t in enumerate(PIPELINE_TYPES)}
    for i in range(n):
        for k, (t, c) in enumerate(channels.items()):
            time = T0 + i * 2_000_000 + k
            writer.write(c, serialize(sample(t, i)), time, time - 500, i + 1)
    if close:
        writer.close()
    return writer


def test_definitions_are_rosbag2s_complete_ros2msg_texts_with_the_type_hashes() -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    for type_name in PIPELINE_TYPES:
        text = definitions.full_definition(type_name)
        package, name = definitions.split_type(type_name)
        assert text.startswith(definitions.msg_text(package, name))
        deps = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
        assert len(deps) == len(set(deps))
        assert text.count("=" * 80 + "\n") == len(deps)
        # An independent parser rebuilds the same fields from the text alone.
        parsed = get_types_from_msg(text, type_name)
        for typ, (_consts, fields) in parsed.items():
            assert [f[0] for f in fields] == [f[0] for f in store.fielddefs[typ][1]], typ
        assert definitions.type_hash(type_name) == store.hash_rihs01(type_name)
    header = definitions.full_definition("geometry_msgs/msg/PointStamped")
    assert [ln for ln in header.splitlines() if ln.startswith("MSG: ")] == [
        "MSG: geometry_msgs/Point", "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    with pytest.raises(UnknownTypeError):
        definitions.full_definition("no_such_msgs/msg/Thing")
    with pytest.raises(UnknownTypeError):
        definitions.full_definition("not a type")


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_written_bag_reads_back_exactly_in_rosbags_and_our_reader(tmp_path, compression) -> None:
    folder = tmp_path / "bag"
    write_bag(folder, n=300, compression=compression)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(folder) as bag:
        assert {c.topic: (c.msgtype, c.msgcount) for c in bag.connections} == {
            f"/topic_{k}": (t, 300) for k, t in enumerate(PIPELINE_TYPES)}
        assert all(c.ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
                   for c in bag.connections)
        seen = {c.topic: 0 for c in bag.connections}
        for conn, stamp, raw in bag.messages():
            got = store.deserialize_cdr(raw, conn.msgtype)
            i = seen[conn.topic]
            expected = sample(conn.msgtype, i)
            assert stamp == T0 + i * 2_000_000 + PIPELINE_TYPES.index(conn.msgtype)
            if conn.msgtype.endswith("JointState"):
                assert list(got.name) == expected.name
                np.testing.assert_array_equal(got.position, expected.position)
                np.testing.assert_array_equal(got.effort, expected.effort)
            elif conn.msgtype.endswith("PointStamped"):
                assert (got.point.x, got.point.z, got.header.frame_id) == (
                    expected.point.x, expected.point.z, "wam_base")
            elif conn.msgtype.endswith("String"):
                assert got.data == expected.data
            elif conn.msgtype.endswith("Float64MultiArray"):
                np.testing.assert_array_equal(got.data, expected.data)
            elif conn.msgtype.endswith("Clock"):
                assert (got.clock.sec, got.clock.nanosec) == (i, 1000 * i)
            else:
                assert got.status[0].values[0].value == str(i)
            seen[conn.topic] += 1
    reader = BagReader(folder)
    assert reader.message_count == 300 * len(PIPELINE_TYPES)
    msgs = list(reader.messages(["/topic_0"]))
    assert [decode(m.type, m.data).position[0] for m in msgs] == [float(i) for i in range(300)]
    assert all(b.log_time > a.log_time for a, b in itertools.pairwise(msgs))


def test_reader_names_every_kind_of_broken_bag(tmp_path) -> None:
    with pytest.raises(BagError, match="no such bag"):
        BagReader(tmp_path / "missing")
    good = tmp_path / "good"
    write_bag(good)
    with pytest.raises(BagError, match="not a single file"):
        BagReader(good / "good_0.mcap")

    def broken(name: str) -> Path:
        folder = tmp_path / name
        shutil.copytree(good, folder)
        (folder / "good_0.mcap").rename(folder / f"{name}_0.mcap")
        meta = (good / "metadata.yaml").read_text().replace("good_0.mcap", f"{name}_0.mcap")
        (folder / "metadata.yaml").write_text(meta)
        return folder

    no_meta = broken("no_meta")
    (no_meta / "metadata.yaml").unlink()
    with pytest.raises(MissingMetadataError, match="bag_recover"):
        BagReader(no_meta)
    bad_meta = broken("bad_meta")
    (bad_meta / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(CorruptBagError, match="missing key"):
        BagReader(bad_meta)
    empty = broken("empty")
    (empty / "empty_0.mcap").write_bytes(b"")
    with pytest.raises(EmptyBagError):
        BagReader(empty)
    truncated = broken("truncated")
    data = (truncated / "truncated_0.mcap").read_bytes()
    (truncated / "truncated_0.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(TruncatedBagError, match="bag_recover"):
        BagReader(truncated)
    garbage = broken("garbage")
    (garbage / "garbage_0.mcap").write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(CorruptBagError, match="not an MCAP file"):
        BagReader(garbage)
    flipped = broken("flipped")
    data = bytearray((flipped / "flipped_0.mcap").read_bytes())
    data[len(data) // 3: len(data) // 3 + 64] = bytes(64)  # inside a chunk
    (flipped / "flipped_0.mcap").write_bytes(bytes(data))
    with pytest.raises(CorruptBagError):
        list(BagReader(flipped).messages())
    lost_file = broken("lost_file")
    (lost_file / "lost_file_0.mcap").unlink()
    with pytest.raises(CorruptBagError, match="missing"):
        BagReader(lost_file)
    no_messages = tmp_path / "no_messages"
    BagWriter(no_messages).close()
    with pytest.raises(EmptyBagError, match="no messages"):
        BagReader(no_messages)


def test_yaml_and_chunk_bombs_in_a_bag_are_refused_unexpanded(tmp_path) -> None:
    """A few hundred bytes of YAML aliases expand to gigabytes, and a chunk declaring a huge
    uncompressed size would be decompressed whole: each is refused from what it declares."""
    from fwgp_ros.yaml_mapping import DATA_CHARS

    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
    folder = tmp_path / "bag"
    write_bag(folder)
    good = (folder / "metadata.yaml").read_text()
    (folder / "metadata.yaml").write_text(bomb + good)
    with pytest.raises(CorruptBagError, match="aliases are not accepted"):
        BagReader(folder)
    (folder / "metadata.yaml").write_text(good + "#" * DATA_CHARS)
    with pytest.raises(CorruptBagError, match="more than the"):
        BagReader(folder)
    (folder / "metadata.yaml").write_text(good)
    total = BagReader(folder).message_count
    # A chunk record declaring a terabyte (its index, read first, still says a few KiB).
    path = mcap_file(folder)
    with path.open("rb") as f:  # the second: the first holds the schemas and channels
        start = [c for c in StreamReader(f, emit_chunks=True).records
                 if isinstance(c, Chunk)][1]
    data = bytearray(path.read_bytes())
    at = data.find(struct.pack("<QQQ", start.message_start_time, start.message_end_time,
                               start.uncompressed_size)) + 16
    data[at:at + 8] = struct.pack("<Q", 1 << 40)
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptBagError, match="declares 1099511627776 bytes uncompressed"):
        BagReader(folder)
    assert damaged_chunks(path) == 1  # bag_recover drops it undecompressed
    assert recovery.main([str(folder)]) == 0
    assert 0 < BagReader(folder).message_count < total


def test_what_a_chunk_declares_is_judged_before_it_is_decompressed(monkeypatch) -> None:
    import lz4.frame
    import zstandard

    from fwgp_ros.bag import chunk_budget

    monkeypatch.setattr(chunk_budget, "MAX_CHUNK_BYTES", 1000)
    zstd = zstandard.ZstdCompressor().compress(b"x" * 2000)
    assert "declares 2000" in chunk_budget.problem("zstd", 10, len(zstd), zstd[:32])  # its frame
    assert chunk_budget.problem("zstd", 900, len(zstd), zstd[:32]) is not None
    small = zstandard.ZstdCompressor().compress(b"x" * 900)
    assert chunk_budget.problem("zstd", 900, len(small), small[:32]) is None
    unsized = lz4.frame.compress(b"x" * 2000, store_size=False)  # judged by its ratio
    assert chunk_budget.problem("lz4", 10, 3, unsized[:32]) is None
    assert "declares" in chunk_budget.problem("lz4", 10, 100, unsized[:32])
    assert "not zstd, lz4 or none" in chunk_budget.problem("brotli", 10, 10, b"")
    assert "does not parse" in chunk_budget.problem("zstd", 10, 10, b"junk")


def complete_chunk_messages(path: Path) -> int:
    """Messages in the chunks that lie wholly inside ``path`` (scanned independently)."""
    count = 0
    with path.open("rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        try:
            for record in records:
                if isinstance(record, Chunk):
                    count += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except Exception:  # the torn tail
            pass
    return count


def test_recovery_salvages_every_complete_chunk_of_a_torn_file(tmp_path) -> None:
    folder = tmp_path / "torn"
    writer = write_bag(folder, n=400, close=False)
    data = (folder / writer.file_name).read_bytes()  # as a SIGKILL leaves it: chunks, no end
    cut = (folder / writer.file_name)
    cut.write_bytes(data[: len(data) - 1000])  # and tear the last chunk too
    expected = complete_chunk_messages(cut)
    assert 0 < expected < 400 * len(PIPELINE_TYPES)
    with pytest.raises(MissingMetadataError):
        BagReader(folder)
    result = recover(folder)
    assert result.messages == expected
    assert result.lost is None  # a torn file has no statistics to count its losses by
    assert result.kept_original is not None and result.kept_original.exists()
    reader = BagReader(folder)
    assert reader.message_count == expected
    with Reader(folder) as bag:  # rosbags agrees
        assert sum(c.msgcount for c in bag.connections) == expected
    for k, type_name in enumerate(PIPELINE_TYPES):  # each topic: a prefix of what was written
        msgs = list(reader.messages([f"/topic_{k}"]))
        assert [m.data for m in msgs] == [serialize(sample(type_name, i))
                                          for i in range(len(msgs))]


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_bag_files_get_the_mode_open_gives_under_the_umask(tmp_path, umask) -> None:
    """A written and a recovered bag: every file 0666 less the umask, as rosbag2 writes them
    (0644 under the usual 022). metadata.yaml was 0600, unreadable to anyone but the recorder's
    user."""
    old = os.umask(umask)
    try:
        write_bag(tmp_path / "bag", n=20)
        torn = tmp_path / "torn"
        writer = write_bag(torn, n=400, close=False)
        cut = torn / writer.file_name
        cut.write_bytes(cut.read_bytes()[:-1000])
        recover(torn)
    finally:
        os.umask(old)
    for folder in (tmp_path / "bag", torn):
        assert stat.S_IMODE(folder.stat().st_mode) == 0o777 & ~umask
        names = sorted(p.name for p in folder.iterdir())
        assert "metadata.yaml" in names and any(n.endswith(".mcap") for n in names), names
        for path in folder.iterdir():
            assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, (
                f"{path}: {oct(stat.S_IMODE(path.stat().st_mode))}")


def playback_of(times_ms: list[float], names: list[str], **options: object) -> Playback:
    msgs = [BagMessage(t, "std_msgs/msg/String", T0 + round(ms * 1e6), 0, b"")
            for ms, t in zip(times_ms, names)]

    def read(selected: list[str]) -> list[BagMessage]:
        return [m for m in msgs if m.topic in selected]

    return Playback(read, set(names), msgs[0].log_time, msgs[-1].log_time,
                    ReplayOptions(**options))  # type: ignore[arg-type]


def test_replay_schedule_rate_offset_loop_selection_and_remap() -> None:
    times = [0.0, 10.0, 10.0, 30.0, 100.0]
    topics = ["/a", "/b", "/a", "/b", "/a"]
    plain = list(playback_of(times, topics))
    assert [d.at for d in plain] == pytest.approx([0.0, 0.01, 0.01, 0.03, 0.1])
    assert [d.topic for d in plain] == topics
    fast = list(playback_of(times, topics, rate=2.0))
    assert [d.at for d in fast] == pytest.approx([0.0, 0.005, 0.005, 0.015, 0.05])
    later = list(playback_of(times, topics, start_offset=0.01))
    assert [d.at for d in later] == pytest.approx([0.0, 0.0, 0.02, 0.09])
    only_b = list(playback_of(times, topics, topics=("/b",), remap={"/b": "/c"}))
    assert [d.topic for d in only_b] == ["/c", "/c"]
    assert [d.at for d in only_b] == pytest.approx([0.01, 0.03])
    looped = playback_of(times, topics, loop=True)
    first = [d for _, d in zip(range(12), looped)]
    assert [d.loop_index for d in first] == [0] * 5 + [1] * 5 + [2] * 2
    assert [d.at for d in first[5:10]] == pytest.approx([0.1, 0.11, 0.11, 0.13, 0.2])
    assert looped.bag_time(0.15) == T0 + 50_000_000
    with pytest.raises(ReplayError, match="not in the bag"):
        playback_of(times, topics, topics=("/x",))
    with pytest.raises(ReplayError, match="beyond"):
        playback_of(times, topics, start_offset=1.0)
    with pytest.raises(ReplayError, match="rate"):
        ReplayOptions(rate=0.0)
    assert parse_remaps(["/a:=/b", " /c := d "]) == {"/a": "/b", "/c": "d"}
    with pytest.raises(ReplayError, match="FROM:=TO"):
        parse_remaps(["/a=/b"])


def test_command_line_tools_give_one_line_errors_on_bad_bags(tmp_path) -> None:
    (tmp_path / "no_meta").mkdir()
    (tmp_path / "no_meta" / "x.mcap").write_bytes(b"")
    write_bag(tmp_path / "other")
    (tmp_path / "other" / "metadata.yaml").write_text(": : not yaml [")
    # The pipeline's topic names with the wrong types (issue 14: AttributeError tracebacks).
    writer = BagWriter(tmp_path / "wrong_schema")
    point, joints = "geometry_msgs/msg/PointStamped", "sensor_msgs/msg/JointState"
    for topic, type_name in (("/joint_states", point), ("/task_space/measured", point),
                             ("/task_space/desired", joints), ("/task_space/end_effector", point)):
        channel = writer.add_topic(topic, type_name, RELIABLE)
        for i in range(5):
            writer.write(channel, serialize(sample(type_name, i)), T0 + i, T0 + i, i + 1)
    writer.close()
    (tmp_path / "exists.npz").write_bytes(b"keep me")
    cases = [
        ("fwgp_ros.experiments.learn_offline", str(tmp_path / "wrong_schema"), "-o",
         str(tmp_path / "m.npz")),
        ("fwgp_ros.experiments.report", str(tmp_path / "wrong_schema"), "-o", str(tmp_path / "r")),
        ("fwgp_ros.experiments.learn_offline", str(tmp_path / "other"), "-o",
         str(tmp_path / "exists.npz")),
        ("fwgp_ros.bag.recovery", str(tmp_path / "missing")),
        ("fwgp_ros.bag.recovery", str(tmp_path / "no_meta")),
        ("fwgp_ros.experiments.learn_offline", str(tmp_path / "no_meta"), "-o",
         str(tmp_path / "m.npz")),
        ("fwgp_ros.experiments.learn_offline", str(tmp_path / "other"), "-o",
         str(tmp_path / "m.npz")),
        ("fwgp_ros.experiments.report", str(tmp_path / "other"), "-o", str(tmp_path / "r")),
        ("fwgp_ros.experiments.report", str(tmp_path / "missing"), "-o", str(tmp_path / "r")),
    ]
    # and a report asked for windows of no length
    cases.append(("fwgp_ros.experiments.report", str(tmp_path / "missing"), "-o", "x",
                  "--window", "0"))
    runs = run_python([("-m", *argv) for argv in cases], timeout=60)
    for argv, done in zip(cases, runs):
        assert done.returncode != 0, argv
        assert "Traceback" not in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert (tmp_path / "exists.npz").read_bytes() == b"keep me"
    assert runs[-1].returncode == 2 and "window" in runs[-1].stderr


def test_a_flipped_bit_in_a_finished_bag_is_found_and_the_original_kept(tmp_path, capsys) -> None:
    """Issue 14: one flipped bit in a chunk, and ``bag_recover`` said "intact; nothing to do"
    while learning and the report failed on the bag."""
    folder = tmp_path / "bag"
    write_bag(folder, n=400)
    total = BagReader(folder).message_count
    path = mcap_file(folder)
    data = bytearray(path.read_bytes())
    with path.open("rb") as f:  # a bit inside the (compressed) records of the third chunk
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    data[data.find(chunks[2].data) + len(chunks[2].data) // 2] ^= 0x10
    path.write_bytes(bytes(data))
    assert damaged_chunks(path) == 1
    assert recovery.main([str(folder)]) == 0
    out = capsys.readouterr().out
    assert "intact" not in out and "1 chunks fail their CRC" in out, out
    assert (folder / (path.name + ".damaged")).read_bytes() == bytes(data)
    recovered = BagReader(folder).message_count
    assert 0 < recovered < total
    lost = re.search(r"lost, by the file's own statistics: (.*)", out)
    assert lost is not None, out
    assert sum(int(n) for n in re.findall(r" (\d+)(?:,|$)", lost.group(1))) == total - recovered
    assert damaged_chunks(path) == 0


def test_one_forged_message_in_a_bag_is_skipped_and_counted_not_fatal(tmp_path, capsys) -> None:
    """The recorder keeps every message as it came, a forged one too: the offline tools skip
    and count what does not decode, as the nodes do, instead of refusing the whole bag."""
    from fwgp_ros.experiments import learn_offline, report
    from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST, forward_kinematics
    from fwgp_ros.ros.messages import joint_state, point_stamped, to_stamp

    writer = BagWriter(tmp_path / "bag")
    point, joints = "geometry_msgs/msg/PointStamped", "sensor_msgs/msg/JointState"
    topics = {name: writer.add_topic(name, kind, RELIABLE) for name, kind in (
        ("/joint_states", joints), ("/task_space/measured", point),
        ("/task_space/desired", point), ("/task_space/end_effector", point))}
    rng = np.random.default_rng(0)
    for i in range(300):
        t = 1.0 + 0.002 * i
        q = THETA_REST + rng.uniform(-0.1, 0.1, 7)
        x = forward_kinematics(q)
        at = T0 + i * 2_000_000
        for name, msg in (("/joint_states", joint_state(to_stamp(t), JOINT_NAMES, q)),
                          ("/task_space/measured", point_stamped(to_stamp(t), "wam_base", x)),
                          ("/task_space/desired", point_stamped(to_stamp(t), "wam_base", x)),
                          ("/task_space/end_effector", point_stamped(to_stamp(t), "wam_base",
                                                                     x))):
            writer.write(topics[name], serialize(msg), at, at, i + 1)
        if i == 100:  # 44 bytes of junk on two topics, as any publisher on the domain can send
            junk = b"\x00\x01\x00\x00" + b"\xff" * 40
            writer.write(topics["/joint_states"], junk, at + 1, at + 1, i + 1)
            writer.write(topics["/task_space/desired"], junk, at + 1, at + 1, i + 1)
    writer.close()
    assert learn_offline.main([str(tmp_path / "bag"), "-o", str(tmp_path / "m.npz")]) == 0
    assert "malformed 1," in capsys.readouterr().out
    assert report.main([str(tmp_path / "bag"), "-o", str(tmp_path / "r")]) == 0
    assert "skipped 1 messages that do not decode" in capsys.readouterr().err
