"""The learner's and the FWGP IK's rules per sample and period, which the nodes and the headless
runner share (``OnlineLearner``, ``FwgpSolver``); that both run them alike: test_parity.py."""

from __future__ import annotations

import numpy as np
import pytest
from test_outlier_gate import OFFSET, small_model

from fwgp_ros import builders
from fwgp_ros.ik.fwgp_solver import FwgpSolver, prepared
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST, forward_kinematics
from fwgp_ros.models.online_learner import UNTRAINED_STAMP, Learnt, OnlineLearner
from fwgp_ros.models.outlier_gate import OutlierGate
from fwgp_ros.parameters import resolve
from fwgp_ros.schemas.ik_optimizer import PARAMS as IK_PARAMS


def test_a_snapshot_is_due_every_publish_period_of_sample_time_and_at_once_after_a_restart():
    learner = OnlineLearner(small_model(), OutlierGate(400.0, 5), publish_period=0.02)
    assert learner.sample_stamp == UNTRAINED_STAMP
    x = forward_kinematics(THETA_REST)
    due = [t for t in np.arange(0.0, 0.1, 0.002)
           if learner.learn(t, THETA_REST, x) is Learnt.SNAPSHOT_DUE]
    np.testing.assert_allclose(due, [0.0, 0.02, 0.04, 0.06, 0.08], atol=1e-9)
    assert learner.learn(0.5, THETA_REST, x) is Learnt.SNAPSHOT_DUE  # 0.5 - 0.08 > 0.02
    assert learner.learn(0.002, THETA_REST, x) is Learnt.SNAPSHOT_DUE  # stamps went back
    assert learner.sample_stamp == 0.002 and learner.updates == 52


def test_outliers_are_refused_and_samples_no_arm_gives_are_rejected_unlearnt():
    learner = OnlineLearner(small_model(), OutlierGate(400.0, 5), publish_period=0.02)
    x = forward_kinematics(THETA_REST)
    seen = learner.gp.n_seen
    assert learner.learn(0.0, THETA_REST, x + OFFSET) is Learnt.REFUSED
    assert learner.learn(0.0, THETA_REST, np.array([np.nan, 0.0, 0.0])) is Learnt.REJECTED
    assert learner.learn(0.0, JOINT_UPPER + 1.0, x) is Learnt.REJECTED
    assert learner.rejected == 2 and learner.updates == 0 and learner.gp.n_seen == seen
    assert learner.sample_stamp == UNTRAINED_STAMP and "limits" in learner.last_error


def solver() -> FwgpSolver:
    p = resolve(IK_PARAMS, {}, "test")
    return builders.fwgp_solver(p, 0.002, JOINT_LOWER + p["limit_margin"],
                                JOINT_UPPER - p["limit_margin"])


def test_the_model_in_force_comes_by_stamp_in_lockstep_and_at_once_in_realtime():
    model = prepared(small_model(), 1e-3)
    lockstep = solver()
    lockstep.add_model(1.0, model, by_stamp=True)
    delay = lockstep.delayed.delay
    assert not lockstep.can_act() and not lockstep.model_known(1.0 + delay + 0.01)
    lockstep.take_model(1.0 + delay - 0.002)  # a state before the model's time
    assert not lockstep.can_act()
    lockstep.take_model(1.0 + delay)
    assert lockstep.can_act() and lockstep.basis_size == model[0]
    realtime = solver()
    realtime.add_model(1.0, model, by_stamp=False)
    assert realtime.can_act()


def test_a_model_not_finite_at_the_joints_is_held_until_the_next_one(monkeypatch):
    s = solver()
    s.add_model(0.0, prepared(small_model(), 1e-3), by_stamp=False)
    q = THETA_REST + 0.01
    target = s.solve(forward_kinematics(q), q).theta
    assert np.all(np.isfinite(target)) and s.can_act()

    def not_finite(*_: object) -> None:
        raise ValueError("forward model is not finite at theta_current")
    monkeypatch.setattr(s.ik, "step", not_finite)
    with pytest.raises(ValueError):
        s.solve(forward_kinematics(q), q)
    assert not s.can_act()
    s.add_model(0.02, prepared(small_model(), 1e-3), by_stamp=False)
    assert s.can_act()
