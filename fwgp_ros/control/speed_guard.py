"""The controller's last line against a target that would move a joint too fast.

Whatever arrives on ``joint_command`` (a restarted IK, a user, a flood at any rate, stamps
forged far apart), the reference a target is added to moves at most at the joint speed limits
on the controller's own clock, plus a burst of a few periods. The time a target may use is its
stamps' step, paid out of a bank that the clock fills and that holds at most ``BURST_PERIODS``
periods: a regular stream at the control rate never notices it, a flood of targets in one
period shares one period's motion, and stamps 0.9 s apart buy no more than the clock has seen
pass. The velocity a target comes with (:func:`guard_velocity`) is held to the same limits.

The arithmetic on the 7-vectors is compiled (:mod:`fwgp_ros.jit`), in numpy's order of
operations, so a run rounds as it did with numpy: every control period of both the controller
node and the headless loop goes through it, and numpy's per-call dispatch was a fifth of the
headless period.
"""

from __future__ import annotations

import numpy as np

from fwgp_ros.control.reference import JointReference
from fwgp_ros.jit import njit
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, MAX_JOINT_SPEED, FloatArray
from fwgp_ros.timing import STAMP_TOLERANCE, restarted
from fwgp_ros.vector_checks import all_finite, clipped, largest_ratio, stepped

BURST_PERIODS = 5  # the bank's size: the IK's jitter, the pipelined start's early targets


class SpeedGuard:
    def __init__(self, period: float, speed: FloatArray = MAX_JOINT_SPEED) -> None:
        self.period = period
        self.speed = np.asarray(speed, dtype=float)
        self.bank = 0.0  # s of motion at the speed limits not yet used
        self.banked_at: float | None = None
        self.sent: FloatArray | None = None  # the last target as it came, before the guard

    def limit(self, now: float, start: FloatArray, target: FloatArray,
              stamp_step: float | None) -> FloatArray:
        """``target`` clipped into the joint limits and to a step from ``start`` that the
        speed limits allow in the time it may use. ``stamp_step`` None: a first target (after a
        start or a restart of the reference), one period's step, and a full bank."""
        if stamp_step is None or self.banked_at is None:
            dt = self.period
            self.bank = BURST_PERIODS * self.period
            self.banked_at = now
        else:
            self.bank = min(self.bank + max(now - self.banked_at, 0.0),
                            BURST_PERIODS * self.period)
            dt = min(max(stamp_step, 0.0), self.bank)
            self.bank -= dt
            # a clock that steps back (forged states in lockstep) pays nothing and buys
            # nothing: only time beyond the latest it has shown fills the bank again
            self.banked_at = max(self.banked_at, now)
        return _stepped_toward(start, target, self.speed, dt, JOINT_LOWER, JOINT_UPPER)

    def sent_in_time(self, target: FloatArray, stamp_step: float | None) -> bool:
        """Whether ``target``, as it came, is within the joint limits and, from the last one
        that came, within the speed limits over its stamp step: if the guard moved it, the
        reference is behind (a burst after a stall, an earlier limited target), the target is
        not too fast. Remembers it as the last one."""
        previous, self.sent = self.sent, target
        return (previous is not None and stamp_step is not None
                and _inside_and_within(target, previous, self.speed,
                                       stamp_step + STAMP_TOLERANCE, JOINT_LOWER, JOINT_UPPER))


def guard_velocity(target: FloatArray, velocity: FloatArray, speed: FloatArray) -> FloatArray:
    """A target's velocity scaled down as a whole to the joint speed limits, and not pushing a
    joint that sits at its limit further out (the reference carries the target along it); a
    velocity that is not finite is none (zeros)."""
    velocity = np.asarray(velocity, dtype=float)
    # the kernel checks no bounds
    if not velocity.shape == target.shape == speed.shape == JOINT_LOWER.shape:
        raise ValueError(f"a velocity of shape {velocity.shape}, a target of {target.shape}, "
                         f"speeds of {speed.shape} for {JOINT_LOWER.shape} joints")
    guarded = np.zeros(target.shape[0])
    _guarded_velocity(target, velocity, speed, guarded, JOINT_LOWER, JOINT_UPPER)
    return guarded


def add_guarded(guard: SpeedGuard, reference: JointReference, now: float, q: FloatArray | None,
                stamp: float, target: FloatArray,
                velocity: FloatArray | None) -> tuple[bool, bool, bool]:
    """Add a target stamped ``stamp`` and its velocity to ``reference`` through ``guard`` on the
    clock ``now`` (``q``: the latest state's joints, None before the first state), as the
    controller node and the headless loop both do; (added: False if not newer; limited: the
    guard moved it, and it was beyond the joint limits or faster than the speed limits over its
    own stamp step; late: the guard moved a target within both, its stamp not ahead of the clock:
    the guard is still catching up, after a stall upstream or an earlier limited target). A
    target the guard moved loses its velocity (the reference estimates it from the targets): the
    velocity was the IK's motion, not the guarded one's. A stamp far behind the reference's (its
    source restarted) steps from the joints, not from the old timeline's target. A target the
    reference would not take (not newer) is dropped before the guard, which would find its stamp
    step 0 and count it as too fast."""
    target = np.asarray(target, dtype=float)  # one compiled signature: float64 arrays
    if target.shape != guard.speed.shape:  # the kernels check no bounds
        raise ValueError(f"a target of shape {target.shape} for {guard.speed.shape} joints")
    if not reference.takes(stamp):
        return False, False, False
    if reference.stamp is not None and restarted(stamp, reference.stamp):
        reference.reset()
    step = None if reference.stamp is None else stamp - reference.stamp
    if reference.stamp is None and q is None:
        limited = np.clip(target, JOINT_LOWER, JOINT_UPPER)  # nothing to step from yet
    else:
        start = reference.target if reference.stamp is not None else q
        limited = guard.limit(now, start, target, step)
    # late, not forged: a burst's stamps lie behind the clock; stamps forged far apart run ahead
    late = guard.sent_in_time(target, step) and stamp <= now + BURST_PERIODS * guard.period
    # what is reported: a move beyond the stamps' round-off (a stream at the limits is clipped
    # by an ulp now and then)
    moved, reported = _moved(limited, target, guard.speed, STAMP_TOLERANCE)
    if velocity is not None:
        velocity = None if moved else guard_velocity(limited, velocity, guard.speed)
    return reference.add(stamp, limited, velocity), reported and not late, reported and late


def within_limits(q_des: FloatArray, qd_des: FloatArray) -> None:
    """Clip a reference into the joint limits in place, and stop it at a limit it runs into:
    carried along its velocity it could be driven past the stop by the velocity term."""
    _within_limits(q_des, qd_des, JOINT_LOWER, JOINT_UPPER)


@njit
def _stepped_toward(start: FloatArray, target: FloatArray, speed: FloatArray, dt: float,
                    lower: FloatArray, upper: FloatArray) -> FloatArray:
    """start + clip(clip(target, lower, upper) − start, ±speed · dt)."""
    out = np.empty(start.shape[0])
    for i in range(start.shape[0]):
        out[i] = stepped(start[i], clipped(target[i], lower[i], upper[i]), speed[i] * dt)
    return out


@njit
def _inside_and_within(target: FloatArray, previous: FloatArray, speed: FloatArray, dt: float,
                       lower: FloatArray, upper: FloatArray) -> bool:
    """``target`` within [lower, upper] and within ``speed`` · ``dt`` of ``previous``."""
    for i in range(target.shape[0]):
        if not (lower[i] <= target[i] <= upper[i]
                and abs(target[i] - previous[i]) <= speed[i] * dt):
            return False
    return True


@njit
def _moved(limited: FloatArray, target: FloatArray, speed: FloatArray,
           tolerance: float) -> tuple[bool, bool]:
    """(the guard changed the target, by more than ``speed`` · ``tolerance`` on some joint)."""
    moved, beyond = False, False
    for i in range(target.shape[0]):
        if limited[i] != target[i]:
            moved = True
            beyond |= abs(limited[i] - target[i]) > speed[i] * tolerance
    return moved, beyond


@njit
def _guarded_velocity(target: FloatArray, velocity: FloatArray, speed: FloatArray,
                      out: FloatArray, lower: FloatArray, upper: FloatArray) -> None:
    """:func:`guard_velocity` into ``out`` (zeros: a velocity not finite)."""
    if not all_finite(velocity):
        return
    ratio = largest_ratio(velocity, speed)
    for i in range(velocity.shape[0]):
        out[i] = velocity[i] / ratio if ratio > 1.0 else velocity[i]
    _stop_outward(target, out, lower, upper)


@njit
def _within_limits(q: FloatArray, qd: FloatArray, lower: FloatArray, upper: FloatArray) -> None:
    """:func:`within_limits` (the limits passed: a cached kernel does not see a changed global)."""
    for i in range(q.shape[0]):
        q[i] = clipped(q[i], lower[i], upper[i])
    _stop_outward(q, qd, lower, upper)


@njit
def _stop_outward(q: FloatArray, qd: FloatArray, lower: FloatArray, upper: FloatArray) -> None:
    """qd 0 where it drives a joint at or past its limit further out."""
    for i in range(q.shape[0]):
        if (q[i] <= lower[i] and qd[i] < 0) or (q[i] >= upper[i] and qd[i] > 0):
            qd[i] = 0.0
