"""``fwgp_bringup``: named pipelines as processes, stopped together, never orphaned."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from fwgp_ros.bringup import BringupError, load_pipeline
from fwgp_ros.ros.composed import node_parameters
from fwgp_ros.share import config_dir

CONFIG_DIR = config_dir()


def children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry.name))
    return kids


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_for(condition, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        time.sleep(0.05)
    return bool(condition())


@pytest.fixture
def pipelines(tmp_path: Path) -> Path:
    path = tmp_path / "pipelines.yaml"
    path.write_text(
        f"pair:\n  params: {CONFIG_DIR / 'figure_eight.yaml'}\n"
        "  nodes: [wam_sim, trajectory_commander]\n  nice: {trajectory_commander: 7}\n"
        "typo:\n  nodes: [wam_sim, ik_optimiser]\n"
        "stranger:\n  nodes: [wam_sim]\n  nice: {ik_optimizer: 5}\n"
        "greedy:\n  nodes: [wam_sim]\n  nice: {wam_sim: -5}\n"
    )
    return path


def test_bad_pipelines_are_refused_before_anything_starts(pipelines: Path) -> None:
    with pytest.raises(BringupError, match="unknown pipeline 'nope'"):
        load_pipeline("nope", pipelines)
    with pytest.raises(BringupError, match="unknown executables \\['ik_optimiser'\\]"):
        load_pipeline("typo", pipelines)
    with pytest.raises(BringupError, match="does not exist"):
        load_pipeline("pair", pipelines, params_file=Path("/nonexistent.yaml"))
    for name in ("stranger", "greedy"):  # a node not in the pipeline; a raised priority
        with pytest.raises(BringupError, match=f"pipeline '{name}': 'nice' must map its nodes"):
            load_pipeline(name, pipelines)


def niceness(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[16])


def test_lockstep_sets_the_sim_mode_and_sim_time() -> None:
    specs = {s.executable: s for s in load_pipeline("figure_eight", lockstep=True)}
    assert "mode:=lockstep" in specs["wam_sim"].arguments
    assert "use_sim_time:=true" in specs["ik_optimizer"].arguments


def test_a_namespace_is_given_to_the_nodes_absolute() -> None:
    """rcl refuses ``-r __ns:=robot1``; the launch file's and README's ``robot1`` must work."""
    for given in ("robot1", "/robot1", "/robot1/"):
        args = load_pipeline("figure_eight", namespace=given)[0].arguments
        assert args[args.index("-r") + 1] == "__ns:=/robot1", given
    assert "-r" not in load_pipeline("figure_eight", namespace="/")[0].arguments


def test_composed_puts_the_loop_nodes_in_one_process_with_each_nodes_own_parameters() -> None:
    specs = load_pipeline("ball_slow", lockstep=True, composed=True, namespace="/r2",
                          overrides={"torque_controller": ["kp:=[1.0]"]})
    assert [s.executable for s in specs] == ["fwgp_loop", "forward_model_learner",
                                             "mcap_recorder"]
    loop = specs[0].arguments
    ros = loop.index("--ros-args")
    assert loop[:2] == ["--nodes", "wam_sim,ik_optimizer,torque_controller,trajectory_commander"]
    params = [loop[i + 1] for i in range(2, ros, 2)]
    assert loop[2:ros:2] == ["--param"] * len(params)
    assert params == ["wam_sim:mode=lockstep", 'wam_sim:model="ball"',
                      'wam_sim:tracked_point="ball"', "ik_optimizer:use_sim_time=true",
                      "torque_controller:use_sim_time=true", "torque_controller:kp=[1.0]",
                      "trajectory_commander:use_sim_time=true",
                      'trajectory_commander:initial_command="{shape: circle, period: 24.0}"']
    assert loop[ros:ros + 3] == ["--ros-args", "-r", "__ns:=/r2"]  # rcl's -p: every node's
    assert "-p" not in loop and "-p" in specs[1].arguments
    assert specs[0].nice == 0 and specs[1].nice == 10


def test_the_composed_loop_reads_one_parameter_per_node() -> None:
    assert node_parameters(["a:x=1", "a:y=[1.0, 2]", 'b:x="s"', "b:z={shape: star}"]) == {
        "a": {"x": 1, "y": [1.0, 2]}, "b": {"x": "s", "z": {"shape": "star"}}}
    with pytest.raises(ValueError, match="expected NODE:NAME=VALUE"):
        node_parameters(["x:=1"])


def test_a_dying_node_stops_the_pipeline_and_says_which(spawn, pipelines: Path) -> None:
    proc = spawn("-m", "fwgp_ros.bringup", "pair", "--pipelines", str(pipelines))
    assert wait_for(lambda: len(children(proc.pid)) == 2, 20)
    assert wait_for(lambda: "[wam_sim             ]" in proc.log.read_text(), 20)
    kids = children(proc.pid)
    nice = {"sim_bridge" in Path(f"/proc/{k}/cmdline").read_text(): niceness(k) for k in kids}
    assert nice == {True: niceness(proc.pid), False: niceness(proc.pid) + 7}
    sim = next(k for k in kids if "sim_bridge" in Path(f"/proc/{k}/cmdline").read_text())
    os.kill(sim, signal.SIGKILL)
    assert proc.wait(timeout=10) == 1
    log = proc.log.read_text()
    assert "wam_sim killed by SIGKILL: stopping the pipeline" in log
    assert "Traceback" not in log
    assert wait_for(lambda: not any(alive(k) for k in kids), 5)


def test_ctrl_c_stops_every_node_cleanly(spawn, pipelines: Path) -> None:
    proc = spawn("-m", "fwgp_ros.bringup", "pair", "--pipelines", str(pipelines))
    assert wait_for(lambda: len(children(proc.pid)) == 2, 20)
    kids = children(proc.pid)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=10) == 0
    assert "all nodes stopped" in proc.log.read_text()
    assert not any(alive(k) for k in kids)


def test_a_killed_bringup_leaves_no_orphan(spawn, pipelines: Path) -> None:
    proc = spawn("-m", "fwgp_ros.bringup", "pair", "--pipelines", str(pipelines))
    assert wait_for(lambda: len(children(proc.pid)) == 2, 20)
    kids = children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=5)
    assert wait_for(lambda: not any(alive(k) for k in kids), 5), "orphaned nodes"


def test_a_pipeline_sets_node_parameters_with_their_types_kept(tmp_path: Path) -> None:
    pipelines = tmp_path / "pipelines.yaml"
    pipelines.write_text(
        "p:\n  nodes: [wam_sim, trajectory_commander]\n  parameters:\n"
        "    wam_sim: {model: ball, string_damping: 0.002}\n"
        "    trajectory_commander: {initial_command: '{shape: circle, period: 24.0}'}\n"
        "bad:\n  nodes: [wam_sim]\n  parameters: {wam_sim: {model: {a: 1}}}\n")
    specs = {s.executable: s.argv() for s in load_pipeline("p", pipelines)}
    assert "model:=\"ball\"" in specs["wam_sim"] and "string_damping:=0.002" in specs["wam_sim"]
    assert 'initial_command:="{shape: circle, period: 24.0}"' in specs["trajectory_commander"]
    with pytest.raises(BringupError, match="parameter values"):
        load_pipeline("bad", pipelines)
