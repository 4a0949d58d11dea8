"""The parameters of ``wam_sim``, ROS-free so that the headless runner and the docs read them
without rclpy."""

from __future__ import annotations

import numpy as np

from fwgp_ros.kinematics.wam_dh import THETA_REST
from fwgp_ros.parameters import (
    BUILT,
    ONCE,
    SAFETY,
    SEED,
    TIMING,
    WIRING,
    Param,
    all_finite,
    all_non_negative,
    all_positive,
    between,
    each_at_most,
    length,
    non_negative,
    one_of,
    positive,
)
from sim_bridge.mjcf import STRING_DAMPING, TORQUE_LIMITS

HOLD_STIFFNESS = np.array([100.0, 100.0, 30.0, 30.0, 3.0, 3.0, 0.5])
HOLD_DAMPING = np.array([30.0, 30.0, 10.0, 10.0, 1.0, 1.0, 0.05])
PARAMS = (
    Param("mode", "realtime", "realtime: step on the wall clock; lockstep: wait for each torque",
          (one_of("realtime", "lockstep"),), fixed=TIMING),
    Param("model", "end_effector", "end_effector (arm) or ball (arm with a ball on a 20 cm string)",
          (one_of("end_effector", "ball"),), fixed=WIRING),
    Param("tracked_point", "end_effector", "point on task_space/measured: end_effector or ball",
          (one_of("end_effector", "ball"),), fixed=WIRING),
    Param("command_timeout", 0.05, "s of sim time without a valid command before the hold",
          (positive,), fixed=SAFETY),
    Param("lockstep_timeout", 0.5, "wall s lockstep waits for a command before stepping anyway",
          (positive,), fixed=TIMING),
    Param("measurement_noise_std", 0.0,
          "std [m] of Gaussian noise on task_space/measured (at most 5 cm, 50 times the "
          "realistic world's: a live value may not drown what the learner learns)",
          (between(0.0, 0.05),), live=True),
    Param("noise_seed", 0, "seed of the measurement noise", (non_negative,), fixed=SEED),
    Param("torque_limits", list(TORQUE_LIMITS), "per-joint torque bound [N m]; larger is clamped",
          (length(7), all_positive), fixed=SAFETY),
    Param("hold_stiffness", HOLD_STIFFNESS.tolist(),
          "spring [N m/rad] of the hold to the posture where it began (at most 10 × the default)",
          (length(7), all_non_negative, each_at_most(10 * HOLD_STIFFNESS)), live=True),
    Param("hold_damping", HOLD_DAMPING.tolist(),
          "viscous damping [N m s/rad] of the hold (at most 10 × the default)",
          (length(7), all_non_negative, each_at_most(10 * HOLD_DAMPING)), live=True),
    Param("joint_damping", [0.0] * 7, "joint viscous friction [N m s/rad] in the physics",
          (length(7), all_non_negative), fixed=BUILT),
    Param("joint_friction", [0.0] * 7, "joint Coulomb friction [N m] in the physics",
          (length(7), all_non_negative), fixed=BUILT),
    Param("string_damping", STRING_DAMPING, "viscous damping [N m s/rad] of the ball's swing "
          "(ball model; docs/ball.md)", (non_negative,), fixed=BUILT),
    Param("initial_positions", THETA_REST.tolist(), "posture [rad] at start and on ~/reset",
          (length(7), all_finite), fixed=ONCE),
    Param("frame_id", "wam_base", "frame of the task-space points", (), fixed=WIRING),
    Param("viewer", False, "open MuJoCo's passive viewer on the simulation (needs a display)",
          fixed=WIRING),
    Param("viewer_rate_hz", 30.0, "frames a second the viewer draws, in its own thread",
          (positive,), fixed=TIMING),
    Param("clock_period", 0.01, "lockstep: s of sim time between /clock messages (the nodes "
          "step on their inputs' stamps; /clock only sets their clocks, as rosbag2's player does "
          "at 40 Hz); 0: every period", (non_negative,), fixed=TIMING),
)
