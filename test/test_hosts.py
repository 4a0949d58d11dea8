"""Across hosts (issue 8, item 4): the simulator runs in one Linux network namespace, learner,
IK, controller and commander in another, joined only by a veth pair, so every state and every
torque crosses a real (virtual) link over DDS/UDP, in realtime. The link is taken down for a
second: the controller must stop commanding on stale states, the simulator's
``command_timeout`` hold must bring the arm to rest inside its limits, and the loop must close
again and track once the link is back.

The test process stays in the host namespace. An observer on each side prints the messages it
sees as JSON lines stamped with CLOCK_MONOTONIC, which network namespaces share, so their
times compare with the test's own; the one beside the simulator sees the arm while the link is
down. Numbers are printed (docs/testing.md, "Fault matrix").
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER
from fwgp_ros.metrics import tracking_errors
from sim_bridge.mjcf import TORQUE_LIMITS

PARAMS = Path(__file__).resolve().parent.parent / "config" / "figure_eight.yaml"
REST_NODES = ("fwgp_ros.nodes.learner_node", "fwgp_ros.nodes.ik_node",
              "fwgp_ros.nodes.controller_node", "fwgp_ros.nodes.commander_node")
OUTAGE = 1.0  # s the link is down
SETTLE = 10.0  # s of closed loop before the outage: the blend onto the eight, then learning
AFTER = 15.0  # s of closed loop after the link is back at most (back onto the eight took
# 0.1–12 s): the test goes on as soon as tracking is
STARTUP = 25.0  # s at most for the loop to close over the link (rclpy imports, discovery)
QUIET_FROM = 0.5  # s after the link goes down from which the controller's own count of
# torques sent may not grow (its state_timeout is 0.05 s; the rest is its backlog of states on a
# loaded 2-core machine, as in test_faults.py); what it sends in the window's first and last
# diagnostics period (DIAG_PERIOD) is not seen
DIAG_PERIOD = 0.1  # s between the controller's diagnostics here: several reports in the outage
RECOVERED = 0.03  # m: tracking again once the error stays below this (as test_faults.py),
# or below the worst error of the 2 s before the outage, on a machine too loaded to do better
HOLD = 0.1  # at the end of the outage the arm moves at most this fraction of its speed on the
# eight before it. The sim's hold is the last torque for command_timeout (0.05 s), then gravity
# compensation, damping and a spring to the posture where the hold began: a brake.
TRACKED = 1.0  # s the error must stay within bounds, once back, to count as tracking again
STOP_COMPLIANCE = 0.03  # rad a joint may sink into its soft stop (as test_faults.py)
PR_SET_PDEATHSIG = 1

OBSERVER = '''\
"""Observer: one JSON line per message of the kinds in argv[2:], with its CLOCK_MONOTONIC
arrival time; written out every 50 ms (a write per message would load the loop it watches)."""
import json, os, signal, sys, time
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

lines = []

def stamp(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec

def out(**row):
    lines.append(json.dumps({"t": time.monotonic(), **row}))

def controller_report(msg):
    for status in msg.status:
        if status.name.split(":")[0].endswith("torque_controller"):
            sent = next(kv.value for kv in status.values if kv.key == "torques_sent")
            out(k="diag", s=stamp(msg), sent=int(sent))

def flush(*_):
    if lines:
        sys.stdout.write("\\n".join(lines) + "\\n")
        sys.stdout.flush()
        lines.clear()

def stop(*_):
    flush()
    os._exit(0)

signal.signal(signal.SIGTERM, stop)
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node(sys.argv[1])
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
subs = {
    "state": (JointState, "joint_states",
              lambda m: out(k="state", s=stamp(m), q=list(m.position), e=list(m.effort))),
    "torque": (Float64MultiArray, "effort_controller/commands",
               lambda m: out(k="torque", u=list(m.data))),
    "desired": (PointStamped, "task_space/desired", lambda m: out(
        k="desired", s=stamp(m), x=[m.point.x, m.point.y, m.point.z])),
    "actual": (PointStamped, "task_space/end_effector", lambda m: out(
        k="actual", s=stamp(m), x=[m.point.x, m.point.y, m.point.z])),
    "diag": (DiagnosticArray, "/diagnostics", controller_report),
}
for kind in sys.argv[2:]:
    node.create_subscription(*subs[kind], qos)
node.create_timer(0.05, flush)
rclpy.spin(node)
'''


def _die_with_parent() -> None:
    """A SIGKILLed pytest must not leave nodes running inside a namespace nobody sees."""
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


class Hosts:
    """Two network namespaces, "sim" and "rest", joined by a veth pair on 10.231.<x>.0/24."""

    def __init__(self, domain_id: int, env: dict[str, str], logs: Path) -> None:
        tag = f"{domain_id}x{os.getpid()}"
        self.ns = {"sim": f"fwgp_sim_{tag}", "rest": f"fwgp_rest_{tag}"}
        self.dev = {"sim": f"fh{tag}s"[:15], "rest": f"fh{tag}r"[:15]}
        self.addr = {"sim": f"10.231.{domain_id}.1", "rest": f"10.231.{domain_id}.2"}
        self.env = env
        self.logs = logs
        self.made: list[str] = []
        self.procs: list[subprocess.Popen[str]] = []

    def build(self) -> str | None:
        """Create the namespaces and the link; the reason they cannot be made, or None."""
        for side in ("sim", "rest"):
            done = _ip("netns", "add", self.ns[side])
            if done.returncode:
                return f"ip netns add: {done.stderr.strip()}"
            self.made.append(self.ns[side])
        steps = [("link", "add", self.dev["sim"], "type", "veth", "peer", "name",
                  self.dev["rest"])]
        steps += [("link", "set", self.dev[s], "netns", self.ns[s]) for s in ("sim", "rest")]
        for side in ("sim", "rest"):
            ns, dev = self.ns[side], self.dev[side]
            steps += [("-n", ns, "addr", "add", f"{self.addr[side]}/24", "dev", dev),
                      ("-n", ns, "link", "set", "lo", "up"),
                      ("-n", ns, "link", "set", dev, "up")]
        for step in steps:
            done = _ip(*step)
            if done.returncode:
                return f"ip {' '.join(step)}: {done.stderr.strip()}"
        for side in ("sim", "rest"):
            self.route_multicast(side)
        return None

    def route_multicast(self, side: str) -> None:
        """SPDP discovery multicasts; a namespace with no default route has nowhere to send it
        (and a link going down drops the route with it)."""
        done = _ip("-n", self.ns[side], "route", "replace", "224.0.0.0/4", "dev", self.dev[side])
        assert done.returncode == 0, done.stderr

    def set_link(self, up: bool) -> float:
        """Take the simulator's end of the link down or up. Returns a monotonic time when the
        link surely was down: after `ip` returns for down, before it starts for up (so every
        time measured from it is an upper bound). Only that end: the other namespace keeps its
        addresses and routes, so traffic among its own nodes is untouched."""
        at = time.monotonic()
        done = _ip("-n", self.ns["sim"], "link", "set", self.dev["sim"], "up" if up else "down")
        assert done.returncode == 0, done.stderr
        if up:
            self.route_multicast("sim")
            return at
        return time.monotonic()

    def start(self, side: str, *argv: str) -> subprocess.Popen[str]:
        """A Python process in namespace ``side``, on UDP only (shared memory would bypass
        the link; under SUBNET rmw_fastrtps leaves Fast DDS's builtin transports, so the
        variable selects them), discovering the other side by multicast on the subnet and by
        address."""
        other = "rest" if side == "sim" else "sim"
        env = {**self.env, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
               "ROS_STATIC_PEERS": self.addr[other], "PYTHONUNBUFFERED": "1"}
        log = self.logs / f"{side}{len(self.procs)}.log"
        with log.open("w") as out:
            proc = subprocess.Popen(
                ["ip", "netns", "exec", self.ns[side], sys.executable, *argv], env=env,
                stdout=out, stderr=subprocess.STDOUT, text=True, cwd=self.logs,
                preexec_fn=_die_with_parent)
        proc.log = log  # type: ignore[attr-defined]
        self.procs.append(proc)
        return proc

    def dead(self) -> list[str]:
        return [f"{p.args[5:]} exited {p.returncode}" for p in self.procs if p.poll() is not None]

    def close(self) -> None:
        """Stop every process we started, then remove the namespaces (and so the veth pair)."""
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        for proc in self.procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        _ip("link", "del", self.dev["sim"])  # only there if moving it into a namespace failed
        for ns in self.made:
            _ip("netns", "del", ns)


@pytest.fixture
def hosts(
    ros_domain_id: int, ros_env: dict[str, str], tmp_path: Path, request: pytest.FixtureRequest
) -> Hosts:
    """The two namespaces, torn down at the end of the test whatever happens; a skip where
    this machine does not let us make them."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("no `ip` (iproute2) to make network namespaces")
    made = Hosts(ros_domain_id, ros_env, tmp_path)
    request.addfinalizer(made.close)
    problem = made.build()
    if problem is not None:
        pytest.skip(f"cannot make two hosts from network namespaces: {problem}")
    return made


class Stream:
    """The observer's JSON lines, read on as the file grows."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.rows: dict[str, list[dict[str, Any]]] = {
            k: [] for k in ("state", "torque", "desired", "actual", "diag")}

    def read(self) -> None:
        with self.path.open() as f:
            f.seek(self.offset)
            chunk = f.read()
        end = chunk.rfind("\n") + 1
        self.offset += len(chunk[:end].encode())
        for line in chunk[:end].splitlines():
            if line.startswith("{"):
                row = json.loads(line)
                self.rows[row["k"]].append(row)

    def times(self, kind: str) -> np.ndarray:
        return np.array([r["t"] for r in self.rows[kind]])

    def first_after(self, kind: str, t: float) -> dict[str, Any] | None:
        return next((r for r in self.rows[kind] if r["t"] > t), None)

    def last_before(self, kind: str, t: float) -> dict[str, Any]:
        rows = [r for r in self.rows[kind] if r["t"] < t]
        assert rows, f"no {kind} before t = {t:.3f}"
        return rows[-1]

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector error against the desired path, by stamp (wall clock)."""
        d, a = self.rows["desired"], self.rows["actual"]
        assert len(d) > 1 and a, "no task-space points seen"
        return tracking_errors(np.array([r["s"] for r in d]), np.array([r["x"] for r in d]),
                               np.array([r["s"] for r in a]), np.array([r["x"] for r in a]))


def max_beyond(states: list[dict[str, Any]]) -> float:
    """How far [rad] the joints went beyond their limits at worst (<= 0: never)."""
    q = np.array([r["q"] for r in states]).reshape(-1, 7)
    return float(np.maximum(JOINT_LOWER - q, q - JOINT_UPPER).max(initial=-np.inf))


def recovery_start(t: np.ndarray, err: np.ndarray, since: float, bound: float) -> float:
    """The first stamp from ``since`` on from which the error stays within ``bound`` for
    TRACKED s (the realtime loop, learning on, may wobble out of it later; that is not the
    outage); inf if there is none yet."""
    post_t, post = t[t >= since], err[t >= since]
    within = post < bound
    for i in np.flatnonzero(within & ~np.r_[False, within[:-1]]):  # each start of a good run
        end = i + int(np.argmin(within[i:])) if not within[i:].all() else post.size
        if post_t[end - 1] - post_t[i] >= TRACKED:
            return float(post_t[i])
    return np.inf


def wait_for(hosts: Hosts, stream: Stream, done: Callable[[], bool], timeout: float,
             what: str) -> None:
    """Poll the observer until ``done()``; fail, with the nodes' logs, if a process dies or
    ``timeout`` passes."""
    end = time.monotonic() + timeout
    while True:
        stream.read()
        if done():
            return
        if hosts.dead() or time.monotonic() > end:
            tails = "\n".join(f"--- {p.log.name}\n{p.log.read_text()[-1500:]}"  # type: ignore[attr-defined]
                              for p in hosts.procs)
            pytest.fail(f"waiting for {what}: dead {hosts.dead()}\n{tails}")
        time.sleep(0.05)


def test_loop_closes_across_a_veth_link_and_rides_out_a_1_s_outage(
    hosts: Hosts, tmp_path: Path, trained_model: Path
) -> None:
    """The learner starts from a model of the eight (conftest), so what is measured is the
    loop riding out the outage, not how fast it learns from nothing."""
    wall = time.monotonic()
    observer = tmp_path / "observer.py"
    observer.write_text(OBSERVER)
    args = ("--ros-args", "--params-file", str(PARAMS))
    hosts.start("sim", "-m", "sim_bridge.sim_node", *args)
    extra = {"learner_node": ("-p", f"initial_model:={trained_model}"),
             "controller_node": ("-p", f"diagnostics_period:={DIAG_PERIOD}")}
    rest = {name: hosts.start("rest", "-m", m, *args, *extra.get(name, ()))
            for m in REST_NODES for name in [m.rsplit(".", 1)[1]]}
    watch = hosts.start("rest", str(observer), "observer_rest", "torque", "desired", "actual",
                        "diag")
    remote = Stream(watch.log)  # type: ignore[attr-defined]
    # The sim's side too: what the arm does while the other side cannot see it.
    watch = hosts.start("sim", str(observer), "observer_sim", "state", "actual", "torque")
    local = Stream(watch.log)  # type: ignore[attr-defined]

    wait_for(hosts, remote, lambda: bool(remote.rows["actual"] and remote.rows["torque"]),
             STARTUP, "the sim's states and the controller's torques on the controller's side")
    closed = remote.rows["torque"][0]["t"]
    wait_for(hosts, remote, lambda: time.monotonic() > closed + SETTLE, SETTLE + 5.0,
             "the loop to settle")
    controller_log = rest["controller_node"].log  # type: ignore[attr-defined]
    logged_before = len(controller_log.read_text())
    down = hosts.set_link(up=False)
    wait_for(hosts, remote, lambda: time.monotonic() > down + OUTAGE, OUTAGE + 5.0, "the outage")
    up = hosts.set_link(up=True)
    wait_for(hosts, remote, lambda: remote.first_after("torque", up) is not None, 15.0,
             "a torque after the link came back")
    # Tracking, by stamp: over the 2 s before the outage, and from the first state after it.
    t, err = remote.errors()
    last_s = remote.last_before("actual", down)["s"]
    pre = float(err[(t > last_s - 2.0) & (t <= last_s)].max())
    bound = max(RECOVERED, pre)
    checked = [0.0]

    def tracking_again() -> bool:  # the error check, not cheap, twice a second
        if time.monotonic() < checked[0] + 0.5 or remote.first_after("actual", up) is None:
            return False
        checked[0] = time.monotonic()
        t, err = remote.errors()
        return np.isfinite(recovery_start(t, err, remote.first_after("actual", up)["s"], bound))

    wait_for(hosts, remote, lambda: time.monotonic() > up + AFTER or tracking_again(),
             AFTER + 5.0, "tracking after the outage")
    # the sim's side, whose observer may take its messages late: up to the link coming back
    to_wall = time.time() - time.monotonic()
    wait_for(hosts, local, lambda: local.first_after("torque", up) is not None and bool(
        local.rows["actual"]) and local.rows["actual"][-1]["s"] >= up + to_wall, 15.0,
        "the sim's side to see the link come back")
    logged = controller_log.read_text()[logged_before:]

    # The controller, in its namespace: silent from shortly after the link went down, by its
    # own count in its reports stamped then (system clock), not by when an observer that may
    # be starved takes the torques.
    reports = [r for r in remote.rows["diag"]
               if down + QUIET_FROM + to_wall <= r["s"] < up + to_wall]
    assert len(reports) >= 2, f"{len(reports)} controller reports in the outage"
    during = reports[-1]["sent"] - reports[0]["sent"]
    torque_t = remote.times("torque")
    last_torque = torque_t[torque_t < up].max() - down
    back, torque_back = remote.first_after("actual", up), remote.first_after("torque", up)
    at_sim = local.first_after("torque", up)  # the loop closed again: a torque at the sim
    assert back is not None and torque_back is not None and at_sim is not None
    # The arm, by the sim's own stamps (wall clock; an observer on a loaded machine may take
    # its messages late, so arrival times would blur the outage): where it was when the link
    # went down, and where it is when the link is back.
    sim_points = [r for r in local.rows["actual"] if down + to_wall <= r["s"] <= up + to_wall]
    assert sim_points, "the sim's side saw no states during the outage"
    drift = np.linalg.norm(np.subtract(sim_points[-1]["x"], sim_points[0]["x"]))
    second = np.array([r["x"] for r in remote.rows["actual"] if down - 1.0 < r["t"] < down])
    speed = np.linalg.norm(np.diff(second, axis=0), axis=1).sum() / 1.0  # m/s along the eight
    q_back = local.last_before("state", back["t"] + 1e-3)["q"]  # the state ``back`` came with
    dq = float(np.abs(np.subtract(q_back, local.last_before("state", down)["q"])).max())
    # ... and, as the sim's side sees it, at rest by the end of the outage.
    held = np.array([r["x"] for r in sim_points if r["s"] > up + to_wall - 0.2])
    assert held.size, "the sim's side saw no states at the end of the outage"
    still = float(np.linalg.norm(np.diff(held, axis=0), axis=1).sum()) / 0.2  # m/s
    outage = [r for r in local.rows["state"] if down <= r["t"] <= up]
    t, err = remote.errors()
    post = err[t >= back["s"]]
    recovered_at = recovery_start(t, err, back["s"], bound)
    print(f"\nloop closed over the link {closed - wall:.1f} s after the start; link down "
          f"{up - down:.2f} s: last torque taken {last_torque:.3f} s after, {during} sent "
          f"between its {len(reports)} reports from {QUIET_FROM} s after; controller logged "
          f"'joint_states stale: not commanding' "
          f"{logged.count('joint_states stale: not commanding')}x; over the outage the arm "
          f"moved {1e3 * drift:.1f} mm (max joint {dq:.3f} rad), at {1e3 * still:.1f} mm/s over "
          f"its last 0.2 s ({1e3 * speed:.0f} mm/s on the eight before); after link up: first "
          f"state {back['t'] - up:.3f} s, first torque {torque_back['t'] - up:.3f} s, at the sim "
          f"{at_sim['t'] - up:.3f} s; error "
          f"{1e3 * pre:.1f} mm at worst over 2 s before, {1e3 * post.max():.1f} mm after, back "
          f"within {1e3 * bound:.0f} mm {recovered_at - back['s']:.3f} s after the first state; "
          f"joints beyond their limits by at most {max_beyond(outage):.3f} rad over the outage, "
          f"{max_beyond(local.rows['state']):.3f} rad over the run; whole test "
          f"{time.monotonic() - wall:.1f} s")
    assert not hosts.dead(), hosts.dead()
    for proc in hosts.procs:
        assert "Traceback" not in proc.log.read_text()  # type: ignore[attr-defined]
    assert during == 0, "the controller kept commanding without states"
    assert "joint_states stale: not commanding" in logged
    limits = np.array(TORQUE_LIMITS) + 1e-9
    assert np.all(np.abs([r["e"] for r in local.rows["state"]]) <= limits)
    assert np.all(np.abs([r["u"] for r in remote.rows["torque"]]) <= limits)
    assert still < HOLD * speed, "the sim's hold did not bring the arm to rest"
    assert max_beyond(outage) <= STOP_COMPLIANCE, "the hold let a joint through its limit"
    assert np.isfinite(recovered_at), (
        f"never tracking again for {TRACKED} s within {AFTER} s: error {1e3 * post[-1]:.1f} mm "
        "at the end")
