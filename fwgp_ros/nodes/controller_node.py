"""``torque_controller``: computed-torque tracking of ``joint_command`` from ``joint_states``,
publishing ``effort_controller/commands``.

Watchdog: a ``joint_command`` older than ``command_timeout`` means hold the current posture;
a ``joint_states`` older than ``state_timeout`` means stop commanding (the simulator's or the
robot's own command timeout then holds the arm). In realtime a state stamped more than
``max_state_age`` before the node's clock is dropped, so one delivered late after a stall does
not buy another ``state_timeout`` of torques. All are logged and counted.

Lockstep: the torque for the state stamped t waits for the IK's target solved from that
state (stamped t + the IK's lead, one period). With ``lockstep_pipelined`` it uses only the
targets stamped ≤ t instead — the one solved from the state before — so the IK solves for
the next state while this one is controlled and simulated, and a target that arrives early
waits for its state. Either way which targets a torque used never depends on timing.
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from fwgp_ros import builders
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.parameters import ParameterError
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.ros.runner import run_node
from fwgp_ros.schemas.torque_controller import PARAMS
from fwgp_ros.timing import RESTART_JUMP, STAMP_TOLERANCE, restarted


class TorqueControllerNode(PeriodicNode):
    def __init__(self) -> None:
        super().__init__("torque_controller")
        p = declare(self, PARAMS, self.on_parameter_set)
        self.p = p
        if 0 < p["max_state_age"] < p["state_timeout"]:
            raise ParameterError(f"parameter 'max_state_age' = {p['max_state_age']}: below "
                                 f"state_timeout ({p['state_timeout']}), it would drop live states")
        self.trigger_timeout = p["lockstep_timeout"]
        self.tracker = builders.joint_tracker(p, self.period)
        self.decoder = JointStateDecoder(JOINT_NAMES)
        self.q = self.qd = np.zeros(7)
        self.state_stamp: float | None = None
        self.state_received = -np.inf
        self.command_received = -np.inf
        self.commanded_stamp: float | None = None
        self.last_torque: Float64MultiArray | None = None
        # lockstep: (stamp, target, velocity) for a later state
        self.early: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        self.latencies: list[float] = []  # state stamp → its torque published [s]
        self.counts = {"holds": 0, "state_stale_periods": 0, "saturated_periods": 0,
                       "bad_states": 0, "old_states": 0, "bad_commands": 0, "limited_commands": 0,
                       "late_commands": 0, "stamp_restarts": 0, "torques_sent": 0}
        self.pub = self.advertise(Float64MultiArray, "effort_controller/commands", qos.COMMAND_PUB)
        self.state_sub = self.subscribe(JointState, "joint_states", self.on_state,
                                        qos.input_sub(self.lockstep))
        self.subscribe(JointState, "joint_command", self.on_command, qos.COMMAND)

    def on_state(self, msg: JointState) -> None:
        try:
            q = self.decoder.decode(msg, "position")
            qd = self.decoder.decode(msg, "velocity")
        except ValueError as exc:
            self.reject("bad_states", "joint_states", exc)
            return
        stamp = from_stamp(msg.header.stamp)
        if self.from_the_future("joint_states", stamp) or self.too_old(stamp):
            return
        if (self.lockstep and stamp == self.state_stamp and self.commanded_stamp == stamp
                and self.last_torque is not None):
            self.send_torque(self.last_torque)  # the simulator still waits: ours was lost
        if self.state_stamp is not None and restarted(stamp, self.state_stamp):
            self.stamps_restarted("joint_states", stamp, self.state_stamp)
            self.state_stamp = self.commanded_stamp = None
            self.early = []
            self.tracker.law.reset()
        if self.state_stamp is not None and stamp <= self.state_stamp:
            return  # an old or repeated state carries nothing new
        self.q, self.qd, self.state_stamp = q, qd, stamp
        self.input_stamp = stamp
        self.state_received = self.now()
        self.early = [e for e in self.early if e[0] - stamp <= RESTART_JUMP]  # bogus: gone
        due = stamp + (STAMP_TOLERANCE if self.p["lockstep_pipelined"] else RESTART_JUMP)
        while self.early and self.early[0][0] <= due:
            self.accept(*self.early.pop(0))
        if self.commanded() or self.command_stale(self.state_received) or self.early:
            self.trigger()  # lockstep: nothing (more) to wait for

    def too_old(self, stamp: float) -> bool:
        """Realtime: drop (count, log) a state delivered long after its stamp (a stalled
        process, a DDS backlog), or it would count as fresh for another state_timeout of
        torques."""
        age = self.now() - stamp
        if self.lockstep or not self.p["max_state_age"] or age <= self.p["max_state_age"]:
            return False
        self.counts["old_states"] += 1  # a stalled host, like a stale stream: a warning
        self.throttled("warning", f"joint_states stamped {age:.3f} s ago (max_state_age "
                       f"{self.p['max_state_age']:g} s): dropped", key="old_states")
        return True

    def on_command(self, msg: JointState) -> None:
        try:
            target = self.decoder.decode(msg, "position")
            velocity = self.decoder.decode(msg, "velocity") if len(msg.velocity) else None
        except ValueError as exc:
            self.reject("bad_commands", "joint_command", exc)
            return
        stamp = from_stamp(msg.header.stamp)
        if self.from_the_future("joint_command", stamp):
            return
        if self.lockstep and self.is_early(stamp):
            if not self.early or stamp > self.early[-1][0]:
                self.early.append((stamp, target, velocity))
                self.command_received = self.now()
            self.trigger()  # the IK is past this state: no target for it will come
        elif self.accept(stamp, target, velocity) and self.commanded():
            self.trigger()

    def is_early(self, stamp: float) -> bool:
        """Before the first state (whatever order processes start in, the first target is
        guarded and used alike); pipelined also for a later state, unless so far ahead that it
        is bogus (that restarts the reference like any jump)."""
        return self.state_stamp is None or (
            self.p["lockstep_pipelined"]
            and STAMP_TOLERANCE < stamp - self.state_stamp <= RESTART_JUMP)

    def accept(self, stamp: float, target: np.ndarray, velocity: np.ndarray | None) -> bool:
        """Add a target and its velocity to the reference, clipped into the joint limits and
        its step to the joint speed limits on this node's clock — in lockstep the states'
        stamps, the sim time itself — (:mod:`fwgp_ros.control.speed_guard`): whatever an IK or
        a user sends, at any rate and with any stamps, no torque spike and no joint faster
        than its limit. False if it was not newer."""
        clock = self.state_stamp if self.lockstep and self.state_stamp is not None else self.now()
        added, limited, late = self.tracker.add_target(
            clock, None if self.state_stamp is None else self.q, stamp, target, velocity)
        if limited:
            self.counts["limited_commands"] += 1
            self.throttled("warning", "joint_command beyond the joint limits or speed limits: "
                           "limited")
        if late:
            self.counts["late_commands"] += 1
            self.throttled("info", "joint_command ahead of the reference (after a stall or "
                           "a limited target): it catches up at the speed limits",
                           key="late_commands", period=10.0)
        if not added:
            return False
        self.command_received = self.now()
        return True

    def commanded(self) -> bool:
        """The reference has the target for the latest state: pipelined, one stamped at it (or
        later); else one stamped after it, which only the IK's solve from this state makes —
        the target solved from the state before is stamped at it, and a torque computed from
        it would depend on which message came first."""
        reference = self.tracker.reference.stamp
        if self.state_stamp is None or reference is None:
            return False
        if self.p["lockstep_pipelined"]:
            return reference >= self.state_stamp - STAMP_TOLERANCE
        return reference > self.state_stamp + STAMP_TOLERANCE

    def command_stale(self, now: float) -> bool:
        return now - self.command_received > self.p["command_timeout"]

    def tick(self) -> None:
        now = self.now()
        if self.state_stamp is None or now - self.state_received > self.p["state_timeout"]:
            if self.state_stamp is not None:
                self.counts["state_stale_periods"] += 1
                self.throttled("warning", "joint_states stale: not commanding")
                self.tracker.law.reset()
            else:
                self.say_waiting_for("joint_states", self.state_sub)
            return
        if self.lockstep and self.commanded_stamp == self.state_stamp:
            return  # one command per state, or the simulator would step on a stale one
        if self.lockstep and not np.isfinite(self.command_received):
            self.throttled("info", "lockstep: waiting for the first joint_command", period=5.0)
            return  # the simulator's time starts only when the whole loop is up
        hold = self.command_stale(now)
        if hold and self.tracker.hold_posture is None:
            self.counts["holds"] += 1
            if np.isfinite(self.command_received):
                self.throttled("warning", "joint_command stale: holding the current "
                               "posture (holds counted in diagnostics)")
        tau, saturated = self.tracker.torque(self.state_stamp, self.q, self.qd, hold)
        if saturated:
            self.counts["saturated_periods"] += 1
        self.last_torque = Float64MultiArray(data=tau.tolist())
        self.send_torque(self.last_torque)
        self.commanded_stamp = self.state_stamp
        if not self.lockstep:  # in lockstep the clock stands still (and lags up to clock_period)
            self.latencies.append(self.now() - self.state_stamp)

    def on_parameter_set(self, name: str, value: list[float]) -> None:
        """A live gain or limit (``ros2 param set``): the next torque uses it."""
        setattr(self.tracker.law, name, np.array(value, dtype=float))  # kp, kd, torque_limits

    def send_torque(self, torque: Float64MultiArray) -> None:
        self.pub.publish(torque)
        self.counts["torques_sent"] += 1

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        now = self.now()
        state_age = now - self.state_received
        command_age = now - self.command_received
        problems = []
        if self.state_stamp is None:  # a startup wait, not an outage
            problems.append("no joint_states yet: not commanding")
        elif not state_age <= self.p["state_timeout"]:
            problems.append("joint_states stale: not commanding")
        elif self.tracker.hold_posture is not None:
            problems.append("joint_command stale: holding")
        latency = 1e3 * np.array(self.latencies or [np.nan])
        self.latencies = []
        figures: dict[str, float | int | str] = {
            "state_to_torque_p50_ms": float(np.percentile(latency, 50)),
            "state_to_torque_p99_ms": float(np.percentile(latency, 99)),
            "state_to_torque_max_ms": float(latency.max()),
            "state_age_s": state_age if np.isfinite(state_age) else -1.0,
            "command_age_s": command_age if np.isfinite(command_age) else -1.0,
            **self.counts,
            "speed_limited_periods": self.tracker.law.speed_limited_periods,
        }
        return figures, problems


def main(args: list[str] | None = None) -> int:
    return run_node(TorqueControllerNode, "torque_controller", args)


if __name__ == "__main__":
    raise SystemExit(main())
