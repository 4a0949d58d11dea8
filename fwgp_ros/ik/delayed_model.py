"""Which published model the IK uses at a given sample time, the same in every run.

The learner publishes a model every so often, stamped with the newest sample it has learned.
In real time the IK simply uses the latest model to arrive. In lockstep (and in the headless
loop) that would make results depend on process scheduling, so there the model in force at
time t is the newest one stamped at or before t − ``delay``, and the IK waits until it knows
which one that is: until a model stamped after t − ``delay`` has arrived. Stamps are compared
to ``STAMP_TOLERANCE``, so that a model stamped exactly ``delay`` before a state is in force
for it whether the stamps are sums of periods (the headless loop) or read from nanoseconds.
"""

from __future__ import annotations

from typing import Generic, TypeVar

from fwgp_ros.timing import STAMP_TOLERANCE

Model = TypeVar("Model")


class DelayedModels(Generic[Model]):
    def __init__(self, delay: float) -> None:
        if delay < 0:
            raise ValueError(f"delay must be >= 0, got {delay}")
        self.delay = delay
        self._queue: list[tuple[float, Model]] = []
        self.newest_stamp = float("-inf")

    def add(self, stamp: float, model: Model) -> None:
        """A published model; one stamped no later than the newest so far replaces nothing
        before it (a learner that was reset or restarted starts a new sequence)."""
        while self._queue and self._queue[-1][0] >= stamp:
            self._queue.pop()
        self._queue.append((stamp, model))
        self.newest_stamp = stamp

    def known(self, t: float) -> bool:
        """Whether the model in force at ``t`` is known (no earlier-stamped one can follow)."""
        return self.newest_stamp > t - self.delay + STAMP_TOLERANCE

    def take(self, t: float) -> Model | None:
        """The newest model stamped at or before ``t − delay`` if it is newer than the last one
        taken, else None; older ones are dropped."""
        due = [i for i, (stamp, _) in enumerate(self._queue)
               if stamp <= t - self.delay + STAMP_TOLERANCE]
        if not due:
            return None
        model = self._queue[due[-1]][1]
        del self._queue[: due[-1] + 1]
        return model
