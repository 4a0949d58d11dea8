"""The parameters of ``bag_replay``, ROS-free so that the headless runner and the docs read them
without rclpy."""

from __future__ import annotations

from fwgp_ros.parameters import ONCE, TIMING, WIRING, Param, non_negative, positive

PARAMS = (
    Param("bag", "", "bag folder to play", fixed=WIRING),
    Param("rate", 1.0, "playback speed factor (2.0: twice as fast)", (positive,), fixed=TIMING),
    Param("start_offset", 0.0, "s of the bag skipped at the start", (non_negative,), fixed=ONCE),
    Param("loop", False, "start over at the end, until stopped", fixed=ONCE),
    Param("publish_clock", False, "publish the bag's time on /clock", fixed=TIMING),
    Param("clock_rate_hz", 100.0, "/clock messages per wall second", (positive,), fixed=TIMING),
    Param("queue_depth", 2500, "keep-last depth of the publishers (5 s at 500 Hz, as the "
          "pipeline's writers: a reliable reader, a recorder, stalled up to 2 s misses nothing)",
          (positive,), fixed=WIRING),
    Param("wait_for_subscribers", 0.0,
          "s to wait at most for a subscriber on every played topic (0: don't wait)",
          (non_negative,), fixed=ONCE),
    Param("delay", 0.0, "s between creating the publishers and the first message",
          (non_negative,), fixed=ONCE),
    Param("progress_period", 1.0, "s between progress lines", (positive,), fixed=TIMING),
)
LIST_PARAMS = {
    "topics": "topics to play (unset: all)",
    "remap": "FROM:=TO entries: play FROM's messages on TO",
}
