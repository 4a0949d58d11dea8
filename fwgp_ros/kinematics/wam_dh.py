"""Barrett WAM 7-DoF forward kinematics from the manual's standard (Spong) DH table.

Frame 0 (``wam_base``) is at the shoulder; the tool point is the origin of frame 7
(the flange). All lengths in metres, angles in radians.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.jit import njit
from fwgp_ros.vector_checks import all_within, finite_within_radius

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


@njit
def dh_forward(table: FloatArray, theta: FloatArray, x: FloatArray, J: FloatArray) -> None:
    """Flange position into x (3,) and, if J has rows, the 3×n Jacobian into J: column i is
    z_{i−1} × (p − o_{i−1}). Frame i is frame i−1 · Rz(θ_i + offset) Tz(d) Tx(a) Rx(α)."""
    R = np.eye(3)
    o = np.zeros(3)
    n = table.shape[0]
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    A = np.empty((3, 3))
    for i in range(n):
        axes[i] = R[:, 2]
        origins[i] = o
        a, alpha, d = table[i, 0], table[i, 1], table[i, 2]
        ct, st = math.cos(theta[i] + table[i, 3]), math.sin(theta[i] + table[i, 3])
        ca, sa = math.cos(alpha), math.sin(alpha)
        A[0, 0], A[0, 1], A[0, 2] = ct, -st * ca, st * sa
        A[1, 0], A[1, 1], A[1, 2] = st, ct * ca, -ct * sa
        A[2, 0], A[2, 1], A[2, 2] = 0.0, sa, ca
        t0, t1, t2 = a * ct, a * st, d
        o_next = np.empty(3)
        for r in range(3):
            o_next[r] = R[r, 0] * t0 + R[r, 1] * t1 + R[r, 2] * t2 + o[r]
        o = o_next
        R = _matmul3(R, A)
    x[:] = o
    if J.shape[0] == 0:
        return
    for i in range(n):
        z, v = axes[i], o - origins[i]
        J[0, i] = z[1] * v[2] - z[2] * v[1]
        J[1, i] = z[2] * v[0] - z[0] * v[2]
        J[2, i] = z[0] * v[1] - z[1] * v[0]


@njit
def _matmul3(R: FloatArray, A: FloatArray) -> FloatArray:
    out = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            out[r, c] = R[r, 0] * A[0, c] + R[r, 1] * A[1, c] + R[r, 2] * A[2, c]
    return out


def _joints(theta: ArrayLike) -> FloatArray:
    theta = np.ascontiguousarray(theta, dtype=float)
    if theta.shape != (7,):
        raise ValueError(f"theta must have shape (7,), got {theta.shape}")
    return theta


def frame_origins(theta: ArrayLike) -> FloatArray:
    """Origins [m] of frames 0…7 in ``wam_base`` (8×3; row 7 is the flange): the arm's
    skeleton, as a viewer draws it. Frame i's origin is the tip of the chain's first i rows."""
    theta = _joints(theta)
    origins = np.empty((len(DH_TABLE) + 1, 3))
    for i in range(len(origins)):
        dh_forward(DH_TABLE[:i], theta, origins[i], _NO_JACOBIAN)
    return origins


def forward_kinematics(theta: ArrayLike) -> FloatArray:
    """Flange position [m] in ``wam_base`` for joint angles ``theta`` (7,)."""
    x = np.empty(3)
    dh_forward(DH_TABLE, _joints(theta), x, _NO_JACOBIAN)
    return x


def position_jacobian(theta: ArrayLike) -> FloatArray:
    """3x7 Jacobian d(flange position)/d(theta)."""
    x, jac = np.empty(3), np.empty((3, 7))
    dh_forward(DH_TABLE, _joints(theta), x, jac)
    return jac


_NO_JACOBIAN = np.empty((0, 7))


# m from the shoulder: every tracked point is within it (the flange reaches 0.91 m, the ball
# hangs 0.21 m beyond); a measured point farther out is a glitch or forged.
POINT_REACH = 1.2

SAMPLE_LIMIT_SLACK = 0.05  # rad: a sample this far outside a joint limit is a sensor glitch
_SAMPLE_LOWER = JOINT_LOWER - SAMPLE_LIMIT_SLACK
_SAMPLE_UPPER = JOINT_UPPER + SAMPLE_LIMIT_SLACK


def plausible_joints(theta: np.ndarray) -> bool:
    """Whether a measured posture can be learned from (the arm cannot be far past a stop)."""
    return all_within(np.asarray(theta, dtype=float), _SAMPLE_LOWER, _SAMPLE_UPPER)


def plausible_point(x: np.ndarray) -> bool:
    """Whether a measured point can be learned from: finite and within :data:`POINT_REACH`."""
    return finite_within_radius(np.asarray(x, dtype=float), POINT_REACH)
