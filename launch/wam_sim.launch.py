"""Start ``wam_sim`` on a full ROS 2 install: ``ros2 launch fwgp_ros wam_sim.launch.py``.

Arguments: ``config`` (a parameter file, default the figure-eight config), ``namespace``.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    share = Path(get_package_share_directory("fwgp_ros"))
    return LaunchDescription([
        DeclareLaunchArgument(
            "config", default_value=str(share / "config" / "figure_eight.yaml"),
            description="parameter file for wam_sim (its parameters: docs/nodes/wam_sim.md)"),
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="namespace of the node and its topics (leave it out for the root "
                        "namespace: an empty 'namespace:=' is refused by ros2 launch)"),
        Node(
            package="fwgp_ros",
            executable="wam_sim",
            name="wam_sim",
            exec_name="wam_sim",
            namespace=LaunchConfiguration("namespace"),
            parameters=[LaunchConfiguration("config")],
            output="screen",
        ),
    ])
