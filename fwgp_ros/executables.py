"""The package's executables: name → module with a ``main()``. setup.py installs each as a
console script in lib/fwgp_ros (for ``ros2 run``); the bring-up starts them by module."""

EXECUTABLES: dict[str, str] = {
    "wam_sim": "sim_bridge.sim_node",
    "forward_model_learner": "fwgp_ros.nodes.learner_node",
    "ik_optimizer": "fwgp_ros.nodes.ik_node",
    "analytic_ik": "fwgp_ros.nodes.analytic_node",
    "lwpr_ik": "fwgp_ros.nodes.lwpr_node",
    "torque_controller": "fwgp_ros.nodes.controller_node",
    "trajectory_commander": "fwgp_ros.nodes.commander_node",
    "fwgp_loop": "fwgp_ros.ros.composed",
    "wam_markers": "fwgp_ros.nodes.markers_node",
    "fwgp_bringup": "fwgp_ros.bringup",
    "fwgp_demo": "fwgp_ros.demo",
    "mcap_recorder": "fwgp_ros.nodes.recorder_node",
    "bag_replay": "fwgp_ros.nodes.replay_node",
    "bag_recover": "fwgp_ros.bag.recovery",
    "fwgp_learn_offline": "fwgp_ros.experiments.learn_offline",
    "fwgp_report": "fwgp_ros.experiments.report",
    "fwgp_experiment": "fwgp_ros.experiments.experiment",
}

# The nodes ``fwgp_loop`` can run in its one process: executable → its node class (in its module).
COMPOSABLE: dict[str, str] = {
    "wam_sim": "WamSimNode",
    "trajectory_commander": "TrajectoryCommanderNode",
    "ik_optimizer": "IkOptimizerNode",
    "analytic_ik": "AnalyticIkNode",
    "lwpr_ik": "LwprIkNode",
    "torque_controller": "TorqueControllerNode",
}


def console_scripts() -> list[str]:
    return [f"{name} = {module}:main" for name, module in EXECUTABLES.items()]
