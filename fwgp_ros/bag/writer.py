"""Write a rosbag2 bag folder: one chunked MCAP file (ROS 2 profile) plus ``metadata.yaml``.

Laid out as rosbag2's MCAP storage plugin does it, so ``ros2 bag``, rosbags and Foxglove read
it: the header's profile is ``ros2``; one schema per type (``ros2msg``, the full definition);
one channel per topic (``cdr``, with ``offered_qos_profiles`` and ``topic_type_hash``); message
log time = receive time, publish time = the publisher's source time; a ``rosbag2`` metadata
record and ``metadata.yaml`` at the end.

Every completed chunk is handed to the kernel at once, so a recorder killed with SIGKILL loses
only the chunk it was filling (see :mod:`fwgp_ros.bag.recovery`); ``write`` does no more than
append to that chunk, as it runs once per recorded message.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from fwgp_ros.bag import definitions
from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.metadata import (
    BagInfo,
    Offer,
    TopicEntry,
    dump_offers,
    to_yaml,
    write_metadata,
)

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 64 * 1024
LIBRARY = "fwgp_ros bag writer"


class _FlushingFile:
    """A file whose every write reaches the kernel: mcap writes once per finished chunk."""

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f

    def write(self, data: bytes) -> int:
        n = self._f.write(data)
        self._f.flush()
        return n

    def tell(self) -> int:
        return self._f.tell()

    def close(self) -> None:
        self._f.close()


class BagWriter:
    """Creates ``folder`` (which must not exist yet) and records into ``file_name``, by default
    ``<folder name>_0.mcap`` as rosbag2 names it."""

    def __init__(
        self,
        folder: str | os.PathLike[str],
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        file_name: str | None = None,
    ) -> None:
        if compression not in COMPRESSION:
            raise BagError(f"compression {compression!r} is not one of {sorted(COMPRESSION)}")
        if chunk_size < 1:
            raise BagError(f"chunk size must be >= 1 byte, got {chunk_size}")
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True)
        except FileExistsError as exc:
            raise BagError(f"{self.folder} already exists; bags are never overwritten") from exc
        except OSError as exc:
            raise BagError(f"cannot create {self.folder}: {exc.strerror}") from exc
        self.file_name = file_name or f"{self.folder.name}_0.mcap"
        self._file = _FlushingFile(open(self.folder / self.file_name, "wb"))
        self._mcap = Writer(self._file, chunk_size=chunk_size,  # type: ignore[arg-type]
                            compression=COMPRESSION[compression])
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: dict[int, TopicEntry] = {}
        self._counts: dict[int, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self.closed = False

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos: list[Offer],
        definition: str | None = None,
        type_hash: str | None = None,
    ) -> int:
        """Register a topic; returns its channel id for :meth:`write`.

        ``definition`` and ``type_hash`` default to the installed package's (UnknownTypeError if
        it is not installed); recovery passes the ones the damaged bag carried.
        """
        type_name = definitions.normalized(type_name)
        if definition is None:
            definition = definitions.full_definition(type_name)
        if type_hash is None:
            type_hash = definitions.type_hash(type_name)
        schema = self._schemas.get(type_name)
        if schema is None:
            schema = self._mcap.register_schema(type_name, "ros2msg", definition.encode())
            self._schemas[type_name] = schema
        channel = self._mcap.register_channel(
            name, "cdr", schema,
            {"offered_qos_profiles": dump_offers(offered_qos), "topic_type_hash": type_hash})
        self.topics[channel] = TopicEntry(name, type_name, offered_qos, type_hash)
        self._counts[channel] = 0
        return channel

    def write(
        self, channel: int, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int = 0
    ) -> None:
        """Append one CDR message (the hot path: no copies, no decoding)."""
        self._mcap.add_message(channel, log_time_ns, data, publish_time_ns, sequence)
        self._counts[channel] += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    def info(self) -> BagInfo:
        topics = [TopicEntry(t.name, t.type, t.offered_qos, t.type_hash, self._counts[c])
                  for c, t in self.topics.items()]
        start = self._start_ns or 0
        return BagInfo([self.file_name], start, max(self._end_ns, start), topics)

    def close(self) -> BagInfo:
        """Finish the MCAP file (last chunk, indexes, summary) and write metadata.yaml."""
        if self.closed:
            return self.info()
        info = self.info()
        serialized: dict[str, Any] = info.to_dict()["rosbag2_bagfile_information"]
        self._mcap.add_metadata("rosbag2", {
            "serialized_metadata": to_yaml(serialized)})
        self._mcap.finish()
        self._file.close()
        write_metadata(self.folder, info)
        self.closed = True
        return info
