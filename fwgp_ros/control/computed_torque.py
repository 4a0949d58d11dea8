"""Computed-torque (inverse-dynamics) control from the controller's own MuJoCo arm model.

τ = M(q)·(q̈_d + K_d (q̇_d − q̇) + K_p (q_d − q)) + h(q, q̇) + d̂, evaluated by one call of
MuJoCo's recursive Newton–Euler inverse dynamics, where d̂ is what the model did not explain
of the last period (:mod:`fwgp_ros.control.disturbance_observer`; off with a time constant 0).
The model is the arm without the ball: the ball is the learned part of the system, never
known to the controller.

**Speed limits.** Like the WAM's own controller, it keeps the arm within the joint speed limits
whatever the reference does: the commanded acceleration is clamped to what brings each joint's
velocity within its limit by the end of the period, (±v_max − q̇)/T. A torque beyond the limits
is scaled down as a whole, from the torque of no acceleration, rather than clipped joint by
joint: a clipped joint would change the acceleration's direction, and through the arm's inertia
coupling speed up the joints that are not saturated.

The acceleration's arithmetic is compiled, in numpy's order of operations: it runs every period.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from fwgp_ros.control.disturbance_observer import DisturbanceObserver
from fwgp_ros.jit import njit
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, MAX_JOINT_SPEED
from fwgp_ros.vector_checks import any_abs_above, clipped

FloatArray = NDArray[np.float64]
DISTURBANCE_BOUND = 0.2  # of each torque limit: the most the observer may add (the realistic
# arm's losses and mass errors need under 5 %)


class ComputedTorque:
    """The control law; ``mass_scale`` perturbs the model's link masses and inertias;
    ``disturbance_time_constant`` [s] is the observer's low-pass (0: no observer), which
    stops updating across gaps between states of more than five ``period`` s."""

    def __init__(
        self,
        model_file: Path,
        kp: FloatArray,
        kd: FloatArray,
        torque_limits: FloatArray,
        mass_scale: FloatArray | None = None,
        disturbance_time_constant: float = 0.0,
        period: float = 0.002,
    ) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(model_file))
        self.data = mujoco.MjData(self.model)
        dofs = [self.model.joint(n).dofadr[0] for n in JOINT_NAMES]
        if dofs != list(range(7)):
            raise ValueError(f"{model_file}: the arm's joints must be its first seven dofs")
        # views of the arm's dofs in the data's buffers, valid for its life: a read through
        # ``self.data`` makes a new array object each time
        d = self.data
        self._q, self._qd, self._qdd = d.qpos[:7], d.qvel[:7], d.qacc[:7]
        self._tau = d.qfrc_inverse[:7]
        if mass_scale is not None:
            bodies = np.array([self.model.joint(n).bodyid[0] for n in JOINT_NAMES])
            self.model.body_mass[bodies] *= mass_scale
            self.model.body_inertia[bodies] *= np.asarray(mass_scale)[:, None]
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        if self.kp.shape != (7,) or self.kd.shape != (7,):
            raise ValueError(f"kp and kd need one gain per joint, got {self.kp.shape}, "
                             f"{self.kd.shape}")
        self.torque_limits = np.asarray(torque_limits, dtype=float)
        self.period = period
        self.speed_limited_periods = 0  # periods whose acceleration the speed limits clamped
        self.observer = (DisturbanceObserver(self.inverse_dynamics, disturbance_time_constant,
                                             5.0 * period)
                         if disturbance_time_constant > 0 else None)

    def reset(self) -> None:
        """The arm was not under this law for a while: forget what the observer learned."""
        if self.observer is not None:
            self.observer.reset()

    def inverse_dynamics(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """The model's joint torques [N m] for that motion (a copy)."""
        self._q[:] = q
        self._qd[:] = qd
        self._qdd[:] = qdd
        mujoco.mj_inverse(self.model, self.data)
        return self._tau.copy()

    def _scaled_into_limits(self, q: FloatArray, qd: FloatArray, tau: FloatArray,
                            disturbance: FloatArray | None) -> FloatArray:
        """The torque of the commanded acceleration scaled down as a whole until every joint is
        within its limit: clipping joint by joint would change the acceleration's direction,
        and through the arm's inertia coupling speed up the joints that are not saturated."""
        bias = self.inverse_dynamics(q, qd, np.zeros(7))
        if disturbance is not None:
            bias = bias + disturbance
        change = tau - bias
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(change > 0, (self.torque_limits - bias) / change,
                            np.where(change < 0, (-self.torque_limits - bias) / change, np.inf))
        scale = float(np.clip(room.min(), 0.0, 1.0))
        return bias + scale * change

    def torque(
        self,
        q: FloatArray,
        qd: FloatArray,
        q_des: FloatArray,
        qd_des: FloatArray,
        qdd_des: FloatArray,
        stamp: float,
    ) -> tuple[FloatArray, bool]:
        """Clamped torque [N m] for the state stamped ``stamp`` [s] and whether any joint
        saturated."""
        # the kernel checks no bounds
        if not q.shape == qd.shape == q_des.shape == qd_des.shape == qdd_des.shape == (7,):
            raise ValueError("the control law takes vectors of the seven joints")
        accel = np.empty(7)
        self.speed_limited_periods += _commanded_acceleration(
            q, qd, q_des, qd_des, qdd_des, self.kp, self.kd, MAX_JOINT_SPEED, self.period, accel)
        tau = self.inverse_dynamics(q, qd, accel)
        disturbance = (self.observer.update(stamp, qd, DISTURBANCE_BOUND * self.torque_limits)
                       if self.observer is not None else None)
        if disturbance is not None:
            tau = tau + disturbance
        saturated = any_abs_above(tau, self.torque_limits)
        if saturated:
            tau = self._scaled_into_limits(q, qd, tau, disturbance)
        _clip_symmetric(tau, self.torque_limits)
        if self.observer is not None:
            self.observer.sent(stamp, q, qd, tau)
        return tau, saturated


@njit
def _commanded_acceleration(q: FloatArray, qd: FloatArray, q_des: FloatArray,
                            qd_des: FloatArray, qdd_des: FloatArray, kp: FloatArray,
                            kd: FloatArray, speed: FloatArray, period: float,
                            out: FloatArray) -> bool:
    """q̈_d + K_d (q̇_d − q̇) + K_p (q_d − q) into ``out``, clamped to (±speed − q̇)/period if
    it is beyond that anywhere (NaN counts as beyond); whether it was."""
    beyond = False
    for i in range(q.shape[0]):
        out[i] = qdd_des[i] + kd[i] * (qd_des[i] - qd[i]) + kp[i] * (q_des[i] - q[i])
        beyond |= not ((-speed[i] - qd[i]) / period <= out[i] <= (speed[i] - qd[i]) / period)
    if beyond:
        for i in range(q.shape[0]):
            out[i] = clipped(out[i], (-speed[i] - qd[i]) / period, (speed[i] - qd[i]) / period)
    return beyond


@njit
def _clip_symmetric(tau: FloatArray, limits: FloatArray) -> None:
    """τ clipped into ±limits in place."""
    for i in range(tau.shape[0]):
        tau[i] = clipped(tau[i], -limits[i], limits[i])
