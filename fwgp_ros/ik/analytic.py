"""Resolved-velocity IK with the true kinematics: the paper's analytic baseline.

    θ̇ = J⁺(ẋ_d + K(x_d − x)) + (I − J⁺J)·k₀(θ_rest − θ)

integrated to a joint target once per desired sample. ẋ_d is the finite difference of the
stamped desired points (:class:`StampedDifference`).

**What x and θ are.** The law is integrated from the previous *target* θ_d, with x = g(θ_d)
computed by the kinematics, not measured: closed-loop inverse kinematics. The IK loop then runs
on exact, noise-free numbers, and its error obeys e_k = (1 − K·dt)·e_{k−1} up to the
second-order remainder of the linearisation whatever the arm does; following θ_d is the joint
controller's job. Feeding back the measured x (or integrating from the measured θ) would put
the controller's lag and the sensor noise inside an integrating loop: the target would wind up
while the arm lags and every noise sample would be integrated into it.

**Discretisation.** Forward Euler over the interval [t_prev, t] between desired samples: ẋ_d is
the mean velocity over it and the feedback uses the error at its start, x_d(t_prev) − g(θ_d),
so the target stamped t belongs to x_d(t) with no lag of one period (using x_d(t) in the
feedback as well would count the step ẋ_d·dt twice).

**Damped least squares** near singularities (Nakamura & Hanafusa 1986, with Chiaverini's
variable damping): J⁺ = Jᵀ(JJᵀ + ρ²I)⁻¹ with ρ² = ρ_max²(1 − (σ_min/ε)²) when the smallest
singular value σ_min of J falls below ε, else ρ = 0 (the exact pseudo-inverse). Computed from
the SVD of the 3×7 J, which also gives I − J⁺J. The law is one compiled call a period.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import ForwardModel, true_kinematics
from fwgp_ros.ik.joint_target import JointTarget
from fwgp_ros.ik.stamped_difference import StampedDifference
from fwgp_ros.jit import njit
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST

FloatArray = NDArray[np.float64]


@njit
def damped_pseudo_inverse(
    jac: FloatArray, epsilon: float, rho_max: float
) -> tuple[FloatArray, FloatArray, float]:
    """(J⁺, I − J⁺J, σ_min) for J (p×n) with the variable damping above."""
    u, sigma, vt = np.linalg.svd(jac, full_matrices=False)
    p, n = jac.shape
    smallest = sigma[-1]
    rho2 = rho_max**2 * (1.0 - (smallest / epsilon) ** 2) if smallest < epsilon else 0.0
    gain = sigma / (sigma**2 + rho2)
    pinv, null = np.zeros((n, p)), np.eye(n)
    for k in range(sigma.shape[0]):
        for i in range(n):
            for j in range(p):
                pinv[i, j] += vt[k, i] * gain[k] * u[j, k]
            for j in range(n):
                null[i, j] -= vt[k, i] * (sigma[k] * gain[k]) * vt[k, j]
    return pinv, null, smallest


@njit
def _resolved_rate(x: FloatArray, jac: FloatArray, theta: FloatArray, x_desired: FloatArray,
                   velocity: FloatArray, dt: float, gain: float, nullspace_gain: float,
                   rest: FloatArray, epsilon: float,
                   rho_max: float) -> tuple[FloatArray, float, float]:
    """(θ̇, ‖x_d − velocity·dt − x‖, σ_min) of the law at θ, x = g(θ), J = ∂g/∂θ."""
    error = (x_desired - velocity * dt) - x
    pinv, null, smallest = damped_pseudo_inverse(jac, epsilon, rho_max)
    task = velocity + gain * error
    posture = nullspace_gain * (rest - theta)
    qdot = np.zeros(theta.shape[0])
    for i in range(theta.shape[0]):
        for j in range(task.shape[0]):
            qdot[i] += pinv[i, j] * task[j]
        for j in range(theta.shape[0]):
            qdot[i] += null[i, j] * posture[j]
    return qdot, math.sqrt(error @ error), smallest


class AnalyticIK:
    """The :class:`~fwgp_ros.ik.base.IKMethod` of the resolved-velocity law."""

    def __init__(
        self,
        max_speed: FloatArray,
        gain: float = 20.0,
        nullspace_gain: float = 0.5,
        theta_rest: FloatArray = THETA_REST,
        lower: FloatArray = JOINT_LOWER,
        upper: FloatArray = JOINT_UPPER,
        epsilon: float = 0.05,
        rho_max: float = 0.05,
        max_gap: float = 0.1,
        kinematics: ForwardModel = true_kinematics,
    ) -> None:
        if not (gain >= 0 and nullspace_gain >= 0 and epsilon > 0 and rho_max >= 0):
            raise ValueError("gains and rho_max must be >= 0, epsilon > 0")
        self.gain, self.nullspace_gain = gain, nullspace_gain
        self.theta_rest = np.asarray(theta_rest, dtype=float)
        self.epsilon, self.rho_max = epsilon, rho_max
        self.kinematics = kinematics
        self.desired = StampedDifference(max_gap)
        self.target = JointTarget(max_speed, lower, upper)
        self.error = float("nan")  # ‖x_d − g(θ_d)‖ [m] at the start of the last step
        self.sigma_min = float("nan")
        self.damped = 0

    def observe(self, t: float, q: FloatArray, qd: FloatArray, x: FloatArray) -> None:
        """Nothing to learn: the kinematics are known."""

    def hold(self, q: FloatArray) -> FloatArray:
        self.target.stop()
        return self.target.hold(q)

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        dt = self.desired.update(t, x_desired)
        theta = self.target.hold(q)
        if not dt:
            if dt == 0.0:
                self.target.stop()  # the desired stream (re)starts from rest
            return theta
        x, jac = self.kinematics(theta)
        qdot, self.error, self.sigma_min = _resolved_rate(
            x, jac, theta, np.asarray(x_desired, dtype=float), self.desired.velocity, dt,
            self.gain, self.nullspace_gain, self.theta_rest, self.epsilon, self.rho_max)
        self.damped += int(self.sigma_min < self.epsilon)
        return self.target.integrate(qdot, dt)

    def velocity(self) -> FloatArray:
        return self.target.velocity

    def figures(self) -> dict[str, float]:
        return {"ik_error_m": self.error, "sigma_min": self.sigma_min,
                "damped_steps": self.damped, "speed_limited": self.target.speed_limited,
                "non_finite": self.target.non_finite}
