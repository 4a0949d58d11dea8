"""A loop node's publisher that a composed loop (:mod:`fwgp_ros.ros.composed`) can short-cut.

Every message still goes out on DDS, for the processes and tools outside; a composed loop adds
the callbacks of the nodes in its own process that take the topic, which then get the same
message object at once, without serialisation (they must not modify it), and may hold the DDS
copies until the end of its pass, so that publishing them costs the state → torque path
nothing. Outside a composed loop the outlet is the publisher. A local callback that raises
ends the loop, as the same error in a node's own process would end that node (fail fast:
no loop goes on with one of its nodes half-updated).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.publisher import Publisher


class Outlet:
    """``publish`` to every in-process subscriber in ``local``, and on DDS (at once, or at
    :meth:`flush` while :meth:`hold` is on)."""

    __slots__ = ("held", "local", "publisher")

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher
        self.local: list[Callable[[Any], None]] = []
        self.held: list[Any] | None = None

    @property
    def topic_name(self) -> str:
        """The fully qualified topic (namespace applied)."""
        return self.publisher.topic_name

    @property
    def msg_type(self) -> Any:
        return self.publisher.msg_type

    def hold(self) -> None:
        """From now on, DDS copies wait for :meth:`flush`."""
        self.held = []

    def publish(self, msg: Any) -> None:
        for callback in self.local:
            callback(msg)
        if self.held is None:
            self.publisher.publish(msg)
        else:
            self.held.append(msg)

    def flush(self) -> None:
        """Publish the held DDS copies, in their order."""
        assert self.held is not None
        held, self.held = self.held, []  # a publish that raises sends none of them twice
        for msg in held:
            self.publisher.publish(msg)
