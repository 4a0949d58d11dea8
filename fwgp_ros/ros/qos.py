"""QoS per kind of stream (docs/architecture.md has the table of every topic).

Publishers are reliable so that every subscriber matches them: the control loop subscribes
best effort with depth 1 (the latest value is all it wants), the recorder reliably with a deep
queue (it wants every message). A reliable reader never matches a best-effort writer. The
writers' history: :mod:`fwgp_ros.ros.history`.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fwgp_ros.ros.history import MODEL_QUEUE, WRITER_HISTORY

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
# Lockstep: the IK picks the model in force by its stamp, so none may be overwritten unread
# (and the IK's reader in both modes: MODEL_SUB).
LATCHED_QUEUE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=MODEL_QUEUE,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def model_qos(lockstep: bool) -> QoSProfile:
    """QoS of the learner's ``fwgp/model`` writer."""
    return LATCHED_QUEUE if lockstep else LATCHED


# The IK's reader: it checks every model on arrival and keeps the newest good one, so a queue
# lets a good model outlast a burst of junk from another publisher on the domain (realtime).
MODEL_SUB = LATCHED_QUEUE
