"""Every node refuses a bad parameter at startup: exit code 2, one line naming it."""

from __future__ import annotations

import importlib
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
from cli_runs import run_python

from fwgp_ros.executables import EXECUTABLES

CASES = [
    ("wam_sim", "rate_hz:=-1.0", "rate_hz"),
    ("wam_sim", "noise_seed:=-1", "noise_seed"),
    ("wam_sim", "model:=octopus", "model"),
    ("wam_sim", "hold_damping:=[1.0, 2.0]", "hold_damping"),
    ("wam_sim", "measurement_noise_std:=1.0", "measurement_noise_std"),
    ("wam_sim", "initial_positions:=[0.0, 0.5, 0.0, 9.0, 0.0, 0.0, 0.0]", "initial_positions"),
    ("forward_model_learner", "kernel_width:=[0.7, 0.7]", "kernel_width"),
    ("forward_model_learner", "initial_model:=/nonexistent/model.npz", "initial_model"),
    ("forward_model_learner", "noise_var:=0.0", "noise_var"),
    ("ik_optimizer", "limit_margin:=2.0", "limit_margin"),
    ("ik_optimizer", "seed:=-1", "seed"),
    ("ik_optimizer", "max_joint_speed:=[1.0]", "max_joint_speed"),
    ("torque_controller", "kp:=[1.0, 2.0]", "kp"),
    ("torque_controller", "state_timeout:=abc", "state_timeout"),
    ("torque_controller", "diagnostics_miss_warn:=1.5", "diagnostics_miss_warn"),
    ("torque_controller", "max_state_age:=0.01", "max_state_age"),
    ("torque_controller", "torque_limits:=[150.0, 125.0, 40.0, 60.0, 5.0, 5.0, 9.0]",
     "torque_limits"),
    ("trajectory_commander", 'initial_command:="{shape: spiral}"', "initial_command"),
    ("trajectory_commander", "size:=[0.4, -0.5]", "size"),
    ("trajectory_commander", "loop:=fast", "loop"),
    ("trajectory_commander", "workspace_floor:=-5.0", "workspace_floor"),
    ("trajectory_commander", "start_point:=[0.3, 0.0, -0.5]", "start_point"),
    ("lwpr_ik", "init_lambda:=1.5", "init_lambda"),
    ("lwpr_ik", "max_reg:=0", "max_reg"),
    ("lwpr_ik", "max_reg:=11", "max_reg"),
    ("analytic_ik", "gain:=-1.0", "gain"),
    ("analytic_ik", "limit_margin:=2.0", "limit_margin"),
]


# As processes too (the rest in-process, through the same main()): a console script's exit
# code is main()'s, and the output is one line
PROCESS_CASES = [CASES[0], CASES[6]]


@pytest.fixture
def own_signal_handlers() -> Iterator[None]:
    """A node's main() sets SIGINT and SIGTERM to stop its loop: pytest's own come back after."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.mark.parametrize(("executable", "override", "name"), CASES)
def test_bad_parameter_stops_the_node_naming_it(
    executable: str, override: str, name: str, ros_domain_id: int,
    monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str], own_signal_handlers: None,
) -> None:
    """In-process, through the executable's own main() (what ``ros2 run`` calls): a process
    start per case cost a second of CPU each."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_domain_id))
    main = importlib.import_module(EXECUTABLES[executable]).main
    assert main(["--ros-args", "-p", override]) == 2
    out = "".join(capfd.readouterr())
    assert f"parameter '{name}'" in out, out
    assert "Traceback" not in out


@pytest.fixture(scope="module")
def bad_parameter_runs(module_ros_env: dict[str, str]) -> dict[tuple[str, str], tuple[int, str]]:
    """PROCESS_CASES' (exit code, output), the nodes started side by side."""
    done = run_python([("-m", EXECUTABLES[e], "--ros-args", "-p", o) for e, o, _ in PROCESS_CASES],
                      module_ros_env, timeout=60)
    return {(e, o): (d.returncode, d.stdout + d.stderr)
            for (e, o, _), d in zip(PROCESS_CASES, done)}


@pytest.mark.parametrize(("executable", "override", "name"), PROCESS_CASES)
def test_a_node_process_with_a_bad_parameter_exits_2_with_one_line(
    bad_parameter_runs, executable: str, override: str, name: str
) -> None:
    code, out = bad_parameter_runs[executable, override]
    assert code == 2, out
    assert f"parameter '{name}'" in out and len(out.strip().splitlines()) == 1, out
    assert "Traceback" not in out


def test_a_malformed_command_line_is_one_line(spawn) -> None:
    proc = spawn("-m", EXECUTABLES["wam_sim"], "--ros-args", "-p", "mode:={unclosed")
    assert proc.wait(timeout=20) == 2
    out = proc.log.read_text()
    assert "wam_sim: bad command line" in out and "Traceback" not in out


def test_live_gains_are_checked_like_at_startup_and_the_rest_is_read_only(ros_domain_id) -> None:
    """In-process, as ``ros2 param set`` does it: the controller's gains and torque limits
    change the running law; a bad value is refused with the startup check's reason; a
    parameter used once at startup is read-only and its descriptor says why."""
    import numpy as np
    import rclpy
    from rclpy.parameter import Parameter

    from fwgp_ros.nodes.controller_node import TorqueControllerNode
    from fwgp_ros.parameters import (
        BUILT,
        ONCE,
        READ_ONLY_REASONS,
        SAFETY,
        TIMING,
        Param,
        at_least_one,
        fraction,
    )
    from fwgp_ros.ros.params import declare
    from sim_bridge.mjcf import TORQUE_LIMITS

    rclpy.init(domain_id=ros_domain_id)
    try:
        node = TorqueControllerNode()
        try:
            lower = (0.6 * np.array(TORQUE_LIMITS)).tolist()
            done = node.set_parameters([Parameter("kp", value=[400.0] * 7),
                                        Parameter("torque_limits", value=lower)])
            assert all(r.successful for r in done), done
            np.testing.assert_array_equal(node.tracker.law.kp, [400.0] * 7)
            np.testing.assert_array_equal(node.tracker.law.torque_limits, lower)
            # A floor: too weak a drive could not hold the arm up against gravity.
            weak = node.set_parameters([Parameter("torque_limits", value=[1.0] * 7)])[0]
            assert not weak.successful and "below their floors" in weak.reason
            assert node.p["kp"] == [400.0] * 7

            short = node.set_parameters([Parameter("kd", value=[1.0] * 6)])[0]
            assert not short.successful and "must have 7 elements, has 6" in short.reason
            negative = node.set_parameters([Parameter("kd", value=[-1.0] * 7)])[0]
            assert not negative.successful and "every element must be >= 0" in negative.reason
            np.testing.assert_array_equal(node.tracker.law.kd, [60.0] * 7)  # unchanged
            over = node.set_parameters([Parameter("torque_limits",
                                                  value=[*lower[:6], TORQUE_LIMITS[6] + 0.1])])[0]
            assert not over.successful and "above their bounds" in over.reason
            np.testing.assert_array_equal(node.tracker.law.torque_limits, lower)  # unchanged
            assert list(node.get_parameter("kd").value) == [60.0] * 7

            for name, value, why in (("mass_scale", [2.0] * 7, BUILT),
                                     ("rate_hz", 100.0, TIMING),
                                     ("command_timeout", 10.0, SAFETY)):
                refused = node.set_parameters([Parameter(name, value=value)])[0]
                assert not refused.successful and "read-only" in refused.reason, name
                descriptor = node.describe_parameter(name)
                assert descriptor.read_only and descriptor.additional_constraints.endswith(
                    f"read-only: {READ_ONLY_REASONS[why]}; restart the node to change it")
            assert not node.describe_parameter("kp").read_only
            # An array's element constraints, as text: rclpy declares ranges for scalars only.
            assert node.describe_parameter("mass_scale").additional_constraints.startswith(
                "7 values, each > 0; read-only")
            assert node.describe_parameter("kd").additional_constraints == \
                "7 values, each ≥ 0; settable at runtime"
            # Scalar ranges are declared, as ros2 param describe shows them.
            rate = node.describe_parameter("rate_hz").floating_point_range
            assert len(rate) == 1 and rate[0].from_value == 0.0 and rate[0].to_value > 1e300
            miss = node.describe_parameter("diagnostics_miss_warn").floating_point_range
            assert (miss[0].from_value, miss[0].to_value) == (0.0, 1.0)
            assert not node.describe_parameter("kp").floating_point_range  # an array
            extra = declare(node, [Param("test_count", 5, "", (at_least_one,), fixed=ONCE),
                                   Param("test_share", 0.5, "", (fraction,), live=True)])
            count = node.describe_parameter("test_count").integer_range[0]
            assert (count.from_value, count.to_value, extra["test_count"]) == (1, sys.maxsize, 5)
            wide = node.set_parameters([Parameter("test_share", value=1.5)])[0]
            assert not wide.successful and extra["test_share"] == 0.5
            # Switched live, use_sim_time would stop the clock every watchdog reads.
            clock = node.set_parameters([Parameter("use_sim_time", value=True)])[0]
            assert not clock.successful and "read-only" in clock.reason
            assert node.get_parameter("use_sim_time").value is False
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


def test_a_parameter_is_live_or_says_why_not() -> None:
    from fwgp_ros.parameters import SEED, Param

    for flags in ({}, {"live": True, "fixed": SEED}, {"fixed": "because"}):
        with pytest.raises(ValueError, match="either live or fixed"):
            Param("gain", 1.0, "", **flags)


WATCHDOGS = {"command_timeout", "state_timeout", "desired_timeout", "max_state_age",
             "max_stamp_ahead", "max_joint_speed", "limit_margin", "max_model_size",
             "workspace_radius", "workspace_floor", "max_command_rate", "max_path_speed"}


def test_no_watchdog_or_safety_bound_can_be_loosened_live() -> None:
    from fwgp_ros.parameters import SAFETY
    from fwgp_ros.schemas import SCHEMAS, params_of
    from fwgp_ros.schemas.loop import LOOP_PARAMS

    found = {p.name: p for name in SCHEMAS for p in (*params_of(name), *LOOP_PARAMS)
             if p.name in WATCHDOGS}
    assert set(found) == WATCHDOGS
    assert all(p.fixed == SAFETY for p in found.values()), [
        n for n, p in found.items() if p.fixed != SAFETY]


def test_the_ik_gains_and_the_hold_gains_are_live(ros_domain_id) -> None:
    """Every IK node's gains reach its core; λ the next solve, β the next model; the
    simulator's hold uses the new gains on its next tick."""
    import numpy as np
    import rclpy
    from rclpy.parameter import Parameter

    from fwgp_ros.nodes.analytic_node import AnalyticIkNode
    from fwgp_ros.nodes.ik_node import IkOptimizerNode
    from fwgp_ros.nodes.lwpr_node import LwprIkNode
    from sim_bridge.sim_node import WamSimNode

    rclpy.init(domain_id=ros_domain_id)
    nodes = []
    try:
        nodes = [AnalyticIkNode(), LwprIkNode(), IkOptimizerNode(), WamSimNode()]
        analytic, lwpr, fwgp, sim = nodes
        for node, name, core in ((analytic, "gain", analytic.ik),
                                 (analytic, "nullspace_gain", analytic.ik),
                                 (lwpr, "gain", lwpr.ik), (lwpr, "posture_gain", lwpr.ik)):
            assert node.set_parameters([Parameter(name, value=3.5)])[0].successful, name
            assert getattr(core, name) == 3.5 and node.p[name] == 3.5
            refused = node.set_parameters([Parameter(name, value=-1.0)])[0]
            assert not refused.successful and getattr(core, name) == 3.5
        assert fwgp.set_parameters([Parameter("regularization", value=1e-3),
                                    Parameter("variance_penalty", value=0.0)])[0].successful
        assert fwgp.solver.ik.solver.lam == 1e-3 and fwgp.beta == 0.0
        for node in nodes:  # switched live, it would stop the clock every watchdog reads
            clock = node.set_parameters([Parameter("use_sim_time", value=True)])[0]
            assert not clock.successful and "read-only" in clock.reason, node.get_name()
        stiff = [1.0] * 7
        assert sim.set_parameters([Parameter("hold_stiffness", value=stiff)])[0].successful
        np.testing.assert_array_equal(sim.hold_stiffness, stiff)
        assert not sim.set_parameters([Parameter("hold_damping", value=[1.0] * 6)])[0].successful
        assert not sim.set_parameters([Parameter("hold_stiffness", value=[1e6] * 7)])[0].successful
        assert sim.hold_damping.shape == (7,)
        np.testing.assert_array_equal(sim.hold_stiffness, stiff)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown()


def test_noise_and_the_model_file_are_live(ros_domain_id, tmp_path) -> None:
    """What a user tunes while the arm runs: the simulator's measurement noise (read every
    tick) and the learner's model file (the next save goes there)."""
    import rclpy
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    from fwgp_ros.nodes.learner_node import ForwardModelLearnerNode
    from sim_bridge.sim_node import WamSimNode

    rclpy.init(domain_id=ros_domain_id)
    try:
        sim, learner = WamSimNode(), ForwardModelLearnerNode()
        try:
            assert sim.set_parameters([Parameter("measurement_noise_std", value=0.002)])[0] \
                .successful
            assert sim.p["measurement_noise_std"] == 0.002
            bad = sim.set_parameters([Parameter("measurement_noise_std", value=-1.0)])[0]
            assert not bad.successful and sim.p["measurement_noise_std"] == 0.002
            target = tmp_path / "live.npz"
            assert learner.set_parameters([Parameter("model_file", value=str(target))])[0] \
                .successful
            reply = learner.on_save(Trigger.Request(), Trigger.Response())
            assert reply.success and target.is_file(), reply.message
            # Anyone on the domain can set it: only a .npz, and no file but a model replaced.
            script = tmp_path / "run.sh"
            refused = learner.set_parameters([Parameter("model_file", value=str(script))])[0]
            assert not refused.successful and ".npz" in refused.reason
            foreign = tmp_path / "data.npz"
            foreign.write_bytes(b"not a model")
            assert learner.set_parameters([Parameter("model_file", value=str(foreign))])[0] \
                .successful
            reply = learner.on_save(Trigger.Request(), Trigger.Response())
            assert not reply.success and "not replaced" in reply.message, reply.message
            assert foreign.read_bytes() == b"not a model"
        finally:
            sim.destroy_node()
            learner.destroy_node()
    finally:
        rclpy.shutdown()


READ_WITHOUT_ROS = """
import sys

import fwgp_ros.docs_params
from fwgp_ros import schemas
from fwgp_ros.executables import EXECUTABLES

nodes = [name for name in EXECUTABLES if name in schemas.SCHEMAS]
assert sorted(nodes) == sorted(schemas.SCHEMAS), nodes
for name in nodes:
    assert schemas.params_of(name), name
    schemas.list_params_of(name)
fwgp_ros.docs_params.schemas()
assert "rclpy" not in sys.modules, "reading the schemas imported rclpy"

import fwgp_ros.ros.message_types  # the runner's bag decoder: rclpy's deserializer
decoder = {m for m in sys.modules if m.split(".")[0] == "rclpy"}
import fwgp_ros.experiments.learn_offline
from fwgp_ros.experiments import experiment

for name in nodes:
    experiment._node_params({}, name)
ros = {m for m in sys.modules if m.split(".")[0] == "rclpy"} - decoder
adapters = sorted(m for m in sys.modules if m.startswith(
    ("fwgp_ros.nodes", "sim_bridge.sim_node", "fwgp_ros.ros.params", "fwgp_ros.ros.periodic",
     "fwgp_ros.ros.runner")))
assert not ros and not adapters, (sorted(ros), adapters)
"""


def test_the_schemas_are_read_without_ros() -> None:
    """The docs generator and the schemas import no rclpy at all; the headless runner and
    fwgp_learn_offline read every node's schema without a node module, a ROS adapter or any
    rclpy beyond the bag decoder they import anyway."""
    done = subprocess.run([sys.executable, "-c", READ_WITHOUT_ROS], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_a_flood_of_service_calls_costs_one_log_line_a_second(ros_domain_id, tmp_path,
                                                              monkeypatch) -> None:
    """Anyone on the domain may call ~/load_model, ~/save_model and ~/reset at any rate: each
    reply says what happened, the log says it at most once a second (issue 14: every failed
    load was a line)."""
    import rclpy
    from std_srvs.srv import Trigger

    from fwgp_ros.nodes.learner_node import ForwardModelLearnerNode

    rclpy.init(domain_id=ros_domain_id)
    try:
        learner = ForwardModelLearnerNode()
        try:
            lines: list[str] = []

            class Logger:
                def error(self, message: str) -> None:
                    lines.append(message)

                info = warning = error

            monkeypatch.setattr(learner, "get_logger", Logger)
            learner.model_file = tmp_path / "missing.npz"
            started = time.monotonic()
            replies = [learner.on_load(Trigger.Request(), Trigger.Response()) for _ in range(200)]
            replies += [learner.on_reset(Trigger.Request(), Trigger.Response())
                        for _ in range(200)]
            seconds = time.monotonic() - started  # a loaded machine may take more than one
            assert not any(r.success for r in replies[:200])
            assert all(r.success for r in replies[200:])
            assert 2 <= len(lines) <= 2 * (1 + int(seconds)), (seconds, lines)
        finally:
            learner.destroy_node()
    finally:
        rclpy.shutdown()
