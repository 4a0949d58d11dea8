"""What every IK node shares, so that ``ik_optimizer``, ``analytic_ik`` and ``lwpr_ik`` are
drop-ins for one another: ``joint_states`` and ``task_space/desired`` in, ``joint_command`` out
(θ_d in ``wam_j1``…``wam_j7`` order, with the velocity θ̇_d it moves with if the method has
one, stamped with the desired point it serves; in lockstep never before the next state), the
lockstep trigger, holding while the method cannot act, and the diagnostics of all that.

Lockstep: the target solved at the state stamped t is for the desired point of t + lead and
is stamped t + lead; the controller applies it at this state (or, with its
``lockstep_pipelined``, at the next, while the IK solves the next one). The lead is the
commander's lookahead, read from the stamps (:meth:`IkNode.learn_lead`). Which desired point, model
and state a solve uses is fixed by stamps alone: every state is solved, in order, and the
desired point is the newest stamped ≤ t + lead, waited for.

A subclass adapts one IK core: :meth:`IkNode.solve` (the target for a desired point),
:meth:`IkNode.hold`, :meth:`IkNode.target_velocity`, and optionally :meth:`IkNode.can_act`,
extra inputs (:meth:`IkNode.on_joint_state`, :meth:`IkNode.inputs_ready`) and its own figures.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PointStamped
from numpy.typing import NDArray
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    POINT_REACH,
    plausible_point,
)
from fwgp_ros.parameters import Param, ParameterError
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp, joint_state, to_stamp
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.periodic import PeriodicNode
from fwgp_ros.timing import STAMP_TOLERANCE, StampedHistory, restarted

FloatArray = NDArray[np.float64]
MAX_QUEUED_STATES = 50  # lockstep: states waiting to be solved (more: a stalled IK skips)
MAX_SHARE = 2.0  # realtime: periods of motion one target may cover (a tick with nothing newer
# between two targets; more after a stall would be a jump)


class IkNode(PeriodicNode):
    def __init__(self, name: str, params: Sequence[Param]) -> None:
        """``params``: the node's own parameters followed by
        :data:`fwgp_ros.schemas.ik_shared.SHARED_PARAMS`."""
        super().__init__(name)
        p = declare(self, params, self.on_parameter)
        self.p = p
        self.trigger_timeout = p["lockstep_timeout"]
        margin = p["limit_margin"]
        if np.any(JOINT_LOWER + margin >= JOINT_UPPER - margin):
            raise ParameterError(f"parameter 'limit_margin' = {margin}: leaves no joint range")
        self.lower, self.upper = JOINT_LOWER + margin, JOINT_UPPER - margin
        self.theta_rest = np.array(p["theta_rest"])
        if np.any(self.theta_rest < self.lower) or np.any(self.theta_rest > self.upper):
            raise ParameterError("parameter 'theta_rest': outside the joint limits less the margin")
        self.max_joint_speed = np.array(p["max_joint_speed"])
        self.decoder = JointStateDecoder(JOINT_NAMES)
        self.q: FloatArray | None = None
        self.state_stamp = -np.inf
        self.state_received = -np.inf
        self.desired: FloatArray | None = None
        self.desired_stamp = -np.inf
        self.desired_received = -np.inf
        self.lead: float | None = None  # lockstep: learnt from the stamps (learn_lead)
        self.lead_seen: float | None = None  # lockstep, before time starts: the last offset
        self.state_moved = False  # lockstep: two states with different stamps have come
        # to pick the desired point for a state (lockstep) or a measured point (correction)
        self.recent_desired: StampedHistory[FloatArray] = StampedHistory()
        self.queued_states: deque[tuple[JointState, float, FloatArray]] = deque()
        self.solved_stamp = -np.inf
        self.published_stamp = -np.inf  # the latest target's
        self.target_stamp = -np.inf  # the one being made
        self.solved_desired = -np.inf  # stamp of the newest desired point solved for
        self.solve_times: list[float] = []
        self.synced = False  # lockstep: a tick has had all its inputs (then waits may time out)
        self.last_command: JointState | None = None
        self.wait_for_desired = True  # lockstep; off after a wait for it timed out
        self.counts = {"solves": 0, "bad_desired": 0, "bad_states": 0, "hold_ticks": 0,
                       "stamp_restarts": 0, "state_stale_ticks": 0, "states_skipped": 0,
                       "repeat_ticks": 0}
        self.pub = self.advertise(JointState, "joint_command", qos.COMMAND_PUB)
        self.state_sub = self.subscribe(JointState, "joint_states", self.on_state,
                                        self.state_qos())
        self.subscribe(PointStamped, "task_space/desired", self.on_desired,
                       qos.input_sub(self.lockstep))

    # hooks ------------------------------------------------------------------------------
    def on_parameter(self, name: str, value: float) -> None:
        """A live gain set with ``ros2 param set``: the method's next step uses it. By default
        the IK core ``self.ik``'s attribute of the same name."""
        setattr(self.ik, name, float(value))

    def solve(self, x_desired: FloatArray, stamp: float, q: FloatArray) -> FloatArray:
        """The joint target for ``x_desired`` stamped ``stamp``, the arm being at ``q``."""
        raise NotImplementedError

    def hold(self, q: FloatArray) -> FloatArray:
        """The target while the method cannot act (never a jump)."""
        raise NotImplementedError

    def target_velocity(self) -> FloatArray | None:
        """θ̇_d [rad/s] the last target (solved or held) moves with, sent with it (None: sent
        without, the controller estimates it)."""
        raise NotImplementedError

    def can_act(self) -> bool:
        """False while the method lacks an input of its own (a model, a measurement)."""
        return True

    def state_qos(self) -> QoSProfile:
        return qos.input_sub(self.lockstep)

    def on_joint_state(self, msg: JointState, stamp: float, q: FloatArray) -> None:
        """A new state has been taken (a learning method reads more of it here)."""

    def inputs_ready(self) -> bool:
        """Lockstep: whatever else the method needs for the current state has arrived."""
        return True

    def on_wait_expired(self) -> None:
        """Lockstep: the tick goes ahead although :meth:`ready` is False (a timed-out wait)."""

    def on_lockstep_step(self) -> None:
        """Lockstep: just before the step for the state stamped ``self.state_stamp``."""

    def method_diagnostics(self) -> tuple[dict[str, float | int | str], list[str]]:
        """The method's own figures and problems for /diagnostics."""
        return {}, []

    # inputs -----------------------------------------------------------------------------
    def on_state(self, msg: JointState) -> None:
        try:
            q = self.decoder.decode(msg, "position")
        except ValueError as exc:
            self.reject("bad_states", "joint_states", exc)
            return
        stamp = from_stamp(msg.header.stamp)
        if self.from_the_future("joint_states", stamp):
            return
        if stamp == self.state_stamp and self.lockstep and self.last_command is not None:
            self.pub.publish(self.last_command)  # the simulator still waits: ours was lost
        if restarted(stamp, self.state_stamp):
            self.stamps_restarted("joint_states", stamp, self.state_stamp)
            self.state_stamp = self.solved_stamp = self.published_stamp = -np.inf
            self.queued_states.clear()
        newest = self.queued_states[-1][1] if self.queued_states else self.state_stamp
        if stamp <= newest:
            return
        self.state_moved = self.state_moved or bool(np.isfinite(newest))
        if self.lockstep and not self.synced and np.isfinite(newest):
            self.synced = True  # time runs without us (we were restarted): no start to wait for
        if self.lockstep and self.state_stamp > self.solved_stamp:
            self.queued_states.append((msg, stamp, q))  # solved after the current one
            if len(self.queued_states) > MAX_QUEUED_STATES:
                self.queued_states.popleft()
                self.counts["states_skipped"] += 1
                self.throttled("warning", "lockstep: states arrive faster than the IK solves "
                               "them (the simulator steps without the controller?): skipping")
            return
        self.take_state(msg, stamp, q)

    def take_state(self, msg: JointState, stamp: float, q: FloatArray) -> None:
        self.q, self.state_stamp = q, stamp
        self.input_stamp = stamp
        self.state_received = self.now()
        self.on_joint_state(msg, stamp, q)
        self.maybe_trigger()

    def on_desired(self, msg: PointStamped) -> None:
        x = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not plausible_point(x):  # NaN, Inf, or where no posture reaches: nothing to steer to
            self.reject("bad_desired", "task_space/desired",
                        "NaN or Inf" if not np.all(np.isfinite(x)) else
                        f"{np.round(x, 3).tolist()} m is beyond {POINT_REACH} m of the shoulder")
            return
        stamp = from_stamp(msg.header.stamp)
        if self.from_the_future("task_space/desired", stamp):
            return
        if restarted(stamp, self.desired_stamp):
            self.stamps_restarted("task_space/desired", stamp, self.desired_stamp)
            # a target made from the old stream's stamp is no bar to the new one's (the
            # states may have started over a tick before, and their target carried it)
            self.desired_stamp = self.solved_desired = self.published_stamp = -np.inf
            self.recent_desired.clear()
        if self.lockstep and self.lead is None:
            self.learn_lead(stamp)  # repeated points too: before time starts only they come
        if stamp <= self.desired_stamp:
            return
        self.desired, self.desired_stamp = x, stamp
        self.recent_desired.add(stamp, x)
        self.desired_received = self.now()
        self.wait_for_desired = True
        self.maybe_trigger()

    def maybe_trigger(self) -> None:
        if self.ready():
            self.trigger()

    def learn_lead(self, stamp: float) -> None:
        """Lockstep: the lead from a desired point's stamp and the newest state's. Before time
        starts the simulator repeats its initial state and the commander its point: their
        offset, seen twice, is the lead. An IK (re)started into a running loop cannot tell
        which state a point was made for (the loop runs on without it, and the two streams
        come in any order), but both lie on the period's grid: the offset modulo the period,
        in (0, period], is the lead of any lookahead up to one period (the default). Kept for
        the rest of the run: a restarted simulator or commander has the same lookahead."""
        if self.q is None:
            return
        newest = self.queued_states[-1][1] if self.queued_states else self.state_stamp
        offset = stamp - newest
        if self.state_moved:
            offset %= self.period
            if offset <= STAMP_TOLERANCE or offset >= self.period - STAMP_TOLERANCE:
                offset = self.period  # a whole number of periods: one
            self.lead = offset
            self.get_logger().info(
                f"lockstep: joined a running loop: desired points come {self.lead:.4f} s "
                "after their states, modulo a period (a commander lookahead of more than a "
                "period is not seen this way)")
            return
        seen, self.lead_seen = self.lead_seen, offset
        if offset < -STAMP_TOLERANCE or seen is None or abs(offset - seen) > STAMP_TOLERANCE:
            return
        self.lead = max(offset, 0.0)
        self.get_logger().info(f"lockstep: desired points come {self.lead:.4f} s after their "
                               "states: solving each state for that lead")
        if self.lead <= STAMP_TOLERANCE:
            self.get_logger().error(
                "a lead of 0: a lockstep torque_controller (unless lockstep_pipelined) waits "
                "for a target stamped after its state and now waits out its lockstep_timeout "
                "every step; give the commander a lookahead of a period")

    def desired_due(self) -> bool:
        """Lockstep: the desired point of the current state has come (stamped t + lead)."""
        return (self.lead is not None
                and self.desired_stamp >= self.state_stamp + self.lead - STAMP_TOLERANCE)

    def ready(self) -> bool:
        """Lockstep: a state not solved from yet, and its desired point."""
        return (self.state_stamp > self.solved_stamp
                and (self.desired_due() or not self.wait_for_desired) and self.inputs_ready())

    def desired_for_state(self) -> tuple[FloatArray | None, float]:
        """The desired point to solve for: the latest (realtime), or the newest stamped at or
        before the state's stamp + lead (lockstep; none if there is none: after a restart of
        the states the old timeline's points are all later)."""
        if not self.lockstep:
            return self.desired, self.desired_stamp
        if self.lead is None:
            return None, -np.inf
        found = self.recent_desired.at(self.state_stamp + self.lead)
        return (None, -np.inf) if found is None else (found[1], found[0])

    def target_lead(self) -> float:
        """How far after its state a target is stamped: in lockstep the lead (one period while
        no desired point has shown it: a held target must still be after its state)."""
        if not self.lockstep:
            return 0.0
        return self.period if self.lead is None else self.lead

    def period_share(self) -> float:
        """The periods the target being made covers, for a rate limit per period: in realtime
        its stamp's step from the last target's, at most MAX_SHARE (stamps come jittered,
        1.5–2.5 ms apart: a period's motion in a shorter step is one the controller limits as
        too fast; a tick with nothing newer publishes nothing, and the next covers two); in
        lockstep, where targets are a period apart, one."""
        if self.lockstep or not np.isfinite(self.published_stamp):
            return 1.0
        return min(MAX_SHARE, (self.target_stamp - self.published_stamp) / self.period)

    # loop -------------------------------------------------------------------------------
    def desired_stale(self) -> bool:
        return self.now() - self.desired_received > self.p["desired_timeout"]

    def tick(self) -> None:
        if self.q is None:
            self.say_waiting_for("joint_states", self.state_sub)
            return
        if not self.lockstep and self.now() - self.state_received > self.p["state_timeout"]:
            self.counts["state_stale_ticks"] += 1
            self.throttled("warning", "joint_states stale: target held, not published")
            return
        if self.lockstep:
            if self.solved_stamp == self.state_stamp:
                return
            if not self.ready():
                if not self.synced:
                    self.throttled("info", "lockstep: waiting for every input before time starts",
                                   period=5.0)
                    return  # the simulator's time starts only when the whole loop is up
                if not self.desired_due() and self.wait_for_desired:
                    self.wait_for_desired = False  # a dead commander must not stall the loop
                    self.get_logger().warning("lockstep: no desired point within "
                                              "lockstep_timeout; not waiting for one until it "
                                              "comes")
                self.on_wait_expired()
            self.synced = True
            self.on_lockstep_step()
        desired, desired_stamp = self.desired_for_state()
        # never older than the state; in lockstep for the next one, even while holding
        stamp = max(desired_stamp, self.state_stamp + self.target_lead())
        if not self.lockstep and stamp <= self.published_stamp:
            # a tick whose stamp (the newer of the desired point's and the state's) is not
            # newer than the last target's: solved again, the target would move on by a
            # period's step in no time, and the controller takes no target that is not newer
            self.counts["repeat_ticks"] += 1
            return
        self.target_stamp = stamp
        if desired is None or self.desired_stale() or not self.can_act():
            self.counts["hold_ticks"] += 1
            target = self.hold(self.q)
            velocity = self.target_velocity()
        else:
            started = time.perf_counter()
            target = self.solve(desired, desired_stamp, self.q)
            self.solve_times.append(time.perf_counter() - started)
            self.counts["solves"] += 1
            # a target solved again for the same desired point has not moved along the path:
            # without a velocity, the controller's estimate lets it decay instead of carrying
            # the last one on (a dead commander) or dropping it for one period (jitter)
            new = desired_stamp > self.solved_desired
            velocity = self.target_velocity() if new else None
            self.solved_desired = max(self.solved_desired, desired_stamp)
        self.last_command = joint_state(to_stamp(stamp), JOINT_NAMES, target, velocity)
        self.pub.publish(self.last_command)
        self.solved_stamp, self.published_stamp = self.state_stamp, stamp
        if self.queued_states:
            self.take_state(*self.queued_states.popleft())

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        times = np.array(self.solve_times or [0.0]) * 1e3
        self.solve_times = []
        own, problems = self.method_diagnostics()
        if self.desired_stale():
            problems = [*problems, "no recent task_space/desired: holding"]
        figures: dict[str, float | int | str] = {
            "solve_p50_ms": float(np.percentile(times, 50)),
            "solve_p99_ms": float(np.percentile(times, 99)),
            **own,
            **self.counts,
        }
        return figures, problems
