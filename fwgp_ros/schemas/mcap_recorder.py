"""The parameters of ``mcap_recorder``, ROS-free so that the headless runner and the docs read
them without rclpy."""

from __future__ import annotations

from fwgp_ros.bag.writer import COMPRESSION, DEFAULT_CHUNK_SIZE
from fwgp_ros.parameters import TIMING, WIRING, Param, one_of, positive

PARAMS = (
    Param("output", "", "bag folder to create ('' = fwgp_bag_<date>-<time> here)", fixed=WIRING),
    Param("global_topics", ["/clock", "/diagnostics"],
          "discovery mode: topics outside the namespace recorded too", fixed=WIRING),
    Param("exclude_topics", ["/rosout", "/parameter_events"], "never recorded", fixed=WIRING),
    Param("compression", "zstd", "chunk compression", (one_of(*COMPRESSION),), fixed=WIRING),
    Param("chunk_size", DEFAULT_CHUNK_SIZE,
          "bytes per chunk: what a SIGKILL can lose (64 KiB ≈ 60 ms of the pipeline)", (positive,),
          fixed=WIRING),
    Param("queue_depth", 2500, "messages queued per topic: >= rate x (worst stall + 3 s, "
          "Fast DDS's heartbeat, for a repair that comes late): 5 s at 500 Hz", (positive,),
          fixed=WIRING),
    Param("max_topics", 256, "topics recorded at most: a flood of topic names on the domain "
          "must not make the recorder subscribe to every one (more are skipped, logged once a "
          "second)", (positive,), fixed=WIRING),
    Param("rate_hz", 100.0, "how often the queues are emptied into the bag [Hz]", (positive,),
          fixed=TIMING),
    Param("discovery_period", 0.5, "s between looks for new topics and publishers", (positive,),
          fixed=TIMING),
    Param("diagnostics_period", 1.0, "s between /diagnostics messages", (positive,), fixed=TIMING),
)
# String-array parameters, unset by default (a Param needs a typed default).
LIST_PARAMS = {"topics": "topics to record (unset: discover all)"}
