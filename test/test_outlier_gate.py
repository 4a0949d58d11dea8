"""The learner's outlier test: a wild sample changes nothing, a persistent change is learned."""

from __future__ import annotations

import numpy as np
from gp_cases import assert_identical

from fwgp_ros.kinematics.wam_dh import THETA_REST, forward_kinematics
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.models.sogp import SparseOnlineGP

OFFSET = np.array([-0.5, 0.0, 0.0])  # m: farther than the ball can swing


def small_model() -> SparseOnlineGP:
    """The figure eight's GP after 300 samples within 0.1 rad of the rest posture: sure there,
    unsure elsewhere."""
    gp = SparseOnlineGP(7, 3, SquaredExponential(1.0, 0.7), noise_var=1e-4, eps_tol=1e-2,
                        max_size=25)
    rng = np.random.default_rng(0)
    for _ in range(300):
        theta = THETA_REST + rng.uniform(-0.1, 0.1, 7)
        gp.update(theta, forward_kinematics(theta))
    assert gp.predict(THETA_REST)[1] < 5e-4  # 400 × (σ_n² + σ²) < 0.5²: the offset is wild
    return gp


def test_a_wild_sample_where_the_model_is_sure_changes_nothing() -> None:
    gp, twin = small_model(), small_model()
    gate = OutlierGate(400.0, persist=5)
    x = forward_kinematics(THETA_REST)
    assert not gate.learn(gp, THETA_REST, x + OFFSET)
    assert gate.refused == 1
    assert_identical(gp, twin, THETA_REST[None, :])  # not one array changed, n_seen included
    assert gate.learn(gp, THETA_REST, x)  # a plausible one is learned
    far = THETA_REST + 1.5  # where the model is unsure: learned, however far off
    assert OutlierGate(400.0, 5).learn(small_model(), far, forward_kinematics(far) + OFFSET)


def test_a_change_that_persists_is_learned_after_persist_refusals() -> None:
    gp = small_model()
    gate = OutlierGate(400.0, persist=50)
    x = forward_kinematics(THETA_REST) + OFFSET
    learned = [gate.learn(gp, THETA_REST, x) for _ in range(600)]
    assert learned[:100] == [False] * 50 + [True] * 50  # refused 50 in a row, then learned 50
    mu, _ = gp.predict(THETA_REST)
    assert np.linalg.norm(mu - x) < 0.1, (np.linalg.norm(mu - x), gate.reopened)
    assert gate.learn(gp, THETA_REST, x)  # the new world is the model's now
    off = OutlierGate(0.0, persist=1)  # chi2 = 0: learn everything
    assert off.learn(small_model(), THETA_REST, x) and off.refused == 0


def test_scattered_refusals_never_open_the_test() -> None:
    """A forger's wild pairs in every direction (or alternating offsets): however many in a row,
    they are no steady change and the model stays as it was."""
    gp, twin = small_model(), small_model()
    gate = OutlierGate(400.0, persist=50)
    x = forward_kinematics(THETA_REST)
    rng = np.random.default_rng(1)
    directions = rng.normal(size=(1000, 3))
    wild = x + 0.5 * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    flipped = [x + (OFFSET if i % 2 else -OFFSET) for i in range(1000)]
    assert not any(gate.learn(gp, THETA_REST, w) for w in [*wild, *flipped])
    assert gate.reopened == 0 and gate.refused == 2000
    assert_identical(gp, twin, THETA_REST[None, :])


def test_while_a_shift_is_learned_wild_samples_stay_refused() -> None:
    gp = small_model()
    gate = OutlierGate(400.0, persist=50)
    x = forward_kinematics(THETA_REST) + OFFSET
    for _ in range(50):
        assert not gate.learn(gp, THETA_REST, x)
    assert gate.reopened == 1
    assert not gate.learn(gp, THETA_REST, x + np.array([0.0, 0.6, 0.0]))  # wild in the window
    assert gate.learn(gp, THETA_REST, x)  # the shift itself is learned
