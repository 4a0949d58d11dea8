"""Process faults (issue 8): each node of the figure-eight pipeline is SIGKILLed mid-run and,
where the issue says so, restarted with the arguments the pipeline gave it. Every test checks
that the arm never exceeds its torque or joint limits, that no surviving node dies or logs a
traceback, and measures how long tracking takes to recover (printed; docs/testing.md, "Fault
matrix").

The pipeline runs in lockstep (simulated time: CPU-independent) except where the fault is
about wall-clock watchdogs. The learner starts from a model learned headless for 20 s, so the
arm tracks within millimetres before the fault and "recovered" has a meaning: the error of the
end-effector against the desired path stays below RECOVERED for the rest of the run.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from transports import over_udp

from fwgp_ros.bag.reader import BagReader
from fwgp_ros.bringup import NodeSpec, Pipeline, load_pipeline
from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_UPPER,
)
from fwgp_ros.metrics import tracking_errors
from fwgp_ros.models.model_io import load_model
from fwgp_ros.ros.array_blocks import unpack
from fwgp_ros.ros.messages import from_stamp, reporting_node
from sim_bridge.mjcf import TORQUE_LIMITS

ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
MODELS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
STOP_COMPLIANCE = 0.03  # rad a joint may sink into its soft stop (as in test_pipeline.py)
RECOVERED = 0.03  # m: tracking has recovered once the error stays below this (the
# issue's tracking bound, as in test_pipeline.py; before a fault it is 5–25 mm here)
QUIET_AFTER = 0.5  # system-clock s after the sim's kill from which the controller's own count of
# torques sent may not grow (it stops after its 0.05 s state_timeout; the rest is its backlog of
# states on a loaded machine)
HOLD_SEEN = 0.2  # s of sim time without torques after which the sim must report its hold (its
# command_timeout is 0.05 s)
SETTLE = 3.0  # s of sim time before a fault: the 1 s blend onto the eight, then tracking
HELD = 2.0  # s of sim the error must stay below RECOVERED for tracking to count as recovered
REJOIN_TARGETS = 10_000  # realtime: IK targets (20 s of a 500 Hz IK) solved from a model
# within which tracking must be back (a niced learner may publish its first model late).
# Counted, not timed: the simulator keeps wall time while a loaded machine starves the IK,
# whose targets then come slower (back after 0-9 s on a quiet machine, from the rest posture a
# restarted simulator starts in, up to 0.3 m off the path)
REALTIME_LIMIT = 100.0  # s of sim: the bound behind that count (WALL_LIMIT stops a phase too)
REJOIN = 6.0  # s of sim after a restarted node's first message to be back on the path: the
# IK's target gains on the desired point at most catch_up_speed (0.1 m/s), from up to ~0.3 m
CATCH_UP_SPEED = 0.1  # m/s: ik_optimizer's catch_up_speed (config/figure_eight.yaml)
WALL_LIMIT = 120.0  # s: no phase of a test may take longer than this


@pytest.fixture
def ros_env(ros_env: dict[str, str]) -> dict[str, str]:
    """Every test here SIGKILLs a node while the rest run on: over UDP (transports.py)."""
    return over_udp(ros_env)


class Watch:
    """What the test sees of the running pipeline, by sim (stamp) time."""

    def __init__(self, probe) -> None:  # type: ignore[no-untyped-def]
        self.probe = probe
        self.desired: list[tuple[float, ...]] = []
        self.actual: list[tuple[float, ...]] = []
        self.q: list[list[float]] = []
        self.effort: list[list[float]] = []
        self.state_t: list[float] = []
        self.commands: list[tuple[float, list[float]]] = []  # (wall time, torques)
        self.targets: list[float] = []  # joint_command stamps
        self.modelled_targets = 0  # joint_commands since the first model: the IK is inverting
        self.model_stamps: list[float] = []
        self.diag: dict[str, list[dict[str, str]]] = {}
        node = probe.node
        node.create_subscription(PointStamped, "task_space/desired",
                                 lambda m: self.desired.append(_row(m)), ALL)
        node.create_subscription(PointStamped, "task_space/end_effector",
                                 lambda m: self.actual.append(_row(m)), ALL)
        node.create_subscription(JointState, "joint_states", self.on_state, ALL)
        node.create_subscription(Float64MultiArray, "effort_controller/commands",
                                 lambda m: self.commands.append((time.monotonic(), list(m.data))),
                                 ALL)
        node.create_subscription(JointState, "joint_command", self.on_target, ALL)
        node.create_subscription(Float64MultiArray, "fwgp/model", self.on_model, MODELS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, 100)

    def on_state(self, msg: JointState) -> None:
        self.state_t.append(from_stamp(msg.header.stamp))
        self.q.append(list(msg.position))
        self.effort.append(list(msg.effort))

    def on_target(self, msg: JointState) -> None:
        self.targets.append(from_stamp(msg.header.stamp))
        self.modelled_targets += bool(self.model_stamps)

    def on_model(self, msg: Float64MultiArray) -> None:
        self.model_stamps.append(float(unpack(msg)["stamp"][0, 0]))

    def on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = reporting_node(status)
            values = {kv.key: kv.value for kv in status.values}
            values["message"] = status.message
            values["stamp"] = str(from_stamp(msg.header.stamp))
            self.diag.setdefault(name, []).append(values)

    def last_report_stamp(self, node: str) -> float:
        """The latest stamp of ``node``'s diagnostics so far (-inf: none)."""
        return max((float(d["stamp"]) for d in self.diag.get(node, [])), default=-np.inf)

    def reports_after(self, node: str, t: float) -> list[dict[str, str]]:
        """``node``'s diagnostics stamped after ``t``. Lockstep nodes but the simulator report
        in sim time, so with ``t`` the killed node's last report (taken once the loop has run
        on a while, so that none of its reports is still on the way) these are the restarted
        node's only. Counting the reports that arrive after the kill instead once took a late
        one of the killed recorder for its replacement's."""
        return [d for d in self.diag.get(node, []) if float(d["stamp"]) > t]

    def sim_time(self) -> float:
        return self.state_t[-1] if self.state_t else 0.0

    def seen_until(self) -> float:
        """Sim time up to which both the state and the end-effector stream have arrived: the
        two topics reach the probe each at its own pace, under load 0.25 s (sim) apart."""
        return min(self.sim_time(), self.actual[-1][0] if self.actual else 0.0)

    def run_until(self, pipeline: Pipeline, sim_time: float, killed: tuple[str, ...] = (),
                  extra: tuple[subprocess.Popen[str], ...] = (),
                  done: Callable[[], bool] | None = None) -> None:
        """Spin until the sim's stamps reach ``sim_time``, or, given ``done``, until ``done()``
        (which must itself end by some sim time); fail if a node we did not kill dies."""
        def died() -> dict[str, int | None]:
            gone: dict[str, int | None] = {
                n: c for n, c in pipeline.exited().items() if n not in killed}
            gone.update({f"replacement {p.args}": p.poll() for p in extra if p.poll() is not None})
            return gone

        reached = [False]  # kept: ``done`` may be throttled, asked again it can say no

        def check() -> bool:
            reached[0] = reached[0] or (done() if done is not None
                                        else self.seen_until() >= sim_time)
            return reached[0] or bool(died())

        self.probe.spin_until(check, WALL_LIMIT)
        assert not died(), f"nodes died: {died()}"
        assert reached[0], f"reached only {self.seen_until():.3f} s of {sim_time:.3f} s"

    def spin_until(self, done: Callable[[], bool], what: str,
                   proc: subprocess.Popen[str] | None = None) -> None:
        """Serve callbacks until ``done()``; on a timeout say what ``proc`` (the node waited
        for) logged: whether it runs, and what it hears."""
        if self.probe.spin_until(done, WALL_LIMIT):
            return
        said = proc.log.read_text()[-2000:] if proc is not None else ""  # type: ignore[attr-defined]
        raise AssertionError(f"timed out waiting for {what}; it logged:\n{said}")

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.desired or not self.actual:  # a node still starting
            return np.zeros(0), np.zeros(0)
        d, a = np.array(self.desired), np.array(self.actual)
        return tracking_errors(d[:, 0], d[:, 1:], a[:, 0], a[:, 1:])

    def max_error(self, start: float, end: float = np.inf) -> float:
        t, err = self.errors()
        window = err[(t >= start) & (t < end)]
        return float(window.max()) if window.size else float("nan")

    def _recovered_at(self, since: float) -> tuple[float, float]:
        """Sim time from which the error stayed below RECOVERED, and the last sample's time."""
        t, err = self.errors()
        after = t >= since
        t, err = t[after], err[after]
        if not t.size:
            return np.inf, since
        bad = np.flatnonzero(err >= RECOVERED)
        return (since if bad.size == 0 else t[bad[-1]] + 0.002), t[-1]

    def run_until_recovered(self, pipeline: Pipeline, since: float, limit: float,
                            killed: tuple[str, ...],
                            extra: tuple[subprocess.Popen[str], ...] = (),
                            max_targets: int | None = None) -> None:
        """Run until tracking has been back for HELD s of sim, or ``limit`` s after ``since``,
        or the IK has sent ``max_targets`` targets from a model from this call on."""
        def back() -> bool:
            start, last = self._recovered_at(since)
            return last - start >= HELD

        checked = [0.0]
        first = self.modelled_targets  # the IK's targets from now on, once it has a model

        def done() -> bool:  # the error check, not cheap, four times a second
            if self.sim_time() >= since + limit:
                return True
            if max_targets is not None and self.modelled_targets - first >= max_targets:
                return True
            if time.monotonic() - checked[0] < 0.25:
                return False
            checked[0] = time.monotonic()
            return back()

        self.run_until(pipeline, since + limit, killed, extra, done)

    def recovery(self, since: float) -> float:
        """Sim seconds after ``since`` until the error stays below RECOVERED to the end of the
        run; asserts that it then stayed there for at least HELD s."""
        start, last = self._recovered_at(since)
        assert np.isfinite(start), "no tracking samples after the fault"
        t, err = self.errors()
        err = err[t >= since]
        assert last - start >= HELD, (
            f"not recovered: error {1e3 * err[-1]:.1f} mm at the end, "
            f"{1e3 * err.max():.1f} mm at worst after the fault")
        return start - since

    def assert_safe(self) -> None:
        """Torques and joints inside the arm's limits over the whole run."""
        limits = np.array(TORQUE_LIMITS) + 1e-9
        assert np.all(np.abs(np.array(self.effort)) <= limits), "applied torque over a limit"
        commanded = np.array([c for _, c in self.commands])
        assert np.all(np.abs(commanded) <= limits), "commanded torque over a limit"
        q = np.array(self.q)
        beyond = np.maximum(JOINT_LOWER - q, q - JOINT_UPPER).max()
        assert beyond <= STOP_COMPLIANCE, f"a joint went {beyond:.4f} rad through its limit"

    def moved(self, start: float, end: float = np.inf) -> float:
        """Largest end-effector displacement [m] from its position at ``start``."""
        a = np.array(self.actual)
        window = a[(a[:, 0] >= start) & (a[:, 0] < end), 1:]
        assert len(window), f"no end-effector samples from {start:.3f} s to {end:.3f} s"
        return float(np.linalg.norm(window - window[0], axis=1).max())


def _row(msg: PointStamped) -> tuple[float, ...]:
    return from_stamp(msg.header.stamp), msg.point.x, msg.point.y, msg.point.z


@contextmanager
def running_pipeline(
    ros_env: dict[str, str], tmp_path: Path, trained_model: Path, lockstep: bool = True,
    overrides: dict[str, list[str]] | None = None,
) -> Iterator[tuple[Pipeline, dict[str, NodeSpec], Path]]:
    """The figure-eight pipeline, learner from ``trained_model``, node output to a log."""
    extra = {"mcap_recorder": [f"output:={tmp_path / 'bag'}"],
             "forward_model_learner": [f"initial_model:={trained_model}"]}
    for node, args in (overrides or {}).items():
        extra[node] = extra.get(node, []) + args
    specs = load_pipeline("figure_eight", lockstep=lockstep, overrides=extra)
    log = tmp_path / "pipeline.log"
    with log.open("w") as out, Pipeline(specs, env=ros_env, out=out) as pipeline:
        yield pipeline, {s.executable: s for s in specs}, log


def restart(spawn, spec: NodeSpec, *extra: str) -> subprocess.Popen[str]:  # type: ignore[no-untyped-def]
    """The replacement of a killed node: the pipeline's own arguments (plus ``extra``)."""
    argv = spec.argv()
    assert argv[0] == sys.executable
    return spawn(*argv[1:], *extra)


def kill(pipeline: Pipeline, name: str) -> None:
    proc = pipeline.procs[name]
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=5) == -signal.SIGKILL


def assert_clean_logs(log: Path, *procs: subprocess.Popen[str]) -> None:
    for text in (log.read_text(), *(p.log.read_text() for p in procs)):  # type: ignore[attr-defined]
        assert "Traceback" not in text


def first_after(stamps: list[float], t: float) -> float:
    later = [s for s in stamps if s > t]
    assert later, f"nothing after t = {t:.3f} s"
    return later[0]


def test_killed_ik_makes_the_controller_hold_and_a_restarted_one_tracks_again(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model) as (pipeline, specs, log):
        watch.run_until(pipeline, SETTLE)
        before = watch.max_error(SETTLE - 1.0, SETTLE)
        kill(pipeline, "ik_optimizer")
        killed = watch.sim_time()
        watch.run_until(pipeline, killed + 0.5, killed=("ik_optimizer",))
        held = watch.moved(killed + 0.2)
        old_report = watch.last_report_stamp("ik_optimizer")
        replacement = restart(spawn, specs["ik_optimizer"])
        started = time.monotonic()

        def solving() -> list[dict[str, str]]:
            return [d for d in watch.reports_after("ik_optimizer", old_report)
                    if int(d["solves"]) > 0]

        watch.spin_until(lambda: bool(solving()), "the restarted IK's first solve", replacement)
        wall_start = time.monotonic() - started
        # Tracking resumes once the IK inverts a model, not with its first (held) target: over
        # UDP the learner's models can reach it seconds after the states do, while lockstep
        # steps on after each expired wait. From the last report without a solve, if any.
        idle = [float(d["stamp"]) for d in watch.reports_after("ik_optimizer", old_report)
                if int(d["solves"]) == 0]
        resumed = max([first_after(watch.targets, killed + 0.5), *idle])
        # How far the path went on while the IK was down depends on how long its restart took
        # (lockstep steps on after an expired wait); the arm gains on it at catch_up_speed.
        gap = watch.max_error(resumed - 0.1, resumed)
        rejoin = max(REJOIN, HELD + 1.0 + gap / CATCH_UP_SPEED)
        watch.run_until_recovered(pipeline, resumed, rejoin, killed=("ik_optimizer",),
                                  extra=(replacement,))
        recovery = watch.recovery(resumed)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
    text = log.read_text()
    assert "joint_command stale: holding the current posture" in text
    print(f"\nIK killed at {killed:.3f} s (error before {1e3 * before:.1f} mm): held within "
          f"{1e3 * held:.2f} mm from 0.2 s after; restarted IK solving after {wall_start:.1f} s"
          f" wall, from {resumed:.3f} s (sim); tracking within {1e3 * RECOVERED:.0f} mm "
          f"{recovery:.3f} s (sim) after it resumed; worst error after the kill "
          f"{1e3 * watch.max_error(killed):.1f} mm")
    assert before < RECOVERED
    assert held < 1e-3


def test_killed_learner_leaves_the_ik_its_last_model_and_a_restarted_one_resumes(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    autosaved = tmp_path / "autosave.npz"
    learner = [f"model_file:={autosaved}", "autosave_period:=0.5"]
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model,
                          overrides={"forward_model_learner": learner}) as (pipeline, specs, log):
        watch.run_until(pipeline, SETTLE)
        watch.spin_until(autosaved.exists, "the first autosave")
        watch.spin_until(lambda: "forward_model_learner" in watch.diag, "learner diagnostics")
        kill(pipeline, "forward_model_learner")
        killed = watch.sim_time()
        last_model = max(watch.model_stamps)
        seen_before = int(watch.diag["forward_model_learner"][-1]["samples_seen"])
        saved = load_model(autosaved, 7, 3)
        watch.run_until(pipeline, killed + 1.0, killed=("forward_model_learner",))
        without_learner = watch.max_error(killed, killed + 1.0)
        old_report = watch.last_report_stamp("forward_model_learner")
        replacement = restart(spawn, specs["forward_model_learner"],
                              "-p", f"initial_model:={autosaved}")
        n_models = len(watch.model_stamps)
        watch.spin_until(lambda: any(s > killed + 1.0 for s in watch.model_stamps[n_models:]),
                         "a model from the restarted learner", replacement)
        resumed = first_after(watch.model_stamps[n_models:], killed + 1.0)
        watch.run_until(pipeline, resumed + 1.0, killed=("forward_model_learner",),
                        extra=(replacement,))
        watch.spin_until(lambda: bool(watch.reports_after("forward_model_learner", old_report)),
                         "diagnostics of the restarted learner")
        seen_after = int(
            watch.reports_after("forward_model_learner", old_report)[-1]["samples_seen"])
        worst = watch.max_error(killed)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
    assert f"starting from {autosaved} ({saved.size} bases)" in replacement.log.read_text()
    print(f"\nlearner killed at {killed:.3f} s: the IK used the model of {last_model:.3f} s; "
          f"worst error over 1 s without a learner {1e3 * without_learner:.1f} mm; the autosave "
          f"held {saved.n_seen} of {seen_before} samples seen at the kill; the restarted learner "
          f"published a new model stamped {resumed - killed:.3f} s after the kill, "
          f"{resumed - (killed + 1.0):.3f} s after it got samples again, and had seen "
          f"{seen_after} samples; worst error after the kill {1e3 * worst:.1f} mm")
    assert without_learner < RECOVERED  # the IK kept tracking with the last model
    assert worst < RECOVERED
    assert saved.n_seen > load_model(trained_model, 7, 3).n_seen  # it saved what it learned
    assert seen_after > saved.n_seen  # it resumed from the autosave, not from scratch


def test_killed_commander_makes_the_ik_hold_and_a_restarted_one_moves_on(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    # After one expired wait for a desired point the lockstep IK stops waiting for one, so a
    # dead commander does not stall the loop (the defaults, as the pipeline runs them).
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model) as (
            pipeline, specs, log):
        watch.run_until(pipeline, SETTLE)
        kill(pipeline, "trajectory_commander")
        killed = watch.sim_time()
        wall = time.monotonic()
        watch.run_until(pipeline, killed + 1.0, killed=("trajectory_commander",))
        wall = time.monotonic() - wall
        # the killed commander's last point, read once all it sent has come (over UDP the
        # probe gets its last points after the kill: taken at once, they passed for the
        # replacement's first)
        last_desired = watch.desired[-1][0]
        held = watch.moved(killed + 0.75)  # desired_timeout 0.5 s: then the IK holds

        def holding_reports() -> list[dict[str, str]]:  # lockstep: stamped in sim time
            return [d for d in watch.diag.get("ik_optimizer", [])
                    if float(d["stamp"]) >= killed + 0.75]

        watch.spin_until(lambda: bool(holding_reports()), "diagnostics of the IK")
        ik_problem = holding_reports()[0]["message"]
        replacement = restart(spawn, specs["trajectory_commander"])
        watch.spin_until(lambda: watch.desired[-1][0] > last_desired + 0.01,
                         "the restarted commander's desired points", replacement)
        resumed = first_after([d[0] for d in watch.desired], last_desired + 0.01)
        watch.run_until_recovered(pipeline, resumed, REJOIN, killed=("trajectory_commander",),
                                  extra=(replacement,))
        recovery = watch.recovery(resumed)
        # the eight must be under way: a run that recovered at once may end before it is
        watch.run_until(pipeline, resumed + 3.0, killed=("trajectory_commander",),
                        extra=(replacement,))
        moving = watch.moved(resumed + 1.0)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
    print(f"\ncommander killed at {killed:.3f} s: 1 s (sim) took {wall:.1f} s wall; the arm "
          f"moved at most {1e3 * held:.2f} mm from 0.75 s after; IK: {ik_problem!r}; the "
          f"restarted commander's stream began at {resumed:.3f} s; tracking within "
          f"{1e3 * RECOVERED:.0f} mm {recovery:.3f} s after it; "
          f"worst error after it {1e3 * watch.max_error(resumed):.1f} mm")
    assert held < 1e-3
    assert "no recent task_space/desired: holding" in ik_problem
    assert moving > 0.01  # the restarted commander's eight moves the arm again


def test_killed_controller_leaves_the_arm_to_the_sims_hold_and_a_restarted_one_takes_over(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    # After one expired wait for a torque the lockstep sim steps every period (wall) until a
    # command comes, so a dead controller does not stall the world (the defaults).
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model,
                          overrides={"wam_sim": ["diagnostics_period:=0.5"]}) as (
            pipeline, specs, log):
        watch.run_until(pipeline, SETTLE)
        kill(pipeline, "torque_controller")
        killed = watch.sim_time()
        wall = time.monotonic()
        watch.run_until(pipeline, killed + 0.8, killed=("torque_controller",))
        wall = time.monotonic() - wall
        held = watch.moved(killed + 0.7)

        def later_reports() -> list[str]:
            """The sim's diagnostics from sim time it ran without torques (lockstep: it can
            be at most a few periods ahead of the states the test has seen)."""
            return [d["message"] for d in watch.diag.get("wam_sim", [])
                    if float(d["sim_time_s"]) > killed + HOLD_SEEN]

        watch.spin_until(lambda: bool(later_reports()), "diagnostics of the sim")
        sim_problem = later_reports()[0]
        n_commands = len(watch.commands)
        replacement = restart(spawn, specs["torque_controller"])
        watch.spin_until(lambda: len(watch.commands) > n_commands,
                         "the restarted controller's first torque", replacement)
        resumed = watch.sim_time()
        watch.run_until_recovered(pipeline, resumed, REJOIN, killed=("torque_controller",),
                                  extra=(replacement,))
        recovery = watch.recovery(resumed)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
    print(f"\ncontroller killed at {killed:.3f} s: 0.8 s (sim) took {wall:.1f} s wall; the arm "
          f"moved at most {1e3 * held:.2f} mm from 0.7 s after; sim: {sim_problem!r}; the "
          f"restarted controller commanded from {resumed:.3f} s; tracking within "
          f"{1e3 * RECOVERED:.0f} mm {recovery:.3f} s after it; "
          f"worst error after it {1e3 * watch.max_error(resumed):.1f} mm")
    assert "no recent effort command: holding" in sim_problem
    assert held < 1e-3


def bag_joint_stamps(folder: Path) -> list[float]:
    return [from_stamp(deserialize_message(m.data, JointState).header.stamp)
            for m in BagReader(folder).messages(["/joint_states"])]


def test_killed_recorder_leaves_a_bag_that_recovers_up_to_the_kill(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model) as (pipeline, specs, log):
        watch.run_until(pipeline, SETTLE)
        watch.spin_until(lambda: any(float(d.get("topics", 0)) >= 8
                                     for d in watch.diag.get("mcap_recorder", [])),
                         "the recorder's report of the pipeline's topics")
        topics = max(int(float(d["topics"])) for d in watch.diag["mcap_recorder"])
        kill(pipeline, "mcap_recorder")
        killed = watch.sim_time()
        watch.run_until(pipeline, killed + 0.5, killed=("mcap_recorder",))
        second = tmp_path / "bag_after"
        old_report = watch.last_report_stamp("mcap_recorder")
        replacement = restart(spawn, specs["mcap_recorder"], "-p", f"output:={second}")
        restarted = watch.sim_time()
        # Its start (imports, discovery) takes wall time that a loaded machine stretches: wait
        # for its own diagnostics to report every topic the first one recorded, and messages,
        # then record a little more.
        watch.spin_until(lambda: any(float(d.get("topics", 0)) >= topics
                                     and float(d.get("messages", 0)) > 100
                                     for d in watch.reports_after("mcap_recorder", old_report)),
                         "the restarted recorder's first messages on every topic")
        watch.run_until(pipeline, max(restarted + 1.5, watch.sim_time() + 0.5),
                        killed=("mcap_recorder",), extra=(replacement,))
        worst = watch.max_error(SETTLE - 1.0)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
        replacement.send_signal(signal.SIGTERM)
        assert replacement.wait(timeout=10) == 0
    done = subprocess.run([sys.executable, "-m", "fwgp_ros.bag.recovery", str(tmp_path / "bag")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    recorded = bag_joint_stamps(tmp_path / "bag")
    after = bag_joint_stamps(second)
    assert recorded and after, f"joint_states: {len(recorded)} before the kill, {len(after)} after"
    print(f"\nrecorder killed at {killed:.3f} s: bag_recover: {done.stdout.strip()}; the bag "
          f"holds joint_states {recorded[0]:.3f}–{recorded[-1]:.3f} s, "
          f"{killed - recorded[-1]:.3f} s (sim) lost before the kill; the restarted recorder "
          f"from {after[0]:.3f} s, {after[0] - restarted:.3f} s after its start; worst tracking "
          f"error {1e3 * worst:.1f} mm")
    # Every state from the recorder's discovery of the topic to its last complete chunk, none
    # missing: lockstep states are exactly one 2 ms period apart (t = 0 repeats until the loop
    # closes).
    steps = np.diff(np.unique(np.round(recorded, 6)))
    np.testing.assert_allclose(steps, 0.002, atol=1e-6)
    assert killed - recorded[-1] < 0.5
    assert worst < RECOVERED  # the loop never noticed
    assert after and after[0] > killed


def test_killed_sim_stops_the_controller_and_a_restarted_one_is_controlled_again(
    probe, spawn, ros_env, tmp_path, trained_model
) -> None:
    """Realtime: the controller's state watchdog is about wall time; a lockstep simulator
    would restart its clock at 0, which the other nodes ignore as old stamps."""
    watch = Watch(probe)
    with running_pipeline(ros_env, tmp_path, trained_model, lockstep=False,
                          overrides={"torque_controller": ["diagnostics_period:=0.5"]}) as (
            pipeline, specs, log):
        watch.spin_until(lambda: bool(watch.state_t), "the first state")
        start = watch.state_t[0]
        # Tracking first (judged by the error, not by a fixed time): killing a simulator the
        # rest of the loop has not yet caught up with would test the start-up, not the restart.
        watch.run_until_recovered(pipeline, start + SETTLE, REALTIME_LIMIT, killed=(),
                                  max_targets=REJOIN_TARGETS)
        watch.recovery(start + SETTLE)
        before = watch.max_error(watch.sim_time() - 1.0)
        kill(pipeline, "wam_sim")
        killed_clock = time.time()  # realtime: the controller's diagnostics bear system time
        killed = watch.sim_time()

        def stale_reports() -> list[dict[str, str]]:
            return [d for d in watch.diag.get("torque_controller", [])
                    if float(d["stamp"]) > killed_clock + QUIET_AFTER]

        watch.spin_until(lambda: len(stale_reports()) >= 2, "the controller's diagnostics")
        assert not {n for n in pipeline.exited() if n != "wam_sim"}, pipeline.exited()
        reports = stale_reports()
        during = int(reports[-1]["torques_sent"]) - int(reports[0]["torques_sent"])
        replacement = restart(spawn, specs["wam_sim"])
        watch.spin_until(lambda: watch.sim_time() > killed + 0.5, "the restarted sim's state",
                         replacement)
        resumed = watch.sim_time()
        n_commands = len(watch.commands)
        watch.run_until_recovered(pipeline, resumed, REALTIME_LIMIT, killed=("wam_sim",),
                                  extra=(replacement,), max_targets=REJOIN_TARGETS)
        recovery = watch.recovery(resumed)
        watch.assert_safe()
        assert_clean_logs(log, replacement)
        commanded_again = len(watch.commands) - n_commands
    text = log.read_text()
    print(f"\nsim killed (realtime; error before {1e3 * before:.1f} mm): {during} torques "
          f"sent between the controller's reports {QUIET_AFTER} s and more after the kill; "
          f"{reports[-1]['message']!r}; the restarted sim's state "
          f"{resumed - killed:.2f} s after the last; {commanded_again} torques while it ran "
          f"{watch.sim_time() - resumed:.1f} s; tracking within {1e3 * RECOVERED:.0f} mm "
          f"{recovery:.3f} s after it came back; worst error after it "
          f"{1e3 * watch.max_error(resumed):.1f} mm")
    assert "joint_states stale: not commanding" in text
    assert "joint_states stale: not commanding" in reports[-1]["message"]
    assert during == 0, "the controller kept commanding a dead simulator"
    assert commanded_again > 500


SHM_MAPPED = ("import rclpy, time; rclpy.init(); node = rclpy.create_node('transport_probe'); "
              "time.sleep(0.3); print(sum('/dev/shm/fastrtps' in line "
              "for line in open('/proc/self/maps')))")


def test_the_kill_tests_run_without_shared_memory(ros_env) -> None:  # type: ignore[no-untyped-def]
    """The tests above rely on it; under LOCALHOST discovery the obvious variable does not do it
    (rmw_fastrtps sets its own transports, shared memory included)."""
    def mapped(env: dict[str, str]) -> int:
        out = subprocess.run([sys.executable, "-c", SHM_MAPPED], env=env, capture_output=True,
                             text=True, timeout=60, check=True)
        return int(out.stdout.split()[-1])

    assert mapped(ros_env) == 0  # this module's fixture: over_udp
    plain = {k: v for k, v in ros_env.items() if k != "FASTRTPS_DEFAULT_PROFILES_FILE"}
    assert mapped({**plain, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                   "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}) > 0
