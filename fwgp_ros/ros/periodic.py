"""The loop every fwgp node runs, instrumented once for all of them.

``realtime``: tick on absolute wall-clock deadlines (zero-order hold on the latest inputs),
serving callbacks while waiting. ``lockstep``: tick once per trigger (a new input sample the
node calls :meth:`trigger` for), optionally giving up after ``trigger_timeout`` wall seconds,
so results do not depend on the machine's speed. Either way the loop's rate, period jitter
and deadline misses go to ``/diagnostics`` with the node's own figures.
"""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor

from fwgp_ros.ros.messages import diagnostic_status
from fwgp_ros.ros.params import Param, declare, positive
from fwgp_ros.ros.runner import LoopingNode, spin_until
from fwgp_ros.timing import DeadlineClock, LoopStats

LOOP_PARAMS = (
    Param("rate_hz", 500.0, "loop rate [Hz] in realtime mode", (positive,)),
    Param("diagnostics_period", 1.0, "s between /diagnostics messages", (positive,)),
)


class PeriodicNode(LoopingNode):
    """Subclasses implement :meth:`tick` and may override the hooks below."""

    trigger_timeout: float | None = None  # lockstep: tick anyway after this many wall seconds

    def __init__(self, name: str) -> None:
        super().__init__(name)
        loop = declare(self, LOOP_PARAMS)
        self.period = 1.0 / loop["rate_hz"]
        self.diagnostics_period = loop["diagnostics_period"]
        self.lockstep = bool(self.get_parameter("use_sim_time").value)
        self.stats = LoopStats(self.period)
        self.trigger_timeouts = 0
        self._triggered = False
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

    # hooks ------------------------------------------------------------------------------
    def tick(self) -> None:
        raise NotImplementedError

    def on_start(self) -> None:
        """Called once before the first tick."""

    def on_dropped_periods(self, total: int) -> None:
        """Realtime: the loop fell so far behind that ``total`` periods have been skipped."""

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        """The node's own figures and current problems (empty when all is well); ``loop``
        holds the loop's figures of the same window."""
        return {}, []

    # loop -------------------------------------------------------------------------------
    def trigger(self) -> None:
        self._triggered = True

    def run(self, executor: SingleThreadedExecutor, stop: threading.Event) -> None:
        clock = DeadlineClock(self.period)
        dropped = 0
        self._diag_due = time.monotonic() + self.diagnostics_period
        self.on_start()
        while not stop.is_set():
            if self.lockstep:
                if not self._wait_for_trigger(executor, stop):
                    continue
                slot = time.monotonic()
            else:
                spin_until(executor, clock.remaining)
                slot = clock.deadline
                clock.advance()
                if clock.dropped_periods != dropped:
                    dropped = clock.dropped_periods
                    self.on_dropped_periods(dropped)
            started = self.stats.tick_started()
            self.tick()
            self.stats.tick_finished(started, slot)
            self._maybe_publish_diagnostics(dropped)

    def _wait_for_trigger(self, executor: SingleThreadedExecutor, stop: threading.Event) -> bool:
        """Serve callbacks until triggered (True) or the trigger timeout / a stop (False)."""
        give_up = None if self.trigger_timeout is None else time.monotonic() + self.trigger_timeout
        executor.spin_once(timeout_sec=0.0)
        while not self._triggered:
            if stop.is_set():
                return False
            now = time.monotonic()
            if give_up is not None and now >= give_up:
                self.trigger_timeouts += 1
                return True
            self._maybe_publish_diagnostics(0)
            limit = self._diag_due if give_up is None else min(give_up, self._diag_due)
            executor.spin_once(timeout_sec=max(0.0, min(limit - now, 0.05)))
        self._triggered = False
        return True

    def _maybe_publish_diagnostics(self, dropped: int) -> None:
        now = time.monotonic()
        if now < self._diag_due:
            return
        self._diag_due = now + self.diagnostics_period
        figures = self.stats.summary()
        own, problems = self.node_diagnostics(figures)
        loop_figures: dict[str, float | int | str] = {
            "mode": "lockstep" if self.lockstep else "realtime", **figures,
            "dropped_periods": dropped, "trigger_timeouts": self.trigger_timeouts,
        }
        if figures["deadline_misses"] > 0 and not self.lockstep:
            problems = [*problems, f"{int(figures['deadline_misses'])} deadline misses"]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(f"{self.get_fully_qualified_name()}: loop",
                                        self.get_name(), {**loop_figures, **own}, problems)]
        self._pub_diag.publish(msg)
