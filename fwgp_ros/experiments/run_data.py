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

from fwgp_ros.bag.errors import BagError, CorruptBagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.ros.message_types import decode
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp, reporting_node
from fwgp_ros.yaml_mapping import load_bounded

TOPIC_TYPES = {"desired": "geometry_msgs/msg/PointStamped",
               "actual": "geometry_msgs/msg/PointStamped",
               "flange": "geometry_msgs/msg/PointStamped",
               "model": "std_msgs/msg/Float64MultiArray", "status": "std_msgs/msg/String",
               "command": "sensor_msgs/msg/JointState",
               "effort": "std_msgs/msg/Float64MultiArray", "joints": "sensor_msgs/msg/JointState",
               "diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
TAKE_OVER = ("active", "accepted")  # the commander's states that start what is in force


@dataclass
class RunData:
    label: str
    desired: np.ndarray  # (N, 4): t [s], x, y, z [m]
    actual: np.ndarray  # (M, 4)
    basis: np.ndarray  # (K, 2): t [s], basis size
    diagnostics: dict[str, list[tuple[float, dict[str, str]]]] = field(default_factory=dict)
    trajectory: dict[str, Any] = field(default_factory=dict)  # the last active command
    flange: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))  # when the ball is tracked
    commands: list[tuple[float, dict[str, Any]]] = field(default_factory=list)  # took over
    controlled: tuple[float, float] | None = None  # span under control [s]
    joints: np.ndarray = field(default_factory=lambda: np.empty((0, 8)))  # t, θ1…θ7 if loaded
    malformed: int = 0  # messages skipped because they do not decode as their topic's type

    @property
    def duration(self) -> float:
        return float(self.desired[-1, 0]) if len(self.desired) else 0.0


def load_run(reader: BagReader, label: str, tracked: str = "end_effector",
             namespace: str = "", joints: bool = False) -> RunData:
    """The run in ``reader`` (with every joint state if ``joints``: for a video); BagError if
    it lacks the desired or the tracked stream.

    The controlled span runs from the first moment both the IK's ``joint_command`` and the
    controller's torques are flowing to the last joint command, within the desired stream:
    before it the arm is not driven, after it the pipeline is shutting down."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    topics = {"desired": f"{ns}/task_space/desired", "actual": f"{ns}/task_space/{tracked}",
              "model": f"{ns}/fwgp/model", "status": f"{ns}/trajectory/status",
              "command": f"{ns}/joint_command", "effort": f"{ns}/effort_controller/commands",
              "diagnostics": "/diagnostics"}
    if tracked != "end_effector":
        topics["flange"] = f"{ns}/task_space/end_effector"
    if joints:
        topics["joints"] = f"{ns}/joint_states"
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
    joint_decoder = JointStateDecoder(JOINT_NAMES)
    malformed = 0
    for m in reader.messages([t for t in topics.values() if t in reader.topics]):
        kind = by_topic[m.topic]
        if kind == "effort":  # only when torques flowed: no need to decode them
            rows["effort"].append(1e-9 * m.log_time)
            continue
        try:
            msg = decode(m.type, m.data)
        except CorruptBagError:  # one forged message: skipped and counted, as the nodes do
            malformed += 1
            continue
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
            rows["status_time"].append(1e-9 * m.log_time)
        elif kind == "command":
            rows["command"].append(from_stamp(msg.header.stamp))
        elif kind == "joints":
            try:
                rows["joints"].append((from_stamp(msg.header.stamp),
                                       *joint_decoder.decode(msg, "position")))
            except ValueError:  # not our joints, or not finite: no posture to draw
                pass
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
        """Interpolated inside the desired stream; beyond it, at its first or last offset."""
        inside = np.interp(log_times, clock[:, 0], clock[:, 1])
        before, after = log_times < clock[0, 0], log_times > clock[-1, 0]
        inside[before] = log_times[before] + (clock[0, 1] - clock[0, 0])
        inside[after] = log_times[after] + (clock[-1, 1] - clock[-1, 0])
        return inside - t0

    model = np.array(rows["model"], dtype=float).reshape(-1, 2)
    model[:, 0] = on_axis(model[:, 0])
    diagnostics = {}
    for name, entries in diag_rows.items():
        times = on_axis(np.array([t for t, _ in entries]))
        diagnostics[name] = [(float(t), values) for t, (_, values) in zip(times, entries)]
    statuses = list(zip(on_axis(np.array(rows["status_time"], dtype=float)),
                        [_status(text) for text in rows["status"]]))
    controlled = _controlled(np.array(rows["command"], dtype=float) - t0,
                             on_axis(np.array(rows["effort"], dtype=float)), desired[-1, 0])
    commands = [(float(t), s["active"]) for t, s in statuses
                if s.get("state", "accepted") in TAKE_OVER and s["active"]]
    if statuses and controlled and statuses[0][0] > controlled[0] and statuses[0][1]["active"]:
        # the recorder got the latched status after control began: it is what ran since then
        if commands and commands[0][0] == statuses[0][0]:
            commands.pop(0)
        commands.insert(0, (controlled[0], statuses[0][1]["active"]))
    last = next((s["active"] for _, s in reversed(statuses) if s["active"]), {})
    joint_rows = np.array(rows["joints"], dtype=float).reshape(-1, 8)
    joint_rows[:, 0] -= t0
    return RunData(label, desired, actual, model, diagnostics, last, flange, commands,
                   controlled, joint_rows, malformed)


def _controlled(commands: np.ndarray, torques: np.ndarray,
                end: float) -> tuple[float, float] | None:
    """From when joint commands and torques both flow (and the path has begun) to the last
    joint command within the path; None without joint commands (then the tracking stream)."""
    if commands.size == 0:
        return None
    begin = max(float(commands.min()), float(torques.min()) if torques.size else 0.0, 0.0)
    return begin, min(float(commands.max()), end)


def _status(text: str) -> dict[str, Any]:
    """A trajectory/status (JSON, or YAML from other commanders) with a mapping as 'active'
    ({} when it has none or cannot be read)."""
    try:
        status = json.loads(text)
    except ValueError:
        try:
            status = load_bounded(text)
        except yaml.YAMLError:
            status = None
    if not isinstance(status, dict):
        return {"active": {}}
    active = status.get("active")
    return {**status, "active": active if isinstance(active, dict) else {}}
