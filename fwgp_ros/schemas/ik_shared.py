"""The parameters every IK node shares (:mod:`fwgp_ros.nodes.ik_base`), ROS-free so that the
headless runner and the docs read them without rclpy."""

from __future__ import annotations

from fwgp_ros.kinematics.wam_dh import MAX_JOINT_SPEED, THETA_REST
from fwgp_ros.parameters import (
    BUILT,
    SAFETY,
    TIMING,
    Param,
    all_finite,
    all_positive,
    length,
    non_negative,
    positive,
)

SHARED_PARAMS = (
    Param("theta_rest", THETA_REST.tolist(), "rest posture [rad]", (length(7), all_finite),
          fixed=BUILT),
    Param("limit_margin", 0.05, "distance [rad] kept from every joint limit (room for the "
          "tracking error: the arm itself must never reach a limit)", (non_negative,),
          fixed=SAFETY),
    Param("max_joint_speed", MAX_JOINT_SPEED.tolist(), "rate limit [rad/s] of the published target",
          (length(7), all_positive), fixed=SAFETY),
    Param("desired_timeout", 0.5, "s without task_space/desired before holding the target",
          (positive,), fixed=SAFETY),
    Param("state_timeout", 0.05, "s without joint_states before the target stops moving (a "
          "target that moved on without the arm would make the arm lunge when states return)",
          (positive,), fixed=SAFETY),
    Param("lockstep_timeout", 0.2, "lockstep: wall s to wait for the desired point of a state",
          (positive,), fixed=TIMING),
)
