"""Proof that fwgp_ros is a real ROS 2 package: colcon builds it into the standard install
layout, and an executable resolved the way ``ros2 run`` does it (ament index prefix +
``lib/fwgp_ros/<exe>``) starts, publishes and stops cleanly on SIGTERM.

The workspace is built once per module from a copy of the working tree (so the build never
writes into the repo). colcon runs as ``python -m colcon`` with this interpreter, so the test
needs only the test environment, not its bin directory on PATH.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES

REPO = Path(__file__).resolve().parent.parent
PACKAGE = "fwgp_ros"
BUILD_TIMEOUT_S = 180.0
STARTUP_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 2.0
COPY_IGNORE = shutil.ignore_patterns(
    ".venv", ".git", "build", "install", "log", "__pycache__", "*.egg-info", ".pytest_cache",
    ".ruff_cache",
)


def _build_env() -> dict[str, str]:
    """This environment minus any sourced ROS/colcon workspace that could leak into the build."""
    env = os.environ.copy()
    for key in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        env.pop(key, None)
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon workspace with fwgp_ros built (no --symlink-install); returns its root."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, ws / "src" / PACKAGE, ignore=COPY_IGNORE)
    cmd = [sys.executable, "-m", "colcon", "--log-base", "log", "build", "--base-paths", "src",
           "--build-base", "build", "--install-base", "install"]
    try:
        done = subprocess.run(cmd, cwd=ws, env=_build_env(), capture_output=True, text=True,
                              timeout=BUILD_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired as exc:
        pytest.fail(f"colcon build did not finish in {BUILD_TIMEOUT_S} s:\n{exc.stdout}")
    if done.returncode != 0:
        logs = "\n".join(p.read_text(errors="replace")
                         for p in (ws / "log").glob("latest_build/*/std*.log"))
        pytest.fail(f"colcon build failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
                    f"\n{logs}")
    return ws


def _site_packages(prefix: Path) -> Path:
    """The dir install/setup.bash puts on PYTHONPATH (the pythonpath hook of the package)."""
    found = sorted(prefix.glob("lib/python3*/site-packages"))
    assert len(found) == 1, f"expected one site-packages under {prefix}/lib, found {found}"
    return found[0]


def test_colcon_build_installs_the_ros_layout(workspace: Path) -> None:
    prefix = workspace / "install" / PACKAGE
    exe = prefix / "lib" / PACKAGE / "wam_sim"
    assert exe.is_file(), f"{exe} missing: setup.cfg must install scripts to lib/{PACKAGE}"
    assert os.access(exe, os.X_OK), f"{exe} is not executable"
    assert (prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    share = prefix / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    assert (share / "models" / "wam7.xml").is_file()
    assert (share / "models" / "wam7_ball.xml").is_file()
    configs = sorted(p.name for p in (share / "config").glob("*.yaml"))
    assert configs == sorted(p.name for p in (REPO / "config").glob("*.yaml"))
    assert configs, "no config/*.yaml installed"
    site = _site_packages(prefix)
    for pkg in ("fwgp_ros", "sim_bridge"):
        assert (site / pkg / "__init__.py").is_file(), f"python package {pkg} not installed"
    assert (site / "sim_bridge" / "models" / "wam7.xml").is_file()


def test_every_python_module_is_installed(workspace: Path) -> None:
    """A sub-package without ``__init__.py`` imports from the source tree but find_packages()
    skips it, so the installed nodes would fail to import it."""
    site = _site_packages(workspace / "install" / PACKAGE)
    src = workspace / "src" / PACKAGE
    missing = [
        str(path.relative_to(src))
        for top in ("fwgp_ros", "sim_bridge")
        for path in sorted((src / top).rglob("*.py"))
        if not (site / path.relative_to(src)).is_file()
    ]
    assert not missing, (f"not installed by colcon (add __init__.py to their directory?): "
                         f"{missing}")


def test_ros2_run_style_resolution_starts_wam_sim(
    workspace: Path, ros_domain_id: int, ros_env: dict[str, str], probe: Any,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from sensor_msgs.msg import JointState

    install = workspace / "install" / PACKAGE
    # What install/setup.bash does: AMENT_PREFIX_PATH and PYTHONPATH (prepended).
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(install))
    prefix = Path(get_package_prefix(PACKAGE))
    assert prefix == install
    assert Path(get_package_share_directory(PACKAGE), "package.xml").is_file()
    exe = prefix / "lib" / PACKAGE / "wam_sim"  # what `ros2 run fwgp_ros wam_sim` executes
    env = dict(ros_env)
    env["AMENT_PREFIX_PATH"] = str(install)
    site = _site_packages(install)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)

    # The installed copy, not the repo or an editable install, is what the child imports.
    where = subprocess.run(
        [sys.executable, "-c", "import sim_bridge.sim_node as m; print(m.__file__)"],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=30, check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(site), where

    received: list[JointState] = []
    probe.node.create_subscription(JointState, "joint_states", received.append, 10)
    log_path = workspace / f"wam_sim_{ros_domain_id}.log"
    with log_path.open("wb") as log:
        proc = subprocess.Popen([str(exe)], cwd=workspace, env=env, stdout=log,
                                stderr=subprocess.STDOUT)
    try:
        probe.spin_until(lambda: bool(received) or proc.poll() is not None, STARTUP_TIMEOUT_S)
        output = log_path.read_text(errors="replace")
        assert proc.poll() is None, f"wam_sim exited with {proc.returncode}:\n{output}"
        assert received, (f"no joint_states within {STARTUP_TIMEOUT_S} s (domain "
                          f"{ros_domain_id}):\n{output}")
        assert tuple(received[0].name) == JOINT_NAMES
        assert len(received[0].position) == 7
        proc.send_signal(signal.SIGTERM)
        try:
            code = proc.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"wam_sim still running {STOP_TIMEOUT_S} s after SIGTERM")
        output = log_path.read_text(errors="replace")
        assert code == 0, output
        assert "realtime end_effector model at 500 Hz" in output, output
    finally:
        if proc.poll() is None:  # only the process this test started
            proc.kill()
            proc.wait(timeout=5)
