"""Conversions between numpy and the messages that cross process boundaries."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState

from fwgp_ros.health import level
from fwgp_ros.timing import stamp_parts, stamp_seconds


def to_stamp(seconds: float) -> Time:
    sec, nanosec = stamp_parts(seconds)
    return Time(sec=sec, nanosec=nanosec)


def from_stamp(stamp: Time) -> float:
    return stamp_seconds(stamp.sec, stamp.nanosec)


def stamp_key(msg: JointState | PointStamped) -> tuple[int, int]:
    """The exact stamp of a message, for pairing streams sample by sample."""
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def joint_state(
    stamp: Time,
    names: Sequence[str],
    position: np.ndarray,
    velocity: np.ndarray | None = None,
    effort: np.ndarray | None = None,
) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = position.tolist()
    if velocity is not None:
        msg.velocity = velocity.tolist()
    if effort is not None:
        msg.effort = effort.tolist()
    return msg


def point_stamped(stamp: Time, frame_id: str, xyz: np.ndarray) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
    return msg


def reporting_node(status: DiagnosticStatus) -> str:
    """The node a status of :func:`diagnostic_status` is about: its name is ``/ns/node: what``."""
    return status.name.split(":")[0].split("/")[-1]


def diagnostic_status(
    name: str, hardware_id: str, figures: Mapping[str, float | int | str], problems: Sequence[str]
) -> DiagnosticStatus:
    """OK when ``problems`` is empty, else WARN, or ERROR if one is a :class:`health.Error`;
    the problems are the message."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = bytes([level(problems)])
    status.message = "; ".join(problems) if problems else "OK"
    status.values = [
        KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
        for k, v in figures.items()
    ]
    return status


class JointStateDecoder:
    """Reads our joints from a JointState by name, in our order, whatever order it uses.

    Names we do not control may be present (a gripper, a ball joint) and are ignored; a
    missing joint, a length that does not match the names, or a NaN/Inf is a ValueError.
    """

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self._cached_names: list[str] = []
        self._index = np.zeros(0, dtype=int)

    def _indices(self, msg_names: Sequence[str]) -> np.ndarray:
        if msg_names != self._cached_names:
            lookup = {n: i for i, n in enumerate(msg_names)}
            if len(lookup) != len(msg_names):
                raise ValueError(f"repeated joint names {list(msg_names)}")
            missing = [n for n in self.names if n not in lookup]
            if missing:
                raise ValueError(f"missing joints {missing} (got {list(msg_names)})")
            self._index = np.array([lookup[n] for n in self.names])
            self._cached_names = list(msg_names)
        return self._index

    def decode(self, msg: JointState, field: str) -> np.ndarray:
        """The ``field`` ('position', 'velocity', 'effort') of our joints."""
        names = list(msg.name)
        values = getattr(msg, field)
        if len(values) != len(names):
            raise ValueError(f"{len(values)} {field} values for {len(names)} joint names")
        out = np.asarray(values, dtype=float)[self._indices(names)]
        if not np.all(np.isfinite(out)):
            raise ValueError(f"NaN or Inf in {field}")
        return out
