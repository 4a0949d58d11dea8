"""Proof that fwgp_ros is a real ROS 2 package: colcon builds it (without --symlink-install) into
the standard install layout, an executable resolved the way ``ros2 run`` does it (ament index
prefix + ``lib/fwgp_ros/<exe>``) starts, publishes and stops cleanly on SIGTERM, and the
installed ``fwgp_bringup``, ``fwgp_experiment`` and ``fwgp_report`` find their config in the
share directory and run: installed = source.

The workspace is built once per module from a copy of the working tree (so the build never
writes into the repo). colcon runs as ``python -m colcon`` with this interpreter, so the test
needs only the test environment, not its bin directory on PATH.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from fwgp_ros.bag.reader import BagReader
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.share import python_path_first

REPO = Path(__file__).resolve().parent.parent
PACKAGE = "fwgp_ros"
BUILD_TIMEOUT_S = 180.0
STARTUP_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 2.0
WARM_UP_TIMEOUT_S = 200.0  # should numba not take the seeded cache: ~40 s to compile
BRINGUP_WALL_LIMIT_S = 120.0  # bound on the lockstep pipeline's run (usually ~12 s)
RUN_TIMEOUT_S = 60.0
MIN_SIM_STEPS = 500  # joint_states in the bag: at least 1 s of sim at 500 Hz
MATCH_MARGIN_STEPS = 500  # steps the probe waits beyond: the recorder's match may lag its log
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
    for sub in ("config", "config/experiments", "launch"):
        installed = sorted(p.name for p in (share / sub).glob("*.*"))
        assert installed == sorted(p.name for p in (REPO / sub).glob("*.*")), sub
        assert installed, f"nothing installed in share/{PACKAGE}/{sub}"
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
    site = _site_packages(install)
    env = python_path_first(site, ros_env)
    env["AMENT_PREFIX_PATH"] = str(install)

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


def _installed_env(workspace: Path, env: Mapping[str, str]) -> dict[str, str]:
    """``env`` as ``source install/setup.bash`` leaves it, with only the install space on
    PYTHONPATH, and numba's cache in the workspace (the installed modules are other files than
    the source tree's, so they get their own cache entries, deleted with the workspace)."""
    install = workspace / "install" / PACKAGE
    out = dict(env)
    out["AMENT_PREFIX_PATH"] = str(install)
    out["PYTHONPATH"] = str(_site_packages(install))
    out["NUMBA_CACHE_DIR"] = str(workspace / "numba_cache")
    return out


def _run(argv: list[str], cwd: Path, env: Mapping[str, str], log: Path,
         timeout: float = RUN_TIMEOUT_S) -> tuple[int, str]:
    """Run to the end with a bounded time and the usual umask; exit code and output."""
    with log.open("wb") as out:
        try:
            code = subprocess.run(argv, cwd=cwd, env=dict(env), stdout=out,
                                  stderr=subprocess.STDOUT, timeout=timeout, umask=0o022,
                                  check=False).returncode
        except subprocess.TimeoutExpired:
            pytest.fail(f"{argv} did not finish in {timeout} s:\n"
                        f"{log.read_text(errors='replace')}")
    return code, log.read_text(errors="replace")


def _seed_numba_cache(workspace: Path) -> None:
    """Start the installed copy's numba cache from the source tree's: numba files a module's
    kernels under a folder named for the module's directory and takes them again if a hash of
    the source file (with its size and mtime, which the copy and the install keep) and of each
    function's bytecode match. A cache it does not take it compiles afresh (~40 s), so a
    mismatch costs time, never correctness."""
    from numba.core.caching import _CacheLocator

    def folder_of(directory: Path) -> str:
        return _CacheLocator.get_suitable_cache_subpath(str(directory / "module.py"))

    source_cache = Path(os.environ["NUMBA_CACHE_DIR"])  # the suite's warm-up filled it
    site = _site_packages(workspace / "install" / PACKAGE)
    for top in ("fwgp_ros", "sim_bridge"):
        for directory in (REPO / top, *(d for d in (REPO / top).rglob("*") if d.is_dir())):
            cached = source_cache / folder_of(directory)
            if cached.is_dir():
                target = workspace / "numba_cache" / folder_of(site / directory.relative_to(REPO))
                shutil.copytree(cached, target, dirs_exist_ok=True)


@pytest.fixture(scope="module")
def installed(workspace: Path) -> Path:
    """The install prefix, with the installed copy's numba kernels loaded once (from a cache
    seeded with the source tree's), so that the nodes started next load them in ~0.5 s instead
    of each compiling them at once for ~40 s."""
    _seed_numba_cache(workspace)
    code, output = _run([sys.executable, "-c", "from fwgp_ros.warm_up import warm_up; warm_up()"],
                        workspace, _installed_env(workspace, os.environ),
                        workspace / "warm_up.log", WARM_UP_TIMEOUT_S)
    assert code == 0, output
    return workspace / "install" / PACKAGE


def test_installed_code_reads_the_share_directory(workspace: Path, installed: Path) -> None:
    env = _installed_env(workspace, os.environ)
    where = subprocess.run(
        [sys.executable, "-c", "import fwgp_ros, sim_bridge.wam as w; from fwgp_ros import share; "
         "print(fwgp_ros.__file__); print(share.config_dir()); print(w.model_path('ball'))"],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=30, check=True,
    ).stdout.split()
    share = installed / "share" / PACKAGE
    assert Path(where[0]).is_relative_to(_site_packages(installed)), where
    assert where[1:] == [str(share / "config"), str(share / "models" / "wam7_ball.xml")]
    # Without the workspace sourced there is no share directory: say so, not "one of []".
    env.pop("AMENT_PREFIX_PATH")
    code, output = _run([str(installed / "lib" / PACKAGE / "fwgp_experiment"), "figure_eight"],
                        workspace, env, workspace / "unsourced.log")
    assert code == 2, output
    assert "source the workspace's install/setup.bash" in output, output


def test_installed_bringup_runs_the_pipeline_in_lockstep_and_fwgp_report_reads_its_bag(
    workspace: Path, installed: Path, ros_env: dict[str, str], tmp_path: Path, probe,
) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    env = _installed_env(workspace, ros_env)
    exe = installed / "lib" / PACKAGE
    states: list[object] = []
    probe.node.create_subscription(JointState, "joint_states", states.append,
                                   QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    log = tmp_path / "bringup.log"
    recorded_from: list[int] = []  # the probe's count when the recorder took joint_states

    def enough() -> bool:
        """Judged by the simulator's steps since the recorder subscribed, not by wall time:
        on a loaded machine the recorder can find /joint_states seconds into the run."""
        if not recorded_from and "recording /joint_states" in log.read_text(errors="replace"):
            recorded_from.append(len(states))
        return bool(recorded_from) and (
            len(states) - recorded_from[0] >= MIN_SIM_STEPS + MATCH_MARGIN_STEPS)

    with log.open("wb") as out:
        bringup = subprocess.Popen([str(exe / "fwgp_bringup"), "figure_eight", "--lockstep"],
                                   cwd=tmp_path, env=env, stdout=out, stderr=subprocess.STDOUT,
                                   umask=0o022)
    try:
        probe.spin_until(lambda: enough() or bringup.poll() is not None, BRINGUP_WALL_LIMIT_S)
    finally:
        bringup.send_signal(signal.SIGINT)
        try:
            code = bringup.wait(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            bringup.kill()
            code = bringup.wait()
    output = log.read_text(errors="replace")
    assert code == 0, output
    assert "SIGKILL" not in output and "[bringup] all nodes stopped" in output, output
    bags = sorted(tmp_path.glob("fwgp_bag_*"))
    assert len(bags) == 1, (bags, output)
    reader = BagReader(bags[0])
    steps = reader.topics["/joint_states"].message_count
    assert steps >= MIN_SIM_STEPS, f"{steps} joint_states in the bag:\n{output}"
    for path in [bags[0], *bags[0].iterdir()]:  # readable by every user, as rosbag2 writes it
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o755 if path.is_dir() else 0o644), f"{path}: {oct(mode)}"

    code, output = _run([str(exe / "fwgp_report"), str(bags[0]), "-o", str(tmp_path / "report"),
                         "--labels", "fwgp"], tmp_path, env, tmp_path / "report.log")
    assert code == 0, output
    run = json.loads((tmp_path / "report" / "report.json").read_text())["runs"]["fwgp"]
    assert run["samples"] >= MIN_SIM_STEPS / 2 and run["duration_s"] >= 1.0, run
    assert run["rmse_mm"] > 0, run
    assert (tmp_path / "report" / "report.md").is_file()


def test_installed_experiment_runs_a_named_config(
    workspace: Path, installed: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    code, output = _run([str(installed / "lib" / PACKAGE / "fwgp_experiment"), "figure_eight",
                         "--method", "fwgp", "--world", "ideal", "--duration", "5", "-o",
                         str(tmp_path / "out"), "--quiet"],
                        tmp_path, _installed_env(workspace, ros_env), tmp_path / "exp.log")
    assert code == 0, output
    summary = json.loads((tmp_path / "out" / "figure_eight" / "summary.json").read_text())
    run = summary["runs"]["fwgp/ideal"]
    assert run["report_final_rmse_mm"] > 0, summary  # its bag was read back
    assert BagReader(tmp_path / "out" / "figure_eight" / "fwgp_ideal").message_count > 0


# What the code imports → where it comes from on a Jazzy install: a rosdep key (ROS packages
# are their own key), or a pin in requirements/runtime.txt (no key for noble).
ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "scipy": "python3-scipy", "PIL": "python3-pil"}
PYPI_ONLY = {"mujoco": "mujoco", "mcap": "mcap", "numba": "numba", "zstandard": "mcap",
             "lz4": "mcap", "glfw": "mujoco",
             "imageio_ffmpeg": "imageio-ffmpeg"}  # module → its requirement


def _imported_top_level_modules() -> set[str]:
    import ast

    found: set[str] = set()
    files = [*(REPO / "fwgp_ros").rglob("*.py"), *(REPO / "sim_bridge").rglob("*.py"),
             *(REPO / "launch").glob("*.py")]
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"fwgp_ros", "sim_bridge"}


def _pins(name: str) -> dict[str, str]:
    lines = (REPO / "requirements" / name).read_text().splitlines()
    pins = [ln.split("#")[0].strip() for ln in lines if ln.split("#")[0].strip()]
    assert all("==" in p for p in pins), f"requirements/{name}: every version pinned: {pins}"
    return {p.split("==")[0].split("[")[0].lower(): p.split("==")[1] for p in pins}


def test_package_xml_and_runtime_requirements_cover_every_import() -> None:
    from catkin_pkg.package import parse_package

    package = parse_package(str(REPO / "package.xml"))
    imported = _imported_top_level_modules()
    unknown = imported - set(PYPI_ONLY) - set(ROSDEP_KEYS) - {
        m for m in imported if m.endswith(("_msgs", "_srvs", "_interfaces"))} - {
        "rclpy", "rosidl_parser", "ament_index_python", "launch", "launch_ros"}
    assert not unknown, f"imports with no known source on a Jazzy install: {unknown}"
    keys = {ROSDEP_KEYS.get(m, m) for m in imported - set(PYPI_ONLY)}
    assert sorted(d.name for d in package.exec_depends) == sorted(keys)
    runtime = _pins("runtime.txt")
    assert {PYPI_ONLY[m] for m in imported & set(PYPI_ONLY)} <= set(runtime)
    # A Jazzy user installs runtime.txt on top of apt's ROS, numpy and PyYAML: none of those.
    assert not [n for n in runtime if n.startswith("ros-") or n in ("numpy", "pyyaml", "scipy",
                                                                   "pillow")]
    wheels, test = _pins("ros-wheels.txt"), _pins("test.txt")
    assert not (set(runtime) & set(wheels) or set(runtime) & set(test) or set(wheels) & set(test))
    assert "scipy" in wheels and "python3-scipy" in {d.name for d in package.exec_depends}


@pytest.mark.skipif(not (Path(sys.prefix) / ".fwgp-requirements.sha256").is_file(),
                    reason="only in the environment ./fwgp sets up from the lock")
def test_the_lock_pins_every_distribution_of_the_environment_as_installed() -> None:
    """requirements/constraints.txt is what a fresh machine resolves: it must be this
    environment, every dependency of a dependency too, and agree with the requirement files."""
    from importlib.metadata import distributions

    def key(name: str) -> str:
        return name.lower().replace("_", "-").replace(".", "-")

    lock = {key(n): v for n, v in _pins("constraints.txt").items()}
    installed = {key(d.metadata["Name"]): d.version for d in distributions()
                 if key(d.metadata["Name"]) not in ("fwgp-ros", "pip", "setuptools", "wheel")}
    assert lock == installed
    for name in ("runtime.txt", "ros-wheels.txt", "test.txt"):
        for package, version in _pins(name).items():
            assert lock[key(package)] == version, f"requirements/{name}: {package}"


def _calls(tree: Any, name: str) -> list[Any]:
    import ast

    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and isinstance(n.func, ast.Name) and n.func.id == name]


def test_launch_files_describe_every_argument_and_label_every_node_by_its_name() -> None:
    """``launch`` is not installed here, so the files are checked as code: they compile, every
    ``DeclareLaunchArgument`` has a description (``ros2 launch --show-args``), and every
    ``Node`` has ``exec_name``, the label of its output lines (a niced node would otherwise
    show as ``[nice-N]``), and ``name``, except the composed loop's (a name would rename
    every node in its process)."""
    import ast

    files = sorted((REPO / "launch").glob("*.launch.py"))
    assert [f.name for f in files] == ["pipeline.launch.py", "wam_sim.launch.py"]
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        compile(tree, str(path), "exec")
        arguments = _calls(tree, "DeclareLaunchArgument")
        assert arguments, path.name
        for call in arguments:
            keywords = {k.arg: k.value for k in call.keywords}
            name = ast.literal_eval(call.args[0])
            assert "description" in keywords, f"{path.name}: {name} has no description"
            description = ast.literal_eval(keywords["description"])
            assert isinstance(description, str) and len(description) > 20, (path.name, name)
        nodes = _calls(tree, "Node")
        assert nodes, path.name
        loop_branches = [n for n in ast.walk(tree) if isinstance(n, ast.If)
                         and "COMPOSED_LOOP" in ast.unparse(n.test)]
        in_loop_branch = {id(c) for b in loop_branches for c in _calls(ast.Module(b.body), "Node")}
        for call in nodes:
            keywords = {k.arg for k in call.keywords}
            wanted = {"exec_name"} if id(call) in in_loop_branch else {"name", "exec_name"}
            assert wanted <= keywords, f"{path.name}: {ast.unparse(call)}"
            assert id(call) not in in_loop_branch or "name" not in keywords, path.name


def test_the_pipeline_launch_file_starts_what_fwgp_bringup_starts(monkeypatch) -> None:
    """``launch`` is not installed here: minimal stand-ins for the four names the file uses
    run its ``nodes`` function, which must give fwgp_bringup's processes and arguments, in
    both modes, and name every node but the composed loop."""
    import importlib.util
    import types

    from fwgp_ros.bringup import load_pipeline

    args = {"pipeline": "ball_slow", "namespace": "/robot2", "lockstep": "true",
            "composed": "false"}

    class Config:
        def __init__(self, name: str) -> None:
            self.name = name

        def perform(self, _context: Any) -> str:
            return args[self.name]

    def stand_in(**names: Any) -> types.ModuleType:
        module = types.ModuleType("stand_in")
        module.__dict__.update(names)
        return module

    monkeypatch.setitem(sys.modules, "launch", stand_in(
        LaunchContext=object, LaunchDescription=list))
    monkeypatch.setitem(sys.modules, "launch.actions", stand_in(
        DeclareLaunchArgument=lambda *a, **k: (a, k), OpaqueFunction=lambda **k: k))
    monkeypatch.setitem(sys.modules, "launch.substitutions", stand_in(LaunchConfiguration=Config))
    monkeypatch.setitem(sys.modules, "launch_ros.actions", stand_in(Node=lambda **k: k))
    spec = importlib.util.spec_from_file_location("pipeline_launch",
                                                  REPO / "launch" / "pipeline.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for composed in ("false", "true"):
        args["composed"] = composed
        launched = module.nodes(None)
        specs = load_pipeline("ball_slow", namespace="/robot2", lockstep=True,
                              composed=composed == "true")
        assert [(n["executable"], n["arguments"]) for n in launched] == \
            [(s.executable, s.arguments) for s in specs]
        assert [n.get("name") for n in launched] == \
            [None if s.executable == "fwgp_loop" else s.executable for s in specs]
        assert ("fwgp_loop" in [s.executable for s in specs]) == (composed == "true")
