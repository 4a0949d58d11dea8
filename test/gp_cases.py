"""Data for the forward-model tests and the GP bench: a 500 Hz stream of WAM joint configurations
along a smooth periodic path, labelled with the analytic (DH) flange position.

The path is a 1:2 Lissajous figure — a figure eight — in each pair of joints around THETA_REST,
period 4 s like the paper's figure-eight task, amplitudes 0.3–0.5 rad well inside the limits.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.kinematics.wam_dh import THETA_REST, forward_kinematics
from fwgp_ros.models.sogp import SparseOnlineGP

FloatArray = NDArray[np.float64]

RATE = 500.0  # Hz
PERIOD = 4.0  # s
AMPLITUDE = np.array([0.5, 0.3, 0.4, 0.4, 0.5, 0.4, 0.5])  # rad
HARMONIC = np.array([1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 1.0])
PHASE = np.arange(7.0)  # rad


def joint_path(t: FloatArray) -> FloatArray:
    """Joint configurations (N×7) [rad] at times t (N,) [s]."""
    omega = 2.0 * np.pi / PERIOD
    return THETA_REST + AMPLITUDE * np.sin(omega * HARMONIC * np.asarray(t)[:, None] + PHASE)


def flange_positions(thetas: FloatArray) -> FloatArray:
    """DH flange positions (N×3) [m] of joint configurations (N×7)."""
    return np.array([forward_kinematics(theta) for theta in thetas])


def stream(n_samples: int) -> tuple[FloatArray, FloatArray]:
    """The first ``n_samples`` of the 500 Hz stream: joints (N×7) and positions (N×3)."""
    thetas = joint_path(np.arange(n_samples) / RATE)
    return thetas, flange_positions(thetas)


def near_path(rng: np.random.Generator, n: int, offset: float) -> tuple[FloatArray, FloatArray]:
    """n held-out points at random phases of the path, each joint moved by up to ±offset [rad]."""
    thetas = joint_path(rng.uniform(0.0, PERIOD, n)) + rng.uniform(-offset, offset, (n, 7))
    return thetas, flange_positions(thetas)


def learn(model: SparseOnlineGP, thetas: FloatArray, xs: FloatArray) -> SparseOnlineGP:
    """Feed a stream to ``model`` sample by sample, as the learner node does; returns it."""
    for theta, x in zip(thetas, xs, strict=True):
        model.update(theta, x)
    return model
