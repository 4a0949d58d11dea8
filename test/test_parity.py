"""One loop, two schedulers: the node pipeline in lockstep and the headless runner step the same
cores (simulator, commander, learner, IK, controller with its guard) on the same stamps, so the
same run gives the same joints and targets at every stamp, bit for bit."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.ros.messages import from_stamp
from fwgp_ros.share import config_dir, experiments_dir

ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RUN_S = 4.0  # s of sim


METHODS = {  # the headless method and the nodes that run it
    "fwgp": ["wam_sim", "forward_model_learner", "ik_optimizer", "torque_controller",
             "trajectory_commander"],
    "analytic": ["wam_sim", "analytic_ik", "torque_controller", "trajectory_commander"],
}
# A wait that expires on a loaded machine would change the run: none may here.
PATIENT = {n: ["lockstep_timeout:=5.0"] for n in ("wam_sim", "ik_optimizer", "analytic_ik",
                                                   "torque_controller")}
# The target correction learning from the first seconds (a gate the early errors pass).
CORRECTED = {"target_correction_gain": 0.2, "target_correction_gate": 1.0}
LOOP = ("wam_sim", "ik_optimizer", "torque_controller", "trajectory_commander")


# Five runs cover each path once (CI's budget): the separate processes, pipelined with the
# correction on, and composed, with the analytic IK's velocities and the commander outside;
# and the ball, whose learner learns the mean of each swing period (its snapshots must keep
# their schedule while the mean fills, or the lockstep IK waits).
@pytest.mark.parametrize("method, pipelined, composed, ik, experiment", [
    ("fwgp", False, (), {}, "figure_eight"), ("fwgp", True, (), CORRECTED, "figure_eight"),
    ("fwgp", False, LOOP, {}, "figure_eight"),
    ("analytic", False, ("wam_sim", "analytic_ik", "torque_controller"), {}, "figure_eight"),
    ("fwgp", False, (), {}, "ball_slow")],
    ids=["fwgp", "fwgp_pipelined_corrected", "fwgp_composed",
         "analytic_composed_commander_outside", "fwgp_ball"])
def test_the_lockstep_pipeline_and_the_headless_runner_give_the_same_run_bit_for_bit(
    probe, ros_env, tmp_path: Path, method: str, pipelined: bool, composed: tuple[str, ...],
    ik: dict[str, float], experiment: str,
) -> None:
    """FWGP from an untrained model (its first models, the excitation, the target's jumps), and
    the analytic IK, whose targets carry their velocity; FWGP with the controller pipelined too
    (each torque from the target solved a state before) and the target correction on (the IK
    then also waits for each state's measured point). Then with the nodes ``composed`` in one
    ``fwgp_loop`` process, so that the composed run is the separate processes' run too: FWGP
    with the simulator, commander, IK and controller in it, and the analytic IK with the
    commander outside (its desired points come over DDS, and the IK waits for them)."""
    params = str(config_dir() / "figure_eight.yaml")
    inside = [n for n in METHODS[method] if n in composed]
    pipelines = tmp_path / "pipelines.yaml"
    # the bring-up's own node parameters for the experiment (the ball's model, tracked point,
    # circle and learner settings)
    shipped = yaml.safe_load((config_dir() / "pipelines.yaml").read_text())
    given = shipped[experiment].get("parameters", {})
    pipelines.write_text(yaml.safe_dump({
        "loop": {"params": params, "nodes": inside or METHODS[method], "parameters": given},
        "outside": {"params": params, "nodes": [n for n in METHODS[method] if n not in inside],
                    "parameters": given},
    }))
    overrides = {**PATIENT, "torque_controller": [*PATIENT["torque_controller"],
                                                  f"lockstep_pipelined:={str(pipelined).lower()}"],
                 "ik_optimizer": [*PATIENT["ik_optimizer"], *(f"{k}:={v}" for k, v in ik.items())]}
    specs = load_pipeline("loop", config=pipelines, lockstep=True, overrides=overrides,
                          composed=bool(composed))
    if composed:
        specs += load_pipeline("outside", config=pipelines, lockstep=True, overrides=overrides)
    states: dict[float, list[float]] = {}
    targets: dict[float, list[float]] = {}

    def on_state(msg: JointState) -> None:
        assert list(msg.name) == list(JOINT_NAMES)
        states[from_stamp(msg.header.stamp)] = [*msg.position, *msg.effort]

    probe.node.create_subscription(JointState, "joint_states", on_state, ALL)
    probe.node.create_subscription(
        JointState, "joint_command",
        lambda m: targets.__setitem__(from_stamp(m.header.stamp), list(m.position)), ALL)
    points: dict[str, dict[float, tuple[float, float, float]]] = {}  # the ball's topics
    for topic in ("task_space/measured", "task_space/ball", "task_space/end_effector"):
        probe.node.create_subscription(
            PointStamped, topic, lambda m, t=topic: points.setdefault(t, {}).__setitem__(
                from_stamp(m.header.stamp), (m.point.x, m.point.y, m.point.z)), ALL)
    # Sim time stands at 0 until the IK has a desired point (from the commander) and a model
    # (from the learner), and the simulator republishes its first state meanwhile: once the
    # probe has it, it sees every state after. A composed loop may hold the commander.
    gate = "forward_model_learner" if "trajectory_commander" in composed else "trajectory_commander"
    loop = [s for s in specs if s.executable != gate]
    commander = [s for s in specs if s.executable == gate]
    with open("/dev/null", "w") as sink, Pipeline(loop, env=ros_env, out=sink) as running:
        assert probe.spin_until(lambda: 0.0 in states or bool(running.exited()), 120), (
            f"no first state: {sorted(states)[:3]}, exited {running.exited()}")
        with Pipeline(commander, env=ros_env, out=sink) as commanding:
            # ... and the target solved from the last state compared (stamped RUN_S), which a
            # pipelined controller does not wait for before the simulator steps on
            reached = probe.spin_until(lambda: (
                max(states) >= RUN_S and max(targets, default=0.0) >= RUN_S - 1e-9) or bool(
                running.exited() or commanding.exited()), 300)
            assert not (running.exited() or commanding.exited())
            assert reached, f"lockstep reached {max(states):.3f} s of {RUN_S} s"

    exp = load_experiment(experiments_dir() / f"{experiment}.yaml")
    world = exp.worlds[0]  # the pipeline's parameter file is the ideal world
    e = replace(exp.in_world(world), duration=RUN_S, commands=exp.commands[:1])
    e = replace(e, params={**e.params, "torque_controller": {
        **e.params["torque_controller"], "lockstep_pipelined": pipelined},
        "ik_optimizer": {**e.params["ik_optimizer"], **ik}})
    trace = build_loop(e, build_method(e, method), world).run(e.duration, e.commands)
    if method == "fwgp":
        grown = 5 if experiment == "figure_eight" else 1  # the slow circle moves little in 4 s
        assert trace.figures[-1][1]["basis_size"] > grown and trace.figures[-1][1]["excited_steps"]
    if ik:
        assert trace.figures[-1][1]["correction_visits"] > 50, trace.figures[-1][1]
    for k, t in enumerate(trace.t):  # the stamps are the same floats: the nodes' reading
        assert t in states, f"no state stamped {t} in the pipeline"
        np.testing.assert_array_equal(states[t][:7], trace.q[k], err_msg=f"joints at {t} s")
        np.testing.assert_array_equal(states[t][7:], trace.effort[k], err_msg=f"torque at {t} s")
    by_state = {round(s - trace.lookahead, 9): v for s, v in targets.items()}
    solved = np.array([by_state[round(t, 9)] for t in trace.t])
    np.testing.assert_array_equal(solved, trace.target)
    if experiment == "ball_slow":  # the learner and the IK get the ball, hanging on its string
        measured, ball, flange = (points[t] for t in (
            "task_space/measured", "task_space/ball", "task_space/end_effector"))
        stamps = sorted(set(measured) & set(ball) & set(flange))
        assert len(stamps) > 1000
        assert all(measured[s] == ball[s] for s in stamps), "task_space/measured is not the ball"
        drop = np.median([flange[s][2] - ball[s][2] for s in stamps])
        assert 0.15 < drop <= 0.2 + 1e-6, drop
