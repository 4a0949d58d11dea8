"""The parameters of ``wam_markers``, ROS-free so that the headless runner and the docs read
them without rclpy."""

from __future__ import annotations

from fwgp_ros.parameters import BUILT, TIMING, WIRING, Param, one_of, positive

PARAMS = (
    Param("rate_hz", 30.0, "markers published per second", (positive,), fixed=TIMING),
    Param("trail_s", 10.0, "s of the desired and tracked paths drawn", (positive,), fixed=BUILT),
    Param("tracked_topic", "task_space/measured", "the red trail's topic",
          (one_of("task_space/measured", "task_space/end_effector", "task_space/ball"),),
          fixed=WIRING),
)
