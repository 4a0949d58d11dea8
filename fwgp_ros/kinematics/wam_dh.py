"""Barrett WAM 7-DoF forward kinematics from the manual's standard (Spong) DH table.

Frame 0 (``wam_base``) is at the shoulder; the tool point is the origin of frame 7
(the flange). All lengths in metres, angles in radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

JOINT_NAMES: tuple[str, ...] = tuple(f"wam_j{i}" for i in range(1, 8))

# Rows: a [m], alpha [rad], d [m], theta offset [rad]  (WAM manual table 5).
DH_TABLE: FloatArray = np.array(
    [
        [0.0, -np.pi / 2, 0.0, 0.0],
        [0.0, np.pi / 2, 0.0, 0.0],
        [0.045, -np.pi / 2, 0.55, 0.0],
        [-0.045, np.pi / 2, 0.0, 0.0],
        [0.0, -np.pi / 2, 0.30, 0.0],
        [0.0, np.pi / 2, 0.0, 0.0],
        [0.0, 0.0, 0.06, 0.0],
    ]
)

JOINT_LOWER: FloatArray = np.array([-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0])
JOINT_UPPER: FloatArray = np.array([2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0])

THETA_REST: FloatArray = np.array([0.0, 0.5, 0.0, 1.9, 0.0, 0.0, 0.0])

# Joint speed limits [rad/s] used for planning (OpenRAVE's WAM model; Barrett publishes none).
MAX_JOINT_SPEED: FloatArray = np.array([1.571, 1.047, 2.094, 2.094, 4.189, 4.189, 1.047])


def dh_transform(a: float, alpha: float, d: float, theta: float) -> FloatArray:
    """Homogeneous transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_frames(theta: FloatArray) -> list[FloatArray]:
    """Transforms of frames 0..7 in frame 0 (eight 4x4 matrices)."""
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (7,):
        raise ValueError(f"theta must have shape (7,), got {theta.shape}")
    frames = [np.eye(4)]
    for (a, alpha, d, offset), q in zip(DH_TABLE, theta):
        frames.append(frames[-1] @ dh_transform(a, alpha, d, q + offset))
    return frames


def forward_kinematics(theta: FloatArray) -> FloatArray:
    """Flange position [m] in ``wam_base`` for joint angles ``theta`` (7,)."""
    return link_frames(theta)[-1][:3, 3].copy()


def position_jacobian(theta: FloatArray) -> FloatArray:
    """3x7 Jacobian d(flange position)/d(theta): column i is z_{i-1} x (p - o_{i-1})."""
    frames = link_frames(theta)
    p = frames[-1][:3, 3]
    jac = np.empty((3, 7))
    for i in range(7):
        z, o = frames[i][:3, 2], frames[i][:3, 3]
        jac[:, i] = np.cross(z, p - o)
    return jac


SAMPLE_LIMIT_SLACK = 0.05  # rad: a sample this far outside a joint limit is a sensor glitch


def plausible_joints(theta: np.ndarray) -> bool:
    """Whether a measured posture can be learned from (the arm cannot be far past a stop)."""
    return bool(np.all(theta >= JOINT_LOWER - SAMPLE_LIMIT_SLACK)
                and np.all(theta <= JOINT_UPPER + SAMPLE_LIMIT_SLACK))
