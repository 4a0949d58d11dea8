"""``bag_replay``: plays a bag onto its topics with the recorded timing, then exits.

The CDR bytes are published as they were recorded (no decoding), each on absolute wall-clock
deadlines from :class:`fwgp_ros.bag.replay.Playback` (rate factor, start offset, loop, topic
selection, remapping), with the QoS the recorded publishers offered. Optionally ``/clock``
carries the bag's time, for nodes running with ``use_sim_time``. Progress is logged every
``progress_period`` seconds; with ``loop`` it plays until SIGINT/SIGTERM.
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.bag.replay import Playback, ReplayError, ReplayOptions, parse_remaps
from fwgp_ros.parameters import WIRING, ParameterError, read_only
from fwgp_ros.ros import qos
from fwgp_ros.ros.bag_qos import replay_profile
from fwgp_ros.ros.message_types import message_class
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.runner import LoopingNode, run_node
from fwgp_ros.schemas.bag_replay import LIST_PARAMS, PARAMS
from fwgp_ros.signals import StopFlag

SERVICE_PERIOD = 0.1  # s between passes of the executor (parameter services)
ACK_TIMEOUT = Duration(seconds=1.0)


class BagReplayNode(LoopingNode):
    def __init__(self) -> None:
        super().__init__("bag_replay")
        p = declare(self, PARAMS)
        self.p = p
        lists = {name: self.declare_parameter(
            name, Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(description=text, read_only=True,
                                additional_constraints=read_only(WIRING))).value or []
            for name, text in LIST_PARAMS.items()}
        if not p["bag"]:
            raise ParameterError("parameter 'bag': give the bag folder to play")
        try:
            self.reader = BagReader(p["bag"])
            options = ReplayOptions(p["rate"], p["start_offset"], p["loop"],
                                    tuple(lists["topics"]), parse_remaps(lists["remap"]))
            self.playback = Playback(self.reader.messages, self.reader.topics,
                                     self.reader.start_ns, self.reader.end_ns, options)
            classes = {t: message_class(self.reader.topics[t].type) for t in self.playback.topics}
        except (BagError, ReplayError) as exc:
            raise ParameterError(f"parameter 'bag' = {p['bag']!r}: {exc}") from exc
        if p["publish_clock"] and "/clock" in classes:
            self.get_logger().warn("the bag's own /clock is not played: publish_clock is set")
            del classes["/clock"]
            self.playback.topics.remove("/clock")
        self.pubs: dict[str, Publisher] = {}
        for topic, cls in classes.items():
            out = self.playback.output_topic(topic)
            profile = replay_profile(self.reader.topics[topic].offered_qos, p["queue_depth"])
            self.pubs[out] = self.create_publisher(cls, out, profile)
        self.clock_pub = (self.create_publisher(Clock, "/clock", qos.STREAM_PUB)
                          if p["publish_clock"] else None)
        self.played = 0
        self.get_logger().info(
            f"playing {self.reader.folder} ({self.reader.message_count} messages, "
            f"{self.reader.duration:.3f} s) at rate {p['rate']:g}"
            f"{', looping' if p['loop'] else ''}: {sorted(self.pubs)}")

    def wait_for_subscribers(self, stop: StopFlag) -> None:
        give_up = time.monotonic() + self.p["wait_for_subscribers"]
        while not stop.is_set() and time.monotonic() < give_up:
            if all(pub.get_subscription_count() > 0 for pub in self.pubs.values()):
                return
            stop.wait(0.05)
        missing = [t for t, pub in self.pubs.items() if pub.get_subscription_count() == 0]
        if missing:
            self.get_logger().warn(f"no subscriber on {missing}; playing anyway")

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        if self.p["wait_for_subscribers"] > 0:
            self.wait_for_subscribers(stop)
        stop.wait(self.p["delay"])
        start = time.monotonic()
        try:
            self.play(executor, stop, start)
        except BagError as exc:  # damage further into the bag than opening could see
            self.get_logger().fatal(str(exc))
            raise SystemExit(1) from None

    def play(self, executor: SingleThreadedExecutor, stop: StopFlag, start: float) -> None:
        clock_period = 1.0 / self.p["clock_rate_hz"]
        clock_due = start if self.clock_pub else float("inf")
        progress_due = start + self.p["progress_period"]
        serve_due = start
        total = self.playback.pass_duration
        for due in self.playback:
            target = start + due.at
            while (now := time.monotonic()) < target:
                if now >= clock_due:
                    self.publish_clock(now - start)
                    clock_due += clock_period * max(1, int((now - clock_due) / clock_period) + 1)
                if now >= progress_due:
                    progress_due = now + self.p["progress_period"]
                    self.get_logger().info(
                        f"pass {due.loop_index + 1}: {(now - start) - due.loop_index * total:.1f}"
                        f"/{total:.1f} s, {self.played} messages")
                if now >= serve_due:
                    serve_due = now + SERVICE_PERIOD
                    executor.spin_once(timeout_sec=0.0)
                if stop.wait(max(0.0, min(target, clock_due, progress_due, serve_due) - now)):
                    return
            self.pubs[due.topic].publish(due.message.data)
            self.played += 1
            if stop.is_set():
                return
        for pub in self.pubs.values():
            pub.wait_for_all_acked(ACK_TIMEOUT)
        self.get_logger().info(f"finished: {self.played} messages in "
                               f"{time.monotonic() - start:.3f} s")

    def publish_clock(self, elapsed: float) -> None:
        assert self.clock_pub is not None
        sec, nanosec = divmod(self.playback.bag_time(elapsed), 1_000_000_000)
        self.clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))


def main(args: list[str] | None = None) -> int:
    return run_node(BagReplayNode, "bag_replay", args)


if __name__ == "__main__":
    raise SystemExit(main())
