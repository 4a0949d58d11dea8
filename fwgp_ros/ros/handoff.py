"""A loop node's publisher that a composed loop (:mod:`fwgp_ros.ros.composed`) can short-cut.

Every message still goes out on DDS, for the processes and tools outside; a composed loop adds
the callbacks of the nodes in its own process that take the topic, which then get the same
message object at once, without serialisation (they must not modify it). Outside a composed
loop the list is empty and the outlet is the publisher.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.publisher import Publisher


class Outlet:
    """``publish`` on DDS, then to every in-process subscriber in ``local``."""

    __slots__ = ("local", "publisher")

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher
        self.local: list[Callable[[Any], None]] = []

    @property
    def topic_name(self) -> str:
        """The fully qualified topic (namespace applied)."""
        return self.publisher.topic_name

    @property
    def msg_type(self) -> Any:
        return self.publisher.msg_type

    def publish(self, msg: Any) -> None:
        self.publisher.publish(msg)
        for callback in self.local:
            callback(msg)
