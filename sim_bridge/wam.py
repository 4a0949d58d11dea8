"""MuJoCo WAM wrapper: the physics behind ``wam_sim`` and the headless runner (no ROS here)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, MAX_JOINT_SPEED, THETA_REST
from fwgp_ros.share import models_dir
from fwgp_ros.vector_checks import largest_ratio
from sim_bridge.mjcf import STRING_DAMPING

FloatArray = NDArray[np.float64]

MODEL_FILES = {"end_effector": "wam7.xml", "ball": "wam7_ball.xml"}
CONTROL_PERIOD = 0.002  # s, 500 Hz
# A period whose predicted end speed reaches this fraction of a limit is stepped with the
# drives' speed limiting (the prediction is approximate: a margin).
SPEED_GUARD = 0.8
# The drives' speed limits [rad/s]: 2 × the planning speeds the IK and the controller keep to.
# Tracking overshoots those (J7, the flange's roll, past 1.5× while the ball swings: at 1.5× the
# drives acted in normal learning and the slow ball's seed 0 ended at 32.5 mm instead of
# 7.6 mm), so the envelope sits above them and never acts in normal motion (docs/robot.md).
DRIVE_SPEED_LIMITS = 2.0 * MAX_JOINT_SPEED


@njit
def _within(qvel: FloatArray, qacc: FloatArray, change: FloatArray, period: float,
            guard: FloatArray) -> bool:
    """Whether every arm joint ends the period below ``guard`` at the predicted acceleration."""
    for i in range(guard.shape[0]):
        if abs(qvel[i] + period * (qacc[i] + change[i])) >= guard[i]:
            return False
    return True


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

    **Safety envelope**, as the WAM's drives and stops provide it, whatever torque arrives:
    the joint stops are stiff (MJCF ``solreflimit``, 2 ms), and the drives hold every joint
    within ``speed_limits`` (default :data:`DRIVE_SPEED_LIMITS`). When a period's torque would
    take a joint past its speed limit (predicted from the last accelerations), the period is
    stepped sub-step by sub-step and the torque changed, through the arm's exact inertia with
    the ball left free, so that the limited joints' accelerations just stop at the limit
    (docs/robot.md has the measured envelope). What no prediction sees (a joint hitting its
    stiff stop whips a light neighbour within a sub-step) the drives' hard cap takes: a speed
    beyond the limit after a step is set to the limit, so no state the simulator reports has a
    joint faster than it. In normal motion nothing comes near a limit and the physics is the
    plain step. :attr:`speed_limited_steps` counts the periods the drives limited by torque,
    :attr:`speed_capped_steps` the steps the cap acted in.
    """

    def __init__(
        self,
        model: str = "end_effector",
        control_period: float = CONTROL_PERIOD,
        torque_limits: FloatArray | None = None,
        joint_damping: FloatArray | None = None,
        joint_friction: FloatArray | None = None,
        string_damping: float = STRING_DAMPING,
        speed_limits: FloatArray = DRIVE_SPEED_LIMITS,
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
        self.speed_limits = np.asarray(speed_limits, dtype=float)
        if self.speed_limits.shape != (7,) or not (self.speed_limits > 0).all():
            raise ValueError(f"speed_limits must be 7 values > 0, got {speed_limits}")
        if not (np.array_equal(self._vadr, np.arange(7))
                and np.array_equal(self._qadr, np.arange(7))):
            raise ValueError("the arm's joints must be the model's first seven dofs")
        self._dtau = np.zeros((1, self.model.nv))
        self._dqacc = np.zeros((1, self.model.nv))
        # The envelope's solver, imported by the simulator, not with the module: every node
        # imports this one for its model path, and scipy.optimize is a tenth of a start-up.
        from scipy.optimize import lsq_linear

        self._lsq_linear = lsq_linear
        # views into the data's buffers, valid for its life: a read through ``self.data``
        # makes a new array object each time, a third of what a period's reads cost
        self._qacc, self._qvel = self.data.qacc, self.data.qvel
        self._arm_q, self._arm_qd = self.data.qpos[:7], self.data.qvel[:7]
        self._tool_xpos = self.data.site_xpos[self._tool]
        self._ball_xpos = self.data.site_xpos[self._ball] if self.has_ball else None
        self._guard = SPEED_GUARD * self.speed_limits
        _within(self._qvel, self._qacc, self._dqacc[0], control_period, self._guard)  # compile now
        largest_ratio(self._qvel, self.speed_limits)
        self._lower = -self.torque_limits
        self._others = np.setdiff1d(np.arange(self.model.nv), self._vadr)  # the ball's dofs
        self._full_m = np.zeros((self.model.nv, self.model.nv))
        self.applied_torque = np.zeros(7)
        self.speed_limited_steps = 0
        self.speed_capped_steps = 0  # sub-steps or periods the hard cap acted in
        self.fastest_before_cap = 0.0  # the largest speed / limit it met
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
        """Advance one control period holding ``torque`` [N m] (clamped to the limits, and
        changed where the drives must hold a joint within its speed limit)."""
        d, change = self.data, self._dtau[0, :7]
        change[:] = d.ctrl
        np.minimum(np.maximum(torque, self._lower), self.torque_limits, out=self.applied_torque)
        d.ctrl[:] = self.applied_torque
        # The accelerations this torque gives: the last step's plus M⁻¹ times the change
        # (the factorised M of the last step; the coupling matters: a wrist joint's torque
        # whips the light J7 around). Views, buffers and one compiled check: every period.
        np.subtract(self.applied_torque, change, out=change)
        mujoco.mj_solveM(self.model, d, self._dqacc, self._dtau)
        if _within(self._qvel, self._qacc, self._dqacc[0], self.control_period, self._guard):
            mujoco.mj_step(self.model, d, nstep=self.substeps)
            self._cap_speeds()  # what no prediction sees: a stop's impulse whips a neighbour
        else:
            limited = False
            for _ in range(self.substeps):
                limited |= self._limit_speed()
                mujoco.mj_step(self.model, d)
                self._cap_speeds()
            self.speed_limited_steps += limited
            self.applied_torque[:] = d.ctrl
        # mj_step computes positions before it integrates: without this the tool and the
        # ball would be those of one sub-step ago (0.5 ms; 0.05 mm at 0.1 m/s), inconsistent
        # with the joints, in every pair the learner learns from and every error measured.
        mujoco.mj_kinematics(self.model, d)

    def _cap_speeds(self) -> None:
        """The drives' hard cap: an arm joint beyond its speed limit is set to the limit, by an
        impulse that leaves the ball's dofs their momentum (M_oa Δq̇_a + M_oo Δq̇_o = 0)."""
        fastest = largest_ratio(self._qvel, self.speed_limits)
        if fastest <= 1.0:
            return
        self.speed_capped_steps += 1
        self.fastest_before_cap = max(self.fastest_before_cap, fastest)
        a, o, qvel = self._vadr, self._others, self._qvel
        change = np.clip(qvel[a], -self.speed_limits, self.speed_limits) - qvel[a]
        qvel[a] += change
        if o.size:
            mujoco.mj_fullM(self.model, self.data, self._full_m)
            qvel[o] -= np.linalg.solve(self._full_m[np.ix_(o, o)],
                                       self._full_m[np.ix_(o, a)] @ change)

    def _limit_speed(self) -> bool:
        """Change ``ctrl`` so that no joint ends the next sub-step beyond its speed limit;
        whether it had to."""
        m, d = self.model, self.data
        d.ctrl[:] = self.applied_torque
        mujoco.mj_forward(m, d)
        h, v = m.opt.timestep, self.speed_limits
        qd, qacc = d.qvel[self._vadr], d.qacc[self._vadr]
        lowest, highest = (-v - qd) / h, (v - qd) / h  # the accelerations the limits allow
        wanted = np.clip(qacc, lowest, highest)
        if np.array_equal(wanted, qacc):
            return False
        # The arm's inertia with the ball's dofs free (their torque is 0): the Schur complement.
        mujoco.mj_fullM(m, d, self._full_m)
        a, o = self._vadr, self._others
        inertia = self._full_m[np.ix_(a, a)]
        if o.size:
            coupling = self._full_m[np.ix_(a, o)]
            inertia = inertia - coupling @ np.linalg.solve(self._full_m[np.ix_(o, o)], coupling.T)
        d.ctrl[:] = np.clip(self.applied_torque + inertia @ (wanted - qacc),
                            -self.torque_limits, self.torque_limits)
        self._dtau[0, a] = d.ctrl - self.applied_torque
        mujoco.mj_solveM(m, d, self._dqacc, self._dtau)
        reached = qacc + self._dqacc[0, a]
        missed = (reached < lowest - 1e-9) | (reached > highest + 1e-9)
        if missed.any():
            # A joint out of torque while the others' torques drive it on: the torques, within
            # their limits, whose accelerations come nearest the wanted ones (least squares),
            # each miss weighed as the fraction of its speed limit it costs; the joints that
            # were within their limits may give way (weight 1 %).
            weight = (np.where(missed, 1.0, 0.01) * h / v)[:, None]
            response = np.linalg.inv(inertia)  # arm accelerations per arm torque
            fit = self._lsq_linear(weight * response, weight[:, 0] * (wanted - qacc),
                                   bounds=(-self.torque_limits - self.applied_torque,
                                           self.torque_limits - self.applied_torque))
            d.ctrl[:] = np.clip(self.applied_torque + fit.x, -self.torque_limits,
                                self.torque_limits)
        return True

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
        return self._arm_q.copy()  # the arm's joints come first (checked at init)

    @property
    def velocities(self) -> FloatArray:
        return self._arm_qd.copy()

    def tool_position(self) -> FloatArray:
        """Flange position [m] in ``wam_base``."""
        return self._tool_xpos.copy()

    def ball_position(self) -> FloatArray:
        """Ball centre [m] in ``wam_base`` (ball model only)."""
        if self._ball_xpos is None:
            raise ValueError("this model has no ball")
        return self._ball_xpos.copy()
