"""Cases shared by the forward-model tests and the GP bench.

- A 500 Hz stream of WAM joint configurations along a smooth periodic path, labelled with the
  analytic (DH) flange position. The path is a 1:2 Lissajous figure — a figure eight — in each
  pair of joints around THETA_REST, period 4 s like the paper's figure-eight task, amplitudes
  0.3–0.5 rad, well inside the limits.
- Inversion problems "from θ_current near a solution": x_d = g(θ*), θ* = θ_current + U(±0.05 rad).
- The reference inversion, scipy.optimize.minimize(method="CG") on the same F and ∇F.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import ForwardModel
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST, forward_kinematics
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


@dataclass(frozen=True)
class Problem:
    """Invert at ``x_desired`` = g(``theta_star``) starting from ``theta_current``."""

    theta_current: FloatArray
    theta_star: FloatArray
    x_desired: FloatArray


def problems(
    rng: np.random.Generator,
    n: int,
    starts: Callable[[np.random.Generator, int], FloatArray],
    forward: Callable[[FloatArray], FloatArray],
    perturbation: float = 0.05,
) -> list[Problem]:
    """n problems, θ_current from ``starts``, θ* = θ_current + U(±perturbation), both in limits."""
    lower, upper = JOINT_LOWER + 0.05, JOINT_UPPER - 0.05
    current = np.clip(starts(rng, n), lower, upper)
    star = np.clip(current + rng.uniform(-perturbation, perturbation, current.shape), lower, upper)
    return [Problem(c, s, forward(s)) for c, s in zip(current, star, strict=True)]


def around_rest(rng: np.random.Generator, n: int) -> FloatArray:
    """Starting postures THETA_REST + U(±0.8 rad): varied, all on the elbow-up branch."""
    return THETA_REST + rng.uniform(-0.8, 0.8, (n, 7))


def on_path(rng: np.random.Generator, n: int) -> FloatArray:
    """Starting postures on the learning path, where a learnt model is meaningful."""
    return joint_path(rng.uniform(0.0, PERIOD, n))


class _ReachedError(Exception):
    """Raised inside scipy's objective to stop it once the tolerance is reached."""


def scipy_cg(model: ForwardModel, problem: Problem, tol: float, lam: float = 1e-5) -> int:
    """Evaluations scipy's CG needs until it first *evaluates* a point with residual ≤ tol —
    generous to scipy, whose own stopping test would come later; its nfev if it never does."""
    count = 0

    def fun(theta: FloatArray) -> tuple[float, FloatArray]:
        nonlocal count
        count += 1
        x, J = model(theta)
        r = problem.x_desired - x
        dt = theta - THETA_REST
        if r @ r <= tol * tol:
            raise _ReachedError
        return r @ r + 0.5 * lam * (dt @ dt), lam * dt - 2.0 * (r @ J)

    try:
        scipy.optimize.minimize(fun, problem.theta_current, jac=True, method="CG")
    except _ReachedError:
        pass
    return count


def assert_identical(a: SparseOnlineGP, b: SparseOnlineGP, thetas: np.ndarray) -> None:
    """Every array of the two models and every prediction at ``thetas`` equal, bit for bit."""
    state_a, state_b = a.state(), b.state()
    assert state_a.keys() == state_b.keys()
    for key in state_a:
        assert np.array_equal(state_a[key], state_b[key]), key
    for name in ("basis", "alpha", "C", "Q"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for pa, pb in zip(a.predict_batch(thetas), b.predict_batch(thetas), strict=True):
        assert np.array_equal(pa, pb)
    for theta in thetas:
        for call in ("predict", "mean_and_jacobian", "predict_with_gradients"):
            for va, vb in zip(getattr(a, call)(theta), getattr(b, call)(theta), strict=True):
                assert np.array_equal(va, vb), call
