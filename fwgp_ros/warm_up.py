"""Compile (or load from the disk cache) every numba kernel before a loop needs it.

numba compiles a kernel at its first call: ~30 s for all of them on a 2-core machine the first
time, ~0.5 s to load them from the cache (:mod:`fwgp_ros.jit`) afterwards. Done lazily, that
first call would stall a node's control loop or a timed headless run; the builders
(:mod:`fwgp_ros.builders`) call :func:`warm_up` when they build the objects, so it happens at
start instead. Once per process.
"""

from __future__ import annotations

from functools import cache

import numpy as np


@cache
def warm_up() -> None:
    """One GP update, prediction and (rate-limited) inversion of every model kind, on a
    throwaway model, and two steps of the analytic IK; a few periods of the controller's
    rule (targets with and without velocity, the observer) and of the simulator."""
    _learn_and_invert()
    _control_and_step()


def _learn_and_invert() -> None:
    from fwgp_ros.ik.analytic import AnalyticIK
    from fwgp_ros.ik.cg_inverse import CGInverse, true_kinematics
    from fwgp_ros.ik.rate_limited import RateLimitedIK
    from fwgp_ros.ik.variance_penalty import inverted_model
    from fwgp_ros.kinematics.wam_dh import THETA_REST, forward_kinematics
    from fwgp_ros.models.sogp import SparseOnlineGP

    gp = SparseOnlineGP(7, 3, max_size=1)
    for offset in (0.0, 0.1, 0.2):  # add, then add and remove
        gp.update(THETA_REST + offset, forward_kinematics(THETA_REST + offset))
    gp.predict(THETA_REST)
    gp.predict_batch(THETA_REST[None, :])
    target = forward_kinematics(THETA_REST + 0.05)
    for beta in (0.0, 1e-4):
        model, penalties = inverted_model(gp, beta)
        CGInverse().solve(model, target, THETA_REST, penalties, trust_radius=0.1)
        limited = RateLimitedIK(CGInverse(), np.full(7, 0.002), THETA_REST - 1, THETA_REST + 1,
                                0.002, catch_up_speed=0.1)
        limited.step(model, target, THETA_REST, penalties)
    CGInverse().solve(true_kinematics, target, THETA_REST)
    CGInverse().solve(lambda theta: true_kinematics(theta), target, np.array(THETA_REST))
    analytic = AnalyticIK(np.ones(7))
    for k in range(2):
        analytic.step(target, THETA_REST, 0.002 * k)


def _control_and_step() -> None:
    from fwgp_ros.control.computed_torque import ComputedTorque
    from fwgp_ros.control.joint_tracker import JointTracker
    from fwgp_ros.control.reference import JointReference
    from fwgp_ros.control.speed_guard import SpeedGuard
    from fwgp_ros.kinematics.wam_dh import THETA_REST
    from sim_bridge.mjcf import TORQUE_LIMITS
    from sim_bridge.wam import CONTROL_PERIOD, WamSim, model_path

    sim = WamSim("end_effector")
    law = ComputedTorque(model_path("end_effector"), np.full(7, 900.0), np.full(7, 60.0),
                         np.array(TORQUE_LIMITS), disturbance_time_constant=0.05)
    tracker = JointTracker(law, JointReference(0.01, 0.02, 0.02, 0.1), SpeedGuard(CONTROL_PERIOD))
    for k, velocity in enumerate((None, None, np.ones(7), None)):
        t = k * CONTROL_PERIOD
        q, qd = sim.positions, sim.velocities
        tracker.add_target(t, q, t + CONTROL_PERIOD, THETA_REST + 1e-4 * k, velocity)
        sim.step(tracker.torque(t, q, qd, hold=k == 3)[0])
