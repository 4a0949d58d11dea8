"""Small pieces between the nodes: stamp pairing, the joint reference, message layouts."""

from __future__ import annotations

import numpy as np
import pytest
from gp_cases import assert_identical, learn, near_path, stream
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from fwgp_ros.control.reference import JointReference
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.pairing import StampPairer
from fwgp_ros.ros.array_blocks import LayoutError, pack, unpack
from fwgp_ros.ros.messages import JointStateDecoder, from_stamp, to_stamp
from fwgp_ros.ros.model_msg import model_to_msg, msg_to_model
from fwgp_ros.timing import LoopStats, StampedHistory


def test_pairs_form_by_equal_stamps_whatever_the_arrival_order() -> None:
    pairer = StampPairer(depth=10)
    assert pairer.add_point((1, 0), np.array([1.0])) is None
    assert pairer.add_joints((2, 0), np.array([2.0])) is None
    stamp, joints, point = pairer.add_joints((1, 0), np.array([10.0]))
    assert stamp == (1, 0) and joints[0] == 10.0 and point[0] == 1.0
    assert pairer.add_point((2, 0), np.array([20.0]))[1][0] == 2.0
    assert pairer.add_point((1, 5), np.array([0.0])) is None  # older than a formed pair
    assert pairer.add_point((3, 0), np.array([0.0])) is None
    assert pairer.add_point((3, 0), np.array([0.0])) is None  # duplicate
    assert pairer.dropped == {"unmatched": 0, "out_of_order": 1, "duplicate": 1}


def test_unmatched_samples_are_dropped_and_counted() -> None:
    pairer = StampPairer(depth=3)
    for i in range(5):
        pairer.add_joints((i, 0), np.zeros(7))
    assert pairer.dropped["unmatched"] == 2
    pairer.add_point((4, 0), np.zeros(3))
    assert pairer.dropped["unmatched"] == 4  # the older joints can never pair now


def test_reference_is_evaluated_at_the_state_s_time_behind_or_ahead_of_its_last_target() -> None:
    """A target made one period ahead of the controlled state is evaluated back at the
    state's time: the arm is not driven toward where it should be 2 ms later."""
    ref = JointReference(velocity_tau=0.01, accel_tau=0.02, max_extrapolation=0.02, max_gap=0.1)
    v = -0.3
    for k in range(400):
        assert ref.add(0.002 * k, np.full(7, 0.1 + v * 0.002 * k))
    last = 0.002 * 399
    for t in (last - 0.002, last, last + 0.006):
        q, qd, qdd = ref.at(t)
        np.testing.assert_allclose(q, 0.1 + v * t, rtol=1e-6)
        np.testing.assert_allclose(qd, v, rtol=1e-6)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-6)
    assert not ref.add(0.1, np.zeros(7))  # older than the last target
    for far, capped in ((10.0, last + 0.02), (-10.0, last - 0.02)):  # capped either way
        np.testing.assert_allclose(ref.at(far)[0], 0.1 + v * capped, rtol=1e-6)


def test_a_target_s_own_velocity_is_the_reference_s_with_no_filter_lag() -> None:
    """Given with the target, θ̇_d is used as sent (the low-pass of the positions' differences
    would trail it by its time constant) and θ̈_d comes from its differences."""
    ref = JointReference(velocity_tau=0.01, accel_tau=0.02, max_extrapolation=0.02, max_gap=0.1)
    a = 0.5  # rad/s²: θ_d = ½·a·t², θ̇_d = a·t
    for k in range(400):
        t = 0.002 * k
        assert ref.add(t, np.full(7, 0.5 * a * t * t), np.full(7, a * t))
    last = 0.002 * 399
    q, qd, qdd = ref.at(last)
    np.testing.assert_allclose(q, 0.5 * a * last * last, rtol=1e-12)
    np.testing.assert_allclose(qd, a * last, rtol=1e-12)
    np.testing.assert_allclose(qdd, a, rtol=1e-6)
    unsent = JointReference(velocity_tau=0.01, accel_tau=0.02, max_extrapolation=0.02,
                            max_gap=0.1)
    for k in range(400):
        t = 0.002 * k
        unsent.add(t, np.full(7, 0.5 * a * t * t))
    assert unsent.at(last)[1][0] < a * (last - 0.01)  # estimated: it lags by ≥ its 10 ms


def test_blocks_round_trip_and_bad_layouts_are_refused() -> None:
    blocks = {"basis": np.arange(14.0).reshape(2, 7), "noise": np.array(0.1)}
    back = unpack(pack(blocks))
    np.testing.assert_array_equal(back["basis"], blocks["basis"])
    assert back["noise"].shape == (1, 1)
    msg = pack(blocks)
    msg.data = msg.data[:-1]
    with pytest.raises(LayoutError, match="past the end"):
        unpack(msg)
    msg = pack(blocks)
    msg.layout.dim.append(MultiArrayDimension(label="basis", size=0, stride=1))
    with pytest.raises(LayoutError, match="repeated"):
        unpack(msg)
    with pytest.raises(LayoutError, match="NaN"):
        unpack(Float64MultiArray(data=[float("nan")], layout=pack({"a": np.zeros(1)}).layout))


def test_joint_states_are_read_by_name() -> None:
    decoder = JointStateDecoder(JOINT_NAMES)
    names = [*reversed(JOINT_NAMES), "gripper"]
    msg = JointState(name=names, position=[float(i) for i in range(8)])
    np.testing.assert_array_equal(decoder.decode(msg, "position"), [6, 5, 4, 3, 2, 1, 0])
    with pytest.raises(ValueError, match="missing joints"):
        decoder.decode(JointState(name=JOINT_NAMES[:6], position=[0.0] * 6), "position")
    with pytest.raises(ValueError, match="7 velocity values for 8"):
        decoder.decode(JointState(name=names, velocity=[0.0] * 7), "velocity")
    with pytest.raises(ValueError, match="NaN"):
        decoder.decode(JointState(name=JOINT_NAMES, position=[float("inf")] * 7), "position")


def test_stamps_round_trip() -> None:
    for t in (0.0, 1.002, 1797104221.833898):
        assert from_stamp(to_stamp(t)) == pytest.approx(t, abs=1e-9)


@pytest.mark.parametrize("block, value", [
    ("amplitude", np.array([1.0, 2.0])),
    ("noise_var", np.zeros((0, 1))),
    ("width", np.full(3, 0.7)),
    ("S", np.zeros((2, 2))),
])
def test_a_model_message_with_a_bad_layout_is_refused(block: str, value: np.ndarray) -> None:
    gp = SparseOnlineGP(7, 3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        gp.update(rng.uniform(-1, 1, 7), rng.normal(size=3))
    state = gp.state()
    state[block] = value
    with pytest.raises(LayoutError):
        msg_to_model(pack(state), 7, 3)
    assert msg_to_model(pack(gp.state()), 7, 3)[0].size == gp.size


def test_a_model_message_carries_the_model_bit_identically() -> None:
    gp = learn(SparseOnlineGP(7, 3, max_size=15), *stream(2000))
    received, stamp = msg_to_model(model_to_msg(gp, 4.0), 7, 3)
    assert stamp == 4.0
    assert_identical(received, gp, near_path(np.random.default_rng(0), 30, 0.05)[0])


def test_a_huge_max_size_does_not_allocate_it() -> None:
    state = SparseOnlineGP(7, 3).state()
    state["max_size"] = np.array(10_000_000)
    assert msg_to_model(pack(state), 7, 3)[0].max_size == 10_000_000


def test_the_value_in_force_is_the_newest_at_or_before_and_a_restart_drops_the_old_timeline(
) -> None:
    history: StampedHistory[str] = StampedHistory(3)
    assert history.at(1.0) is None
    for stamp, value in ((1.0, "a"), (1.002, "b"), (1.004, "c"), (1.006, "d")):
        history.add(stamp, value)
    assert history.at(1.005) == (1.004, "c")
    assert history.at(1.004 - 1e-9) == (1.004, "c")  # to the stamps' float tolerance
    assert history.at(1.001) is None  # "a" fell out of the 3 kept
    history.add(0.5, "new")  # the source restarted
    assert history.at(1.006) == (0.5, "new") and history.at(0.4) is None


def test_loop_stats_count_misses_and_report_input_age_only_when_there_is_one() -> None:
    clock = [0.0]
    stats = LoopStats(0.002, now=lambda: clock[0])
    assert "input_age_p50_ms" not in stats.summary()  # a node without a stamped input
    for k, late in enumerate([0.0, 0.0, 0.003, 0.0]):  # the third tick ends past its slot
        slot = 0.002 * k
        clock[0] = slot
        started = stats.tick_started()
        stats.input_age(0.001 * (k + 1))
        clock[0] = slot + 0.0005 + late
        stats.tick_finished(started, slot)
    figures = stats.summary()
    assert figures["ticks"] == 4 and figures["deadline_misses"] == 1
    assert figures["period_p50_ms"] == pytest.approx(2.0)
    assert figures["input_age_p50_ms"] == pytest.approx(2.5)
    assert figures["input_age_max_ms"] == pytest.approx(4.0)


def test_diagnostics_levels_come_from_the_documented_thresholds() -> None:
    """A second of 500 Hz with the odd miss is OK; over ``diagnostics_miss_warn`` of the ticks
    (here 1 %) is WARN in realtime only; a rejected input is ERROR."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from fwgp_ros.health import DEFAULT_MISS_WARN, ERROR, OK, WARN, Error, level
    from fwgp_ros.health import loop_problems as loop
    from fwgp_ros.health import rejected_problems as rejected
    from fwgp_ros.ros.messages import diagnostic_status

    clock = [0.0]
    stats = LoopStats(0.002, now=lambda: clock[0])
    for k in range(500):  # 1 s at 500 Hz; ticks 100 and 300 end past their slot
        slot = 0.002 * k
        clock[0] = slot
        started = stats.tick_started()
        clock[0] = slot + (0.005 if k in (100, 300) else 0.0005)
        stats.tick_finished(started, slot)
    healthy = stats.summary()
    assert healthy["deadline_misses"] == 2
    assert loop(healthy, lockstep=False, miss_warn=DEFAULT_MISS_WARN) == []
    behind = {**healthy, "deadline_misses": 6.0}  # 1.2 % of 500
    assert loop(behind, lockstep=False, miss_warn=0.01) == [
        "6 of 500 ticks missed their deadline (1.2 % > 1 %)"]
    assert loop(behind, lockstep=True, miss_warn=0.01) == []  # lockstep has no deadlines
    assert loop({**healthy, "deadline_misses": 5.0}, False, 0.01) == []  # exactly 1 %: OK
    assert loop(healthy, False, 0.0) != []  # 0: any miss warns, as before

    assert rejected({"bad_states": 0}) == []
    errors = rejected({"bad_states": 3, "bad_desired": 1})
    assert errors == ["invalid input rejected: 1 bad_desired, 3 bad_states"]
    assert level([]) == OK and level(["joint_command stale: holding"]) == WARN
    assert level(["joint_command stale: holding", *errors]) == ERROR
    assert level([Error("x")]) == ERROR
    status = diagnostic_status("/n: loop", "n", {"ticks": 500}, [])
    assert status.level == DiagnosticStatus.OK and status.message == "OK"
    status = diagnostic_status("/n: loop", "n", {}, loop(behind, False, 0.01))
    assert status.level == DiagnosticStatus.WARN and "1.2 %" in status.message
    assert diagnostic_status("/n: loop", "n", {}, errors).level == DiagnosticStatus.ERROR
