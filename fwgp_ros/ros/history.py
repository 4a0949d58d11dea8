"""How many samples the pipeline's writers keep, ROS-free so that the headless runner's bags
declare the same QoS as the nodes offer without importing rclpy.

A reliable keep-last writer drops a sample its reader has not acknowledged once its history
moves on: at depth 10 each 0.5 s stall of the recorder lost ~170 messages a topic at 500 Hz.
A stalled reader also stops emptying its shared-memory port (Fast DDS: 512 messages), which at
the pipeline's rates overflows within 0.15 s; what overflows is repaired from the writer's
history when the reader asks again, at once after the stall or, if that round is lost, at the
writer's next heartbeat, up to 3 s later. The writers keep 5 s of 500 Hz, as the recorder's
queues do (``queue_depth``), so that a stall of up to 2 s plus one missed repair round loses
nothing. Best-effort readers never wait for it.
"""

WRITER_HISTORY = 2500
# Lockstep models: 2 s of the learner's default 50 a second (at 50 Hz the port takes 10 s).
MODEL_QUEUE = 100
