"""``main()`` plumbing shared by every node and the composed loop: init, clean exit on Ctrl-C
and SIGTERM.

rclpy's own signal handlers are disabled so that a signal only sets a flag: the node's loop
ends its current period, the node releases what it holds and the process exits with 0.
"""

from __future__ import annotations

import faulthandler
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Literal, Protocol

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from fwgp_ros.parameters import ParameterError
from fwgp_ros.signals import StopFlag, stop_on_signals


class Loop(Protocol):
    """What :func:`run_node` runs: one node's own loop, or a composed loop over several."""

    def loop_nodes(self) -> Sequence[Node]:
        """The nodes whose services and parameters the executor serves."""
        ...

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        """Loop until ``stop`` is set."""
        ...


class LoopingNode(Node):
    """A node that owns its loop: it runs until ``stop`` is set, serving callbacks itself.

    ``use_sim_time`` is fixed at startup: switched at runtime it would stop the node's clock
    (no /clock in realtime) and with it every watchdog that compares input ages."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.add_on_set_parameters_callback(_refuse_clock_switch)
        self._log_due: dict[str, float] = {}  # throttled() key → monotonic time it may log again

    def loop_nodes(self) -> Sequence[Node]:
        return (self,)

    def log_due(self, key: str, period: float) -> bool:
        """Whether a line of ``key`` may be logged now (then not again for ``period`` s)."""
        now = time.monotonic()
        if now < self._log_due.get(key, -math.inf):
            return False
        self._log_due[key] = now + period
        return True

    def throttled(
        self, level: Literal["info", "warning", "error"], message: str, period: float = 1.0,
        key: str | None = None,
    ) -> None:
        """Log at ``level`` at most once per ``period`` wall s per ``key`` (default: the
        message). rclpy's own throttle costs ≈ 0.2 ms per suppressed call (it inspects the
        caller's frame): at 500 Hz a tenth of a core, spent exactly while a node is in trouble."""
        if not self.log_due(message if key is None else key, period):
            return
        logger = self.get_logger()  # one call per severity: rclpy fixes it per calling line
        if level == "error":
            logger.error(message)
        elif level == "warning":
            logger.warning(message)
        else:
            logger.info(message)

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        raise NotImplementedError


def _refuse_clock_switch(changed: list[Parameter]) -> SetParametersResult:
    if any(p.name == "use_sim_time" for p in changed):
        return SetParametersResult(successful=False,
                                   reason="use_sim_time is read-only once the node runs")
    return SetParametersResult(successful=True)


SLOW_SHUTDOWN_S = 3.0  # s: a teardown this slow is a hang
HUNG_EXIT_S = 4.0  # s: then the process ends without it, before a bring-up's SIGKILL at 5 s


def _exit_hung(name: str) -> None:
    """The middleware's teardown hung (rcl's node destruction, now and then, in Fast DDS):
    the node's own work ended cleanly, so end the process rather than wait for a SIGKILL; the
    OS releases what DDS held and peers drop the participant by its lease."""
    sys.stderr.write(f"{name}: the middleware's teardown hung for {HUNG_EXIT_S:g} s (stacks "
                     "above): exiting without it\n")
    sys.stderr.flush()
    os._exit(0)


def run_node(
    factory: Callable[[], Loop], name: str, args: Sequence[str] | None = None
) -> int:
    """Build the node (or composed loop) with ``factory`` and run its loop until a signal;
    return the exit code."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # e.g. a --ros-args value that is not valid YAML
        print(f"{name}: bad command line: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    executor = SingleThreadedExecutor()
    loop: Loop | None = None
    try:
        try:
            loop = factory()
        except ParameterError as exc:
            rclpy.logging.get_logger(name).fatal(str(exc))
            return 2
        for node in loop.loop_nodes():
            executor.add_node(node)
        loop.run(executor, stop)
        return 0
    finally:
        # A bring-up SIGKILLs a node still there 5 s after its SIGTERM: should the middleware's
        # teardown hang, say where first (every thread's stack, on stderr).
        faulthandler.dump_traceback_later(SLOW_SHUTDOWN_S)
        hung = threading.Timer(HUNG_EXIT_S, _exit_hung, (name,))
        hung.daemon = True
        hung.start()
        executor.shutdown(timeout_sec=0.5)
        for node in loop.loop_nodes() if loop is not None else ():
            node.destroy_node()
        rclpy.try_shutdown()
        hung.cancel()
        faulthandler.cancel_dump_traceback_later()


def spin_until(executor: SingleThreadedExecutor, remaining: Callable[[], float]) -> None:
    """Serve callbacks until ``remaining()`` reaches 0; always one non-blocking pass first."""
    executor.spin_once(timeout_sec=0.0)
    while (left := remaining()) > 0:
        executor.spin_once(timeout_sec=left)
