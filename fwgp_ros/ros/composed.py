"""``fwgp_loop``: the simulator, the trajectory commander, an IK node and the torque controller
as separate rclpy nodes in one process, ticked in data-flow order each period, as ROS 2
composition and ros2_control's controller manager (read → controllers → write) do.

Each period: the simulator publishes the state of now (:meth:`WamSimNode.read`), the commander,
the IK and the controller tick in that order, and the simulator steps with the torque computed
from that state (:meth:`WamSimNode.write`): state → torque is one pass of compute, not a DDS
hop per node. The nodes are the nodes' own classes, with their own parameters, services and
diagnostics; the loop only drives their :class:`~fwgp_ros.ros.periodic.PeriodicNode` pieces.

**Handoff.** A message one of them publishes on a topic another one takes is handed to that
node's callback directly (the same object) and still published on DDS, so the learner, the
recorder and every tool see the topics, types and stamps they see from separate processes;
the DDS copies of every loop topic (``PeriodicNode.advertise``) go out at the end of the
pass, after the simulator's step, off the state → torque path. The taking node's DDS
subscription to such a topic is destroyed, so nothing arrives twice, and nothing from outside
the process arrives on it either: the loop owns ``joint_states``, ``task_space/measured``,
``task_space/desired``, ``joint_command`` and ``effort_controller/commands`` as a controller
manager owns its command interfaces. What none of them publishes stays a DDS subscription:
``fwgp/model`` from the learner, ``trajectory/command`` and ``trajectory/path`` from a user,
or ``task_space/desired`` when the commander runs in its own process.

**Timing.** Realtime: one absolute-deadline clock for the process; each pass first takes the
DDS inputs from outside on the state → torque path (a topic of the loop whose publisher runs
in another process), and ends, after the step and the DDS copies, by taking those that can
wait (``off_path``: a model, a command, used from the next pass) and the nodes'
:meth:`~fwgp_ros.ros.periodic.PeriodicNode.after_tick`; services and parameters are served
every ``SERVICE_PERIOD`` in the slack before the deadline. The simulator's tick spans the
whole pass.
Lockstep (the simulator in ``mode: lockstep``, the others on ``use_sim_time``): passes as
fast as the CPU allows, each node ticking on what its peers handed it; a node that is not
triggered by them and takes inputs from outside waits for those as its own lockstep loop does
(the IK for the learner's model, up to its ``lockstep_timeout``).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.utilities import remove_ros_args

from fwgp_ros.bringup import lockstep_override
from fwgp_ros.executables import COMPOSABLE, EXECUTABLES
from fwgp_ros.parameters import ParameterError
from fwgp_ros.ros.handoff import Outlet
from fwgp_ros.ros.periodic import SERVICE_PERIOD, PeriodicNode, serve_then_sleep
from fwgp_ros.ros.runner import run_node
from fwgp_ros.signals import StopFlag
from fwgp_ros.timing import DeadlineClock

if TYPE_CHECKING:
    from sim_bridge.sim_node import WamSimNode

HARDWARE = "wam_sim"  # read first, written last
IDLE_WAIT = 0.01  # s between lockstep passes in which the simulator could not step
IK_NODES = ("ik_optimizer", "analytic_ik", "lwpr_ik")
DEFAULT_NODES = ("wam_sim", "trajectory_commander", "ik_optimizer", "torque_controller")


def node_class(executable: str) -> type[PeriodicNode]:
    """The node class of a composable executable, imported only when it is used."""
    return getattr(importlib.import_module(EXECUTABLES[executable]), COMPOSABLE[executable])


def check_nodes(names: Sequence[str]) -> list[str]:
    """``names`` in data-flow order; ParameterError unless they can form one loop."""
    unknown = sorted(set(names) - set(COMPOSABLE))
    if unknown:
        raise ParameterError(f"not composable: {unknown}; composable: {list(COMPOSABLE)}")
    if HARDWARE not in names:
        raise ParameterError(f"a composed loop needs {HARDWARE}, which it reads and writes")
    if len(set(names) & set(IK_NODES)) > 1:
        raise ParameterError(f"at most one IK node of {list(IK_NODES)}")
    return [n for n in COMPOSABLE if n in names]


class ComposedLoop:
    """The nodes ``names``, built in data-flow order and wired for in-process handoff."""

    def __init__(self, names: Sequence[str]) -> None:
        built: list[PeriodicNode] = []
        try:
            for name in check_nodes(names):
                try:
                    built.append(node_class(name)())
                except ParameterError as exc:
                    raise ParameterError(f"{name}: {exc}") from exc
            self.sim = cast("WamSimNode", built[0])
            self.chain = built[1:]
            self.nodes: tuple[PeriodicNode, ...] = tuple(built)
            self._check_timing()
            self.handed = self._wire()
        except BaseException:
            for node in built:
                node.destroy_node()
            raise

    def loop_nodes(self) -> tuple[PeriodicNode, ...]:
        return self.nodes

    def _check_timing(self) -> None:
        """One period, one timing mode and the drain loop for every node."""
        lockstep = self.sim.lockstep
        for node in self.chain:
            name = node.get_name()
            if node.period != self.sim.period:
                raise ParameterError(f"{name}: parameter 'rate_hz' = {1 / node.period:g}: a "
                                     f"composed loop runs at wam_sim's {1 / self.sim.period:g}")
            if node.lockstep != lockstep:
                raise ParameterError(f"{name}: parameter 'use_sim_time' = {node.lockstep}: "
                                     f"must be {lockstep} with wam_sim in mode "
                                     f"{'lockstep' if lockstep else 'realtime'}")
        for node in self.nodes:
            if not node.drain_loop:
                raise ParameterError(f"{node.get_name()}: parameter 'loop' = 'executor': a "
                                     "composed loop takes its nodes' messages itself (drain)")

    def _wire(self) -> list[str]:
        """Hand every loop topic a node publishes to the nodes here that take it (their DDS
        subscriptions to it go); return those topics."""
        outlets = {o.topic_name: o for node in self.nodes for o in node.outlets}
        handed = set()
        for node in self.nodes:
            for sub in node.loop_inputs():
                topic = sub.topic_name
                outlet = outlets.get(topic)
                if outlet is None or outlet in node.outlets:
                    continue
                if outlet.msg_type is not sub.msg_type:
                    raise ParameterError(f"{node.get_name()}: {topic} is "
                                         f"{outlet.msg_type.__name__} in this process, not "
                                         f"{sub.msg_type.__name__}")
                outlet.local.append(node.take_locally(sub))
                handed.add(topic)
        self.held: list[Outlet] = list(outlets.values())
        for outlet in self.held:
            outlet.hold()
        return sorted(handed)

    def flush(self) -> None:
        """The DDS copies of the pass's messages on the loop topics."""
        for outlet in self.held:
            outlet.flush()

    def run(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        names = ", ".join(n.get_name() for n in self.nodes)
        self.sim.get_logger().info(f"composed loop of {names}; in-process: "
                                   f"{', '.join(self.handed)}")
        spread = self.sim.diagnostics_period / len(self.nodes)  # one report per pass at most
        for i, node in enumerate((*self.chain, self.sim)):  # in lockstep the simulator's start
            node.start_loop(i * spread)                     # hands the first state to the others
        self.flush()
        gc.collect()
        gc.freeze()  # start-up's objects are never scanned again: shorter collections
        if self.sim.lockstep:
            self._run_lockstep(executor, stop)
        else:
            self._run_realtime(executor, stop)
        self.flush()  # a pass a stop ended still sends what its nodes published

    def _run_realtime(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        clock = DeadlineClock(self.sim.period)
        serve_due = time.monotonic()
        while not stop.is_set():
            serve_due = serve_then_sleep(executor, serve_due, clock.remaining, stop)
            slot = clock.deadline
            clock.advance()
            for node in self.nodes:
                node.take_inputs(off_path=False)
            sim_started = self.sim.begin_tick(slot)  # the sim's tick spans the pass
            self.sim.read()
            for node in self.chain:
                started = node.begin_tick(slot)
                node.tick()
                node.end_tick(started)
            self.sim.write()
            self.flush()
            # off the state → torque path, within the sim's tick: the inputs from outside that
            # can wait (a model, a command) for the next pass, and what no output of this one
            # waited for
            for node in self.nodes:
                node.take_inputs(off_path=True)
                node.after_tick()
            self.sim.end_tick(sim_started)
            for node in self.nodes:
                node.publish_diagnostics_if_due(clock.dropped_periods)

    def _run_lockstep(self, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
        order = (*self.chain, self.sim)  # the sim's write publishes the next pass's state
        # Only inputs from outside can still come for a node its peers did not trigger; a node
        # without a timeout (the commander) is triggered by them alone.
        waits = [n.has_outside_inputs() and n.trigger_timeout is not None for n in order]
        serve_due = time.monotonic()
        idle_since: float | None = None  # monotonic s since the passes stopped moving sim time
        timed_out: set[int] = set()  # nodes whose lockstep_timeout has run out while idle
        while not stop.is_set():
            sim_time = self.sim.sim.time
            for node, wait in zip(order, waits, strict=True):
                if not wait:
                    node.take_inputs()
                elif not node.wait_for_trigger(executor, stop):
                    return
                started = node.begin_tick(time.monotonic())
                node.tick()
                node.after_tick()
                node.end_tick(started)
            self.flush()
            if self.sim.sim.time != sim_time:
                idle_since = None
                timed_out.clear()
            else:  # no step: pace the passes, and let each node's own timeout act as alone
                now = time.monotonic()
                idle_since = now if idle_since is None else idle_since
                for node in order:
                    if (node.trigger_timeout is not None and id(node) not in timed_out
                            and now - idle_since >= node.trigger_timeout):
                        timed_out.add(id(node))
                        node.trigger_timeouts += 1
                        node.on_trigger_timeout()
                stop.wait(IDLE_WAIT)
            for node in self.nodes:
                node.publish_diagnostics_if_due(0)
            if time.monotonic() >= serve_due:
                serve_due = time.monotonic() + SERVICE_PERIOD
                executor.spin_once(timeout_sec=0.0)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_loop", description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", default=",".join(DEFAULT_NODES),
                        help=f"comma-separated, of {', '.join(COMPOSABLE)} "
                        f"(default {','.join(DEFAULT_NODES)})")
    parser.add_argument("--param", action="append", default=[], metavar="NODE:NAME=VALUE",
                        help="a parameter of one node (value in YAML; '=', since rcl reads any "
                        "':=' outside --ros-args as a remapping); repeatable")
    parser.add_argument("--lockstep", action="store_true",
                        help="wam_sim in lockstep, the other nodes on /clock")
    return parser.parse_args(argv)


def node_parameters(settings: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``NODE:NAME=VALUE`` settings as node → name → value (rcl's ``-p`` sets a parameter of
    every node in the process; a parameter file has a section per node)."""
    out: dict[str, dict[str, Any]] = {}
    for setting in settings:
        target, sep, value = setting.partition("=")
        node, colon, name = target.partition(":")
        if not (sep and colon and node and name):
            raise ValueError(f"--param {setting!r}: expected NODE:NAME=VALUE")
        try:
            out.setdefault(node, {})[name] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"--param {setting!r}: the value is not YAML") from exc
    return out


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    opts = parse_args(remove_ros_args(argv)[1:])
    names = [n for n in opts.nodes.split(",") if n]
    settings = list(opts.param)
    if opts.lockstep:
        settings = [f"{n}:{lockstep_override(n).replace(':=', '=')}" for n in names] + settings
    try:
        per_node = node_parameters(settings)
    except ValueError as exc:
        print(f"fwgp_loop: bad command line: {exc}", file=sys.stderr)
        return 2
    if not per_node:
        return run_node(lambda: ComposedLoop(names), "fwgp_loop", argv)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", prefix="fwgp_loop_",
                                     delete=False) as params:
        yaml.safe_dump({f"/**/{n}": {"ros__parameters": v} for n, v in per_node.items()}, params)

    def build() -> ComposedLoop:
        os.unlink(params.name)  # rclpy.init has read it
        return ComposedLoop(names)

    try:  # the per-node file last: it overrides the pipeline's parameter file
        return run_node(build, "fwgp_loop", [*argv, "--ros-args", "--params-file", params.name])
    finally:
        Path(params.name).unlink(missing_ok=True)


if __name__ == "__main__":
    raise SystemExit(main())
