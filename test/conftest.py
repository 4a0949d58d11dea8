"""Shared fixtures. Every test that starts ROS gets its own ROS_DOMAIN_ID so tests never
see each other's nodes, and discovery stays on this machine. The numba kernels are compiled
into their disk cache before the first test (~30 s on a cold cache, ~0.5 s warm), so that nodes
started by tests load them instead of each compiling them at once."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from fwgp_ros.kinematics.wam_dh import THETA_REST, forward_kinematics, position_jacobian
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.model_io import save_model
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.trajectories.commander import ShapeDefaults, TrajectoryCommander
from fwgp_ros.warm_up import warm_up

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

_ids = itertools.count()


def pytest_sessionstart(session: pytest.Session) -> None:
    warm_up()


def _fresh_domain_id() -> int:
    """A domain in 100..199 that no other test of this run (or a parallel run) uses."""
    return 100 + (os.getpid() * 7 + next(_ids)) % 100


def _env_in(domain_id: int) -> dict[str, str]:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}


@pytest.fixture
def ros_domain_id() -> int:
    return _fresh_domain_id()


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for child processes that should join the test's domain."""
    return _env_in(ros_domain_id)


@pytest.fixture(scope="module")
def module_ros_env() -> dict[str, str]:
    """A domain of its own for the processes a module's tests share (started all at once)."""
    return _env_in(_fresh_domain_id())


class Probe:
    """The test's own rclpy node in the test's domain, with bounded waits."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Serve callbacks until ``done()`` or ``timeout`` seconds; return ``done()``."""
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def probe(ros_domain_id: int) -> Iterator[Probe]:
    p = Probe(ros_domain_id)
    yield p
    p.close()


@pytest.fixture
def spawn(
    ros_env: dict[str, str], tmp_path: Path
) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Start Python processes in the test's domain, output to ``proc.log`` (a file, so a chatty
    process can never block on a full pipe); at teardown stop those, and only those."""
    started: list[subprocess.Popen[str]] = []

    def start(*argv: str) -> subprocess.Popen[str]:
        log = tmp_path / f"proc{len(started)}.log"
        with log.open("w") as out:
            proc = subprocess.Popen(
                [sys.executable, *argv], env=ros_env, stdout=out, stderr=subprocess.STDOUT,
                text=True,
            )
        proc.log = log  # type: ignore[attr-defined]
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=3)


@pytest.fixture(scope="session")
def trained_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A model of the postures along the eight the pipeline's commander draws from the rest
    posture, learned with the learner's defaults from 20 s of damped least-squares IK on the
    DH kinematics: made from the core modules alone, so it is the same in every run."""
    core = TrajectoryCommander(forward_kinematics(THETA_REST), ShapeDefaults())
    core.command("{shape: figure_eight}", 0.0)
    gp = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7), noise_var=1e-4, eps_tol=1e-2,
                        max_size=25, removal_floor=0.1)
    q = THETA_REST.copy()
    for k in range(10_000):
        x_d = core.position(0.002 * k)
        for _ in range(2):
            jac = position_jacobian(q)
            pinv = jac.T @ np.linalg.inv(jac @ jac.T + 1e-4 * np.eye(3))
            q = q + pinv @ (x_d - forward_kinematics(q))
            q = q + 0.01 * (np.eye(7) - pinv @ jac) @ (THETA_REST - q)
        gp.update(q, forward_kinematics(q))
    path = tmp_path_factory.mktemp("model") / "eight.npz"
    save_model(gp, path)
    return path
