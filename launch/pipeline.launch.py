"""The whole pipeline on a full ROS 2 install: ``ros2 launch fwgp_ros pipeline.launch.py``.

Same nodes and parameters as ``fwgp_bringup <pipeline>``, read from config/pipelines.yaml: the
pipeline's parameter file, then its per-node ``parameters`` (e.g. ball_slow's ball model).
Arguments: ``pipeline`` (default figure_eight), ``namespace`` (default: none; leave it out rather
than give it empty, which ros2 launch refuses), ``lockstep`` (true/false).
"""

from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def _config() -> Path:
    return Path(get_package_share_directory("fwgp_ros")) / "config"


def _pipelines() -> dict:
    return yaml.safe_load((_config() / "pipelines.yaml").read_text())


def nodes(context: LaunchContext) -> list[Node]:
    config = _config()
    name = LaunchConfiguration("pipeline").perform(context)
    entry = _pipelines()[name]
    lockstep = LaunchConfiguration("lockstep").perform(context).lower() == "true"
    namespace = LaunchConfiguration("namespace").perform(context)
    params: list = [str(config / entry["params"])] if "params" in entry else []
    launched = []
    for executable in entry["nodes"]:
        extra = {}
        if lockstep:
            extra = {"mode": "lockstep"} if executable == "wam_sim" else {"use_sim_time": True}
        # A string stays a string: launch_ros would read "{shape: circle}" as a YAML mapping.
        pipeline_params = {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v
                           for k, v in entry.get("parameters", {}).get(executable, {}).items()}
        nice = entry.get("nice", {}).get(executable, 0)
        # Each node is named after its executable (as its code names it). ``exec_name`` labels
        # its output: without it launch names a process after its command's first word, which
        # for a niced node is ``nice`` ("[nice-2]").
        launched.append(Node(package="fwgp_ros", executable=executable, name=executable,
                             exec_name=executable, namespace=namespace,
                             parameters=[*params, extra, pipeline_params], output="screen",
                             prefix=f"nice -n {nice}" if nice else None))
    return launched


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument(
            "pipeline", default_value="figure_eight", choices=list(_pipelines()),
            description="which pipeline of config/pipelines.yaml to start (its nodes, "
                        "parameter file, per-node parameters and nice levels)"),
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="namespace of every node and its topics (leave it out for the root "
                        "namespace: an empty 'namespace:=' is refused by ros2 launch)"),
        DeclareLaunchArgument(
            "lockstep", default_value="false", choices=["true", "false"],
            description="true: wam_sim steps only when its torque has arrived and every other "
                        "node runs on /clock (sim time); false: realtime at 500 Hz"),
        OpaqueFunction(function=nodes),
    ])
