"""The whole pipeline on a full ROS 2 install: ``ros2 launch fwgp_ros pipeline.launch.py``.

The processes and arguments of ``fwgp_bringup <pipeline>``, built by the same code
(:func:`fwgp_ros.bringup.load_pipeline` over config/pipelines.yaml: the pipeline's parameter
file, its per-node ``parameters``, its nice levels). Arguments: ``pipeline`` (default
figure_eight), ``namespace`` (default: none; leave it out rather than give it empty, which ros2
launch refuses), ``lockstep`` and ``composed`` (true/false).
"""

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from fwgp_ros.bringup import COMPOSED_LOOP, NodeSpec, load_pipeline, pipeline_names


def _flag(context: LaunchContext, name: str) -> bool:
    return LaunchConfiguration(name).perform(context).lower() == "true"


def _node(spec: NodeSpec) -> Node:
    # ``exec_name`` labels the output: without it launch names a process after its command's
    # first word, which for a niced node is ``nice`` ("[nice-2]").
    prefix = f"nice -n {spec.nice}" if spec.nice else None
    if spec.executable == COMPOSED_LOOP:
        # No ``name``: launch would remap ``__node`` for the process, renaming all its nodes.
        return Node(package="fwgp_ros", executable=spec.executable, exec_name=spec.executable,
                    arguments=spec.arguments, output="screen", prefix=prefix)
    return Node(package="fwgp_ros", executable=spec.executable, name=spec.executable,
                exec_name=spec.executable, arguments=spec.arguments, output="screen",
                prefix=prefix)


def nodes(context: LaunchContext) -> list[Node]:
    specs = load_pipeline(LaunchConfiguration("pipeline").perform(context),
                           namespace=LaunchConfiguration("namespace").perform(context),
                           lockstep=_flag(context, "lockstep"),
                           composed=_flag(context, "composed"))
    return [_node(spec) for spec in specs]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument(
            "pipeline", default_value="figure_eight", choices=pipeline_names(),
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
        DeclareLaunchArgument(
            "composed", default_value="false", choices=["true", "false"],
            description="true: simulator, commander, IK and controller in one fwgp_loop "
                        "process, ticked in data-flow order (docs/benchmarks.md); false: "
                        "one process per node"),
        OpaqueFunction(function=nodes),
    ])
