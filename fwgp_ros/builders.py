"""The core objects from a node's parameter values: one construction for the node and the
headless runner, so both run exactly the same thing (the dicts are what
:func:`fwgp_ros.ros.params.declare` or :func:`~fwgp_ros.parameters.resolve` return)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.control.computed_torque import ComputedTorque
from fwgp_ros.control.joint_tracker import JointTracker
from fwgp_ros.control.reference import JointReference
from fwgp_ros.control.speed_guard import SpeedGuard
from fwgp_ros.ik.analytic import AnalyticIK
from fwgp_ros.ik.cg_inverse import CGInverse
from fwgp_ros.ik.fwgp_solver import FwgpSolver
from fwgp_ros.ik.lwpr_ik import LwprIK, velocity_model
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.ik.target_correction import TargetCorrection
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.online_learner import OnlineLearner
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.models.sample_average import SampleAverage
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.warm_up import warm_up
from sim_bridge.wam import model_path

FloatArray = NDArray[np.float64]
Params = dict[str, Any]


def outlier_gate(p: Params) -> OutlierGate:
    """``forward_model_learner``'s test of every sample against the model."""
    return OutlierGate(p["outlier_chi2"], p["outlier_persist"])


def online_learner(p: Params, gp: SparseOnlineGP) -> OnlineLearner:
    """The learner's per-sample rule over ``gp`` (built by :func:`sparse_gp` or loaded)."""
    return OnlineLearner(gp, outlier_gate(p), p["model_publish_period"],
                         SampleAverage(p["sample_average"], p["sample_average_pair"]))


def sparse_gp(p: Params) -> SparseOnlineGP:
    """``forward_model_learner``'s untrained GP; ValueError for a bad kernel width."""
    warm_up()
    width = p["kernel_width"]
    if len(width) not in (1, 7):
        raise ValueError(f"parameter 'kernel_width': {len(width)} values, expected 1 or 7")
    kernel = SquaredExponential(p["kernel_amplitude"],
                                width[0] if len(width) == 1 else np.array(width))
    return SparseOnlineGP(7, 3, kernel, noise_var=p["noise_var"],
                          eps_tol=p["novelty_threshold"], max_size=p["max_basis_size"],
                          removal_floor=p["removal_floor"],
                          refine_after=p["novelty_refine_after"])


def rate_limited_ik(p: Params, period: float, lower: FloatArray,
                    upper: FloatArray) -> RateLimitedIK:
    """``ik_optimizer``'s inversion."""
    warm_up()
    solver = CGInverse(lam=p["regularization"], theta_rest=p["theta_rest"], lower=lower,
                       upper=upper, max_evals=p["max_evals"], tol=p["tolerance"])
    return RateLimitedIK(solver, np.array(p["max_joint_speed"]) * period, lower, upper, period,
                         p["exploration_std"], p["exploration_tau"], p["exploration_residual"],
                         p["exploration_max_gain"], p["seed"], p["trust_radius"],
                         p["catch_up_speed"] or math.inf)


def target_correction(p: Params) -> TargetCorrection:
    """``ik_optimizer``'s correction of the desired point (off with a gain of 0)."""
    return TargetCorrection(p["target_correction_gain"], p["target_correction_cell"],
                            p["target_correction_gate"], p["target_correction_limit"])


def fwgp_solver(p: Params, period: float, lower: FloatArray, upper: FloatArray) -> FwgpSolver:
    """``ik_optimizer``'s rule per period: the model in force, the correction, the inversion."""
    return FwgpSolver(rate_limited_ik(p, period, lower, upper), target_correction(p),
                      p["lockstep_model_delay"])


def joint_tracker(p: Params, period: float, mass_errors: FloatArray | None = None) -> JointTracker:
    """``torque_controller``'s rule per state; ``mass_errors`` scale its model's link masses
    further (the headless realistic world's, which the node gets in ``mass_scale``)."""
    warm_up()
    scale = np.array(p["mass_scale"]) * (np.ones(7) if mass_errors is None else mass_errors)
    law = ComputedTorque(model_path("end_effector"), np.array(p["kp"]), np.array(p["kd"]),
                         np.array(p["torque_limits"]), scale, p["disturbance_time_constant"],
                         period)
    reference = JointReference(p["velocity_filter_tau"], p["accel_filter_tau"],
                               p["max_extrapolation"], max_gap=p["command_timeout"])
    return JointTracker(law, reference, SpeedGuard(period))


def analytic_ik(p: Params, lower: FloatArray, upper: FloatArray) -> AnalyticIK:
    warm_up()
    return AnalyticIK(np.array(p["max_joint_speed"]), gain=p["gain"],
                      nullspace_gain=p["nullspace_gain"], theta_rest=np.array(p["theta_rest"]),
                      lower=lower, upper=upper, epsilon=p["damping_threshold"],
                      rho_max=p["max_damping"], max_gap=p["max_gap"])


def lwpr_ik(p: Params, lower: FloatArray, upper: FloatArray) -> LwprIK:
    warm_up()
    model = velocity_model(
        init_D_velocity=p["init_D_velocity"], init_D_joints=p["init_D_joints"],
        init_alpha=p["init_alpha"], init_lambda=p["init_lambda"],
        final_lambda=p["final_lambda"], tau_lambda=p["tau_lambda"], w_gen=p["w_gen"],
        max_reg=p["max_reg"], ridge=p["ridge"])
    return LwprIK(model, np.array(p["max_joint_speed"]), gain=p["gain"],
                  posture_gain=p["posture_gain"], theta_rest=np.array(p["theta_rest"]),
                  lower=lower, upper=upper, exploration_std=p["exploration_std"],
                  exploration_tau=p["exploration_tau"],
                  exploration_decay=p["exploration_decay"],
                  velocity_filter_tau=p["velocity_filter_tau"], max_gap=p["max_gap"],
                  seed=p["seed"])

