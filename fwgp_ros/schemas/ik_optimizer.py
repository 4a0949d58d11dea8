"""The parameters of ``ik_optimizer``, ROS-free so that the headless runner and the docs read
them without rclpy."""

from __future__ import annotations

from fwgp_ros.parameters import (
    BUILT,
    LEARNT,
    SAFETY,
    SEED,
    TIMING,
    Param,
    at_least_one,
    between,
    fraction,
    non_negative,
    positive,
)
from fwgp_ros.schemas.ik_shared import SHARED_PARAMS

PARAMS = (
    Param("regularization", 3e-4, "λ of the rest-posture term (the paper: 1e-5)", (non_negative,),
          live=True),
    Param("variance_penalty", 1e-4, "β of the GP-variance term (0: the paper's F exactly)",
          (non_negative,), live=True),
    Param("max_evals", 10, "evaluation budget of one inversion", (positive,), fixed=BUILT),
    Param("tolerance", 5e-5, "residual [m] at which an inversion stops", (positive,), fixed=BUILT),
    Param("exploration_std", 0.02, "std [rad] per joint of the excitation added while the "
          "model cannot reach its target (0: none)", (non_negative,), fixed=BUILT),
    Param("exploration_tau", 1.0, "correlation time [s] of the excitation", (positive,),
          fixed=BUILT),
    Param("exploration_residual", 0.01, "m: the model's residual above which the excitation "
          "starts (exploration_std at twice it)", (positive,), fixed=BUILT),
    Param("exploration_max_gain", 3.0, "the excitation grows with the residual up to this "
          "multiple of exploration_std", (at_least_one,), fixed=BUILT),
    Param("seed", 0, "seed of the excitation", (non_negative,), fixed=SEED),
    Param("catch_up_speed", 0.1, "m/s: the target moves the tracked point, as the model "
          "predicts it, at most this much faster than the desired point moves (0: no limit)",
          (non_negative,), fixed=SAFETY),
    Param("trust_radius", 0.2, "rad: each solution stays this close to the current joints",
          (positive,), fixed=SAFETY),
    Param("max_model_size", 40, "largest basis accepted on fwgp/model, refused before it is "
          "built (the learner's max_basis_size: decoding a model costs m^3, 12.6 ms at 200)",
          (positive,), fixed=SAFETY),
    Param("target_correction_gain", 0.0, "share of a visit's mean error x_d - x by which the "
          "correction of the desired point at that cell moves (iterative learning of a "
          "repeated path, docs/algorithms.md; 0: off, the paper's IK)", (fraction,), fixed=LEARNT),
    Param("target_correction_cell", 0.01, "m: edge of the cubes of the path the correction "
          "is learnt per (at least 1 mm: finer, a path would use up the 10 000 cells)",
          (between(0.001, 1.0),), fixed=LEARNT),
    Param("target_correction_gate", 0.1, "m: a visit with a larger mean error teaches the "
          "correction nothing", (positive,), fixed=LEARNT),
    Param("target_correction_limit", 0.1, "m: largest correction of a desired point",
          (positive,), fixed=SAFETY),
    Param("lockstep_model_delay", 0.03, "lockstep: s of sample time between a state and the "
          "newest model it may use (fixed, so runs repeat exactly)", (non_negative,), fixed=TIMING),
    *SHARED_PARAMS,
)
