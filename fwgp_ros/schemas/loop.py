"""The parameters of every looping node (:mod:`fwgp_ros.ros.periodic`), ROS-free so that the
headless runner and the docs read them without rclpy."""

from __future__ import annotations

from fwgp_ros.health import DEFAULT_MISS_WARN
from fwgp_ros.parameters import BUILT, SAFETY, TIMING, Param, fraction, one_of, positive

LOOP_PARAMS = (
    Param("rate_hz", 500.0, "loop rate [Hz] in realtime mode", (positive,), fixed=TIMING),
    Param("diagnostics_period", 1.0, "s between /diagnostics messages", (positive,), fixed=TIMING),
    Param("diagnostics_miss_warn", DEFAULT_MISS_WARN,
          "realtime: WARN when more than this fraction of a diagnostics window's ticks missed "
          "their deadline", (fraction,), fixed=BUILT),
    Param("max_stamp_ahead", 0.5, "s: an input stamped further ahead of the node's clock is "
          "dropped and counted as future_stamps, never waited for", (positive,), fixed=SAFETY),
    Param("loop", "drain", "realtime loop: drain (take messages in the loop) or executor",
          (one_of("drain", "executor"),), fixed=TIMING),
)
