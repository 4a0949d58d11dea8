"""The target correction learns a repeated path's systematic error and nothing else."""

from __future__ import annotations

import numpy as np

from fwgp_ros.ik.target_correction import MAX_CELLS, TargetCorrection
from fwgp_ros.timing import StampedHistory

PERIOD = 0.62
DT = 0.002


def circle(t: float) -> np.ndarray:
    phase = 2 * np.pi * t / PERIOD
    return np.array([0.55 + 0.2 * np.cos(phase), 0.2 * np.sin(phase), 0.05])


class Fed:
    """A correction fed as the IK feeds it: each measured point with the desired point in
    force at its stamp."""

    def __init__(self, correction: TargetCorrection) -> None:
        self.correction = correction
        self.desired = StampedHistory()

    def step(self, t: float, desired: np.ndarray, plant) -> np.ndarray:
        self.desired.add(t, desired)
        reached = plant(self.correction.corrected(desired))
        self.measured(t, reached)
        return reached

    def measured(self, t: float, x: np.ndarray) -> None:
        self.correction.measured(t, x, self.desired.value_at(t))


def run(correction: TargetCorrection, plant, turns: int) -> float:
    """A plant that lands at ``plant(aim)``; the RMSE over the last turn [m]."""
    fed = Fed(correction)
    errors = []
    steps = round(turns * PERIOD / DT)
    for k in range(steps):
        t = k * DT
        desired = circle(t)
        reached = fed.step(t, desired, plant)
        if k >= steps - round(PERIOD / DT):
            errors.append(np.linalg.norm(desired - reached))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_a_repeated_path_missed_by_a_constant_scale_is_corrected_within_a_cell_s_resolution():
    """The fast ball circle's failure, in kind: the tracked point circles 10 % too wide."""
    def too_wide(aim: np.ndarray) -> np.ndarray:
        return np.array([0.55, 0.0, 0.05]) + 1.1 * (aim - np.array([0.55, 0.0, 0.05]))

    assert run(TargetCorrection(0.0, 0.01, 0.1, 0.1), too_wide, 100) > 0.019
    corrected = TargetCorrection(0.2, 0.01, 0.1, 0.1)
    assert run(corrected, too_wide, 100) < 0.004  # a 1 cm cell's step, times 1.1
    assert 100 < corrected.figures()["correction_cells"] < 400


def test_errors_above_the_gate_teach_nothing_and_the_correction_stays_within_its_limit():
    far = TargetCorrection(0.5, 0.01, 0.1, 0.1)
    run(far, lambda aim: aim + np.array([0.0, 0.0, 0.3]), 5)
    assert far.figures()["correction_cells"] == 0 and far.figures()["correction_gated"] > 0
    near = TargetCorrection(0.5, 0.01, 0.1, 0.03)
    run(near, lambda aim: aim + np.array([0.0, 0.0, 0.08]), 20)
    assert 0.029 < near.figures()["correction_max_m"] <= 0.03 + 1e-12


def test_a_flood_of_desired_points_cannot_grow_the_correction_without_bound():
    correction = TargetCorrection(0.1, 0.01, 0.1, 0.1)
    rng = np.random.default_rng(0)
    for k, x in enumerate(rng.uniform(-0.8, 0.8, (3 * MAX_CELLS, 3))):
        correction.measured(k, x + 0.01, x)
    assert correction.figures()["correction_cells"] == MAX_CELLS


def test_a_measured_point_is_paired_with_the_desired_point_for_its_time():
    fed = Fed(TargetCorrection(1.0, 0.01, 0.1, 0.1))
    a, b = np.array([0.5, 0.0, 0.2]), np.array([0.6, 0.0, 0.2])
    fed.desired.add(1.0, a)
    fed.desired.add(1.002, b)  # for the next state: not this one's
    fed.measured(1.0, a - 0.005)
    fed.measured(1.002, b)  # ends a's visit
    np.testing.assert_allclose(fed.correction.corrected(a), a + 0.005)
    np.testing.assert_array_equal(fed.correction.corrected(b), b)


def test_stamps_that_go_back_start_a_new_timeline_and_keep_what_was_learnt():
    fed = Fed(TargetCorrection(1.0, 0.01, 0.1, 0.1))
    correction = fed.correction
    a, b = np.array([0.5, 0.0, 0.2]), np.array([0.6, 0.0, 0.2])
    for t, x in ((5.0, a), (5.002, b)):
        fed.desired.add(t, x)
        fed.measured(t, x - 0.004)
    learnt = correction.corrected(a).copy()
    fed.desired.add(0.0, b)  # the source restarted: 0.0 pairs with b, not with a's 5.0
    fed.measured(0.0, b)  # the visit of b in progress is dropped, not mixed with this
    fed.desired.add(0.002, a)
    fed.measured(0.002, a)  # ends the new visit of b: its mean error 0
    np.testing.assert_array_equal(correction.corrected(a), learnt)
    np.testing.assert_array_equal(correction.corrected(b), b)
