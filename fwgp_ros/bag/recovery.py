"""``bag_recover``: rebuild a bag whose recorder died (SIGKILL, power loss) from its chunks.

Such a file has its header and every chunk completed before the kill, then a torn tail; it
lacks the summary, the end magic and metadata.yaml. Reading it front to back recovers every
complete chunk (a chunk whose CRC fails is skipped and counted); the messages are rewritten,
with the schemas and channel metadata the file itself carries, into a finished MCAP file, and
metadata.yaml is generated from it. The damaged original is always kept beside it, as
``*.torn`` (no footer) or ``*.damaged`` (a finished file with chunks that fail their CRC). A
finished bag is checked chunk by chunk before it is called intact.

    bag_recover BAG_FOLDER
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Chunk, Footer, Header, Message, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from fwgp_ros.bag import chunk_budget
from fwgp_ros.bag.errors import (
    BagError,
    CorruptBagError,
    EmptyBagError,
    MissingMetadataError,
    TruncatedBagError,
)
from fwgp_ros.bag.metadata import load_offers, read_metadata
from fwgp_ros.bag.reader import DECODE_ERRORS, MAGIC, BagReader
from fwgp_ros.bag.writer import BagWriter

WORK_DIR = ".recovery"


@dataclass
class Recovery:
    """What a recovery salvaged."""

    file: Path
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    torn_bytes: int = 0  # bytes after the last complete record
    topics: dict[str, int] = field(default_factory=dict)
    kept_original: Path | None = None
    # messages lost per topic, from the statistics of a finished file (None: a torn file has
    # none, so what its tail held is unknown)
    lost: dict[str, int] | None = None


def mcap_file(folder: Path) -> Path:
    """The bag's MCAP file: the one metadata.yaml names, else the only ``*.mcap`` in it."""
    try:
        return folder / Path(read_metadata(folder).files[0]).name
    except (MissingMetadataError, CorruptBagError):
        found = sorted(folder.glob("*.mcap"))
        if len(found) != 1:
            raise BagError(f"{folder}: expected one .mcap file without a usable metadata.yaml, "
                           f"found {len(found)}") from None
        return found[0]


class _Salvage:
    """Copies the records of a damaged file into a writer, mapping its schema/channel ids."""

    def __init__(self, writer: BagWriter, result: Recovery) -> None:
        self.writer = writer
        self.result = result
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, int] = {}  # old channel id -> new
        self.topic_of: dict[int, str] = {}

    def take(self, record: object) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel) and record.id not in self.channels:
            schema = self.schemas.get(record.schema_id)
            if schema is None:
                raise CorruptBagError(f"{self.result.file}: channel {record.topic} before its "
                                      f"schema")
            self.channels[record.id] = self.writer.add_topic(
                record.topic, schema.name,
                load_offers(record.metadata.get("offered_qos_profiles", "")),
                definition=schema.data.decode(errors="replace"),
                type_hash=record.metadata.get("topic_type_hash", ""))
            self.topic_of[record.id] = record.topic
        elif isinstance(record, Message) and record.channel_id in self.channels:
            self.writer.write(self.channels[record.channel_id], record.data, record.log_time,
                              record.publish_time, record.sequence)
            topic = self.topic_of[record.channel_id]
            self.result.topics[topic] = self.result.topics.get(topic, 0) + 1
            self.result.messages += 1


def recover(folder: str | os.PathLike[str]) -> Recovery:
    """Rewrite the bag in ``folder`` from every complete chunk; BagError if nothing is left."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BagError(f"{folder}: no such bag folder")
    source = mcap_file(folder)
    if not source.is_file() or source.stat().st_size == 0:
        raise EmptyBagError(f"{source}: missing or empty (0 bytes): nothing to recover")
    with source.open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise CorruptBagError(f"{source}: not an MCAP file (bad magic)")
    result = Recovery(source)
    work = folder / WORK_DIR
    shutil.rmtree(work, ignore_errors=True)  # a previous attempt that died
    writer = BagWriter(work, file_name=source.name)
    salvage = _Salvage(writer, result)
    size = source.stat().st_size
    finished = False
    counts: dict[int, int] | None = None
    with source.open("rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        last_good = len(MAGIC)
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except DECODE_ERRORS:
                break  # the torn tail
            last_good = f.tell()
            if isinstance(record, Header) and record.profile != "ros2":
                raise CorruptBagError(f"{source}: MCAP profile {record.profile!r} is not ros2")
            if isinstance(record, Chunk):
                inner = _decoded(record)
                if inner is None:
                    result.bad_chunks += 1
                    continue
                result.chunks += 1
                for item in inner:
                    salvage.take(item)
            elif isinstance(record, Footer):
                finished = True
                break
            else:
                if isinstance(record, Statistics):
                    counts = record.channel_message_counts
                salvage.take(record)
        result.torn_bytes = 0 if finished else size - last_good
        if counts is not None:
            expected: dict[str, int] = {}
            for channel, count in counts.items():
                topic = salvage.topic_of.get(channel, f"channel {channel}")
                expected[topic] = expected.get(topic, 0) + count
            result.lost = {t: n - result.topics.get(t, 0) for t, n in expected.items()
                           if n > result.topics.get(t, 0)}
    if result.messages == 0:
        writer.close()
        shutil.rmtree(work, ignore_errors=True)
        raise EmptyBagError(f"{source}: no complete chunk with messages to recover")
    writer.close()
    kept = _free_name(source.with_name(source.name + (".damaged" if finished else ".torn")))
    os.replace(source, kept)  # the original is never lost, whatever was wrong with it
    result.kept_original = kept
    os.replace(work / source.name, source)
    os.replace(work / "metadata.yaml", folder / "metadata.yaml")
    shutil.rmtree(work, ignore_errors=True)
    return result


def _free_name(path: Path) -> Path:
    """``path``, or ``path.1``, ``path.2``…: the first that does not exist."""
    candidate, n = path, 0
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.name}.{n}")
    return candidate


def damaged_chunks(source: Path) -> int:
    """How many chunks of a finished MCAP file fail their CRC or do not decode: a bag whose
    summary reads fine may still hold a flipped bit."""
    bad = 0
    with source.open("rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                bad += _decoded(record) is None
    return bad


def _decoded(chunk: Chunk) -> list[Any] | None:
    """The records of ``chunk``, or None if it fails its CRC, does not decode or is beyond the
    budget of what a chunk may declare (:mod:`fwgp_ros.bag.chunk_budget`: never decompressed)."""
    if chunk_budget.problem(chunk.compression, chunk.uncompressed_size, len(chunk.data),
                            chunk.data[:64]) is not None:
        return None
    try:
        return list(breakup_chunk(chunk, validate_crc=True))
    except DECODE_ERRORS:
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_recover", description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag folder")
    args = parser.parse_args(argv)
    try:
        BagReader(args.bag)
        bad = damaged_chunks(mcap_file(args.bag))
        if not bad:
            print(f"bag_recover: {args.bag} is intact ({args.bag / 'metadata.yaml'}, a finished "
                  f"MCAP file, every chunk's CRC right); nothing to do")
            return 0
        print(f"bag_recover: {args.bag}: {bad} chunks fail their CRC; recovering the rest")
    except (MissingMetadataError, TruncatedBagError, CorruptBagError):
        pass
    except BagError as exc:
        print(f"bag_recover: {exc}", file=sys.stderr)
        return 1
    except DECODE_ERRORS:
        pass  # a finished file whose records do not decode: recover what does
    try:
        r = recover(args.bag)
    except (BagError, OSError) as exc:
        print(f"bag_recover: {exc}", file=sys.stderr)
        return 1
    topics = ", ".join(f"{t} {n}" for t, n in sorted(r.topics.items()))
    print(f"bag_recover: {r.file}: recovered {r.messages} messages from {r.chunks} complete "
          f"chunks ({topics}); skipped {r.bad_chunks} damaged chunks, dropped a torn tail of "
          f"{r.torn_bytes} bytes")
    if r.lost is None:
        print("bag_recover: the file has no statistics (torn before its summary): how many "
              "messages its damaged part held is unknown")
    else:
        lost = ", ".join(f"{t} {n}" for t, n in sorted(r.lost.items())) or "none"
        print(f"bag_recover: lost, by the file's own statistics: {lost}")
    if r.kept_original is not None:
        print(f"bag_recover: the damaged original is kept as {r.kept_original}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
