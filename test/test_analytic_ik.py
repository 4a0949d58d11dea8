"""The analytic baseline on the DH model in an idealised kinematic loop (the arm is where the
target is): it tracks the figure eight to far below a millimetre, also from a jittered and
gappy desired stream, keeps inside the limits, and stays finite and bounded at singularities.

Measured (seed 0), max error over 10-15 s (the second eight cycle): 0.009 mm (RMS 0.005 mm);
with 20 % of the desired samples dropped and ±0.4 ms stamp jitter 0.017 mm.
"""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.ik.analytic import AnalyticIK, damped_pseudo_inverse
from fwgp_ros.ik.stamped_difference import StampedDifference
from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_UPPER,
    MAX_JOINT_SPEED,
    THETA_REST,
    forward_kinematics,
    position_jacobian,
)
from fwgp_ros.trajectories.commander import ShapeDefaults, TrajectoryCommander

PERIOD = 0.002


def track(stamps: np.ndarray, ik: AnalyticIK | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Targets and task errors of the figure eight sampled at ``stamps``; the arm is at the
    target (idealised kinematic loop)."""
    ik = ik or AnalyticIK(MAX_JOINT_SPEED)
    commander = TrajectoryCommander(forward_kinematics(THETA_REST), ShapeDefaults())
    commander.command("{shape: figure_eight}", 0.0)
    q = THETA_REST.copy()
    targets, errors = np.empty((len(stamps), 7)), np.empty(len(stamps))
    for k, t in enumerate(stamps):
        x_d = commander.position(t)
        q = ik.step(x_d, q, t).copy()
        targets[k], errors[k] = q, np.linalg.norm(forward_kinematics(q) - x_d)
    return targets, errors


def test_tracks_the_figure_eight_far_below_a_millimetre_inside_the_limits() -> None:
    stamps = np.arange(round(15.0 / PERIOD)) * PERIOD
    targets, errors = track(stamps)
    assert errors[stamps >= 10.0].max() < 1e-4
    assert np.all((targets >= JOINT_LOWER) & (targets <= JOINT_UPPER))
    assert np.abs(targets - THETA_REST).max() < 0.8  # the null-space pull keeps the posture


def test_a_jittered_gappy_desired_stream_is_tracked_as_well() -> None:
    rng = np.random.default_rng(0)
    stamps = np.arange(round(15.0 / PERIOD)) * PERIOD
    stamps = stamps[rng.random(len(stamps)) > 0.2]  # 20 % of the samples lost
    stamps = stamps + rng.uniform(-4e-4, 4e-4, len(stamps))  # still in order: 2 ms apart
    _, errors = track(stamps)
    assert errors[stamps >= 10.0].max() < 1e-4


def test_repeated_stamps_leave_the_target_and_it_ignores_the_measured_joints() -> None:
    ik = AnalyticIK(MAX_JOINT_SPEED)
    x0 = forward_kinematics(THETA_REST)
    up = np.array([0.0, 0.001, 0.0])
    first = ik.step(x0, THETA_REST, 0.0).copy()
    moved = ik.step(x0 + up, THETA_REST, PERIOD).copy()
    assert not np.allclose(moved, first)
    np.testing.assert_array_equal(ik.step(x0 + 5 * up, THETA_REST, PERIOD), moved)
    # Integrated from its own target: where the arm lags does not change the next target.
    other = AnalyticIK(MAX_JOINT_SPEED)
    other.step(x0, THETA_REST, 0.0)
    other.step(x0 + up, THETA_REST + 0.3, PERIOD)
    np.testing.assert_array_equal(other.target.value, moved)


def test_damped_least_squares_is_exact_away_from_and_bounded_at_singularities() -> None:
    jac = position_jacobian(THETA_REST)
    pinv, null, sigma_min = damped_pseudo_inverse(jac, 0.05, 0.05)
    assert sigma_min > 0.05
    np.testing.assert_allclose(pinv, np.linalg.pinv(jac), atol=1e-12)
    np.testing.assert_allclose(jac @ null, 0.0, atol=1e-12)
    straight_up = np.zeros(7)  # the arm stretched: J loses rank
    pinv, null, sigma_min = damped_pseudo_inverse(position_jacobian(straight_up), 0.05, 0.05)
    assert sigma_min < 1e-9
    assert np.all(np.isfinite(pinv)) and np.all(np.isfinite(null))
    assert np.linalg.norm(pinv, 2) <= 1 / (2 * 0.05) + 1e-9  # σ/(σ² + ρ²) ≤ 1/(2ρ)


def test_an_unreachable_target_stretches_the_arm_without_nan_or_leaving_the_limits() -> None:
    ik = AnalyticIK(MAX_JOINT_SPEED)
    far = np.array([1.5, 0.0, 0.3])  # beyond the WAM's 0.91 m reach from the shoulder
    q = THETA_REST.copy()
    for k in range(2000):
        q = ik.step(far, q, k * PERIOD).copy()
        assert np.all(np.isfinite(q))
        assert np.all((q >= JOINT_LOWER) & (q <= JOINT_UPPER))
    reach = np.linalg.norm(forward_kinematics(q))
    assert reach > 0.88  # stretched out towards it
    assert ik.damped > 0  # and damped there, near the singularity
    assert ik.sigma_min < 0.05


def test_stamped_difference_restarts_after_a_gap_and_ignores_old_samples() -> None:
    diff = StampedDifference(max_gap=0.1)
    assert diff.update(1.0, np.zeros(3)) == 0.0
    assert diff.update(1.002, np.array([0.002, 0, 0])) == pytest.approx(0.002)
    np.testing.assert_allclose(diff.velocity, [1.0, 0, 0])
    assert diff.update(1.002, np.ones(3)) is None  # repeated stamp
    assert diff.update(0.5, np.ones(3)) is None  # older
    assert diff.update(2.0, np.ones(3)) == 0.0  # after a gap: from rest
    np.testing.assert_array_equal(diff.velocity, np.zeros(3))
