"""MuJoCo WAM wrapper: the physics behind ``wam_sim`` and the headless runner (no ROS here)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST
from fwgp_ros.share import models_dir
from sim_bridge.mjcf import STRING_DAMPING

FloatArray = NDArray[np.float64]

MODEL_FILES = {"end_effector": "wam7.xml", "ball": "wam7_ball.xml"}
CONTROL_PERIOD = 0.002  # s, 500 Hz


def model_path(model: str) -> Path:
    """Path of the MJCF file for ``model`` ('end_effector' or 'ball')."""
    if model not in MODEL_FILES:
        raise ValueError(f"unknown model {model!r}, expected one of {sorted(MODEL_FILES)}")
    return models_dir() / MODEL_FILES[model]


def _quat_from_z_to(v: FloatArray) -> FloatArray:
    """Unit quaternion (w, x, y, z) rotating +z onto the unit vector v."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, v)
    s, c = np.linalg.norm(axis), float(z @ v)
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    half = np.arctan2(s, c) / 2
    return np.concatenate(([np.cos(half)], np.sin(half) * axis / s))


class WamSim:
    """The simulated arm stepped one control period at a time with a zero-order-hold torque.

    Physics sub-steps at the MJCF timestep (0.5 ms, four per period). Torques are clamped
    to ``torque_limits``; :attr:`applied_torque` is what the motors really exerted.
    """

    def __init__(
        self,
        model: str = "end_effector",
        control_period: float = CONTROL_PERIOD,
        torque_limits: FloatArray | None = None,
        joint_damping: FloatArray | None = None,
        joint_friction: FloatArray | None = None,
        string_damping: float = STRING_DAMPING,
    ) -> None:
        """``string_damping`` [N m s/rad]: viscous damping of the ball's swing about the flange
        (ball model only; docs/ball.md derives the default from a free-swing decay)."""
        self.model = mujoco.MjModel.from_xml_path(str(model_path(model)))
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self.has_ball = model == "ball"
        substeps = control_period / self.model.opt.timestep
        if substeps < 1 or abs(substeps - round(substeps)) > 1e-9:
            raise ValueError(
                f"control_period {control_period} s is not a whole multiple of the physics "
                f"timestep {self.model.opt.timestep} s"
            )
        self.substeps = round(substeps)
        self.control_period = control_period
        joints = [self.model.joint(name) for name in JOINT_NAMES]
        self._qadr = np.array([j.qposadr[0] for j in joints])
        self._vadr = np.array([j.dofadr[0] for j in joints])
        self._tool = self.model.site("tool").id
        self._ball = self.model.site("ball").id if self.has_ball else -1
        if torque_limits is not None:
            limits = np.asarray(torque_limits, dtype=float)
            self.model.actuator_ctrlrange[:] = np.stack([-limits, limits], axis=1)
        if joint_damping is not None:
            self.model.dof_damping[self._vadr] = np.asarray(joint_damping, dtype=float)
        if joint_friction is not None:  # Coulomb friction [N m], MuJoCo's frictionloss
            self.model.dof_frictionloss[self._vadr] = np.asarray(joint_friction, dtype=float)
        if self.has_ball:
            if not (math.isfinite(string_damping) and string_damping >= 0):
                raise ValueError(f"string_damping must be finite and >= 0, got {string_damping}")
            adr = self.model.joint("string").dofadr[0]
            self.model.dof_damping[adr : adr + 3] = string_damping
        self.torque_limits = self.model.actuator_ctrlrange[:, 1].copy()
        self.applied_torque = np.zeros(7)
        self.reset()

    def reset(self, q0: FloatArray = THETA_REST) -> None:
        """Arm at rest in ``q0``; the ball, if any, hanging straight down at rest."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q0
        if self.has_ball:
            mujoco.mj_kinematics(self.model, self.data)
            flange_rot = self.data.xmat[self.model.body("wam_link7").id].reshape(3, 3)
            up_in_flange = flange_rot.T @ np.array([0.0, 0.0, 1.0])
            adr = self.model.joint("string").qposadr[0]
            self.data.qpos[adr : adr + 4] = _quat_from_z_to(up_in_flange)
        self.applied_torque[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def step(self, torque: FloatArray) -> None:
        """Advance one control period holding ``torque`` [N m] (clamped to the limits)."""
        np.clip(torque, -self.torque_limits, self.torque_limits, out=self.applied_torque)
        self.data.ctrl[:] = self.applied_torque
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)

    def gravity_torque(self) -> FloatArray:
        """Joint torques that hold the arm (and hanging ball) still in the current posture."""
        s = self._scratch
        s.qpos[:] = self.data.qpos
        s.qvel[:] = 0.0
        mujoco.mj_fwdPosition(self.model, s)
        mujoco.mj_rne(self.model, s, 0, s.qfrc_inverse)
        return s.qfrc_inverse[self._vadr].copy()

    def hold_torque(self, damping: FloatArray, stiffness: FloatArray | None = None,
                    posture: FloatArray | None = None) -> FloatArray:
        """Gravity compensation, viscous damping and, with ``stiffness``, a spring to
        ``posture`` (where the hold began): the safe hold when commands stop, a brake rather
        than a coast."""
        tau = self.gravity_torque() - np.asarray(damping) * self.velocities
        if stiffness is not None and posture is not None:
            tau += np.asarray(stiffness) * (np.asarray(posture) - self.positions)
        return tau

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def positions(self) -> FloatArray:
        return self.data.qpos[self._qadr].copy()

    @property
    def velocities(self) -> FloatArray:
        return self.data.qvel[self._vadr].copy()

    def tool_position(self) -> FloatArray:
        """Flange position [m] in ``wam_base``."""
        return self.data.site_xpos[self._tool].copy()

    def ball_position(self) -> FloatArray:
        """Ball centre [m] in ``wam_base`` (ball model only)."""
        if not self.has_ball:
            raise ValueError("this model has no ball")
        return self.data.site_xpos[self._ball].copy()
