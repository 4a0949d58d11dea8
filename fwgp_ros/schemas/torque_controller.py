"""The parameters of ``torque_controller``, ROS-free so that the headless runner and the docs
read them without rclpy."""

from __future__ import annotations

import numpy as np

from fwgp_ros.parameters import (
    BUILT,
    SAFETY,
    TIMING,
    Param,
    all_non_negative,
    all_positive,
    each_at_least,
    each_at_most,
    length,
    non_negative,
    positive,
)
from sim_bridge.mjcf import TORQUE_LIMITS

PARAMS = (
    Param("kp", [900.0] * 7, "position gains [1/s^2] of the error dynamics",
          (length(7), all_non_negative), live=True),
    Param("kd", [60.0] * 7, "velocity gains [1/s]", (length(7), all_non_negative),
          live=True),
    Param("torque_limits", list(TORQUE_LIMITS), "torque bounds [N m], at most the "
          "simulated WAM's own bounds and at least half of them (holding the arm against gravity "
          "takes up to 23 %)", (length(7), all_positive, each_at_most(TORQUE_LIMITS),
                                each_at_least(0.5 * np.array(TORQUE_LIMITS))), live=True),
    Param("mass_scale", [1.0] * 7, "scale of each link's mass and inertia in the model",
          (length(7), all_positive), fixed=BUILT),
    Param("disturbance_time_constant", 0.0, "low-pass time constant [s] of the disturbance "
          "observer, which adds the torques the model does not explain (0: off)",
          (non_negative,), fixed=BUILT),
    Param("velocity_filter_tau", 0.01, "low-pass time constant [s] of q̇_d estimated from a "
          "joint_command without velocity", (positive,), fixed=BUILT),
    Param("accel_filter_tau", 0.02, "low-pass time constant [s] of q̈_d", (positive,), fixed=BUILT),
    Param("max_extrapolation", 0.02,
          "longest time [s] q_d is carried along q̇_d from its target's stamp, ahead or back",
          (positive,), fixed=SAFETY),
    Param("command_timeout", 0.05, "s without a joint_command before holding", (positive,),
          fixed=SAFETY),
    Param("state_timeout", 0.05, "s without joint_states before commanding stops",
          (positive,), fixed=SAFETY),
    Param("max_state_age", 0.25, "realtime: a joint_states stamped more than this many s "
          "before this node's clock is dropped (0: no check; else at least state_timeout; needs "
          "the hosts' clocks to agree)", (non_negative,), fixed=SAFETY),
    Param("lockstep_timeout", 0.2, "lockstep: wall s to wait for the command of a new state",
          (positive,), fixed=TIMING),
    Param("lockstep_pipelined", False, "lockstep: apply the target solved from the state "
          "before (the IK works in parallel: faster, but learning is less robust) instead of "
          "waiting for the one solved from this state", fixed=TIMING),
)
