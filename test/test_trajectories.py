"""Paths, blends and the command language of the trajectory commander."""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.trajectories.blending import Blend
from fwgp_ros.trajectories.commander import (
    MAX_NESTED_BLENDS,
    CommandError,
    ShapeDefaults,
    TrajectoryCommander,
)
from fwgp_ros.trajectories.shapes import Circle, FigureEight, Star

REST_FLANGE = np.array([0.5795, 0.0, 0.226])
DT = 0.002


def sample(cmd: TrajectoryCommander, start: float, end: float) -> np.ndarray:
    return np.array([cmd.position(t) for t in np.arange(start, end, DT)])


def test_figure_eight_has_the_papers_size_in_a_vertical_plane() -> None:
    eight = FigureEight(np.array([0.55, 0.0, 0.25]), "yz", 10.0, 0.0)
    pts = np.array([eight.position(t) for t in np.arange(0, 10, DT)])
    np.testing.assert_allclose(pts[:, 0], 0.55)  # constant x: a vertical plane facing the arm
    assert np.ptp(pts[:, 1]) == pytest.approx(0.4, abs=1e-4)
    assert np.ptp(pts[:, 2]) == pytest.approx(0.5, abs=1e-4)
    np.testing.assert_allclose(eight.position(10.0), eight.position(0.0), atol=1e-12)


def test_circle_is_horizontal_with_its_radius() -> None:
    circle = Circle(np.array([0.55, 0.0, 0.05]), "xy", 0.62, 0.0)
    pts = np.array([circle.position(t) for t in np.linspace(0, 0.62, 100)])
    np.testing.assert_allclose(pts[:, 2], 0.05)
    np.testing.assert_allclose(np.linalg.norm(pts[:, :2] - [0.55, 0.0], axis=1), 0.2)


def test_star_has_five_tips_and_constant_speed() -> None:
    star = Star(np.zeros(3), "yz", 10.0, 0.0, radius=0.2)
    radii = np.linalg.norm(star.vertices[:-1], axis=1)
    np.testing.assert_allclose(radii[::2], 0.2)  # five tips
    assert np.all(radii[1::2] < 0.1)  # five inner corners
    pts = np.array([star.position(t) for t in np.arange(0, 10, 0.001)])
    np.testing.assert_allclose(pts[0], [0.0, 0.0, 0.2], atol=1e-12)  # starts at the top tip
    speed = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert speed.max() == pytest.approx(np.median(speed), rel=0.05)


def test_switching_never_jumps() -> None:
    cmd = TrajectoryCommander(REST_FLANGE)
    cmd.command("{shape: figure_eight}", 0.0)
    parts = [sample(cmd, 0.0, 13.7)]
    cmd.command('{"shape": "star"}', 13.7)  # mid-cycle, JSON
    parts.append(sample(cmd, 13.7, 25.3))
    cmd.command("{shape: point, target: [0.5, 0.1, 0.3]}", 25.3)
    parts.append(sample(cmd, 25.3, 35.0))
    pts = np.concatenate(parts)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    np.testing.assert_allclose(pts[0], REST_FLANGE)
    # The fastest path here (the eight) moves ≤ ~0.42 m/s; a blend adds at most its crossfade.
    assert steps.max() < 0.6 * DT
    np.testing.assert_allclose(pts[-1], [0.5, 0.1, 0.3], atol=1e-9)


@pytest.mark.parametrize("text, reason", [
    ("{shape: triangle}", "unknown shape"),
    ("[1, 2, 3]", "mapping"),
    ("{shape: star, colour: red}", "unknown keys"),
    ("{shape: circle, period: -1}", "'period' must be > 0"),
    ("{shape: circle, radius: .nan}", "finite"),
    ("{shape: point}", "needs a 'target'"),
    ("{shape: point, target: [10, 0, 0]}", "workspace"),
    ("{shape: figure_eight, size: [0.4]}", "list of 2"),
    ("{shape: figure_eight, plane: ab}", "'plane'"),
    ("shape: [unclosed", "YAML"),
    ("", "mapping"),
    ("{shape: [1, 2]}", "unknown shape"),
    ("{shape: {a: 1}}", "unknown shape"),
    ("{shape: hold, 1: 2, foo: 3}", "every key must be a name"),
    ("{shape: circle, period: 0.05}", "max_path_speed"),
    # The parse budget (issue 14): an alias bomb, a long list, deep nesting, endless blends.
    pytest.param('{a: &a ["x","x"], b: &b [*a,*a], c: [*b,*b], shape: hold}', "aliases",
                 id="yaml_alias_bomb"),
    pytest.param("{shape: hold, point: [" + "0.1, " * 1000 + "0.1]}", "at most 2000 characters",
                 id="a_4_kb_list"),
    pytest.param("{shape: hold, point: [[[[0.1]]]]}", "nested more than 3 levels",
                 id="deep_nesting"),
    pytest.param("{shape: circle, blend: 1.0e+9}", "'blend' must be at most", id="endless_blend"),
    pytest.param("{shape: point, target: [0.3, 0.0, -0.5]}", "below the workspace floor",
                 id="a_point_below_the_base"),
])
def test_bad_commands_are_rejected_and_the_motion_goes_on(text: str, reason: str) -> None:
    cmd = TrajectoryCommander(REST_FLANGE)
    cmd.command("{shape: circle, period: 24}", 0.0)
    before = [cmd.position(t) for t in (5.0, 6.0)]
    with pytest.raises(CommandError, match=reason):
        cmd.command(text, 5.0)
    np.testing.assert_allclose([cmd.position(t) for t in (5.0, 6.0)], before)
    assert cmd.active["shape"] == "circle"


def test_a_flood_of_switches_nests_no_deeper_than_its_bound_and_never_jumps() -> None:
    """200 holds with the longest blends, one a period: every switch blends from the current
    point, but the chain of running blends stays short (it once ended in RecursionError)."""
    cmd = TrajectoryCommander(REST_FLANGE)
    cmd.command("{shape: figure_eight}", 0.0)
    rng = np.random.default_rng(0)
    points = [cmd.position(0.0)]
    for k in range(1, 201):
        target = REST_FLANGE + rng.uniform(-0.1, 0.1, 3)
        cmd.command(f"{{shape: hold, point: {target.tolist()}, blend: 120}}", k * DT)
        points.append(cmd.position(k * DT))
    depth, path = 0, cmd.path
    while isinstance(path, Blend):
        depth, path = depth + 1, path.old
    assert depth <= MAX_NESTED_BLENDS + 1
    assert np.linalg.norm(np.diff(points, axis=0), axis=1).max() < 0.6 * DT


def test_a_point_move_never_outruns_max_speed() -> None:
    cmd = TrajectoryCommander(REST_FLANGE)
    cmd.command("{shape: point, target: [0.3, 0.4, 0.3], duration: 0.002}", 0.0)
    pts = sample(cmd, 0.0, 5.0)
    speed = np.linalg.norm(np.diff(pts, axis=0), axis=1) / DT
    assert speed.max() <= ShapeDefaults().max_speed * 1.001


def test_defaults_fill_what_a_command_leaves_out() -> None:
    defaults = ShapeDefaults(period=7.0, center=(0.5, 0.0, 0.3))
    cmd = TrajectoryCommander(REST_FLANGE, defaults)
    active = cmd.command("{shape: figure_eight}", 0.0)
    assert active["period"] == 7.0 and active["center"] == [0.5, 0.0, 0.3]


def test_a_timed_path_passes_its_poses_at_their_stamps_then_holds() -> None:
    """A ``nav_msgs/Path`` (trajectory/path): after the blend onto it the desired point is the
    spline through the poses, at each pose's time, and then holds the last."""
    cmd = TrajectoryCommander(REST_FLANGE)
    points = REST_FLANGE + np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.1, 0.1],
                                     [0.0, 0.0, 0.1]])
    times = np.array([0.0, 2.0, 4.0, 6.0])
    active = cmd.follow(points, times, 10.0)
    assert active["shape"] == "path" and active["poses"] == 4 and active["duration_s"] == 6.0
    for k in (1, 2, 3):  # the blend (1 s) is over by the second pose
        np.testing.assert_allclose(cmd.position(10.0 + times[k]), points[k], atol=1e-12)
    np.testing.assert_allclose(cmd.position(30.0), points[-1], atol=1e-12)
    pts = sample(cmd, 10.0, 20.0)
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() < 0.2 * DT  # smooth, slow


@pytest.mark.parametrize(("times", "offset", "reason"), [
    ([0.0, 2.0, 1.0], 0.0, "increase strictly"),
    ([1.0, 2.0, 3.0], 0.0, "increase strictly"),
    ([0.0, 1.0, 2.0], 2.0, "workspace radius"),
    ([0.0, 0.01, 0.02], 0.1, "max_path_speed"),
])
def test_a_path_that_cannot_be_followed_is_refused(times: list[float], offset: float,
                                                    reason: str) -> None:
    cmd = TrajectoryCommander(REST_FLANGE)
    points = REST_FLANGE + offset * np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    with pytest.raises(CommandError, match=reason):
        cmd.follow(points, np.array(times), 0.0)
    assert cmd.active["shape"] == "hold"
