"""``mcap_recorder``: records topics, as they arrive in CDR, into a rosbag2 MCAP bag folder.

Topics: the ``topics`` parameter, or, when it is unset, every topic discovered in the node's
namespace plus ``global_topics`` (``/clock``, ``/diagnostics``), including topics that appear
later. Each topic is subscribed with a QoS that matches all its publishers at the time (see
:mod:`fwgp_ros.ros.bag_qos`) and a queue of ``queue_depth`` messages. SIGINT or SIGTERM
finish the bag (last chunk, summary, metadata.yaml); after a SIGKILL, ``bag_recover``.

The recorder is one of several processes sharing two cores at 500 Hz, so it stays out of the
executor's per-callback path (≈ 0.3 ms each, docs/benchmarks.md): its raw subscriptions sit in
a callback group that the executor never waits on, and its own loop, ``rate_hz`` times a
second, takes everything queued on every subscription in one go and appends the bytes to the bag.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from fwgp_ros.bag.errors import BagError, UnknownTypeError
from fwgp_ros.bag.writer import BagWriter
from fwgp_ros.parameters import WIRING, ParameterError, read_only
from fwgp_ros.ros.bag_qos import matches, offer_of, recording_profile
from fwgp_ros.ros.message_types import message_class
from fwgp_ros.ros.messages import diagnostic_status
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import DrainedByOwner
from fwgp_ros.ros.runner import LoopingNode, run_node
from fwgp_ros.schemas.mcap_recorder import LIST_PARAMS, PARAMS
from fwgp_ros.signals import StopFlag
from fwgp_ros.timing import DeadlineClock, LoopStats

SERVICE_PERIOD = 0.1  # s between passes of the executor (parameter services)


@dataclass
class _Recorded:
    sub: Subscription
    channel: int
    qos: QoSProfile
    publishers: set[bytes] = field(default_factory=set)
    messages: int = 0
    last_sequence: int = 0
    sequence_gaps: int = 0


class McapRecorderNode(LoopingNode):
    def __init__(self) -> None:
        super().__init__("mcap_recorder")
        p = declare(self, PARAMS)
        self.p = p
        topics = self.declare_parameter(
            "topics", Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description=LIST_PARAMS["topics"], read_only=True,
                                additional_constraints=read_only(WIRING))).value
        self.configured = {self.resolve_topic_name(t) for t in topics or []}
        self.excluded = set(p["exclude_topics"])
        self.global_topics = set(p["global_topics"])
        output = p["output"] or f"fwgp_bag_{time.strftime('%Y_%m_%d-%H_%M_%S')}"
        try:
            self.writer = BagWriter(Path(output), p["compression"], p["chunk_size"])
        except BagError as exc:
            raise ParameterError(f"parameter 'output': {exc}") from exc
        self.group = DrainedByOwner()
        self.recorded: dict[str, _Recorded] = {}
        self.skipped: set[str] = set()
        self.stats = LoopStats(1.0 / p["rate_hz"])
        self.max_batch = 0
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        what = sorted(self.configured) if self.configured else "every topic found"
        self.get_logger().info(f"recording {what} into {self.writer.folder}")

    # discovery ---------------------------------------------------------------------------
    def wanted(self, topic: str) -> bool:
        if self.configured:
            return topic in self.configured
        if topic in self.excluded or any(part.startswith("_") for part in topic.split("/")):
            return False
        ns = self.get_namespace().rstrip("/")
        return topic.startswith(ns + "/") or topic in self.global_topics

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.recorded or topic in self.skipped or not self.wanted(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: nothing to record, type may be unknown
            if len(self.recorded) >= self.p["max_topics"]:
                self.skip(topic, f"already {len(self.recorded)} topics (max_topics)", "max_topics")
            elif len(types) != 1:
                self.skip(topic, f"it carries {types}", "types")
            else:
                self.subscribe(topic, types[0], publishers)
        for topic, rec in self.recorded.items():
            for pub in self.get_publishers_info_by_topic(topic):
                gid = bytes(pub.endpoint_gid)
                if gid not in rec.publishers:
                    rec.publishers.add(gid)
                    if not matches(rec.qos, pub.qos_profile):
                        self.throttled(
                            "error",
                            f"{topic}: new publisher {pub.node_namespace}/{pub.node_name} offers "
                            f"{_describe(pub.qos_profile)}, which the recording subscription "
                            f"({_describe(rec.qos)}) does not match: its messages are missed",
                            key="qos mismatch")

    def skip(self, topic: str, reason: str, kind: str) -> None:
        """Never look at ``topic`` again; say why, at most once a second per ``kind`` of
        reason (a flood of topics must not hide another reason)."""
        self.skipped.add(topic)
        self.throttled("error", f"not recording {topic}: {reason}", key=f"not recording {kind}")

    def subscribe(self, topic: str, type_name: str, publishers: list[Any]) -> None:
        try:
            cls = message_class(type_name)
            channel = self.writer.add_topic(topic, type_name,
                                            [offer_of(p.qos_profile) for p in publishers])
        except UnknownTypeError as exc:
            self.skip(topic, str(exc), "type")
            return
        qos = recording_profile(publishers, self.p["queue_depth"])
        sub = self.create_subscription(cls, topic, _taken_by_drain, qos,
                                       callback_group=self.group, raw=True)
        self.recorded[topic] = _Recorded(sub, channel, qos,
                                         {bytes(p.endpoint_gid) for p in publishers})
        self.get_logger().info(f"recording {topic} ({type_name}, {_describe(qos)})")

    # recording ---------------------------------------------------------------------------
    def drain(self) -> None:
        """Append every queued message of every topic to the bag (the hot path)."""
        write = self.writer.write
        for rec in self.recorded.values():
            sub = rec.sub
            taken = 0
            single = len(rec.publishers) == 1  # sequence numbers are per publisher
            with sub.handle:
                while (item := sub.handle.take_message(sub.msg_type, True)) is not None:
                    data, info = item
                    seq = info["publication_sequence_number"] or 0
                    write(rec.channel, data, info["received_timestamp"] or time.time_ns(),
                          info["source_timestamp"], seq & 0xFFFFFFFF)
                    if single and seq > rec.last_sequence + 1 and rec.last_sequence:
                        rec.sequence_gaps += seq - rec.last_sequence - 1
                    rec.last_sequence = seq
                    taken += 1
            rec.messages += taken
            if taken > self.max_batch:
                self.max_batch = taken

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        clock = DeadlineClock(1.0 / self.p["rate_hz"])
        now = time.monotonic()
        discover_due = serve_due = now
        diag_due = now + self.p["diagnostics_period"]
        try:
            while not stop.wait(max(0.0, clock.remaining())):
                slot = clock.deadline
                clock.advance()
                started = self.stats.tick_started()
                self.drain()
                self.stats.tick_finished(started, slot)
                now = time.monotonic()
                if now >= discover_due:
                    discover_due = now + self.p["discovery_period"]
                    self.discover()
                if now >= serve_due:
                    serve_due = now + SERVICE_PERIOD
                    executor.spin_once(timeout_sec=0.0)
                if now >= diag_due:
                    diag_due = now + self.p["diagnostics_period"]
                    self.publish_diagnostics()
            self.drain()
        finally:
            info = self.writer.close()
            self.get_logger().info(
                f"closed {self.writer.folder}: {info.message_count} messages on "
                f"{len(info.topics)} topics")

    def publish_diagnostics(self) -> None:
        figures: dict[str, float | int | str] = dict(self.stats.summary())
        gapped = {t: r.sequence_gaps for t, r in self.recorded.items() if r.sequence_gaps}
        gaps = sum(gapped.values())
        figures.update({
            "topics": len(self.recorded),
            "topics_skipped": len(self.skipped),
            "messages": sum(r.messages for r in self.recorded.values()),
            "max_batch": self.max_batch,
            "sequence_gaps": gaps,
            "bag_bytes": self.writer.bytes_written,
        })
        problems = []
        if self.max_batch > self.p["queue_depth"] // 2:
            problems.append(f"a queue was {self.max_batch}/{self.p['queue_depth']} full")
        if gaps:
            where = ", ".join(f"{n} on {t}" for t, n in sorted(gapped.items()))
            problems.append(f"{gaps} messages missed (publisher sequence gaps: {where})")
        self.max_batch = 0
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(f"{self.get_fully_qualified_name()}: loop",
                                        self.get_name(), figures, problems)]
        self._pub_diag.publish(msg)


def _taken_by_drain(_msg: bytes) -> None:
    """Never called: the subscriptions' group is not executed, the loop takes their messages."""


def _describe(qos: QoSProfile) -> str:
    reliability = "reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best effort"
    latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    return f"{reliability}{', transient local' if latched else ''}"


def main(args: list[str] | None = None) -> int:
    return run_node(McapRecorderNode, "mcap_recorder", args)


if __name__ == "__main__":
    raise SystemExit(main())
