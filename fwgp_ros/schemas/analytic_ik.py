"""The parameters of ``analytic_ik``, ROS-free so that the headless runner and the docs read
them without rclpy."""

from __future__ import annotations

from fwgp_ros.parameters import BUILT, Param, non_negative, positive
from fwgp_ros.schemas.ik_shared import SHARED_PARAMS

PARAMS = (
    Param("gain", 20.0, "K [1/s] of the task-space error feedback", (non_negative,), live=True),
    Param("nullspace_gain", 0.5, "k₀ [1/s] of the null-space pull to theta_rest",
          (non_negative,), live=True),
    Param("damping_threshold", 0.05, "ε [m/rad]: damp when σ_min(J) falls below it",
          (positive,), fixed=BUILT),
    Param("max_damping", 0.05, "ρ_max [m/rad] of the damped least squares at σ_min = 0",
          (non_negative,), fixed=BUILT),
    Param("max_gap", 0.1, "s between desired points beyond which ẋ_d restarts from 0",
          (positive,), fixed=BUILT),
    *SHARED_PARAMS,
)
