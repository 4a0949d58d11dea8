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


def nodes(context: LaunchContext) -> list[Node]:
    config = Path(get_package_share_directory("fwgp_ros")) / "config"
    name = LaunchConfiguration("pipeline").perform(context)
    entry = yaml.safe_load((config / "pipelines.yaml").read_text())[name]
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
        launched.append(Node(package="fwgp_ros", executable=executable, namespace=namespace,
                             parameters=[*params, extra, pipeline_params], output="screen",
                             prefix=f"nice -n {nice}" if nice else None))
    return launched


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("pipeline", default_value="figure_eight"),
        DeclareLaunchArgument("namespace", default_value=""),
        DeclareLaunchArgument("lockstep", default_value="false"),
        OpaqueFunction(function=nodes),
    ])
