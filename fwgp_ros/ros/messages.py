"""Conversions between numpy and the messages that cross process boundaries."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState


def to_stamp(seconds: float) -> Time:
    sec = int(np.floor(seconds))
    return Time(sec=sec, nanosec=min(round((seconds - sec) * 1e9), 999_999_999))


def from_stamp(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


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


def diagnostic_status(
    name: str, hardware_id: str, figures: Mapping[str, float | int | str], problems: Sequence[str]
) -> DiagnosticStatus:
    """OK when ``problems`` is empty, else WARN with the problems as the message."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
    status.message = "; ".join(problems) if problems else "OK"
    status.values = [
        KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
        for k, v in figures.items()
    ]
    return status
