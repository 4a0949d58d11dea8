"""The disturbance observer: computed torque on an arm its model does not match (link masses
±10 %, viscous and Coulomb losses in the drives) follows its reference far closer with it, the
estimate stays bounded and finite whatever the velocities do, a gap between states stops its
updates and a reset forgets it."""

from __future__ import annotations

import numpy as np

from fwgp_ros.control.computed_torque import DISTURBANCE_BOUND, ComputedTorque
from fwgp_ros.kinematics.wam_dh import THETA_REST
from sim_bridge.mjcf import TORQUE_LIMITS
from sim_bridge.wam import WamSim, model_path

KP, KD = np.full(7, 900.0), np.full(7, 60.0)
PERIOD = 0.002  # s: the observer skips gaps of more than five
MASS_SCALE = np.array([1.1, 0.9, 1.1, 0.9, 1.1, 0.9, 1.1])  # the realistic world's
DAMPING = np.array([1.5, 1.5, 0.5, 0.5, 0.1, 0.1, 0.02])
FRICTION = np.array([1.5, 1.5, 0.6, 0.6, 0.1, 0.1, 0.03])


def law(time_constant: float) -> ComputedTorque:
    return ComputedTorque(model_path("end_effector"), KP, KD, np.array(TORQUE_LIMITS),
                          MASS_SCALE, time_constant, PERIOD)


def tracking_error(time_constant: float, seconds: float = 4.0) -> float:
    """RMS joint error [rad] over the last half of a 0.5 Hz swing of every joint."""
    sim = WamSim("end_effector", 0.002, np.array(TORQUE_LIMITS), DAMPING, FRICTION)
    sim.reset(THETA_REST)
    control = law(time_constant)
    w, amplitude = np.pi, 0.2
    errors = []
    for _ in range(round(seconds / 0.002)):
        t = sim.time
        q_des = THETA_REST + amplitude * np.sin(w * t)
        qd_des = np.full(7, amplitude * w * np.cos(w * t))
        qdd_des = np.full(7, -amplitude * w * w * np.sin(w * t))
        tau, _ = control.torque(sim.positions, sim.velocities, q_des, qd_des, qdd_des, t)
        if t > seconds / 2:
            errors.append(sim.positions - q_des)
        sim.step(tau)
    return float(np.sqrt(np.mean(np.square(errors))))


def test_the_observer_takes_out_most_of_what_the_model_does_not_know() -> None:
    without, with_observer = tracking_error(0.0), tracking_error(0.05)
    print(f"\nRMS joint error {without:.2e} rad without, {with_observer:.2e} rad with")
    assert with_observer < 0.25 * without


def test_the_estimate_stays_bounded_and_a_gap_stops_its_updates() -> None:
    control = law(0.01)
    q, qd, zero = THETA_REST.copy(), np.zeros(7), np.zeros(7)
    bound = DISTURBANCE_BOUND * np.array(TORQUE_LIMITS)
    stamp = 0.0
    for k in range(200):  # velocities jumping by 1000 rad/s every period
        stamp = PERIOD * k
        control.torque(q, qd + (1e3 if k % 2 else -1e3), q, zero, zero, stamp)
        assert np.all(np.abs(control.observer.estimate) <= bound + 1e-12)
    assert np.abs(control.observer.estimate).max() > 0.5 * bound.min()
    control.torque(q, np.full(7, np.nan), q, zero, zero, stamp + PERIOD)
    assert np.isfinite(control.observer.estimate).all()
    stamp += PERIOD
    held = control.observer.estimate.copy()
    for later in (stamp, stamp - 1.0):  # repeated, restarted
        control.torque(q, qd, q, zero, zero, later)
        np.testing.assert_array_equal(control.observer.estimate, held)
    control.reset()
    np.testing.assert_array_equal(control.observer.estimate, np.zeros(7))
    control.torque(q, qd, q, zero, zero, 0.0)
    control.torque(q, qd + 1.0, q, zero, zero, 5.5 * PERIOD)  # just beyond the gap
    np.testing.assert_array_equal(control.observer.estimate, np.zeros(7))
    control.torque(q, qd + 2.0, q, zero, zero, 6.5 * PERIOD)  # a period later: it updates
    assert np.abs(control.observer.estimate).max() > 0.0
