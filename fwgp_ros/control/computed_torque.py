"""Computed-torque (inverse-dynamics) control from the controller's own MuJoCo arm model.

τ = M(q)·(q̈_d + K_d (q̇_d − q̇) + K_p (q_d − q)) + h(q, q̇), evaluated by one call of MuJoCo's
recursive Newton–Euler inverse dynamics. The model is the arm without the ball: the ball is
the learned part of the system, never known to the controller.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES

FloatArray = NDArray[np.float64]


class ComputedTorque:
    """The control law; ``mass_scale`` perturbs the model's link masses and inertias."""

    def __init__(
        self,
        model_file: Path,
        kp: FloatArray,
        kd: FloatArray,
        torque_limits: FloatArray,
        mass_scale: FloatArray | None = None,
    ) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(model_file))
        self.data = mujoco.MjData(self.model)
        self._dof = np.array([self.model.joint(n).dofadr[0] for n in JOINT_NAMES])
        if mass_scale is not None:
            bodies = np.array([self.model.joint(n).bodyid[0] for n in JOINT_NAMES])
            self.model.body_mass[bodies] *= mass_scale
            self.model.body_inertia[bodies] *= np.asarray(mass_scale)[:, None]
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.torque_limits = np.asarray(torque_limits, dtype=float)

    def torque(
        self,
        q: FloatArray,
        qd: FloatArray,
        q_des: FloatArray,
        qd_des: FloatArray,
        qdd_des: FloatArray,
    ) -> tuple[FloatArray, bool]:
        """Clamped torque [N m] and whether any joint saturated."""
        d = self.data
        d.qpos[self._dof] = q
        d.qvel[self._dof] = qd
        d.qacc[self._dof] = qdd_des + self.kd * (qd_des - qd) + self.kp * (q_des - q)
        mujoco.mj_inverse(self.model, d)
        tau = d.qfrc_inverse[self._dof]
        saturated = bool(np.any(np.abs(tau) > self.torque_limits))
        return np.clip(tau, -self.torque_limits, self.torque_limits), saturated
