"""rosbag2's ``metadata.yaml`` (version 9, as Jazzy writes it) and the QoS offers it lists.

The metadata names the bag's files and topics with their types, message counts, type hashes and
the QoS their publishers offered; rosbag2 (and rosbags) open a bag folder through it. The same
offers go, as a YAML string, into each MCAP channel's ``offered_qos_profiles``, so a bag whose
metadata.yaml is lost can have it rebuilt from the MCAP file alone.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fwgp_ros.bag.errors import CorruptBagError, MissingMetadataError
from fwgp_ros.yaml_mapping import DATA_CHARS, load_bounded

VERSION = 9
METADATA_FILE = "metadata.yaml"
STORAGE = "mcap"
ROS_DISTRO = "jazzy"
INFINITE_NS = 2**63 - 1
Offer = dict[str, Any]


def duration(ns: int) -> dict[str, int]:
    """rmw_time_t as rosbag2 writes it: whole seconds and the remaining nanoseconds."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offer(
    reliability: str,
    durability: str,
    history: str = "unknown",
    depth: int = 0,
    deadline_ns: int = INFINITE_NS,
    lifespan_ns: int = INFINITE_NS,
    liveliness: str = "automatic",
    lease_ns: int = INFINITE_NS,
    avoid_ros_namespace_conventions: bool = False,
) -> Offer:
    """One publisher's QoS in rosbag2's version-9 form (policy names as rmw spells them)."""
    return {
        "history": history, "depth": depth, "reliability": reliability,
        "durability": durability, "deadline": duration(deadline_ns),
        "lifespan": duration(lifespan_ns), "liveliness": liveliness,
        "liveliness_lease_duration": duration(lease_ns),
        "avoid_ros_namespace_conventions": avoid_ros_namespace_conventions,
    }


class _Dumper(yaml.SafeDumper):
    """Block style without anchors and aliases, as rosbag2's yaml-cpp writes it."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def to_yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


def dump_offers(offers: list[Offer]) -> str:
    return to_yaml(offers) if offers else ""


def load_offers(text: str) -> list[Offer]:
    """The offers of a channel's ``offered_qos_profiles``; [] if absent or unreadable."""
    try:
        offers = load_bounded(text) if text else []
    except yaml.YAMLError:
        return []
    return [o for o in offers if isinstance(o, dict)] if isinstance(offers, list) else []


@dataclass
class TopicEntry:
    name: str
    type: str
    offered_qos: list[Offer] = field(default_factory=list)
    type_hash: str = ""
    message_count: int = 0


@dataclass
class BagInfo:
    """What metadata.yaml says: files (relative to the folder), time span [ns], topics."""

    files: list[str]
    start_ns: int
    end_ns: int
    topics: list[TopicEntry]

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    def to_dict(self) -> dict[str, Any]:
        count = self.message_count
        span = {"nanoseconds": self.end_ns - self.start_ns if count else 0}
        start = {"nanoseconds_since_epoch": self.start_ns if count else 0}
        return {"rosbag2_bagfile_information": {
            "version": VERSION,
            "storage_identifier": STORAGE,
            "duration": span,
            "starting_time": start,
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {
                    "name": t.name, "type": t.type, "serialization_format": "cdr",
                    "offered_qos_profiles": t.offered_qos,
                    "type_description_hash": t.type_hash,
                 }, "message_count": t.message_count}
                for t in self.topics
            ],
            # MCAP compresses chunks inside the file; rosbag2's file/message modes are unused.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": list(self.files),
            "files": [{"path": f, "starting_time": start, "duration": span,
                       "message_count": count} for f in self.files[:1]],
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }}


def _umask() -> int:
    """The process's umask, read without changing it (``os.umask`` can only set it, and a
    set-and-restore would race with files other threads create meanwhile)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def write_metadata(folder: Path, info: BagInfo) -> None:
    """Write ``folder/metadata.yaml`` atomically (a reader never sees half of it), with the mode
    ``open()`` gives the MCAP file beside it (0644 under the usual umask): mkstemp's 0600 would
    let only the recording user read a bag that others must open."""
    text = to_yaml(info.to_dict())
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".metadata.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, folder / METADATA_FILE)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _head(path: Path) -> str:
    """The file's text, if it is within the YAML budget: read no more than that."""
    with path.open(encoding="utf-8") as f:
        return f.read(DATA_CHARS + 1)


def read_metadata(folder: Path) -> BagInfo:
    """The metadata of the bag in ``folder``; MissingMetadataError / CorruptBagError if unusable."""
    path = folder / METADATA_FILE
    if not path.is_file():
        raise MissingMetadataError(f"{folder}: no {METADATA_FILE} (a killed recorder leaves "
                                   f"none: run `bag_recover {folder}`)")
    try:
        info = load_bounded(_head(path))["rosbag2_bagfile_information"]
        version = int(info["version"])
        if version > VERSION:
            raise CorruptBagError(f"{path}: rosbag2 metadata version {version} is newer than "
                                  f"the {VERSION} this reader knows")
        if info["storage_identifier"] != STORAGE:
            raise CorruptBagError(f"{path}: storage {info['storage_identifier']!r} is not mcap")
        topics = [
            TopicEntry(name=str(t["topic_metadata"]["name"]), type=str(t["topic_metadata"]["type"]),
                       offered_qos=_offers(t["topic_metadata"].get("offered_qos_profiles")),
                       type_hash=str(t["topic_metadata"].get("type_description_hash", "")),
                       message_count=int(t["message_count"]))
            for t in info["topics_with_message_count"] or []
        ]
        start = int(info["starting_time"]["nanoseconds_since_epoch"])
        end = start + int(info["duration"]["nanoseconds"])
        files = [str(f) for f in info["relative_file_paths"]]
    except CorruptBagError:
        raise
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        detail = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc).splitlines()[0]
        raise CorruptBagError(f"{path}: not rosbag2 metadata ({detail})") from exc
    if not files:
        raise CorruptBagError(f"{path}: lists no bag files")
    return BagInfo(files, start, end, topics)


def _offers(value: Any) -> list[Offer]:
    """Version 9 lists the offers; versions 4–8 held them as one YAML string."""
    if isinstance(value, str):
        return load_offers(value)
    return [o for o in value if isinstance(o, dict)] if isinstance(value, list) else []
