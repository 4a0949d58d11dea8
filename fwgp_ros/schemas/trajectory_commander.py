"""The parameters of ``trajectory_commander``, ROS-free so that the headless runner and the docs
read them without rclpy."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fwgp_ros.kinematics.wam_dh import POINT_REACH
from fwgp_ros.parameters import (
    COMMAND_DEFAULTS,
    ONCE,
    SAFETY,
    TIMING,
    WIRING,
    Param,
    all_finite,
    all_positive,
    between,
    length,
    non_negative,
    one_of,
    positive,
)
from fwgp_ros.trajectories.commander import ShapeDefaults
from fwgp_ros.trajectories.shapes import PLANES

_D = ShapeDefaults()
PARAMS = (
    Param("initial_command", "", "command applied once the start point is known ('' = hold)",
          fixed=ONCE),
    Param("start_at_measured", True, "start holding at the first task_space/measured point",
          fixed=ONCE),
    Param("start_point", [0.58, 0.0, 0.226], "start point [m] when start_at_measured is false",
          (length(3), all_finite), fixed=ONCE),
    Param("center", list(_D.center), "default centre [m] of figure_eight and star",
          (length(3), all_finite), fixed=COMMAND_DEFAULTS),
    Param("size", list(_D.size), "default figure_eight width, height [m]",
          (length(2), all_positive), fixed=COMMAND_DEFAULTS),
    Param("plane", _D.plane, "default plane of figure_eight and star", (one_of(*PLANES),),
          fixed=COMMAND_DEFAULTS),
    Param("period", _D.period, "default period [s] of figure_eight and star", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("star_radius", _D.star_radius, "default outer radius [m] of the star", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("circle_center", list(_D.circle_center), "default circle centre [m]",
          (length(3), all_finite), fixed=COMMAND_DEFAULTS),
    Param("circle_radius", _D.circle_radius, "default circle radius [m]", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("circle_plane", _D.circle_plane, "default circle plane", (one_of(*PLANES),),
          fixed=COMMAND_DEFAULTS),
    Param("circle_period", _D.circle_period, "default circle period [s]", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("blend_time", _D.blend_time, "shortest switch between paths [s]", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("max_speed", _D.max_speed, "peak speed [m/s] of a move onto a path", (positive,),
          fixed=COMMAND_DEFAULTS),
    Param("max_path_speed", _D.max_path_speed, "reject paths faster than this [m/s]",
          (positive,), fixed=SAFETY),
    Param("workspace_radius", _D.workspace_radius, "reject paths beyond this distance [m]",
          (positive,), fixed=SAFETY),
    Param("workspace_floor", _D.workspace_floor, "reject paths below this z [m] (wam_base)",
          (between(-POINT_REACH, POINT_REACH),), fixed=SAFETY),
    Param("max_command_rate", 5.0, "commands a second accepted on average (bursts of as "
          "many); more are rejected", (positive,), fixed=SAFETY),
    Param("lookahead", 0.002, "s ahead of now each desired point is published for (one period:"
          " the IK's target is then ready when the state it is meant for arrives)",
          (non_negative,), fixed=TIMING),
    Param("frame_id", "wam_base", "frame of the desired points", fixed=WIRING),
)


def shape_defaults(p: Mapping[str, Any]) -> ShapeDefaults:
    """``trajectory_commander``'s defaults for what a command leaves out."""
    return ShapeDefaults(
        center=tuple(p["center"]), size=tuple(p["size"]), plane=p["plane"],
        period=p["period"], star_radius=p["star_radius"],
        circle_center=tuple(p["circle_center"]), circle_radius=p["circle_radius"],
        circle_plane=p["circle_plane"], circle_period=p["circle_period"],
        blend_time=p["blend_time"], max_speed=p["max_speed"],
        max_path_speed=p["max_path_speed"], workspace_radius=p["workspace_radius"],
        workspace_floor=p["workspace_floor"])
