"""The trajectory commander's core: parse a command, validate it, switch paths smoothly.

A command is a YAML or JSON mapping such as
``{shape: figure_eight, center: [0.55, 0, 0.25], size: [0.4, 0.5], plane: yz, period: 10}``.
Keys a command leaves out take the commander's defaults. A command that cannot be followed is
rejected with a reason and the current motion goes on unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from fwgp_ros.trajectories.blending import Blend, Path, blend_duration, distance
from fwgp_ros.trajectories.shapes import (
    PLANES,
    Circle,
    FigureEight,
    FloatArray,
    Hold,
    Star,
    Waypoints,
)
from fwgp_ros.yaml_mapping import YamlBudgetError, load_bounded

SHAPE_KEYS: dict[str, set[str]] = {
    "figure_eight": {"center", "size", "plane", "period"},
    "star": {"center", "radius", "plane", "period"},
    "circle": {"center", "radius", "plane", "period"},
    "hold": {"point"},
    "point": {"target", "duration"},
}
COMMON_KEYS = {"shape", "blend"}
# The parse budget: a command is a small flat mapping, so anything longer, deeper or with YAML
# aliases (a 351-byte alias bomb expands to hundreds of MB) is refused before it is built.
MAX_COMMAND_CHARS = 2000
MAX_DEPTH = 3  # the mapping, a list in it, and nothing deeper
MAX_BLEND_S = 120.0  # longest blend or point move [s]
MAX_NESTED_BLENDS = 3  # a switch during a switch blends from the running blend, this deep
MAX_POSES = 10_000  # poses of a nav_msgs/Path command
MAX_PATH_S = 3600.0  # longest timed path [s]


class CommandError(ValueError):
    """The command cannot be followed; the message says why."""


@dataclass(frozen=True)
class ShapeDefaults:
    """What a command leaves out (config/*.yaml sets these per experiment)."""

    center: tuple[float, float, float] = (0.55, 0.0, 0.25)
    size: tuple[float, float] = (0.4, 0.5)
    plane: str = "yz"
    period: float = 10.0
    star_radius: float = 0.3  # reaches past the eight: the switch explores new postures
    circle_center: tuple[float, float, float] = (0.55, 0.0, 0.05)
    circle_radius: float = 0.2
    circle_plane: str = "xy"
    circle_period: float = 24.0
    blend_time: float = 1.0  # s, shortest switch
    max_speed: float = 0.25  # m/s, peak speed of a move to a point or onto a path
    max_path_speed: float = 2.5  # m/s: faster paths are refused (the fast ball circle: 2.03)
    workspace_radius: float = 0.9  # m from the shoulder; the WAM reaches 0.91 m
    workspace_floor: float = -0.3  # m: lowest z; the WAM's mounting surface is at -0.346 m

    def outside_workspace(self, points: FloatArray) -> str | None:
        """Why the point (3,) or any of the points (N×3) is outside the workspace, or None if
        none is: the bound of every path and of the start point."""
        points = np.atleast_2d(points)
        if not np.all(np.isfinite(points)):
            return "is not finite"
        reach = float(np.linalg.norm(points, axis=1).max())
        if reach > self.workspace_radius:
            return (f"reaches {reach:.3f} m from the shoulder, beyond the workspace radius "
                    f"{self.workspace_radius} m")
        lowest = float(points[:, 2].min())
        if lowest < self.workspace_floor:
            return (f"goes down to z = {lowest:.3f} m, below the workspace floor "
                    f"{self.workspace_floor} m")
        return None


def _vector(cmd: dict[str, Any], key: str, n: int) -> FloatArray:
    value = cmd[key]
    if not isinstance(value, list | tuple) or len(value) != n:
        raise CommandError(f"'{key}' must be a list of {n} numbers, got {value!r}")
    out = np.empty(n)
    for i, v in enumerate(value):
        out[i] = _number(v, key)
    return out


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CommandError(f"'{key}' must be a finite number, got {value!r}")
    return float(value)


def _positive(cmd: dict[str, Any], key: str) -> float:
    value = _number(cmd[key], key)
    if value <= 0:
        raise CommandError(f"'{key}' must be > 0, got {value}")
    return value


def _duration(cmd: dict[str, Any], key: str) -> float:
    value = _positive(cmd, key)
    if value > MAX_BLEND_S:
        raise CommandError(f"'{key}' must be at most {MAX_BLEND_S:g} s, got {value:g}")
    return value


def _nested_blends(path: Path) -> int:
    depth = 0
    while isinstance(path, Blend):
        depth, path = depth + 1, path.old
    return depth


def parse(text: str) -> dict[str, Any]:
    """YAML/JSON text → a command mapping with known keys (not yet checked for values)."""
    if len(text) > MAX_COMMAND_CHARS:
        raise CommandError(f"a command is at most {MAX_COMMAND_CHARS} characters, got "
                           f"{len(text)}")
    try:
        cmd = load_bounded(text, MAX_COMMAND_CHARS, MAX_DEPTH)
    except YamlBudgetError as exc:
        raise CommandError(f"a command: {exc}") from exc
    except yaml.YAMLError as exc:
        raise CommandError(f"not valid YAML/JSON: {str(exc).splitlines()[0]}") from exc
    if not isinstance(cmd, dict):
        raise CommandError(f"a command must be a mapping with a 'shape', got {text[:80]!r}")
    if not all(isinstance(key, str) for key in cmd):
        raise CommandError(f"every key must be a name, got {sorted(map(str, cmd))}")
    shape = cmd.get("shape")
    if not isinstance(shape, str) or shape not in SHAPE_KEYS:
        raise CommandError(f"unknown shape {shape!r}, expected one of {sorted(SHAPE_KEYS)}")
    unknown = set(cmd) - SHAPE_KEYS[shape] - COMMON_KEYS
    if unknown:
        raise CommandError(f"unknown keys for {shape}: {sorted(unknown)}")
    return cmd


@dataclass
class TrajectoryCommander:
    """Holds the active path; every accepted command blends from the current desired point."""

    start: FloatArray
    defaults: ShapeDefaults = field(default_factory=ShapeDefaults)
    path: Path = field(init=False)
    active: dict[str, Any] = field(init=False)

    def __post_init__(self) -> None:
        self.path = Hold(np.asarray(self.start, dtype=float))
        self.active = {"shape": "hold", "point": self.path.position(0.0).tolist()}

    def position(self, t: float) -> FloatArray:
        if isinstance(self.path, Blend) and self.path.done(t):
            self.path = self.path.new
        return self.path.position(t)

    def command(self, text: str, t: float) -> dict[str, Any]:
        """Switch to the path ``text`` describes at time ``t``; raise CommandError if it can't."""
        cmd = parse(text)
        new, described = self._build(cmd, t)
        self._check_reach(new, t, described)
        gap = distance(self.position(t), new.position(t))
        minimum = _duration(cmd, "blend") if "blend" in cmd else self.defaults.blend_time
        duration = blend_duration(gap, self.defaults.max_speed, minimum)
        if described["shape"] == "point" and "duration" in cmd:
            duration = max(_duration(cmd, "duration"), blend_duration(gap, self.defaults.max_speed,
                                                                       0.0))
        return self._switch(new, described, t, duration)

    def follow(self, points: FloatArray, times: FloatArray, t: float,
               frame_id: str = "wam_base") -> dict[str, Any]:
        """Switch at ``t`` to the timed waypoints ``points`` (N×3) at ``t + times`` (from 0,
        strictly increasing): a ``nav_msgs/Path``. CommandError if it can't be followed."""
        points, times = np.asarray(points, dtype=float), np.asarray(times, dtype=float)
        if not 1 <= len(points) <= MAX_POSES or points.shape != (len(times), 3):
            raise CommandError(f"a path has 1 to {MAX_POSES} poses, got {len(points)}")
        if not (np.isfinite(points).all() and np.isfinite(times).all()):
            raise CommandError("a path's positions and stamps must be finite")
        if times[0] != 0.0 or (np.diff(times) <= 0).any():
            raise CommandError("a path's pose stamps must increase strictly (they time it)")
        if times[-1] > MAX_PATH_S:
            raise CommandError(f"a path lasts at most {MAX_PATH_S:g} s, got {times[-1]:g}")
        new = Waypoints(points, times, t)
        described = {"shape": "path", "poses": len(points), "duration_s": round(times[-1], 3),
                     "frame_id": frame_id, "end": points[-1].tolist()}
        ends = np.concatenate([times, (times[:-1] + times[1:]) / 2,
                               np.linspace(0.0, times[-1], 1001)])
        self._check_reach(new, t, described, t + np.unique(ends))
        gap = distance(self.position(t), new.position(t))
        duration = blend_duration(gap, self.defaults.max_speed, self.defaults.blend_time)
        return self._switch(new, described, t, duration)

    def _switch(self, new: Path, described: dict[str, Any], t: float,
                duration: float) -> dict[str, Any]:
        """Blend from the current desired point onto ``new`` over ``duration`` from ``t``."""
        old: Path = self.path
        if _nested_blends(old) >= MAX_NESTED_BLENDS:  # a flood of switches: blend from here
            old = Hold(self.position(t))
        self.path = Blend(old, new, t, duration)
        self.active = {**described, "blend_s": round(duration, 3)}
        return self.active

    def _build(self, cmd: dict[str, Any], t: float) -> tuple[Path, dict[str, Any]]:
        d = self.defaults
        shape = cmd["shape"]
        if shape == "hold":
            point = _vector(cmd, "point", 3) if "point" in cmd else self.position(t)
            return Hold(point), {"shape": "hold", "point": point.tolist()}
        if shape == "point":
            if "target" not in cmd:
                raise CommandError("'point' needs a 'target': [x, y, z]")
            target = _vector(cmd, "target", 3)
            return Hold(target), {"shape": "point", "target": target.tolist()}
        is_circle = shape == "circle"
        center = _vector(cmd, "center", 3) if "center" in cmd else np.array(
            d.circle_center if is_circle else d.center, dtype=float)
        plane = cmd.get("plane", d.circle_plane if is_circle else d.plane)
        if plane not in PLANES:
            raise CommandError(f"'plane' must be one of {list(PLANES)}, got {plane!r}")
        period = _positive(cmd, "period") if "period" in cmd else (
            d.circle_period if is_circle else d.period)
        described = {"shape": shape, "center": center.tolist(), "plane": plane, "period": period}
        common = {"center": center, "plane": plane, "period": period, "t0": t}
        if shape == "figure_eight":
            size = _vector(cmd, "size", 2) if "size" in cmd else np.array(d.size, dtype=float)
            if np.any(size <= 0):
                raise CommandError(f"'size' must be > 0, got {size.tolist()}")
            return FigureEight(**common, width=size[0], height=size[1]), {
                **described, "size": size.tolist()}
        default_radius = d.circle_radius if is_circle else d.star_radius
        radius = _positive(cmd, "radius") if "radius" in cmd else default_radius
        cls = Circle if is_circle else Star
        return cls(**common, radius=radius), {**described, "radius": radius}

    def _check_reach(self, path: Path, t: float, described: dict[str, Any],
                     times: FloatArray | None = None) -> None:
        """Refuse paths that leave the workspace or move faster than ``max_path_speed``,
        sampled over a period from ``t`` (or at ``times``)."""
        if times is None:
            times = t + np.linspace(0.0, described.get("period", 1.0), 1001)
        samples = np.array([path.position(s) for s in times])
        if problem := self.defaults.outside_workspace(samples):
            raise CommandError(f"{described['shape']} {problem}")
        steps = np.linalg.norm(np.diff(samples, axis=0), axis=1) / np.diff(times)
        speed = float(steps.max(initial=0.0))
        if speed > self.defaults.max_path_speed:
            raise CommandError(
                f"{described['shape']} moves at up to {speed:.2f} m/s, faster than "
                f"max_path_speed {self.defaults.max_path_speed} m/s"
            )

