"""When and where each message of a bag is played: timing, rate, start offset, loop, topic
selection and remapping, as pure functions of the bag's log times (no ROS, no clock).

A message logged at t is due ``(t − t₀ − offset) / rate`` seconds after playback started, t₀
being the bag's first log time; messages before the offset are skipped. With ``loop``, pass k
starts where pass k − 1 ended, so the streams run on without a gap or a jump in rate.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

from fwgp_ros.bag.reader import BagMessage


class ReplayError(ValueError):
    """Replay options that cannot be honoured."""


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``["/from:=/to", ...]`` as a mapping; ReplayError on a malformed entry."""
    remaps: dict[str, str] = {}
    for item in items:
        source, sep, target = item.partition(":=")
        if not sep or not source.strip() or not target.strip():
            raise ReplayError(f"remap {item!r} is not of the form FROM:=TO")
        remaps[source.strip()] = target.strip()
    return remaps


@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0
    start_offset: float = 0.0  # s of bag time skipped at the start
    loop: bool = False
    topics: tuple[str, ...] = ()  # empty: every topic
    remap: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.rate > 0 or self.rate == float("inf"):
            raise ReplayError(f"rate must be a finite number > 0, got {self.rate}")
        if not self.start_offset >= 0:
            raise ReplayError(f"start offset must be >= 0 s, got {self.start_offset}")


@dataclass(frozen=True, slots=True)
class Due:
    at: float  # s after playback started
    topic: str  # the topic to publish on (after remapping)
    message: BagMessage
    loop_index: int


class Playback:
    """The bag's schedule. ``messages`` re-reads the bag (in log-time order) for each pass."""

    def __init__(
        self,
        messages: Callable[[list[str]], Iterable[BagMessage]],
        bag_topics: Iterable[str],
        start_ns: int,
        end_ns: int,
        options: ReplayOptions,
    ) -> None:
        known = set(bag_topics)
        unknown = [t for t in options.topics if t not in known]
        if unknown:
            raise ReplayError(f"topics {unknown} are not in the bag (it has {sorted(known)})")
        unknown = [t for t in options.remap if t not in known]
        if unknown:
            raise ReplayError(f"remapped topics {unknown} are not in the bag")
        self.topics = list(options.topics) or sorted(known)
        self.options = options
        self._messages = messages
        self.first_ns = start_ns + round(options.start_offset * 1e9)
        if self.first_ns > end_ns:
            raise ReplayError(f"start offset {options.start_offset} s is beyond the bag's "
                              f"{1e-9 * (end_ns - start_ns):.3f} s")
        self.end_ns = end_ns

    @property
    def pass_duration(self) -> float:
        """Wall seconds one pass takes."""
        return 1e-9 * (self.end_ns - self.first_ns) / self.options.rate

    def output_topic(self, topic: str) -> str:
        return self.options.remap.get(topic, topic)

    def bag_time(self, elapsed: float) -> int:
        """The bag time [ns] that ``elapsed`` wall seconds into playback correspond to."""
        span = self.end_ns - self.first_ns
        offset = round(elapsed * self.options.rate * 1e9)
        if self.options.loop and span > 0:
            offset %= span
        return self.first_ns + min(offset, span)

    def __iter__(self) -> Iterator[Due]:
        rate = self.options.rate
        loop_index = 0
        while True:
            pass_start = loop_index * self.pass_duration
            for message in self._messages(self.topics):
                if message.log_time < self.first_ns:
                    continue
                at = pass_start + 1e-9 * (message.log_time - self.first_ns) / rate
                yield Due(at, self.output_topic(message.topic), message, loop_index)
            if not self.options.loop or self.pass_duration <= 0:
                return
            loop_index += 1

