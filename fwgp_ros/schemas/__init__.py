"""Every node's parameter schema by node name, ROS-free so that the headless runner and the docs
read them without rclpy."""

from __future__ import annotations

import importlib

from fwgp_ros.parameters import Param

SCHEMAS: dict[str, str] = {
    "wam_sim": "fwgp_ros.schemas.wam_sim",
    "forward_model_learner": "fwgp_ros.schemas.forward_model_learner",
    "ik_optimizer": "fwgp_ros.schemas.ik_optimizer",
    "analytic_ik": "fwgp_ros.schemas.analytic_ik",
    "lwpr_ik": "fwgp_ros.schemas.lwpr_ik",
    "torque_controller": "fwgp_ros.schemas.torque_controller",
    "trajectory_commander": "fwgp_ros.schemas.trajectory_commander",
    "wam_markers": "fwgp_ros.schemas.wam_markers",
    "mcap_recorder": "fwgp_ros.schemas.mcap_recorder",
    "bag_replay": "fwgp_ros.schemas.bag_replay",
}


def params_of(node_name: str) -> tuple[Param, ...]:
    return importlib.import_module(SCHEMAS[node_name]).PARAMS


def list_params_of(node_name: str) -> dict[str, str]:
    return getattr(importlib.import_module(SCHEMAS[node_name]), "LIST_PARAMS", {})
