"""The control law's own limits: it never commands an acceleration that takes a joint past its
speed limit within a period, and a torque beyond the limits keeps the acceleration's direction
(scaled as a whole), where clipping joint by joint would not."""

from __future__ import annotations

import numpy as np

from fwgp_ros.control.computed_torque import ComputedTorque
from fwgp_ros.kinematics.wam_dh import MAX_JOINT_SPEED, THETA_REST
from sim_bridge.mjcf import TORQUE_LIMITS
from sim_bridge.wam import model_path

PERIOD = 0.002
LIMITS = np.array(TORQUE_LIMITS)


def law(torque_limits: np.ndarray = LIMITS) -> ComputedTorque:
    return ComputedTorque(model_path("end_effector"), np.full(7, 900.0), np.full(7, 60.0),
                          torque_limits, period=PERIOD)


def acceleration(control: ComputedTorque, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The acceleration ``tau`` gives the law's own model at THETA_REST, ``qd``."""
    bias = control.inverse_dynamics(THETA_REST, qd, np.zeros(7))
    mass = np.column_stack([control.inverse_dynamics(THETA_REST, qd, e) - bias
                            for e in np.eye(7)])
    return np.linalg.solve(mass, tau - bias)


def test_a_far_reference_accelerates_no_joint_past_its_speed_limit_in_a_period() -> None:
    control = law(np.full(7, 1e6))  # torque to spare: only the speed clamp may act
    qd = 0.9 * MAX_JOINT_SPEED * np.array([1, -1, 1, -1, 1, -1, 1])
    q_des = THETA_REST + 0.5 * np.sign(qd)  # far ahead of every joint's motion
    tau, saturated = control.torque(THETA_REST, qd, q_des, np.zeros(7), np.zeros(7), 0.0)
    reached = qd + PERIOD * acceleration(control, qd, tau)
    assert not saturated and control.speed_limited_periods == 1
    np.testing.assert_allclose(np.abs(reached), MAX_JOINT_SPEED, rtol=1e-9)


def test_a_joint_over_its_limit_is_brought_back_to_it() -> None:
    control = law(np.full(7, 1e6))
    qd = 1.5 * MAX_JOINT_SPEED
    tau, _ = control.torque(THETA_REST, qd, THETA_REST + 1.0, qd, np.zeros(7), 0.0)
    reached = qd + PERIOD * acceleration(control, qd, tau)
    np.testing.assert_allclose(reached, MAX_JOINT_SPEED, rtol=1e-9)


def test_a_saturated_torque_keeps_the_direction_of_the_acceleration() -> None:
    limits = LIMITS
    control = law(limits)
    q_des = THETA_REST + 0.002 * np.arange(1, 8)  # a small step: within the speed clamp
    tau, saturated = control.torque(THETA_REST, np.zeros(7), q_des, np.zeros(7),
                                    np.full(7, 400.0), 0.0)
    assert saturated and np.all(np.abs(tau) <= limits + 1e-12)
    assert control.speed_limited_periods == 0
    wanted = 400.0 + 900.0 * (q_des - THETA_REST)
    got = acceleration(control, np.zeros(7), tau)
    cosine = got @ wanted / (np.linalg.norm(got) * np.linalg.norm(wanted))
    assert cosine > 1 - 1e-9 and np.linalg.norm(got) < np.linalg.norm(wanted)
