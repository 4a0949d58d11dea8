"""How many samples the pipeline's writers keep, ROS-free so that the headless runner's bags
declare the same QoS as the nodes offer without importing rclpy.

A reliable keep-last writer drops a sample its reader has not acknowledged once its history
moves on: a stalled recorder or learner lost ~45 messages per topic per 0.4 s stall at depth
10. The writers keep 2 s of 500 Hz, as the recorder's queues do (``queue_depth``), so that a
reader stalled less than that misses nothing. Best-effort readers never wait for it.
"""

WRITER_HISTORY = 1000
# Lockstep models: 2 s of the learner's default 50 a second, the recorder's stall budget too.
MODEL_QUEUE = 100
