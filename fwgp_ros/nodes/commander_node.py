"""``trajectory_commander``: turns commands on ``trajectory/command`` (a shape, YAML/JSON) and
``trajectory/path`` (``nav_msgs/Path``, timed by its poses' stamps) into a 500 Hz desired
task-space stream on ``task_space/desired``, with the outcome of each command on
``trajectory/status`` (latched JSON)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path as NavPath
from std_msgs.msg import String

from fwgp_ros.parameters import ParameterError
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import from_stamp, point_stamped, to_stamp
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.trajectory_commander import PARAMS, shape_defaults
from fwgp_ros.timing import TokenBucket
from fwgp_ros.trajectories.commander import MAX_POSES, CommandError, TrajectoryCommander


class TrajectoryCommanderNode(PeriodicNode):
    def __init__(self) -> None:
        super().__init__("trajectory_commander")
        p = declare(self, PARAMS)
        self.frame_id = p["frame_id"]
        self.lookahead = p["lookahead"]
        self.initial_command = p["initial_command"]
        self.defaults = shape_defaults(p)
        if problem := self.defaults.outside_workspace(np.array(p["start_point"])):
            raise ParameterError(f"parameter 'start_point' {problem}")
        if p["initial_command"]:  # refuse a bad one now, not when the arm is found
            try:
                TrajectoryCommander(np.array(p["start_point"]), self.defaults).command(
                    p["initial_command"], 0.0)
            except CommandError as exc:
                raise ParameterError(f"parameter 'initial_command': {exc}") from exc
        self.core: TrajectoryCommander | None = None
        self.counts = {"accepted": 0, "rejected": 0}
        self.command_budget = TokenBucket(p["max_command_rate"])
        self.pub_desired = self.advertise(PointStamped, "task_space/desired", qos.STREAM_PUB)
        self.pub_status = self.create_publisher(String, "trajectory/status", qos.LATCHED)
        self.subscribe(String, "trajectory/command", self.on_command, qos.COMMAND, off_path=True)
        self.subscribe(NavPath, "trajectory/path", self.on_path, qos.COMMAND, off_path=True)
        self.state_stamp: Time | None = None  # lockstep: of the newest measured state
        self.due: list[Time] = []  # lockstep: states not given their desired point yet
        if self.lockstep:
            self.subscribe(PointStamped, "task_space/measured", self.on_measured,
                           qos.TRIGGER_SUB)
        elif p["start_at_measured"]:  # once: the executor serves it, then it goes
            self._measured_sub = self.create_subscription(
                PointStamped, "task_space/measured",
                self.decoding(PointStamped, "task_space/measured", self.on_measured),
                qos.STREAM_SUB, raw=True)
        if not p["start_at_measured"]:
            self.start(np.array(p["start_point"]))

    def stamp(self) -> Time:
        if self.lockstep and self.state_stamp is not None:
            return self.state_stamp
        return self.get_clock().now().to_msg()

    def start(self, point: np.ndarray) -> None:
        self.core = TrajectoryCommander(point, self.defaults)
        self.report("active", self.core.active)
        if self.initial_command:
            self.apply(self.initial_command,
                       lambda t: self.core.command(self.initial_command, t))

    def on_measured(self, msg: PointStamped) -> None:
        """Realtime: the start point. Lockstep also: the tick for each simulated state, for
        exactly its instant of sim time (a repeated one too: before time starts the simulator
        repeats its first state for nodes that missed it, and the IK may have missed ours)."""
        point = np.array([msg.point.x, msg.point.y, msg.point.z])
        if self.from_the_future("task_space/measured", from_stamp(msg.header.stamp)):
            return  # lockstep would tick at its time, realtime start there
        if self.lockstep:  # every state gets its point, even two taken in one pass
            self.state_stamp = msg.header.stamp
            self.due.append(msg.header.stamp)
            self.trigger()
        if self.core is None:  # only if start_at_measured
            if problem := self.defaults.outside_workspace(point):
                self.reject("bad_points", "task_space/measured", f"no start point: it {problem}")
                return
            if not self.lockstep:
                self.destroy_subscription(self._measured_sub)
            self.get_logger().info(f"starting at the measured point {np.round(point, 4)}")
            self.start(point)

    def on_command(self, msg: String) -> None:
        if self.admitted():
            self.apply(msg.data, lambda t: self.core.command(msg.data, t))

    def on_path(self, msg: NavPath) -> None:
        """A ``nav_msgs/Path`` in our frame, timed by its poses' stamps from the first one."""
        if not self.admitted():
            return

        def follow(t: float) -> dict[str, Any]:
            if len(msg.poses) > MAX_POSES:  # before anything is built from them
                raise CommandError(f"a path has at most {MAX_POSES} poses, got "
                                   f"{len(msg.poses)}")
            frames = {msg.header.frame_id, *(p.header.frame_id for p in msg.poses)} - {""}
            if frames - {self.frame_id}:
                raise CommandError(f"a path must be in {self.frame_id}, got frames "
                                   f"{sorted(frames)}")
            points = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                               for p in msg.poses]).reshape(-1, 3)
            stamps = np.array([from_stamp(p.header.stamp) for p in msg.poses])
            return self.core.follow(points, stamps - stamps[:1], t, self.frame_id)

        self.apply(f"nav_msgs/Path of {len(msg.poses)} poses", follow)

    def admitted(self) -> bool:
        """Whether a command may be applied now (a start point, and within the rate limit)."""
        if self.core is None:
            self.report("rejected", reason="no start point yet (waiting for task_space/measured)")
            return False
        if not self.command_budget.take(time.monotonic()):
            self.counts["rejected"] += 1
            self.throttled("error", f"rejected trajectory commands: more than "
                           f"{self.command_budget.rate:g} a second", key="rejected")
            self.report("rejected", self.core.active,
                        reason=f"more than {self.command_budget.rate:g} commands a second")
            return False
        return True

    def apply(self, what: str, switch: Callable[[float], dict[str, Any]]) -> None:
        """Run ``switch`` at the current time; report (and log) what it accepted or why not."""
        assert self.core is not None
        try:
            active = switch(from_stamp(self.stamp()))
        except Exception as exc:  # a command must never take the commander down
            self.counts["rejected"] += 1
            self.throttled("error", f"rejected trajectory command {what[:200]!r}: {exc}",
                           key="rejected")
            self.report("rejected", self.core.active, reason=str(exc))
            return
        self.counts["accepted"] += 1
        self.throttled("info", f"accepted trajectory command: {active}", key="accepted")
        self.report("accepted", active)

    def report(self, state: str, active: dict[str, Any] | None = None, reason: str = "") -> None:
        status: dict[str, Any] = {"state": state, "active": active or {}}
        if reason:
            status["reason"] = reason
        self.pub_status.publish(String(data=json.dumps(status)))

    def tick(self) -> None:
        due, self.due = (self.due, []) if self.lockstep else ([self.stamp()], [])
        if self.core is None:
            return
        for stamp in due:
            t = from_stamp(stamp) + self.lookahead
            self.pub_desired.publish(point_stamped(to_stamp(t), self.frame_id,
                                                   self.core.position(t)))

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        if self.core is None:
            return self.counts, ["waiting for the start point"]
        return {**self.counts, "active_shape": self.core.active["shape"]}, []


def main(args: list[str] | None = None) -> int:
    return run_node(TrajectoryCommanderNode, "trajectory_commander", args)


if __name__ == "__main__":
    raise SystemExit(main())
