"""The IK's target handling: rate limit, the excitation while the model cannot reach its target,
and the catch-up limit (docs/generalisation.md)."""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.ik.cg_inverse import CGInverse
from fwgp_ros.ik.rate_limited import RateLimitedIK
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST

PERIOD = 0.002
A = np.array([[0.5, 0.2, 0.0, 0.1, 0.0, 0.05, 0.0],
              [0.0, 0.4, 0.3, 0.0, 0.1, 0.0, 0.0],
              [0.1, 0.0, 0.2, 0.5, 0.0, 0.1, 0.0]])  # J7 moves nothing, as on the WAM


def linear(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = A θ: a model CG inverts exactly."""
    return A @ theta, A.copy()


def make(**kwargs: float) -> RateLimitedIK:
    solver = CGInverse(lam=0.0, max_evals=50, tol=1e-9)
    return RateLimitedIK(solver, np.full(7, 1.0 * PERIOD), JOINT_LOWER, JOINT_UPPER, PERIOD,
                         seed=3, **kwargs)


def test_a_reachable_target_is_approached_without_excitation_at_the_rate_limit() -> None:
    ik = make(catch_up_speed=np.inf)
    q = THETA_REST.copy()
    x_d = A @ q + np.array([0.01, 0.0, 0.0])  # reachable: the model's residual is 0
    ik.step(linear, x_d, q)
    assert ik.excited_steps == 0
    assert np.abs(ik.target - q).max() == pytest.approx(1.0 * PERIOD)  # one period at 1 rad/s


@pytest.mark.parametrize("share", [0.0, 0.5, 2.0])
def test_the_rate_limit_scales_with_the_periods_a_target_covers(share: float) -> None:
    """Realtime targets cover their stamps' step (jittered, or two periods after a tick that
    published nothing): the step is that many periods' at the speed limit."""
    ik = make(catch_up_speed=np.inf)
    q = THETA_REST.copy()
    ik.step(linear, A @ q + np.array([0.01, 0.0, 0.0]), q, share=share)
    assert np.abs(ik.target - q).max() == pytest.approx(share * 1.0 * PERIOD, abs=1e-15)


@pytest.mark.parametrize(("x_desired", "std"), [
    ([0.02, 0.0, 0.0], 0.02),  # residual twice exploration_residual: exploration_std
    ([0.03, 0.0, 0.0], 0.04),  # three times: twice the std
    ([0.5, 0.5, 0.5], 0.06),  # far: exploration_max_gain (3) times the std
])
def test_an_unreachable_target_is_explored_in_proportion_to_the_residual_without_random_walk(
    x_desired: list[float], std: float
) -> None:
    """A model that cannot reach x_d: the target carries the excitation, whose std grows with
    the model's residual, and the nominal target does not drift with it (the next inversion
    starts from the joints minus the excitation)."""
    ik = make(exploration_std=0.02, exploration_tau=0.2, exploration_residual=0.01,
              exploration_max_gain=3.0, catch_up_speed=np.inf)

    def flat(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.zeros((3, 7))  # a model with no gradient: CG cannot move

    q = THETA_REST.copy()
    offsets = []
    for _ in range(20000):  # 40 s, 200 correlation times
        ik.step(flat, np.array(x_desired), q)
        q = ik.target.copy()  # the arm follows its target exactly (the ideal world)
        offsets.append(q - THETA_REST)
    x = np.array(offsets[2000:])
    assert ik.excited_steps == 20000
    print(f"excitation std {x.std(axis=0).round(4)}, mean {x.mean(axis=0).round(4)}")
    assert np.all(np.abs(x.std(axis=0) - std) < 0.3 * std)
    assert np.abs(x.mean(axis=0)).max() < 0.5 * std  # no random walk away from the start


def test_the_target_moves_the_point_no_faster_than_the_path_plus_the_catch_up_speed() -> None:
    ik = make(exploration_std=0.0, catch_up_speed=0.1)
    q = THETA_REST.copy()
    x_d = A @ q + np.array([0.3, -0.2, 0.1])  # far: the rate limit alone would allow more
    moved = []
    for _ in range(50):
        before = A @ ik.hold(q)
        ik.step(linear, x_d, q)
        moved.append(np.linalg.norm(A @ ik.target - before))
        q = ik.target.copy()
    assert max(moved) == pytest.approx(0.1 * PERIOD, rel=1e-6)  # x_d still: 0.1 m/s


@pytest.mark.parametrize(("name", "value"), [("exploration_std", -0.1),
                                             ("exploration_tau", 0.0),
                                             ("exploration_residual", 0.0),
                                             ("exploration_max_gain", 0.5)])
def test_bad_excitation_settings_are_refused(name: str, value: float) -> None:
    with pytest.raises(ValueError, match="exploration"):
        make(**{name: value})


def test_the_excitation_noise_drawn_in_blocks_is_the_per_period_sequence_of_its_seed() -> None:
    """Blocks only save the generator's per-call cost: a run is the same as with one draw a
    period, across block boundaries."""
    ik = make()  # seed 3
    rng = np.random.default_rng(3)
    for _ in range(1201):  # past two block boundaries
        assert np.array_equal(ik.white_noise.draw(), rng.standard_normal(7))


def _not_finite(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.full(3, np.nan), np.full((3, 7), np.nan)


def _raising(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    raise RuntimeError("the model's own failure")


def _far(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A model whose every point is 1 m out along each axis: nothing near is in its reach."""
    return np.full(3, 1.0), np.zeros((3, 7))


@pytest.mark.parametrize(("model", "error"), [(_not_finite, ValueError),
                                              (_raising, RuntimeError)])
def test_a_step_whose_model_fails_changes_no_state_and_takes_no_noise_draw(
    model: object, error: type[Exception]
) -> None:
    """A failed step (the model not finite at the joints, or raising) leaves the IK as the
    hold it began with left it: the next steps are those of an IK that never saw it, the
    excitation's noise included (an unreachable target, so the excitation acts), and the
    catch-up's previous desired point is not the failed step's."""
    failed, twin = make(catch_up_speed=0.1), make(catch_up_speed=0.1)
    q = THETA_REST.copy()
    x_d = np.zeros(3)
    with pytest.raises(error):
        failed.step(model, x_d + 0.5, q)  # type: ignore[arg-type]
    for _ in range(30):
        failed.step(_far, x_d, q)
        twin.step(_far, x_d, q)
        assert np.array_equal(failed.target, twin.target)
        q = twin.target.copy()
    assert failed.excited_steps == twin.excited_steps == 30
