"""A headless run as a rosbag2 bag with the pipeline's topics, so ``fwgp_report``, ``bag_replay``
and ``ros2 bag`` treat it like a recorded lockstep run.

Messages are stamped with sim time and logged at it (no wall clock exists here). The method's
figures become its node's ``/diagnostics`` once per figures period; FWGP's model goes on
``fwgp/model`` at the same times (the pipeline publishes it every 20 ms; once a second keeps a
20-minute bag small and is all the report needs).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray, String

from fwgp_ros.bag.metadata import offer
from fwgp_ros.bag.writer import BagWriter
from fwgp_ros.experiments.closed_loop import Trace
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.ros.cdr import serialize
from fwgp_ros.ros.history import MODEL_QUEUE, WRITER_HISTORY
from fwgp_ros.ros.messages import diagnostic_status, joint_state, point_stamped, to_stamp

# What the nodes offer in lockstep, which the runner's loop is
RELIABLE = [offer("reliable", "volatile", "keep_last", WRITER_HISTORY)]  # the 500 Hz streams
DIAGNOSTICS = [offer("reliable", "volatile", "keep_last", 10)]
LATCHED = [offer("reliable", "transient_local", "keep_last", 1)]  # trajectory/status
MODELS = [offer("reliable", "transient_local", "keep_last", MODEL_QUEUE)]
POINTS = ("desired", "end_effector", "measured")


def write_trace_bag(folder: Path, trace: Trace, node: str,
                    models: list[tuple[float, Float64MultiArray]], ball: np.ndarray | None,
                    frame: str = "wam_base") -> None:
    """``node``: the IK node the method stands for (its diagnostics' name)."""
    bag = BagWriter(folder)
    try:
        ch: dict[str, int] = {}
        types = {**{f"task_space/{p}": "geometry_msgs/msg/PointStamped" for p in POINTS},
                 "joint_states": "sensor_msgs/msg/JointState",
                 "joint_command": "sensor_msgs/msg/JointState",
                 "effort_controller/commands": "std_msgs/msg/Float64MultiArray"}
        if ball is not None:
            types["task_space/ball"] = "geometry_msgs/msg/PointStamped"
        for name, type_name in types.items():
            ch[name] = bag.add_topic(_absolute(name), type_name, RELIABLE)
        ch["/diagnostics"] = bag.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                                           DIAGNOSTICS)
        ch["trajectory/status"] = bag.add_topic("/trajectory/status", "std_msgs/msg/String",
                                                LATCHED)
        if models:
            ch["fwgp/model"] = bag.add_topic("/fwgp/model", "std_msgs/msg/Float64MultiArray",
                                             MODELS)

        def write(name: str, t: float, msg: Any) -> None:
            ns = round(t * 1e9)
            bag.write(ch[name], serialize(msg), ns, ns)  # the wire's bytes (ros/cdr.py)

        for at, active in trace.commands:  # as the commander node reports them
            write("trajectory/status", at, String(data=json.dumps(
                {"state": "accepted", "active": active})))
        for at, msg in models:
            write("fwgp/model", at, msg)
        t = trace.t
        for k in range(t.size):
            stamp = to_stamp(t[k])
            for p in ("end_effector", "measured"):
                write(f"task_space/{p}", t[k], point_stamped(stamp, frame, trace.columns[p][k]))
            if ball is not None:
                write("task_space/ball", t[k], point_stamped(stamp, frame, ball[k]))
            write("joint_states", t[k], joint_state(stamp, JOINT_NAMES, trace.q[k],
                                                    trace.qd[k], trace.effort[k]))
            t_d = t[k] + trace.lookahead
            write("task_space/desired", t_d, point_stamped(to_stamp(t_d), frame,
                                                           trace.desired[k]))
            write("joint_command", t_d, joint_state(to_stamp(t_d), JOINT_NAMES,
                                                    trace.target[k]))
            write("effort_controller/commands", t[k],
                  Float64MultiArray(data=trace.torque[k].tolist()))
        for at, figures in _windows(trace, node):
            msg = DiagnosticArray()
            msg.header.stamp = to_stamp(at)
            msg.status = [diagnostic_status(f"/{node}: loop", node, figures, [])]
            write("/diagnostics", at, msg)
    finally:
        bag.close()


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _windows(trace: Trace, node: str) -> list[tuple[float, dict[str, float | int | str]]]:
    """Per figures period: the method's figures and the IK step times of that window."""
    out = []
    starts = [at for at, _ in trace.figures] + [float(trace.t[-1]) + 1e-9]
    for (at, figures), end in zip(trace.figures, starts[1:]):
        inside = (trace.t >= at) & (trace.t < end)
        ms = 1e3 * trace.ik_seconds[inside]
        if ms.size == 0:
            continue
        out.append((end, {"mode": "headless", "solves": int(ms.size),
                          "solve_p50_ms": float(np.percentile(ms, 50)),
                          "solve_p99_ms": float(np.percentile(ms, 99)), **figures}))
    return out
