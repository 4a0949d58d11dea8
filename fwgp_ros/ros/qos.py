"""QoS per kind of stream (docs/architecture.md has the table of every topic).

Publishers are reliable so that every subscriber matches them: the control loop subscribes
best effort with depth 1 (the latest value is all it wants), the recorder reliably with a deep
queue (it wants every message). A reliable reader never matches a best-effort writer.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# A reliable keep-last writer drops a sample its reader has not acknowledged once its history
# moves on: a stalled recorder or learner lost ~45 messages per topic per 0.4 s stall at depth
# 10. The writers keep 2 s of 500 Hz, as the recorder's queues do (``queue_depth``), so that a
# reader stalled less than that misses nothing. Best-effort readers never wait for it.
WRITER_HISTORY = 1000
STREAM_PUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=WRITER_HISTORY, reliability=ReliabilityPolicy.RELIABLE
)
STREAM_SUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
# The commands' writers (joint_command, effort_controller/commands) are streams at 500 Hz too.
COMMAND_PUB = STREAM_PUB
# Lockstep: every sample is one step of the loop and must arrive, so inputs that trigger a tick
# are reliable there (one message per step is in flight, so depth 10 never fills).
TRIGGER_SUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)


def input_sub(lockstep: bool) -> QoSProfile:
    """QoS of a stream a node samples (realtime) or is stepped by (lockstep)."""
    return TRIGGER_SUB if lockstep else STREAM_SUB


LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
# Lockstep: the IK picks the model in force by its stamp, so none may be overwritten unread;
# 100 models are 2 s of the learner's default 50 a second, the recorder's stall budget too.
LATCHED_QUEUE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def model_qos(lockstep: bool) -> QoSProfile:
    """QoS of ``fwgp/model``, at both ends."""
    return LATCHED_QUEUE if lockstep else LATCHED
