"""The time series of one recorded run, decoded from its bag for the report.

Tracking data carry the stamps the nodes gave them (sim time in lockstep, wall time in
realtime); the model and diagnostics streams have only the recorder's log time. Both are put
on one axis — seconds since the first desired point — by mapping log time to stamp through the
desired stream itself (interpolated), which works in either timing mode.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.ros.message_types import decode
from fwgp_ros.ros.messages import from_stamp, reporting_node

TOPIC_TYPES = {"desired": "geometry_msgs/msg/PointStamped",
               "actual": "geometry_msgs/msg/PointStamped",
               "flange": "geometry_msgs/msg/PointStamped",
               "model": "std_msgs/msg/Float64MultiArray", "status": "std_msgs/msg/String",
               "diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}


@dataclass
class RunData:
    label: str
    desired: np.ndarray  # (N, 4): t [s], x, y, z [m]
    actual: np.ndarray  # (M, 4)
    basis: np.ndarray  # (K, 2): t [s], basis size
    diagnostics: dict[str, list[tuple[float, dict[str, str]]]] = field(default_factory=dict)
    trajectory: dict[str, Any] = field(default_factory=dict)  # the last active command
    flange: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))  # when the ball is tracked

    @property
    def duration(self) -> float:
        return float(self.desired[-1, 0]) if len(self.desired) else 0.0


def load_run(reader: BagReader, label: str, tracked: str = "end_effector",
             namespace: str = "") -> RunData:
    """The run in ``reader``; BagError if it lacks the desired or the tracked stream."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    topics = {"desired": f"{ns}/task_space/desired", "actual": f"{ns}/task_space/{tracked}",
              "model": f"{ns}/fwgp/model", "status": f"{ns}/trajectory/status",
              "diagnostics": "/diagnostics"}
    if tracked != "end_effector":
        topics["flange"] = f"{ns}/task_space/end_effector"
    for key in ("desired", "actual"):
        if topics[key] not in reader.topics:
            raise BagError(f"{reader.folder}: no {topics[key]} in the bag, so no tracking error "
                           f"(it has {sorted(reader.topics)})")
    for key, topic in topics.items():
        if topic in reader.topics:
            reader.require(topic, TOPIC_TYPES[key])
    rows: dict[str, list[Any]] = defaultdict(list)
    diag_rows: dict[str, list[tuple[float, dict[str, str]]]] = defaultdict(list)
    by_topic = {v: k for k, v in topics.items()}
    for m in reader.messages([t for t in topics.values() if t in reader.topics]):
        kind = by_topic[m.topic]
        msg = decode(m.type, m.data)
        if kind in ("desired", "actual", "flange"):
            rows[kind].append((from_stamp(msg.header.stamp), msg.point.x, msg.point.y,
                               msg.point.z))
            if kind == "desired":
                rows["clock"].append((1e-9 * m.log_time, from_stamp(msg.header.stamp)))
        elif kind == "model":
            size = next((d.size for d in msg.layout.dim if d.label == "basis"), 0)
            rows["model"].append((1e-9 * m.log_time, size))
        elif kind == "status":
            rows["status"].append(msg.data)
        else:
            for status in msg.status:
                diag_rows[reporting_node(status)].append(
                    (1e-9 * m.log_time, {kv.key: kv.value for kv in status.values}))
    desired, actual = np.array(rows["desired"]), np.array(rows["actual"])
    if len(desired) < 2 or len(actual) == 0:
        raise BagError(f"{reader.folder}: too few desired/{tracked} points for a tracking error")
    clock = np.array(rows["clock"])
    t0 = desired[0, 0]
    desired[:, 0] -= t0
    actual[:, 0] -= t0
    flange = np.array(rows["flange"], dtype=float).reshape(-1, 4)
    flange[:, 0] -= t0

    def on_axis(log_times: np.ndarray) -> np.ndarray:
        return np.interp(log_times, clock[:, 0], clock[:, 1]) - t0

    model = np.array(rows["model"], dtype=float).reshape(-1, 2)
    model[:, 0] = on_axis(model[:, 0])
    diagnostics = {}
    for name, entries in diag_rows.items():
        times = on_axis(np.array([t for t, _ in entries]))
        diagnostics[name] = [(float(t), values) for t, (_, values) in zip(times, entries)]
    return RunData(label, desired, actual, model, diagnostics, _last_trajectory(rows["status"]),
                   flange)


def _last_trajectory(statuses: list[str]) -> dict[str, Any]:
    """The active command of the last trajectory/status (JSON, or YAML from other commanders)."""
    for text in reversed(statuses):
        try:
            status = json.loads(text)
        except ValueError:
            try:
                status = yaml.safe_load(text)
            except yaml.YAMLError:
                continue
        if isinstance(status, dict) and isinstance(status.get("active"), dict):
            return status["active"]
    return {}
