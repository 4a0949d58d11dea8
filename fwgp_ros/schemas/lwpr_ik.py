"""The parameters of ``lwpr_ik``, ROS-free so that the headless runner and the docs read them
without rclpy."""

from __future__ import annotations

from fwgp_ros.parameters import BUILT, LEARNT, SEED, Param, between, non_negative, positive
from fwgp_ros.schemas.ik_shared import SHARED_PARAMS

FORGETTING = between(0.0, 1.0, above_low=True)  # a forgetting factor, in (0, 1]
PROJECTIONS = between(1, 10)  # PLS projections: at most the inputs (7) and a margin

PARAMS = (
    Param("gain", 10.0, "K [1/s] of the task-space error feedback", (non_negative,), live=True),
    Param("posture_gain", 0.5, "k₀ [1/s] of the executed pull to theta_rest", (non_negative,),
          live=True),
    Param("exploration_std", 0.1, "std [rad/s] of the exploration velocity per joint",
          (non_negative,), fixed=BUILT),
    Param("exploration_tau", 0.2, "correlation time [s] of the exploration", (positive,),
          fixed=BUILT),
    Param("exploration_decay", 0.0, "s over which exploration fades (0: never)",
          (non_negative,), fixed=BUILT),
    Param("velocity_filter_tau", 0.0, "low-pass [s] of the learned ẋ and θ̇ (0: none)",
          (non_negative,), fixed=LEARNT),
    Param("max_gap", 0.1, "s between samples beyond which a difference restarts",
          (positive,), fixed=BUILT),
    Param("seed", 0, "seed of the exploration", (non_negative,), fixed=SEED),
    Param("init_alpha", 250.0, "LWPR initial learning rate of the distance metrics",
          (positive,), fixed=LEARNT),
    Param("init_lambda", 0.99, "LWPR initial forgetting factor", (FORGETTING,), fixed=LEARNT),
    Param("final_lambda", 0.99999, "LWPR final forgetting factor", (FORGETTING,), fixed=LEARNT),
    Param("tau_lambda", 0.999, "LWPR annealing rate of the forgetting factor", (FORGETTING,),
          fixed=LEARNT),
    Param("init_D_velocity", 0.5, "initial metric [(s/m)²] along the ẋ inputs", (positive,),
          fixed=LEARNT),
    Param("init_D_joints", 20.0, "initial metric [rad⁻²] along the θ inputs", (positive,),
          fixed=LEARNT),
    Param("w_gen", 0.1, "LWPR: a new field where no field is activated above this",
          (positive,), fixed=LEARNT),
    Param("max_reg", 3, "LWPR: most PLS projections per field and output", (PROJECTIONS,),
          fixed=LEARNT),
    Param("ridge", 3e-3, "LWPR ridge ρ of each projection [(m/s)²]", (non_negative,), fixed=LEARNT),
    Param("pair_buffer", 50, "unmatched samples kept per stream while waiting for a partner",
          (positive,), fixed=BUILT),
    *SHARED_PARAMS,
)
