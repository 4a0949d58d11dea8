"""The learner's mean over a window of sample time (``SampleAverage``): what it removes, what it
keeps, and how it starts afresh."""

from __future__ import annotations

import numpy as np
import pytest
from test_outlier_gate import small_model

from fwgp_ros.kinematics.wam_dh import THETA_REST, forward_kinematics
from fwgp_ros.models.online_learner import Learnt, OnlineLearner
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.models.sample_average import MAX_SAMPLES, MAX_WINDOW, SampleAverage

PERIOD = 0.002  # s between samples, the pipeline's
SWING_PERIOD = 0.9  # s: the window, 450 samples


def means(average: SampleAverage, t: np.ndarray, theta: np.ndarray,
          x: np.ndarray) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    out = [(s, average.add(s, a, b)) for s, a, b in zip(t, theta, x)]
    return (np.array([s for s, m in out if m is not None]),
            [m for _, m in out if m is not None])


def test_a_window_of_zero_passes_every_sample_on() -> None:
    average = SampleAverage(0.0)
    theta, x = THETA_REST, forward_kinematics(THETA_REST)
    assert average.add(0.0, theta, x) == (theta, x)


def test_the_mean_over_one_swing_period_holds_no_swing_and_keeps_slow_motion() -> None:
    t = np.round(np.arange(0.0, 5.0, PERIOD), 9)
    slow = 0.05 * t  # a ramp, what the model is for
    swing = 0.03 * np.sin(2 * np.pi * t / SWING_PERIOD + 0.4)
    theta = np.tile(THETA_REST, (t.size, 1)) + slow[:, None]
    x = np.column_stack([slow + swing, 2 * slow - swing, np.zeros_like(t)])
    stamps, out = means(SampleAverage(SWING_PERIOD), t, theta, x)
    # the first mean once the window spans 0.9 s; its samples are centred 0.449 s back
    assert stamps[0] == pytest.approx(SWING_PERIOD)
    lag = (SWING_PERIOD - PERIOD) / 2
    x_mean = np.array([m[1] for m in out])
    np.testing.assert_allclose(x_mean[:, 0], 0.05 * (stamps - lag), atol=1e-12)
    np.testing.assert_allclose(x_mean[:, 1], 0.1 * (stamps - lag), atol=1e-12)
    theta_mean = np.array([m[0] for m in out])
    np.testing.assert_allclose(theta_mean - THETA_REST,
                               np.tile(0.05 * (stamps - lag), (7, 1)).T, atol=1e-12)


def test_stamps_that_go_back_or_a_gap_longer_than_the_window_start_it_afresh() -> None:
    average = SampleAverage(0.01)  # five samples
    theta, x = THETA_REST, forward_kinematics(THETA_REST)
    assert [average.add(k * PERIOD, theta, x) is None for k in range(7)] == [
        True] * 5 + [False] * 2
    assert average.add(0.004, theta, x) is None and average.restarts == 1  # went back
    assert average.add(1.0, theta, x) is None and average.restarts == 2  # a 1 s gap
    with pytest.raises(ValueError, match="window"):
        SampleAverage(-1.0)


def test_a_window_shorter_than_the_samples_spacing_is_each_sample_and_memory_is_bounded() -> None:
    theta, x = THETA_REST, forward_kinematics(THETA_REST)
    short = SampleAverage(0.001)
    assert short.add(0.0, theta, x) is None
    mean = short.add(PERIOD, theta + 0.1, x)
    assert mean is not None  # the newest alone
    np.testing.assert_allclose(mean[0], theta + 0.1, atol=1e-15)
    flood = SampleAverage(MAX_WINDOW)  # a publisher at 1 MHz: the newest MAX_SAMPLES kept
    for k in range(3 * MAX_SAMPLES):
        flood.add(k * 1e-6, theta, x)
    assert len(flood.samples) == MAX_SAMPLES
    with pytest.raises(ValueError):  # a θ of another length never enters the mean
        flood.add(1.0, theta[:6], x)
    assert len(flood.samples) == MAX_SAMPLES and flood.theta_sum.shape == (7,)


def test_the_learner_learns_nothing_until_the_window_is_full_then_the_means() -> None:
    learner = OnlineLearner(small_model(), OutlierGate(400.0, 5), publish_period=0.006,
                            average=SampleAverage(0.01))
    seen = learner.gp.n_seen
    x = forward_kinematics(THETA_REST)
    results = [learner.learn(k * PERIOD, THETA_REST, x) for k in range(8)]
    # its snapshots stay on their schedule of sample time while the mean fills (a lockstep
    # IK waits for each)
    due, averaging, learnt = Learnt.SNAPSHOT_DUE, Learnt.AVERAGING, Learnt.LEARNT
    assert results == [due, averaging, averaging, due, averaging, learnt, due, learnt]
    assert learner.updates == 3 and learner.gp.n_seen == seen + 3
    assert learner.sample_stamp == 7 * PERIOD
    # a sample no arm gives is rejected before it can enter the mean
    assert learner.learn(8 * PERIOD, THETA_REST, np.full(3, np.nan)) is Learnt.REJECTED
    assert len(learner.average.samples) == 5


def test_learning_a_bag_offline_counts_only_the_means_learnt() -> None:
    from fwgp_ros.experiments.learn_offline import Counts, learn

    learner = OnlineLearner(small_model(), OutlierGate(400.0, 5), publish_period=0.006,
                            average=SampleAverage(0.01))
    x = forward_kinematics(THETA_REST)
    pairs = [((0, k * 2_000_000), THETA_REST, x) for k in range(8)]  # (sec, nanosec) stamps
    counts = Counts()
    learn(learner, iter(pairs), counts)
    assert counts.updates == learner.updates == 3


def test_a_pair_half_a_swing_period_apart_holds_no_swing_and_more_of_a_faster_motion() -> None:
    t = np.round(np.arange(0.0, 5.0, PERIOD), 9)
    swing = 0.03 * np.sin(2 * np.pi * t / SWING_PERIOD + 0.4)
    orbit = 0.2 * np.sin(2 * np.pi * t / 0.62)  # the fast circle, 1.61 Hz
    theta = np.tile(THETA_REST, (t.size, 1))
    x = np.column_stack([swing, orbit, np.zeros_like(t)])
    stamps, out = means(SampleAverage(SWING_PERIOD, pair=True), t, theta, x)
    assert stamps[0] == pytest.approx(SWING_PERIOD / 2)  # full once half the window passed
    x_mean = np.array([m[1] for m in out])
    np.testing.assert_allclose(x_mean[:, 0], 0.0, atol=1e-12)
    kept = abs(np.cos(np.pi * SWING_PERIOD / 2 / 0.62))  # 0.65 of the orbit
    assert np.abs(x_mean[:, 1]).max() == pytest.approx(0.2 * kept, rel=1e-3)
    _, boxcar = means(SampleAverage(SWING_PERIOD), t, theta, x)
    assert np.abs(np.array([m[1] for m in boxcar])[:, 1]).max() < 0.25 * 0.2  # the mean: 22 %
