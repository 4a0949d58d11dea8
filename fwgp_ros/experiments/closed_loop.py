"""Algorithm 1 of the paper in one process: learn, command, invert, control, step.

Each period runs the same core objects as the nodes, in the order a lockstep pipeline runs
them: the learner takes the state's (θ, x) pair, the commander gives x_d(t), the IK inverts the
model from the current joints, the controller computes the torque and the simulator steps.
The IK sees every model update at once (the nodes see it after ``model_publish_period``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.control.computed_torque import ComputedTorque
from fwgp_ros.control.reference import JointReference
from fwgp_ros.ik.cg_inverse import CGInverse
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.ik.variance_penalty import inverted_model
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, MAX_JOINT_SPEED, THETA_REST
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.trajectories.commander import ShapeDefaults, TrajectoryCommander
from sim_bridge.wam import WamSim, model_path

FloatArray = NDArray[np.float64]


@dataclass
class LoopConfig:
    """The parameters of one run; defaults as in config/figure_eight.yaml."""

    model: str = "end_effector"
    tracked: str = "end_effector"
    command: str = "{shape: figure_eight}"
    defaults: ShapeDefaults = field(default_factory=ShapeDefaults)
    kernel_amplitude: float = 1.0
    kernel_width: float = 0.7
    noise_var: float = 1e-4
    novelty_threshold: float = 1e-2
    max_basis_size: int = 25
    regularization: float = 1e-5
    variance_penalty: float = 1e-3
    max_evals: int = 20
    tolerance: float = 5e-5
    limit_margin: float = 0.05
    restart_residual: float = 0.01
    restart_sigma: float = 0.05
    trust_radius: float = 0.2
    kp: float = 900.0
    kd: float = 60.0
    velocity_filter_tau: float = 0.01
    accel_filter_tau: float = 0.02
    measurement_noise_std: float = 0.0
    seed: int = 0


@dataclass
class Trace:
    """What a run produced, one row per control period."""

    t: FloatArray
    desired: FloatArray
    actual: FloatArray
    end_effector: FloatArray
    q: FloatArray
    torque: FloatArray
    basis_size: FloatArray
    ik_evals: FloatArray
    ik_seconds: FloatArray


class ClosedLoop:
    def __init__(self, cfg: LoopConfig) -> None:
        self.cfg = cfg
        self.sim = WamSim(cfg.model)
        self.rng = np.random.default_rng(cfg.seed)
        self.gp = SparseOnlineGP(
            7, 3, SquaredExponential(cfg.kernel_amplitude, cfg.kernel_width),
            noise_var=cfg.noise_var, eps_tol=cfg.novelty_threshold, max_size=cfg.max_basis_size)
        solver = CGInverse(lam=cfg.regularization, theta_rest=THETA_REST,
                           lower=JOINT_LOWER + cfg.limit_margin,
                           upper=JOINT_UPPER - cfg.limit_margin,
                           max_evals=cfg.max_evals, tol=cfg.tolerance)
        period = self.sim.control_period
        self.ik = RateLimitedIK(solver, MAX_JOINT_SPEED * period, cfg.restart_residual,
                                cfg.restart_sigma, cfg.seed, cfg.trust_radius)
        self.reference = JointReference(cfg.velocity_filter_tau, cfg.accel_filter_tau,
                                        max_extrapolation=0.02, max_gap=0.05)
        self.law = ComputedTorque(model_path("end_effector"), np.full(7, cfg.kp),
                                  np.full(7, cfg.kd), self.sim.torque_limits)
        self.forward, self.penalties = inverted_model(self.gp, cfg.variance_penalty)
        self.commander = TrajectoryCommander(self.tracked_point(), cfg.defaults)
        self.commander.command(cfg.command, self.sim.time)

    def tracked_point(self) -> FloatArray:
        if self.cfg.tracked == "ball":
            return self.sim.ball_position()
        return self.sim.tool_position()

    def run(self, duration: float, switch_at: float | None = None,
            switch_command: str = "") -> Trace:
        n = round(duration / self.sim.control_period)
        rows = {k: np.zeros((n, d)) for k, d in (
            ("t", 1), ("desired", 3), ("actual", 3), ("end_effector", 3), ("q", 7),
            ("torque", 7), ("basis_size", 1), ("ik_evals", 1), ("ik_seconds", 1))}
        for k in range(n):
            t = self.sim.time
            if switch_at is not None and abs(t - switch_at) < 1e-9:
                self.commander.command(switch_command, t)
            q, qd = self.sim.positions, self.sim.velocities
            actual = self.tracked_point()
            measured = actual
            if self.cfg.measurement_noise_std > 0:
                measured = actual + self.rng.normal(0.0, self.cfg.measurement_noise_std, 3)
            self.gp.update(q, measured)
            x_d = self.commander.position(t)
            started = time.perf_counter()
            result = self.ik.step(self.forward, x_d, q, self.penalties)
            rows["ik_seconds"][k] = time.perf_counter() - started
            rows["ik_evals"][k] = result.n_evals
            assert self.ik.target is not None
            self.reference.add(t, self.ik.target)
            tau, _ = self.law.torque(q, qd, *self.reference.at(t))
            rows["t"][k], rows["desired"][k], rows["actual"][k] = t, x_d, actual
            rows["end_effector"][k], rows["q"][k] = self.sim.tool_position(), q
            rows["torque"][k], rows["basis_size"][k] = tau, self.gp.size
            self.sim.step(tau)
        return Trace(**{k: (v[:, 0] if v.shape[1] == 1 else v) for k, v in rows.items()})
