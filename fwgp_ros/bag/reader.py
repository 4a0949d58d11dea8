"""Read a rosbag2 MCAP bag folder, turning every way it can be broken into one clear error.

Opening checks everything that can be checked without reading the messages: the folder and its
metadata.yaml (within a YAML budget), the files it lists, the MCAP magic at both ends (a missing
end magic means the recorder never finished, see :mod:`fwgp_ros.bag.recovery`), the summary and
what its chunks declare (:mod:`fwgp_ros.bag.chunk_budget`). Reading the
messages checks the chunk CRCs; damage there is a :class:`CorruptBagError` too.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.summary import Summary

from fwgp_ros.bag import chunk_budget
from fwgp_ros.bag.errors import BagError, CorruptBagError, EmptyBagError, TruncatedBagError
from fwgp_ros.bag.metadata import BagInfo, Offer, load_offers, read_metadata

MAGIC = b"\x89MCAP0\r\n"
# What the mcap library and its decompressors raise on bytes that are not valid MCAP.
DECODE_ERRORS: tuple[type[Exception], ...] = (
    McapError, struct.error, ValueError, EOFError, KeyError, zlib.error, RuntimeError,
    zstandard.ZstdError,
)


@dataclass(frozen=True)
class BagTopic:
    name: str
    type: str
    message_count: int
    offered_qos: list[Offer]
    type_hash: str


@dataclass(frozen=True, slots=True)
class BagMessage:
    topic: str
    type: str
    log_time: int  # ns, when the recorder received it
    publish_time: int  # ns, the publisher's source time
    data: bytes  # CDR


class BagReader:
    """The bag in ``folder``; raises a :class:`BagError` subclass if it cannot be read."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if not self.folder.exists():
            raise BagError(f"{self.folder}: no such bag folder")
        if not self.folder.is_dir():
            raise BagError(f"{self.folder}: a bag is a folder holding metadata.yaml and the "
                           f"MCAP file, not a single file")
        self.metadata: BagInfo = read_metadata(self.folder)
        self.files = [self.folder / Path(f).name for f in self.metadata.files]
        summaries = [self._open_summary(path) for path in self.files]
        self.topics = self._topics(summaries)
        self.message_count = sum(t.message_count for t in self.topics.values())
        if self.message_count == 0:
            raise EmptyBagError(f"{self.folder}: the bag holds no messages")
        stats = [s.statistics for s in summaries if s.statistics and s.statistics.message_count]
        self.start_ns = min(s.message_start_time for s in stats)
        self.end_ns = max(s.message_end_time for s in stats)

    def require(self, topic: str, type_name: str) -> None:
        """BagError unless ``topic`` is in the bag as ``type_name``: a tool that reads a topic
        says so in one line instead of failing on a message of another type."""
        if topic not in self.topics:
            raise BagError(f"{self.folder}: no {topic} in the bag (it has {sorted(self.topics)})")
        if self.topics[topic].type != type_name:
            raise BagError(f"{self.folder}: {topic} is recorded as {self.topics[topic].type}, "
                           f"expected {type_name}")

    @property
    def duration(self) -> float:
        """Seconds from the first to the last message."""
        return 1e-9 * (self.end_ns - self.start_ns)

    def _open_summary(self, path: Path) -> Summary:
        if not path.is_file():
            raise CorruptBagError(f"{self.folder}: metadata.yaml lists {path.name}, which is "
                                  f"missing")
        size = path.stat().st_size
        if size == 0:
            raise EmptyBagError(f"{path}: the file is empty (0 bytes)")
        with path.open("rb") as f:
            head = f.read(len(MAGIC))
            f.seek(max(0, size - len(MAGIC)))
            tail = f.read(len(MAGIC))
            if head != MAGIC:
                raise CorruptBagError(f"{path}: not an MCAP file (bad magic {head[:8]!r})")
            if tail != MAGIC or size < 2 * len(MAGIC):
                raise TruncatedBagError(f"{path}: the file ends early (recorder killed?); "
                                        f"`bag_recover {self.folder}` salvages its chunks")
            f.seek(0)
            try:
                summary = make_reader(f).get_summary()
            except DECODE_ERRORS as exc:
                raise CorruptBagError(f"{path}: corrupt MCAP summary ({_one_line(exc)})") from exc
            if summary is None or summary.statistics is None:
                raise CorruptBagError(f"{path}: the MCAP file has no summary statistics; "
                                      f"`bag_recover {self.folder}` rebuilds it")
            if summary.statistics.chunk_count > len(summary.chunk_indexes):
                raise CorruptBagError(f"{path}: chunks without an index, which cannot be judged "
                                      f"before they are decompressed; `bag_recover "
                                      f"{self.folder}` rebuilds the index")
            for index in summary.chunk_indexes:
                why = (chunk_budget.too_large(index.uncompressed_size)
                       or chunk_budget.indexed_chunk_problem(f, index.chunk_start_offset))
                if why:
                    raise CorruptBagError(f"{path}: the chunk at byte {index.chunk_start_offset} "
                                          f"is not read: {why}")
        return summary

    def _topics(self, summaries: list[Summary]) -> dict[str, BagTopic]:
        listed = {t.name: t for t in self.metadata.topics}
        topics: dict[str, BagTopic] = {}
        for summary in summaries:
            assert summary.statistics is not None
            counts = summary.statistics.channel_message_counts
            for cid, channel in summary.channels.items():
                schema = summary.schemas.get(channel.schema_id)
                if channel.message_encoding != "cdr" or schema is None:
                    raise CorruptBagError(f"{self.folder}: topic {channel.topic} is not a ROS 2 "
                                          f"CDR channel with a schema")
                previous = topics.get(channel.topic)
                entry = listed.get(channel.topic)
                offers = load_offers(channel.metadata.get("offered_qos_profiles", ""))
                topics[channel.topic] = BagTopic(
                    channel.topic, schema.name,
                    counts.get(cid, 0) + (previous.message_count if previous else 0),
                    offers or (entry.offered_qos if entry else []),
                    channel.metadata.get("topic_type_hash", entry.type_hash if entry else ""))
        return topics

    def messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """Messages on ``topics`` (all if None) in log-time order; CorruptBagError on damage."""
        wanted = None if topics is None else list(topics)
        count = 0
        for path in self.files:
            try:
                with path.open("rb") as f:
                    reader = make_reader(f, validate_crcs=True)
                    for schema, channel, message in reader.iter_messages(topics=wanted):
                        count += 1
                        yield BagMessage(channel.topic, schema.name if schema else "",
                                         message.log_time, message.publish_time, message.data)
            except DECODE_ERRORS as exc:
                raise CorruptBagError(f"{path}: corrupt data after {count} messages "
                                      f"({_one_line(exc)})") from exc

    def __repr__(self) -> str:
        return f"BagReader({str(self.folder)!r}: {self.message_count} messages)"


def _one_line(exc: Any) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
