"""How many samples the pipeline's writers keep, ROS-free so that the headless runner's bags
declare the same QoS as the nodes offer without importing rclpy.

A reliable keep-last writer drops a sample its reader has not acknowledged once its history
moves on: at depth 10 each 0.5 s stall of the recorder lost ~170 messages a topic at 500 Hz.
The writers keep 2 s of 500 Hz, as the recorder's queues do (``queue_depth``), so that a
recorder stalled less than that misses nothing. Best-effort readers never wait for it.
"""

WRITER_HISTORY = 1000
# Lockstep models: 2 s of the learner's default 50 a second, the recorder's stall budget too.
MODEL_QUEUE = 100
