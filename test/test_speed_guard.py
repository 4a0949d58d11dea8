"""The controller's speed guard: no flood, no forged stamp and no rate moves the reference
faster than the joint speed limits on the controller's clock, plus its burst."""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.control.reference import JointReference
from fwgp_ros.control.speed_guard import BURST_PERIODS, SpeedGuard, add_guarded, guard_velocity
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, MAX_JOINT_SPEED, THETA_REST

PERIOD = 0.002
FAR = np.clip(THETA_REST + 3.0, JOINT_LOWER, JOINT_UPPER)  # beyond any one step


def moved(guard: SpeedGuard, arrivals: list[tuple[float, float]]) -> np.ndarray:
    """Feed targets at FAR with (clock, stamp) pairs; the reference's last target."""
    q = THETA_REST.copy()
    previous = None
    for now, stamp in arrivals:
        q = guard.limit(now, q, FAR, None if previous is None else stamp - previous)
        previous = stamp
    return q


def test_a_regular_stream_moves_at_the_speed_limit_and_no_faster() -> None:
    n = 500
    q = moved(SpeedGuard(PERIOD), [(k * PERIOD, k * PERIOD) for k in range(n)])
    # at the limit every period (first one included), unless the joint is already at FAR
    want = np.minimum(np.abs(FAR - THETA_REST), MAX_JOINT_SPEED * n * PERIOD)
    np.testing.assert_allclose(np.abs(q - THETA_REST), want, atol=1e-12)


def test_a_flood_in_one_period_shares_the_bank_not_one_period_each() -> None:
    flood = [(1.0, 1.0 + k * PERIOD) for k in range(1000)]  # 1000 targets, one clock instant
    q = moved(SpeedGuard(PERIOD), flood)
    # the first target's period, then at most the bank's burst
    bound = MAX_JOINT_SPEED * (1 + BURST_PERIODS) * PERIOD + 1e-12
    assert np.all(np.abs(q - THETA_REST) <= bound)


def test_stamps_forged_far_apart_buy_no_more_than_the_clock_has_seen() -> None:
    forged = [(1.0 + k * PERIOD, 1.0 + 0.9 * k) for k in range(100)]  # 0.9 s apart, at 500 Hz
    q = moved(SpeedGuard(PERIOD), forged)
    bound = MAX_JOINT_SPEED * (100 + BURST_PERIODS) * PERIOD + 1e-12
    assert np.all(np.abs(q - THETA_REST) <= bound)
    assert np.any(np.abs(q - THETA_REST) > 0.5 * bound)  # it still moves, at the limit


def test_targets_are_clipped_into_the_joint_limits() -> None:
    q = SpeedGuard(PERIOD).limit(0.0, JOINT_UPPER.copy(), JOINT_UPPER + 1.0, None)
    np.testing.assert_array_equal(q, JOINT_UPPER)


def test_a_target_s_velocity_is_held_to_the_speed_limits_and_never_out_of_a_stop() -> None:
    """Sent with a target, θ̇_d is scaled as a whole (its direction kept) to the speed limits,
    and a joint at a stop is not carried further out along it."""
    velocity = MAX_JOINT_SPEED * np.linspace(-3.0, 3.0, 7)
    guarded = guard_velocity(THETA_REST, velocity, MAX_JOINT_SPEED)
    assert np.all(np.abs(guarded) <= MAX_JOINT_SPEED * (1 + 1e-12))
    np.testing.assert_allclose(guarded, velocity / 3.0)
    at_stops = THETA_REST.copy()
    at_stops[0], at_stops[1] = JOINT_LOWER[0], JOINT_UPPER[1]
    small = np.array([-0.1, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0])
    guarded = guard_velocity(at_stops, small, MAX_JOINT_SPEED)
    np.testing.assert_array_equal(guarded, [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    back = guard_velocity(at_stops, -small, MAX_JOINT_SPEED)  # back inside: kept
    np.testing.assert_array_equal(back, -small)


def test_a_guarded_target_loses_its_velocity_and_a_restart_steps_from_the_joints() -> None:
    """The velocity belongs to the IK's motion: a target the guard moved is added without it
    (the reference estimates it); a stamp far behind the reference's steps from the joints, not
    from the old timeline's target; a non-finite velocity is none."""
    from fwgp_ros.control.speed_guard import within_limits

    def fresh() -> JointReference:
        return JointReference(0.01, 0.02, 0.02, max_gap=0.1)

    guard, reference = SpeedGuard(PERIOD), fresh()
    v = np.full(7, 0.1)
    assert add_guarded(guard, reference, 10.0, THETA_REST, 10.0, THETA_REST, v) == (
        True, False, False)
    np.testing.assert_array_equal(reference.velocity, v)
    added, limited, late = add_guarded(guard, reference, 10 + PERIOD, THETA_REST, 10 + PERIOD,
                                       FAR, v)
    assert added and limited and not late
    raw = (reference.target - THETA_REST) / PERIOD  # estimated from the guarded step
    np.testing.assert_allclose(reference.velocity, v + PERIOD / (0.01 + PERIOD) * (raw - v))
    elsewhere = THETA_REST + 0.4
    added, limited, late = add_guarded(guard, reference, 10.004, elsewhere, 5.0, elsewhere, v)
    assert added and not limited and not late and reference.stamp == 5.0
    np.testing.assert_array_equal(reference.target, elsewhere)  # not dragged back
    np.testing.assert_array_equal(guard_velocity(THETA_REST, np.full(7, np.nan),
                                                 MAX_JOINT_SPEED), 0.0)
    q_des = JOINT_UPPER + 0.01
    qd_des = np.full(7, 0.5)
    within_limits(q_des, qd_des)
    np.testing.assert_array_equal(q_des, JOINT_UPPER)
    np.testing.assert_array_equal(qd_des, 0.0)  # carried no further out


def test_a_clock_stepping_back_and_forth_refills_no_bank() -> None:
    """In lockstep the guard's clock is the states' stamps, which anyone may forge: a state
    stamped back and then forward again must not buy a new burst each time."""
    guard = SpeedGuard(PERIOD)
    q = guard.limit(10.0, THETA_REST, FAR, None)  # a first target: one period, a full bank
    clock, stamp = 10.0, 10.0
    for _ in range(50):  # targets a period apart while the clock jumps back and forth
        stamp += PERIOD
        clock = 9.0 if clock > 9.5 else 10.0
        q = guard.limit(clock, q, FAR, PERIOD)
    moved = (np.abs(q - THETA_REST) / (MAX_JOINT_SPEED * PERIOD)).max()  # periods of motion
    assert moved <= 1 + BURST_PERIODS + 1e-9  # the first period and the burst, nothing more


def test_a_target_not_newer_is_dropped_before_the_guard_counts_it() -> None:
    """An IK that ticks twice on one stamp sends a second target with that stamp, a little
    further along: not taken, it is not a target too fast either."""

    guard, reference = SpeedGuard(PERIOD), JointReference(0.01, 0.02, 0.02, max_gap=0.1)
    assert add_guarded(guard, reference, 10.0, THETA_REST, 10.0, THETA_REST, None) == (
        True, False, False)
    nudged = THETA_REST + 0.5 * MAX_JOINT_SPEED * PERIOD
    for stamp in (10.0, 10.0 - PERIOD):  # the same stamp again, and an older one
        assert add_guarded(guard, reference, 10.001, THETA_REST, stamp, nudged, None) == (
            False, False, False)
    np.testing.assert_array_equal(reference.target, THETA_REST)


def test_a_burst_after_a_stall_is_late_not_too_fast_and_still_limited() -> None:
    """Targets a period apart in their stamps, within the speed limits over each step, that
    arrive at once after a stall (20 periods): the reference still moves no faster than the
    bank allows, but the sender did nothing wrong, so they are late, not limited."""

    guard, reference = SpeedGuard(PERIOD), JointReference(0.01, 0.02, 0.02, max_gap=0.1)
    add_guarded(guard, reference, 10.0, THETA_REST, 10.0, THETA_REST, None)
    step = MAX_JOINT_SPEED * PERIOD  # a full period's motion at the limits, each target
    verdicts = [add_guarded(guard, reference, 10.04, THETA_REST, 10.0 + k * PERIOD,
                            THETA_REST + k * step, None) for k in range(1, 21)]
    assert all(added and not limited for added, limited, _ in verdicts)
    assert any(late for *_, late in verdicts)
    moved = (np.abs(reference.target - THETA_REST) / step).max()  # periods of motion
    assert moved <= BURST_PERIODS + 1e-9
    # Stamps forged 0.9 s apart, each step within the speed limits over its stamps: they run
    # ahead of the clock, so they are limited, not late.
    guard, reference = SpeedGuard(PERIOD), JointReference(0.01, 0.02, 0.02, max_gap=10.0)
    add_guarded(guard, reference, 10.0, THETA_REST, 10.0, THETA_REST, None)
    forged = [add_guarded(guard, reference, 10.0 + k * PERIOD, THETA_REST, 10.0 + 0.9 * k,
                          THETA_REST + 3 * k * step, None) for k in range(1, 21)]
    assert not any(late for *_, late in forged) and any(limited for _, limited, _ in forged)
    # A stream at exactly the limits, its stamps a period apart up to their round-off, is
    # neither: the guard clips it by an ulp at most.
    guard, reference = SpeedGuard(PERIOD), JointReference(0.01, 0.02, 0.02, max_gap=0.1)
    stamps = np.round(1.8e9 + np.arange(300) * PERIOD, 9)  # nanosecond stamps at epoch scale
    for k, stamp in enumerate(stamps):
        verdict = add_guarded(guard, reference, float(stamp), THETA_REST, float(stamp),
                              THETA_REST + min(k, 100) * step, None)
        assert verdict[1:] == (False, False), (k, verdict)


def test_a_target_or_velocity_of_the_wrong_length_is_an_error_not_a_read_past_its_end() -> None:
    """The guard's kernels check no bounds: the shapes are checked before them."""
    guard, reference = SpeedGuard(PERIOD), JointReference(0.01, 0.02, 0.02, max_gap=0.1)
    with pytest.raises(ValueError, match="shape"):
        add_guarded(guard, reference, 0.0, THETA_REST, 0.0, THETA_REST[:6], None)
    with pytest.raises(ValueError, match="shape"):
        guard_velocity(THETA_REST, np.ones(6), MAX_JOINT_SPEED)
