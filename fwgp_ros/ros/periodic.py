"""The loop every fwgp node runs, instrumented once for all of them.

``realtime``: tick on absolute wall-clock deadlines (zero-order hold on the latest inputs).
With ``loop: drain`` (the default) the loop sleeps until the deadline, then takes every queued
message of its subscriptions itself and hands it to their callbacks — no executor in the hot
path, whose per-callback overhead is the limit at 500 Hz (docs/benchmarks.md); the executor
still serves services and parameter requests every ``SERVICE_PERIOD``. ``loop: executor``
serves everything through ``spin_once`` while waiting (the comparison in
bench/bench_pipeline.py).
``lockstep``: tick once per trigger (a new input sample the node calls :meth:`trigger` for),
optionally giving up after ``trigger_timeout`` wall seconds, so results do not depend on the
machine's speed. With ``loop: drain`` the lockstep loop waits on one wait set over all the
node's subscriptions (rclpy's own ``WaitSet``, as the executor uses it) and takes every
message itself, including the ``/clock`` of the node's time source; ``loop: executor`` waits
in ``spin_once``. Either way the loop's rate, period jitter and deadline misses go to
``/diagnostics`` with the node's own figures.

:meth:`PeriodicNode.run` is one node's loop; a composed loop (:mod:`fwgp_ros.ros.composed`)
drives several nodes in one process through the same pieces: :meth:`~PeriodicNode.start_loop`,
:meth:`~PeriodicNode.take_inputs` or :meth:`~PeriodicNode.wait_for_trigger`,
:meth:`~PeriodicNode.begin_tick` / :meth:`~PeriodicNode.tick` / :meth:`~PeriodicNode.end_tick`,
:meth:`~PeriodicNode.after_tick`,
:meth:`~PeriodicNode.publish_diagnostics_if_due`, with the loop topics' publishers
(:meth:`~PeriodicNode.advertise`) handing messages to the subscribers in the process
(:meth:`~PeriodicNode.take_locally`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

from fwgp_ros.health import loop_problems, rejected_problems
from fwgp_ros.ros.handoff import Outlet
from fwgp_ros.ros.message_types import UndecodableError, deserialized
from fwgp_ros.ros.messages import diagnostic_status
from fwgp_ros.ros.params import declare
from fwgp_ros.ros.runner import LoopingNode, spin_until
from fwgp_ros.schemas.loop import LOOP_PARAMS
from fwgp_ros.signals import StopFlag
from fwgp_ros.timing import DeadlineClock, LoopStats

SERVICE_PERIOD = 0.05  # s between executor passes for services and parameters (drain loop)


class DrainedByOwner(CallbackGroup):
    """Subscriptions the node takes from itself: the executor never waits on nor runs them."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        """Never called: nothing in this group is executed."""


def drain(sub: Subscription, callback: Callable[[Any], None]) -> int:
    """Hand every queued message of ``sub`` to ``callback``; return how many there were."""
    taken = 0
    with sub.handle:
        while (item := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
            callback(item[0])
            taken += 1
    return taken


def _never(_msg: Any) -> None:
    """The executor never runs drained subscriptions."""


def serve_then_sleep(
    executor: SingleThreadedExecutor, serve_due: float, remaining: Callable[[], float],
    stop: StopFlag,
) -> float:
    """The drain loop's wait: one executor pass for services and parameters if one is due
    (every SERVICE_PERIOD), then sleep the ``remaining()`` s to the deadline (or until a stop);
    return when the next pass is due. The pass comes first, in the slack before the deadline."""
    now = time.monotonic()
    if now >= serve_due:
        serve_due = now + SERVICE_PERIOD
        executor.spin_once(timeout_sec=0.0)
    stop.wait(max(0.0, remaining()))
    return serve_due


class PeriodicNode(LoopingNode):
    """Subclasses implement :meth:`tick` and may override the hooks below."""

    trigger_timeout: float | None = None  # lockstep: tick anyway after this many wall seconds

    def __init__(self, name: str) -> None:
        super().__init__(name)
        loop = declare(self, LOOP_PARAMS)
        self.period = 1.0 / loop["rate_hz"]
        self.diagnostics_period = loop["diagnostics_period"]
        self.miss_warn = loop["diagnostics_miss_warn"]
        self.drain_loop = loop["loop"] == "drain"
        self.max_stamp_ahead = loop["max_stamp_ahead"]
        self.lockstep = bool(self.get_parameter("use_sim_time").value)
        # id(sub) → (sub, its bytes' decoder, its callback) of every subscription the loop
        # takes from itself
        self._drained: dict[int, tuple[Subscription, Callable[[bytes], None],
                                       Callable[[Any], None]]] = {}
        self._drained_group = DrainedByOwner()
        self._off_path: set[int] = set()  # ids of the drained subscriptions marked off_path
        self.stats = LoopStats(self.period)
        self.counts: dict[str, int] = {}  # the node's event counters, for its diagnostics
        self.rejected: dict[str, int] = {}  # inputs rejected in this diagnostics window
        self.trigger_timeouts = 0
        self.input_stamp: float | None = None  # node clock [s] of the newest driving input
        self.slot = 0.0  # time.monotonic() [s] of the current tick's slot (realtime: deadline)
        self._triggered = False
        self.outlets: list[Outlet] = []  # the loop topics it publishes (advertise)
        self._diag_due = self._serve_due = time.monotonic()
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

    # hooks ------------------------------------------------------------------------------
    def tick(self) -> None:
        raise NotImplementedError

    def after_tick(self) -> None:
        """Work for later ticks that no output of this one waits for; the node's own loop runs
        it right after the tick, a composed realtime loop after the pass's torque is applied
        and sent, a composed lockstep loop right after the node's tick."""

    def on_start(self) -> None:
        """Called once before the first tick."""

    def on_trigger_timeout(self) -> None:
        """Lockstep: a wait for the trigger has just given up."""

    def node_diagnostics(
        self, loop: dict[str, float]
    ) -> tuple[dict[str, float | int | str], list[str]]:
        """The node's own figures and current problems (empty when all is well); ``loop``
        holds the loop's figures of the same window."""
        return {}, []

    # loop -------------------------------------------------------------------------------
    def subscribe(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None], qos: QoSProfile,
        off_path: bool = False,
    ) -> Subscription:
        """A subscription that the realtime drain loop empties itself, or a normal one. Taken
        as bytes and decoded here: rclpy drops a message it cannot deserialize without a
        trace, so only this way is a malformed one counted (``malformed``). ``off_path``: an
        input the node acts on from its next tick just as well (a model, a command), which a
        composed realtime loop takes after the pass's torque (:meth:`take_inputs`)."""
        decoded = self.decoding(msg_type, topic, callback)
        if not self.drain_loop:
            return self.create_subscription(msg_type, topic, decoded, qos, raw=True)
        sub = self.create_subscription(msg_type, topic, _never, qos, raw=True,
                                       callback_group=self._drained_group)
        self._drained[id(sub)] = (sub, decoded, callback)
        if off_path:
            self._off_path.add(id(sub))
        return sub

    def decoding(
        self, msg_type: Any, topic: str, callback: Callable[[Any], None]
    ) -> Callable[[bytes], None]:
        def decoded(data: bytes) -> None:
            try:
                msg = deserialized(data, msg_type)
            except UndecodableError as exc:
                self.reject("malformed", topic, exc)
                return
            callback(msg)
        return decoded

    def advertise(self, msg_type: Any, topic: str, qos: QoSProfile) -> Outlet:
        """A publisher of a loop topic, which a composed loop may also hand to its nodes."""
        outlet = Outlet(self.create_publisher(msg_type, topic, qos))
        self.outlets.append(outlet)
        return outlet

    def loop_inputs(self) -> list[Subscription]:
        """Every subscription the loop takes from DDS itself."""
        return [sub for sub, _, _ in self._drained.values()]

    def take_locally(self, sub: Subscription) -> Callable[[Any], None]:
        """Stop taking ``sub`` from DDS (a composed loop hands its messages over in-process
        instead: no copy twice); return its callback."""
        _, _, callback = self._drained.pop(id(sub))
        self._off_path.discard(id(sub))
        self.destroy_subscription(sub)
        return callback

    def trigger(self) -> None:
        self._triggered = True

    def say_waiting_for(self, topic: str, sub: Subscription) -> None:
        """Log, every 5 s, that no message has come on ``topic`` yet and how many publishers
        DDS has matched: a node waiting for its simulator says so instead of waiting silently."""
        if not self.log_due(f"waiting for {topic}", 5.0):
            return
        try:
            matched = f"{sub.get_publisher_count()} publishers matched"
        except InvalidHandle:  # taken locally: a composed loop hands it over in-process
            matched = "handed over in this process"
        self.get_logger().info(f"waiting for the first {topic} ({matched})")

    def now(self) -> float:
        """The node's clock [s]: wall time, or sim time under use_sim_time. Read as
        ``Clock.now`` reads it, without building a ``Time`` (5 µs instead of 12, at a dozen
        calls a period)."""
        clock = self.get_clock().handle
        with clock:
            return clock.get_now().nanoseconds * 1e-9

    def stamps_restarted(self, topic: str, stamp: float, newest: float) -> None:
        """Count in ``stamp_restarts`` and log a stream that starts over (its source
        restarted, or its newest stamp was bogus); logged at most once a second per topic, since
        a publisher alternating two clocks restarts the stream every message."""
        self.counts["stamp_restarts"] = self.counts.get("stamp_restarts", 0) + 1
        self.throttled("warning", f"{topic} stamped {stamp:.3f} s, {newest - stamp:.1f} s before "
                       "the newest: its source restarted; starting over",
                       key=f"stamp_restarts {topic}")

    def from_the_future(self, topic: str, stamp: float) -> bool:
        """Drop (count, log) an input stamped more than ``max_stamp_ahead`` ahead of the node's
        clock: forged or broken, it must neither be waited for nor make every later input look
        old. Lockstep before the first /clock: nothing to compare with."""
        now = self.now()
        if stamp - now <= self.max_stamp_ahead or (self.lockstep and now == 0.0):
            return False
        self.reject("future_stamps", topic, f"stamped {stamp - now:.3f} s ahead of this node's "
                    f"clock (max_stamp_ahead {self.max_stamp_ahead:g} s)")
        return True

    def reject(self, counter: str, topic: str, reason: object) -> None:
        """Count an ignored input in ``self.counts`` and log why, at most once a second per
        counter."""
        self.counts[counter] = self.counts.get(counter, 0) + 1
        self.rejected[counter] = self.rejected.get(counter, 0) + 1
        self.throttled("error", f"ignored {topic}: {reason}", key=counter)

    def _wait_for_deadline(
        self, executor: SingleThreadedExecutor, clock: DeadlineClock, stop: StopFlag
    ) -> None:
        if not self._drained:
            spin_until(executor, clock.remaining)
            return
        self._serve_due = serve_then_sleep(executor, self._serve_due, clock.remaining, stop)
        self.take_inputs()

    def start_loop(self, diagnostics_offset: float = 0.0) -> None:
        """Before the first tick: the first diagnostics after ``diagnostics_period`` (plus
        ``diagnostics_offset``: a composed loop spreads its nodes' reports over the period),
        then :meth:`on_start`."""
        now = time.monotonic()
        self._diag_due = now + self.diagnostics_period + diagnostics_offset
        self._serve_due = now
        self.on_start()

    def take_inputs(self, off_path: bool | None = None) -> None:
        """Hand every queued message the loop takes itself to its callback: realtime its
        drained subscriptions (the executor serves the rest) — with ``off_path`` True or False
        only those subscribed as off the state → torque path or only the others —, lockstep
        every subscription, ``/clock`` of the node's time source included."""
        if self.lockstep:
            self._take_everything()
            return
        for key, (sub, decoded, _) in self._drained.items():
            if off_path is None or (key in self._off_path) == off_path:
                drain(sub, decoded)

    def begin_tick(self, slot: float) -> float:
        """Start the tick of the slot beginning at ``slot`` [monotonic s]; return its start."""
        self.slot = slot
        started = self.stats.tick_started()
        if self.input_stamp is not None and not self.lockstep:  # sim time stands still
            self.stats.input_age(self.now() - self.input_stamp)
        return started

    def end_tick(self, started: float) -> None:
        """The tick begun at ``started`` is done: its work, and a miss if it ended late."""
        self.stats.tick_finished(started, self.slot)

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        clock = DeadlineClock(self.period)
        dropped = 0
        self.start_loop()
        while not stop.is_set():
            if self.lockstep:
                if not self.wait_for_trigger(executor, stop):
                    continue
                slot = time.monotonic()
            else:
                self._wait_for_deadline(executor, clock, stop)
                slot = clock.deadline
                clock.advance()
                dropped = clock.dropped_periods
            started = self.begin_tick(slot)
            self.tick()
            self.after_tick()
            self.end_tick(started)
            self.publish_diagnostics_if_due(dropped)

    def has_outside_inputs(self) -> bool:
        """Whether the loop takes any subscription from DDS itself (in a composed loop: those
        its peers in the process do not hand over)."""
        return bool(self._drained)

    def wait_for_trigger(self, executor: SingleThreadedExecutor, stop: StopFlag) -> bool:
        """Serve callbacks until triggered (True, also after the trigger timeout) or a stop
        (False)."""
        give_up = None if self.trigger_timeout is None else time.monotonic() + self.trigger_timeout
        if self.drain_loop:
            self._take_everything()
        else:
            executor.spin_once(timeout_sec=0.0)
        while not self._triggered:
            if stop.is_set():
                return False
            now = time.monotonic()
            if give_up is not None and now >= give_up:
                self.trigger_timeouts += 1
                self.on_trigger_timeout()
                return True
            self.publish_diagnostics_if_due(0)
            limit = self._diag_due if give_up is None else min(give_up, self._diag_due)
            timeout = max(0.0, min(limit - now, 0.05))
            if not self.drain_loop:
                executor.spin_once(timeout_sec=timeout)
                continue
            if now >= self._serve_due:  # services and parameters
                self._serve_due = now + SERVICE_PERIOD
                executor.spin_once(timeout_sec=0.0)
            self._wait_for_messages(min(timeout, max(0.0, self._serve_due - now)))
            self._take_everything()
        self._triggered = False
        return True

    def _wait_for_messages(self, timeout: float) -> None:
        """Block until any subscription of the node has a message, or ``timeout`` s."""
        with ExitStack() as stack:
            handles = []
            for sub in list(self.subscriptions):
                try:
                    stack.enter_context(sub.handle)
                except InvalidHandle:  # destroyed meanwhile
                    continue
                handles.append(sub.handle)
            stack.enter_context(self.context.handle)
            wait_set = _rclpy.WaitSet(len(handles), 0, 0, 0, 0, 0, self.context.handle)
            wait_set.clear_entities()
            for handle in handles:
                wait_set.add_subscription(handle)
            wait_set.wait(round(timeout * 1e9))

    def _take_everything(self) -> None:
        """Lockstep drain loop: every queued message of every subscription to its callback."""
        for sub in list(self.subscriptions):
            try:
                drained = self._drained.get(id(sub))
                drain(sub, drained[1] if drained else sub.callback)
            except InvalidHandle:
                continue

    def publish_diagnostics_if_due(self, dropped: int) -> None:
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
        problems = [*rejected_problems(self.rejected), *problems,
                    *loop_problems(figures, self.lockstep, self.miss_warn)]
        self.rejected = {}
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(f"{self.get_fully_qualified_name()}: loop",
                                        self.get_name(), {**loop_figures, **own}, problems)]
        self._pub_diag.publish(msg)
