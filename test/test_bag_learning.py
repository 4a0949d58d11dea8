"""From bags to models and reports: offline learning equals online learning from the same
pairs, the model file starts the learner, and the report is made from a real pipeline bag."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from cli_runs import run_python
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_bag_record import start_recorder, stop

from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST, forward_kinematics
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.ros import qos
from fwgp_ros.ros.messages import from_stamp, joint_state, point_stamped, reporting_node

RUN_SIM_S = 11.0  # s of the desired stream recorded (the report needs > 8 s)
PIPELINE_WALL_S = 120.0  # s: bound on the whole run
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
CONFIG = Path(__file__).resolve().parent.parent / "config" / "figure_eight.yaml"
NODES = {"wam_sim", "ik_optimizer", "torque_controller", "forward_model_learner",
         "trajectory_commander", "mcap_recorder"}


def test_offline_learning_from_a_bag_equals_online_learning(probe, spawn, tmp_path) -> None:
    folder = tmp_path / "bag"
    proc = start_recorder(spawn, folder, "-p", "topics:=[joint_states, task_space/measured]")
    js = probe.node.create_publisher(JointState, "joint_states", qos.STREAM_PUB)
    pt = probe.node.create_publisher(PointStamped, "task_space/measured", qos.STREAM_PUB)
    assert probe.spin_until(
        lambda: js.get_subscription_count() > 0 and pt.get_subscription_count() > 0, 20)
    # The online learner's view: every pair, in stamp order, into the figure eight's GP
    # (config/figure_eight.yaml: noise 1e-4, novelty 1e-2, 40 bases, removal floor 0.1; SE C = 1,
    # w = 0.7).
    online = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7), noise_var=1e-4, eps_tol=1e-2,
                            max_size=40, removal_floor=0.1)
    rng = np.random.default_rng(3)
    theta = THETA_REST.copy()
    for k in range(800):
        theta = theta + rng.normal(0.0, 0.03, 7)
        x = forward_kinematics(theta)
        sec, nanosec = divmod(1_000_000 + 2_000_000 * k, 1_000_000_000)
        stamp = Time(sec=1000 + sec, nanosec=nanosec)
        state = joint_state(stamp, JOINT_NAMES, theta, np.zeros(7), np.zeros(7))
        point = point_stamped(stamp, "wam_base", x)
        first, second = (js, pt) if k % 2 else (pt, js)  # either may arrive first
        first.publish(state if first is js else point)
        if k % 97 == 5:
            continue  # half a pair only: never learnt from, online or offline
        second.publish(point if second is pt else state)
        online.update(theta, x)
        time.sleep(0.002)
    time.sleep(1.0)
    assert stop(proc) == 0, proc.log.read_text()

    model = tmp_path / "offline.npz"
    (done,) = run_python([("-m", "fwgp_ros.experiments.learn_offline", str(folder), "-o",
                           str(model), "--params-file", str(CONFIG))])
    assert done.returncode == 0, done.stderr
    assert "unmatched" in done.stdout
    with np.load(model) as saved:
        reference = online.state()
        for key in ("basis", "M", "S", "Q"):
            assert saved[key].shape == reference[key].shape
            np.testing.assert_allclose(saved[key], reference[key], rtol=0, atol=1e-9)
        meta = json.loads(bytes(saved["metadata"]).decode())
    assert meta["n_seen"] == online.n_seen and meta["size"] == online.size == 40

    learner = spawn("-m", "fwgp_ros.nodes.learner_node", "--ros-args",
                    "-p", f"initial_model:={model}")
    assert probe.spin_until(lambda: "starting from" in learner.log.read_text(), 20), \
        learner.log.read_text()
    assert "(40 bases)" in learner.log.read_text()


def test_report_of_a_real_pipeline_bag(probe, ros_env, tmp_path) -> None:
    bag = tmp_path / "eight"
    specs = load_pipeline("figure_eight", overrides={"mcap_recorder": [f"output:={bag}"]})
    stamps: list[float] = []
    probe.node.create_subscription(JointState, "joint_states",
                                   lambda m: stamps.append(from_stamp(m.header.stamp)), BEST_EFFORT)
    models: list[float] = []  # the learner, niced, may come up seconds after the simulator
    probe.node.create_subscription(Float64MultiArray, "fwgp/model",
                                   lambda m: stamps and models.append(stamps[-1]),
                                   BEST_EFFORT)  # a model's time: the newest state's stamp
    reports: dict[str, int] = {}  # diagnostics per node: a niced node may report late
    # The report's time runs from the bag's first desired point: the run is judged by the
    # desired stream from when the recorder is seen subscribed to it, since on a loaded machine
    # the commander (or the recorder's discovery) comes up seconds after the simulator.
    recorded: list[float] = []

    def on_desired(msg: PointStamped) -> None:
        if recorded or any(i.node_name == "mcap_recorder" for i in
                           probe.node.get_subscriptions_info_by_topic("task_space/desired")):
            recorded.append(from_stamp(msg.header.stamp))

    probe.node.create_subscription(PointStamped, "task_space/desired", on_desired, BEST_EFFORT)

    def count(msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = reporting_node(status)
            reports[name] = reports.get(name, 0) + 1

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", count, 100)
    with open(tmp_path / "pipeline.log", "w") as log, Pipeline(specs, env=ros_env, out=log) as p:
        # Judged by stamps, not by wall time: a loaded machine with cold compile caches takes
        # many seconds to bring the pipeline up.
        def ran() -> float:
            return recorded[-1] - recorded[0] if recorded else 0.0

        def learned() -> bool:  # 5 s of sim with the learner's models, 11 s recorded, and
            # three reports of every node (the recorder, starved on a loaded machine, may match
            # a publisher later than the probe: the later ones are in the bag)
            return (bool(models) and stamps[-1] - models[0] >= 5.0 and ran() >= RUN_SIM_S
                    and all(reports.get(n, 0) >= 3 for n in NODES))

        probe.spin_until(lambda: p.dead() is not None or learned(), PIPELINE_WALL_S)
        assert p.dead() is None, (tmp_path / "pipeline.log").read_text()[-3000:]
        assert learned(), (f"in {PIPELINE_WALL_S:g} s: {ran():.1f} s recorded, "
                           f"{len(models)} models, reports {reports}")
    out = tmp_path / "report"
    (done,) = run_python([("-m", "fwgp_ros.experiments.report", str(bag), str(bag), "-o",
                           str(out), "--labels", "GP,GP again", "--window", "2")])
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "report.json").read_text())
    gp = report["runs"]["GP"]
    assert gp["duration_s"] > 8.0 and gp["controlled_s"][1] - gp["controlled_s"][0] > 5.0
    assert [s["name"] for s in gp["segments"]][-1] == "figure_eight (10 s)"
    assert np.isfinite(gp["rmse_mm"]) and np.isfinite(gp["final_rmse_mm"])
    assert gp["basis_size"]["final"] >= 1
    assert gp["ik_solve_time"]["windows"] >= 3
    assert NODES <= set(gp["nodes"]), f"the bag's diagnostics name {sorted(gp['nodes'])}"
    assert gp["trajectory"]["shape"] == "figure_eight"
    assert report["runs"]["GP again"]["rmse_mm"] == gp["rmse_mm"]
    assert "| GP |" in (out / "report.md").read_text()
    for name in report["plots"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert set(report["plots"]) == {"path_GP.png", "path_GP_again.png", "rmse_over_time.png",
                                    "basis_size.png", "ik_solve_time.png", "rmse_bars.png"}
