"""Pair joint states with task-space measurements that carry the same stamp.

The two streams come from one simulator step (or one robot sample) but arrive separately and
may be dropped or reordered on the way; a pair is only formed from equal stamps, never by
arrival order, and each drop is counted by reason.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np

from fwgp_ros.timing import restarted

Stamp = tuple[int, int]  # (sec, nanosec), compared exactly


class StampPairer:
    """Buffers up to ``depth`` half-pairs; emits (stamp, joints, point) in stamp order."""

    def __init__(self, depth: int = 50) -> None:
        self.depth = depth
        self._pending: OrderedDict[Stamp, tuple[int, np.ndarray]] = OrderedDict()
        self.last_paired: Stamp | None = None
        self.dropped = {"unmatched": 0, "out_of_order": 0, "duplicate": 0}
        self.restarts = 0

    def add_joints(self, stamp: Stamp, joints: np.ndarray) -> tuple[Any, ...] | None:
        return self._add(stamp, 0, joints)

    def add_point(self, stamp: Stamp, point: np.ndarray) -> tuple[Any, ...] | None:
        return self._add(stamp, 1, point)

    def _add(self, stamp: Stamp, side: int, value: np.ndarray) -> tuple[Any, ...] | None:
        if self.last_paired is not None and restarted(_seconds(stamp), _seconds(self.last_paired)):
            self._pending.clear()  # the source restarted: start over
            self.last_paired = None
            self.restarts += 1
        if self.last_paired is not None and stamp <= self.last_paired:
            self.dropped["out_of_order"] += 1
            return None
        waiting = self._pending.get(stamp)
        if waiting is not None and waiting[0] == side:
            self.dropped["duplicate"] += 1
            return None
        if waiting is None:
            self._pending[stamp] = (side, value)
            if len(self._pending) > self.depth:
                self._pending.popitem(last=False)
                self.dropped["unmatched"] += 1
            return None
        del self._pending[stamp]
        for old in [s for s in self._pending if s < stamp]:  # these can never pair now
            del self._pending[old]
            self.dropped["unmatched"] += 1
        self.last_paired = stamp
        joints, point = (value, waiting[1]) if side == 0 else (waiting[1], value)
        return stamp, joints, point


def _seconds(stamp: Stamp) -> float:
    return stamp[0] + 1e-9 * stamp[1]
