"""The LWPR IK core's mechanics: it holds until it has measured the arm, learns θ̇ from the
arm's motion at the interval midpoints, explores reproducibly, and never steps faster than
the joint speed limits. (Its closed-loop numbers come from the headless runner.)"""

from __future__ import annotations

import numpy as np

from fwgp_ros.ik.lwpr_ik import LwprIK, velocity_model
from fwgp_ros.kinematics.wam_dh import MAX_JOINT_SPEED, THETA_REST, forward_kinematics

PERIOD = 0.002


def test_holds_until_the_arm_has_been_measured() -> None:
    ik = LwprIK(velocity_model(), MAX_JOINT_SPEED)
    x = forward_kinematics(THETA_REST)
    for k in range(5):
        np.testing.assert_array_equal(ik.step(x, THETA_REST, k * PERIOD), THETA_REST)
    ik.observe(0.0, THETA_REST, np.zeros(7), x)
    moved = ik.step(x, THETA_REST, 5 * PERIOD)
    assert not np.array_equal(moved, THETA_REST)  # exploration (and the pull) act at once


def test_learns_the_joint_velocity_of_a_steady_motion() -> None:
    ik = LwprIK(velocity_model(), MAX_JOINT_SPEED)
    v = np.array([0.2, -0.1, 0.1, 0.3, 0.0, 0.1, 0.0])  # rad/s
    for k in range(300):
        t = k * PERIOD
        q = THETA_REST + v * t
        ik.observe(t, q, v, forward_kinematics(q))
    q_mid = THETA_REST + v * 299.5 * PERIOD
    x_dot = (forward_kinematics(THETA_REST + v * 300 * PERIOD)
             - forward_kinematics(THETA_REST + v * 299 * PERIOD)) / PERIOD
    np.testing.assert_allclose(ik.model.predict(np.concatenate((x_dot, q_mid))), v, atol=0.01)


def test_exploration_is_seeded_and_steps_respect_the_speed_limits() -> None:
    def run(seed: int) -> np.ndarray:
        ik = LwprIK(velocity_model(), MAX_JOINT_SPEED, exploration_std=5.0, seed=seed)
        q = THETA_REST.copy()
        x = forward_kinematics(q)
        targets = [q]
        for k in range(200):
            ik.observe(k * PERIOD, q, np.zeros(7), x)
            targets.append(ik.step(x, q, k * PERIOD).copy())
        return np.array(targets)

    a, b, c = run(0), run(0), run(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    steps = np.abs(np.diff(a, axis=0))
    assert np.all(np.isfinite(a))
    assert np.all(steps <= MAX_JOINT_SPEED * PERIOD + 1e-12)
    assert np.any(steps > 0.99 * MAX_JOINT_SPEED * PERIOD)  # 5 rad/s exploration is capped
