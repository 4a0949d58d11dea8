"""Learned differential IK as in D'Souza, Vijayakumar & Schaal (IROS 2001): LWPR of the
velocity-level mapping (ẋ, θ) → θ̇, learned online from the robot's own motion.

**Learning** (:meth:`LwprIK.observe`): ẋ is the stamped difference of successive measured
task-space points, the mean velocity over the interval; θ and θ̇ (θ̇ measured, from
joint_states) are averaged over the same interval, so all three belong to its midpoint. An
optional first-order low-pass of time constant ``velocity_filter_tau`` acts on ẋ and θ̇ alike
(the same linear filter on both keeps θ̇ ≈ J⁺ẋ consistent) against measurement noise.

**Control** (:meth:`LwprIK.step`): θ̇_d = f̂(ẋ_d + K(x_d − x), θ) with x the latest measured
point and θ the measured joints, integrated from the previous target (:class:`JointTarget`),
ẋ_d being the stamped difference of the desired points. Here x cannot be computed at the target
as in :mod:`fwgp_ros.ik.analytic`: the method has no forward model, so the feedback closes
through the arm.

**Why the mapping can be learned at all.** For one θ the data satisfy ẋ = J(θ)θ̇ exactly, so
the regression E[θ̇ | ẋ, θ] is a weighted pseudo-inverse of J plus the mean null-space motion
of the data: the averaging over redundant solutions that D'Souza et al. rely on for local
consistency. An untrained model predicts θ̇ = 0, which would never move the arm nor produce a
single informative sample, so an exploration term is added to θ̇_d: an Ornstein–Uhlenbeck
process (std ``exploration_std`` per joint, correlation time ``exploration_tau``, seeded),
like the motor babbling that bootstraps the original; ``exploration_decay`` (s, 0: never)
lets it fade as the model takes over.

Defaults of :func:`velocity_model` are the seed paper's LWPR settings: initial learning rate
α = 250 (LWPR's ``init_alpha``), initial forgetting factor 0.99 annealed towards 0.99999.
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
    init_D_joints: float = 50.0,
    joint_scale: float = 10.0,
    init_alpha: float = 250.0,
    init_lambda: float = 0.99,
    final_lambda: float = 0.99999,
    **options: float,
) -> LWPR:
    """LWPR of (ẋ [m/s] ×3, θ [rad] ×7) → θ̇ [rad/s] ×7.

    ``init_D`` is diagonal, in (s/m)² for the velocity inputs and rad⁻² for the joints. The
    joint inputs enter LWPR divided by ``joint_scale``: PLS picks directions by covariance, so
    this makes it regress θ̇ on ẋ first (θ̇ = A(θ)ẋ + b is the resolved-rate structure) and
    leaves θ mostly to localise the receptive fields; a local model steep in θ would turn any
    trend of the self-generated data into an exponential runaway, θ̇ ∝ θ."""
    scale = [1.0] * 3 + [joint_scale] * 7
    init_D = [init_D_velocity] * 3 + [init_D_joints * joint_scale**2] * 7
    return LWPR(10, 7, init_D, init_alpha=init_alpha, init_lambda=init_lambda,
                final_lambda=final_lambda, norm_in=scale, **options)


class LwprIK:
    """The :class:`~fwgp_ros.ik.base.IKMethod` of the learned velocity-level inverse."""

    def __init__(
        self,
        model: LWPR,
        max_speed: FloatArray,
        gain: float = 10.0,
        posture_gain: float = 1.0,
        theta_rest: FloatArray = THETA_REST,
        lower: FloatArray = JOINT_LOWER,
        upper: FloatArray = JOINT_UPPER,
        exploration_std: float = 0.05,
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
        return self.target.hold(q)

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        dt = self.desired.update(t, x_desired)
        theta = self.target.hold(q)
        if not dt or self.x is None:
            return theta
        if self.started is None:
            self.started = t
        command = self.desired.velocity + self.gain * (x_desired - self.x)
        qdot = self.model.predict(np.concatenate((command, q))) + self._posture(q)
        return self.target.integrate(qdot + self._explore(dt, t), dt)

    def _posture(self, q: FloatArray) -> FloatArray:
        """The known pull k₀(θ_rest − θ) [rad/s], executed always and never learned."""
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

    def figures(self) -> dict[str, float]:
        return {"receptive_fields": self.model.n_rf, "lwpr_updates": self.model.n_seen,
                "pruned_fields": self.model.pruned, "speed_limited": self.target.speed_limited,
                "non_finite": self.target.non_finite}
