"""Learned differential IK as in D'Souza, Vijayakumar & Schaal (IROS 2001): LWPR of the
velocity-level mapping (ẋ, θ) → θ̇, learned online from the robot's own motion.

**Learning** (:meth:`LwprIK.observe`): ẋ is the stamped difference of successive measured
task-space points, the mean velocity over the interval; θ and θ̇ (θ̇ measured, from
joint_states) are averaged over the same interval, so all three belong to its midpoint. An
optional first-order low-pass of time constant ``velocity_filter_tau`` acts on ẋ and θ̇ alike
(the same linear filter on both keeps θ̇ ≈ J⁺ẋ consistent) against measurement noise.

**Control** (:meth:`LwprIK.step`): θ̇_d = f̂(ẋ_d + K(x_d − x), θ) + k₀(θ_rest − θ) + ξ with x
the latest measured point and θ the measured joints, integrated from the previous target
(:class:`JointTarget`); ẋ_d is the stamped difference of the desired points. x cannot be
computed at the target as in :mod:`fwgp_ros.ik.analytic`: the method has no forward model, so
this feedback closes through the arm.

**Why it can work, and what we added.** For one θ the data satisfy ẋ = J(θ)θ̇ exactly, so the
regression E[θ̇ | ẋ, θ] is a pseudo-inverse of J plus the mean null-space motion of the data:
the averaging over redundant solutions that D'Souza et al. rely on. Learned from the arm's own
motion that mean is whatever the model commanded before, so the null-space motion would
reproduce itself, and the random part of it integrate, without bound (measured: joints at their
limits within seconds). Two additions, both ours:

- Exploration ξ, an Ornstein–Uhlenbeck velocity (std ``exploration_std`` per joint,
  correlation time ``exploration_tau``, seeded; ``exploration_decay`` > 0 fades it): an
  untrained model predicts θ̇ = 0 and would never move the arm, and isotropic excitation is
  what pulls the learned slope ∂f̂/∂ẋ towards the minimum-norm inverse instead of a copy of
  itself (the regression contracts the old slope by the share of ẋ that ξ explains).
- The posture pull k₀(θ_rest − θ), executed and learned like the rest: the learned null-space
  motion then integrates the posture error while the executed pull acts proportionally, a PI
  loop on the posture instead of a free random walk.

The LWPR settings of :func:`velocity_model` are the seed paper's where it gives them (initial
distance-metric learning rate α = 250, initial forgetting factor 0.99, annealed towards
0.99999) and measured choices of ours elsewhere (its docstring).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.joint_target import JointTarget
from fwgp_ros.ik.stamped_difference import StampedDifference
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST
from fwgp_ros.models.lwpr import LWPR

FloatArray = NDArray[np.float64]


def velocity_model(
    init_D_velocity: float = 0.5,
    init_D_joints: float = 20.0,
    joint_scale: float = 10.0,
    init_alpha: float = 250.0,
    init_lambda: float = 0.99,
    final_lambda: float = 0.99999,
    tau_lambda: float = 0.999,
    max_reg: int = 3,
    ridge: float = 3e-3,
    w_gen: float = 0.1,
) -> LWPR:
    """LWPR of (ẋ [m/s] ×3, θ [rad] ×7) → θ̇ [rad/s] ×7.

    ``init_D`` is diagonal, in (s/m)² for the velocity inputs (wide: θ̇ is linear in ẋ) and
    rad⁻² for the joints. The joint inputs enter LWPR divided by ``joint_scale``: PLS picks
    directions by covariance, so it then regresses θ̇ on ẋ first (the resolved-rate structure
    θ̇ = A(θ)ẋ + b) and leaves θ mostly to localise the fields; a local model steep in θ turns
    any trend of self-generated data into an exponential runaway, θ̇ ∝ θ. ``max_reg`` = 3
    projections (the three directions of ẋ) bound the cost, ``ridge`` [(m/s)²] shrinks the
    slopes along directions a field has barely seen, and ``tau_lambda`` = 0.999 lengthens the
    memory within seconds: at λ = 0.99 a field remembers 0.2 s of a 500 Hz stream, too little
    to tell the slope in ẋ from the drift along the path.

    Measured on the figure eight (ideal world, MuJoCo arm and computed-torque controller, the
    :class:`LwprIK` defaults; RMSE of the 10 s cycle ending at 20 s / 60 s): these defaults
    22 / 23 mm (27 mm at 4 min); init_D_joints 50 or 10: 37 or 35 / 23 mm; joint_scale 1000:
    22 / 24 mm; at init_D_joints 50, no metric adaptation: 74 / 47 mm, ridge 1e-3: 43 / 21 mm,
    1e-2: 63 mm at 20 s (it under-acts); ridge 0, or λ annealed at τ = 0.9999: joints at their
    limits within seconds."""
    scale = [1.0] * 3 + [joint_scale] * 7
    init_D = [init_D_velocity] * 3 + [init_D_joints * joint_scale**2] * 7
    return LWPR(10, 7, init_D, init_alpha=init_alpha, init_lambda=init_lambda,
                final_lambda=final_lambda, tau_lambda=tau_lambda, max_reg=max_reg,
                ridge=ridge, w_gen=w_gen, norm_in=scale)


class LwprIK:
    """The :class:`~fwgp_ros.ik.base.IKMethod` of the learned velocity-level inverse."""

    def __init__(
        self,
        model: LWPR,
        max_speed: FloatArray,
        gain: float = 10.0,
        posture_gain: float = 0.5,
        theta_rest: FloatArray = THETA_REST,
        lower: FloatArray = JOINT_LOWER,
        upper: FloatArray = JOINT_UPPER,
        exploration_std: float = 0.1,
        exploration_tau: float = 0.2,
        exploration_decay: float = 0.0,
        velocity_filter_tau: float = 0.0,
        max_gap: float = 0.1,
        seed: int = 0,
    ) -> None:
        if model.n_in != 10 or model.n_out != 7:
            raise ValueError(f"model maps {model.n_in} → {model.n_out}, expected 10 → 7")
        if not (gain >= 0 and posture_gain >= 0 and exploration_std >= 0 and exploration_tau > 0
                and exploration_decay >= 0 and velocity_filter_tau >= 0):
            raise ValueError("gains, exploration_std, exploration_decay and "
                             "velocity_filter_tau must be >= 0, exploration_tau > 0")
        self.model = model
        self.gain, self.posture_gain = gain, posture_gain
        self.theta_rest = np.asarray(theta_rest, dtype=float)
        self.exploration_std, self.exploration_tau = exploration_std, exploration_tau
        self.exploration_decay = exploration_decay
        self.filter_tau = velocity_filter_tau
        self.rng = np.random.default_rng(seed)
        self.desired = StampedDifference(max_gap)
        self.measured = StampedDifference(max_gap)
        self.target = JointTarget(max_speed, lower, upper)
        self.x: FloatArray | None = None  # latest measured point
        self.previous: tuple[FloatArray, FloatArray] | None = None  # (θ, θ̇) of that sample
        self.filtered: tuple[FloatArray, FloatArray] | None = None  # low-passed (ẋ, θ̇)
        self.exploration = np.zeros(7)
        self.started: float | None = None  # stamp of the first step that acted

    def observe(self, t: float, q: FloatArray, qd: FloatArray, x: FloatArray) -> None:
        dt = self.measured.update(t, x)
        if dt is None:
            return
        if dt > 0 and self.previous is not None:
            q_mid = 0.5 * (q + self.previous[0])
            qd_mid = 0.5 * (qd + self.previous[1])
            xd = self.measured.velocity
            if self.filtered is not None:
                a = dt / (self.filter_tau + dt)
                xd = self.filtered[0] + a * (xd - self.filtered[0])
                qd_mid = self.filtered[1] + a * (qd_mid - self.filtered[1])
            self.filtered = (xd, qd_mid)
            self.model.update(np.concatenate((xd, q_mid)), qd_mid)
        else:
            self.filtered = None  # a (re)start: nothing to difference against
        self.x = np.array(x, dtype=float)
        self.previous = (np.array(q, dtype=float), np.array(qd, dtype=float))

    def hold(self, q: FloatArray) -> FloatArray:
        self.target.stop()
        return self.target.hold(q)

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        dt = self.desired.update(t, x_desired)
        theta = self.target.hold(q)
        if not dt or self.x is None:
            if dt == 0.0:
                self.target.stop()  # the desired stream (re)starts from rest
            return theta
        if self.started is None:
            self.started = t
        command = self.desired.velocity + self.gain * (x_desired - self.x)
        qdot = self.model.predict(np.concatenate((command, q))) + self._posture(q)
        return self.target.integrate(qdot + self._explore(dt, t), dt)

    def _posture(self, q: FloatArray) -> FloatArray:
        """The pull k₀(θ_rest − θ) [rad/s], executed on top of the model (which learns it along
        with the rest of the motion)."""
        return self.posture_gain * (self.theta_rest - q)

    def _explore(self, dt: float, t: float) -> FloatArray:
        """One step of the OU exploration velocity [rad/s]."""
        rho = math.exp(-dt / self.exploration_tau)
        noise = self.rng.standard_normal(7) * math.sqrt(1.0 - rho * rho)
        self.exploration = rho * self.exploration + self.exploration_std * noise
        assert self.started is not None
        if self.exploration_decay > 0:
            return self.exploration * math.exp(-(t - self.started) / self.exploration_decay)
        return self.exploration

    def velocity(self) -> FloatArray:
        return self.target.velocity

    def figures(self) -> dict[str, float]:
        return {"receptive_fields": self.model.n_rf, "lwpr_updates": self.model.n_seen,
                "pruned_fields": self.model.pruned, "speed_limited": self.target.speed_limited,
                "non_finite": self.target.non_finite}
