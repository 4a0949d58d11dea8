"""The MJCF models against the published kinematics and basic physics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from reference_cg import dh_kinematics

from fwgp_ros.kinematics.wam_dh import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    forward_kinematics,
    position_jacobian,
)
from sim_bridge import mjcf
from sim_bridge.wam import WamSim

G = 9.81
STOP_BOUND = 0.01  # rad a joint may pass its stop, whatever the torque (issue 14's aim)
SPEED_ENVELOPE = 1.0 + 1e-12  # × the drives' speed limits, whatever the torque (their hard cap)
TORQUE_ENVELOPE = 1.25  # × them the torque envelope alone allows, before the cap (measured 1.16:
# a joint whipped by a neighbour's stop), so that a broken envelope cannot hide behind the cap


@pytest.mark.parametrize("model", ["end_effector", "ball"])
def test_tool_site_equals_dh_forward_kinematics(model: str) -> None:
    sim = WamSim(model)
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(1000):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        sim.data.qpos[:7] = q
        mujoco.mj_kinematics(sim.model, sim.data)
        errors.append(np.linalg.norm(sim.tool_position() - forward_kinematics(q)))
    assert max(errors) < 1e-6


@pytest.mark.parametrize("model", ["end_effector", "ball"])
def test_points_read_after_a_step_are_those_of_the_joints_it_ends_at(model: str) -> None:
    """A moving arm: the tool (and the ball) must be the new state's, not a sub-step old."""
    sim = WamSim(model)
    for k in range(200):
        sim.step(sim.gravity_torque() + 3.0 * np.sin(0.05 * k + np.arange(7)))
        assert np.linalg.norm(sim.tool_position() - forward_kinematics(sim.positions)) < 1e-9
        if model == "ball":
            hang = np.linalg.norm(sim.ball_position() - sim.tool_position())
            expected = sim.data.site_xpos.copy()
            mujoco.mj_kinematics(sim.model, sim.data)
            np.testing.assert_array_equal(sim.data.site_xpos, expected)
            assert hang == pytest.approx(mjcf.STRING_LENGTH, abs=1e-6)
    assert np.abs(sim.velocities).max() > 0.1  # it did move


def test_compiled_dh_kinematics_match_numpy() -> None:
    """The compiled flange position and Jacobian against the numpy DH chain (reference_cg.py)."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        x, jac = dh_kinematics(q)
        np.testing.assert_allclose(forward_kinematics(q), x, rtol=0, atol=1e-15)
        np.testing.assert_allclose(position_jacobian(q), jac, rtol=0, atol=1e-15)


@pytest.mark.parametrize("filename", sorted(mjcf.MODEL_FILES))
def test_committed_models_are_generated_from_the_tables(filename: str) -> None:
    committed = (mjcf.MODEL_DIR / filename).read_text()
    assert committed == mjcf.build_mjcf(mjcf.MODEL_FILES[filename]), (
        "run `python -m sim_bridge.mjcf` to regenerate the models"
    )


def test_models_carry_the_published_masses_limits_and_torque_bounds() -> None:
    sim = WamSim("end_effector")
    assert sim.model.body_mass.sum() == pytest.approx(19.4588, abs=1e-3)
    np.testing.assert_allclose(sim.model.jnt_range[:, 0], JOINT_LOWER)
    np.testing.assert_allclose(sim.model.jnt_range[:, 1], JOINT_UPPER)
    np.testing.assert_allclose(sim.torque_limits, mjcf.TORQUE_LIMITS)
    assert sim.substeps == 4


def test_zero_torque_the_arm_falls() -> None:
    sim = WamSim("end_effector")
    start = sim.tool_position()
    for _ in range(250):  # 0.5 s
        sim.step(np.zeros(7))
    assert np.linalg.norm(sim.tool_position() - start) > 0.05


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gravity_compensation_holds_within_1mm_for_5s(seed: int) -> None:
    sim = WamSim("end_effector")
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(0.7 * JOINT_LOWER, 0.7 * JOINT_UPPER)
    sim.reset(q0)
    start = sim.tool_position()
    assert np.all(np.abs(sim.gravity_torque()) <= sim.torque_limits), "posture not holdable"
    for _ in range(2500):  # 5 s at 500 Hz
        sim.step(sim.gravity_torque())
    assert np.linalg.norm(sim.tool_position() - start) < 1e-3


def test_commanded_torque_is_clamped_to_the_limits() -> None:
    sim = WamSim("end_effector")
    sim.step(np.array([1e4, -1e4, 0.0, 0.0, 0.0, 0.0, 0.0]))  # the heavy joints: no speed limit
    np.testing.assert_allclose(sim.applied_torque, [150.0, -125.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    sim.step(np.full(7, 1e4))  # the light wrist joints would pass their speed limits
    assert np.all(np.abs(sim.applied_torque) <= sim.torque_limits)


def test_ball_hangs_below_the_flange_after_reset() -> None:
    sim = WamSim("ball")
    np.testing.assert_allclose(
        sim.ball_position() - sim.tool_position(), [0, 0, -mjcf.STRING_LENGTH], atol=1e-9
    )


def free_swing(string_damping: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """The ball's sideways offset from the flange [m] over time [s] after a 4 degree release
    from a still flange (the arm's joints made immovable by a huge armature)."""
    sim = WamSim("ball", string_damping=string_damping)
    adr = sim.model.joint("string").qposadr[0]
    tilt = np.deg2rad(4.0)  # rotate the hanging string about the world y axis
    hang = sim.data.qpos[adr : adr + 4].copy()
    rot_y = np.array([np.cos(tilt / 2), 0.0, np.sin(tilt / 2), 0.0])
    flange = sim.data.xquat[sim.model.body("wam_link7").id]
    # world rotation applied before the flange: q_new = flange^-1 * rot_y * flange * hang
    inv = flange * np.array([1, -1, -1, -1])
    tmp = np.empty(4)
    mujoco.mju_mulQuat(tmp, rot_y, flange)
    mujoco.mju_mulQuat(tmp, inv, tmp)
    mujoco.mju_mulQuat(sim.data.qpos[adr : adr + 4], tmp, hang)
    mujoco.mj_forward(sim.model, sim.data)
    sim.model.dof_armature[[sim.model.joint(name).dofadr[0] for name in JOINT_NAMES]] = 1e9
    offsets, times = [], []
    for _ in range(round(seconds / sim.control_period)):
        sim.step(sim.gravity_torque())
        offsets.append((sim.ball_position() - sim.tool_position())[0])
        times.append(sim.time)
    return np.array(offsets), np.array(times)


def test_ball_swings_with_the_pendulum_period() -> None:
    x, t = free_swing(0.0, 5.0)
    assert abs(x[0]) > 0.01, "the ball was not displaced"
    crossings = []
    for i in np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]:
        crossings.append(t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i]))
    periods = 2 * np.diff(crossings)
    expected = 2 * np.pi * np.sqrt(mjcf.STRING_LENGTH / G)
    assert len(periods) >= 8
    print(f"pendulum period {np.median(periods):.4f} s, expected {expected:.4f} s")
    assert np.median(periods) == pytest.approx(expected, rel=0.02)


def test_the_default_string_damps_the_free_swing_by_its_stated_quality_factor() -> None:
    """docs/ball.md states the decay: amplitude ratio exp(-pi/Q) per period, Q = 10."""
    x, _ = free_swing(mjcf.STRING_DAMPING, 6.0)
    peaks = [i for i in range(1, len(x) - 1) if x[i - 1] < x[i] >= x[i + 1] and x[i] > 0]
    assert len(peaks) >= 5
    ratios = x[peaks[1:5]] / x[peaks[0:4]]
    quality = np.pi / -np.log(np.median(ratios))
    print(f"amplitude ratio per period {np.median(ratios):.3f}: Q = {quality:.2f}, "
          f"stated {mjcf.STRING_QUALITY}")
    assert quality == pytest.approx(mjcf.STRING_QUALITY, rel=0.1)
    undamped, _ = free_swing(0.0, 6.0)
    assert np.abs(undamped[-500:]).max() > 0.8 * np.abs(undamped[:500]).max()  # Q = inf swings on


def _attack(pattern: str, k: int, limits: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Torque of period ``k``: full torque up or down, a bang-bang or random signs."""
    if pattern == "push_up":
        return limits
    if pattern == "push_down":
        return -limits
    if pattern == "bang":
        return limits * np.sign(np.sin(2 * np.pi * k * 0.002 * np.linspace(0.3, 1.9, 7)))
    return limits * rng.choice([-1.0, 1.0], 7)


@pytest.mark.parametrize("model", ["end_effector", "ball"])
@pytest.mark.parametrize("pattern", ["push_up", "push_down", "bang", "random"])
def test_no_torque_drives_a_joint_past_its_stop_or_speed_envelope(pattern: str,
                                                                  model: str) -> None:
    """Issue 14: full torque into the stops once took J7 1.26 rad past its stop at 159 times
    its planning speed (the ball model, whose string couples back into the wrist: 1196 times).
    Bounds: the stops 0.01 rad; the drives' limits exactly, and the torque envelope before
    their hard cap within 1.25× (docs/robot.md)."""
    sim = WamSim(model)
    rng = np.random.default_rng(0)
    past_stop = speed = 0.0
    for k in range(1500):  # 3 s
        sim.step(_attack(pattern, k, sim.torque_limits, rng))
        q = sim.positions
        past_stop = max(past_stop, float(np.maximum(q - JOINT_UPPER, JOINT_LOWER - q).max()))
        speed = max(speed, float((np.abs(sim.velocities) / sim.speed_limits).max()))
    assert past_stop <= STOP_BOUND, past_stop
    assert speed <= SPEED_ENVELOPE, speed
    assert sim.fastest_before_cap <= TORQUE_ENVELOPE, sim.fastest_before_cap
    assert sim.speed_limited_steps > 0
