"""Task-space paths as functions of absolute time t [s] (ROS time), positions in metres.

Every shape starts at ``t0`` and is periodic with ``period``; a plane is named by the two
``wam_base`` axes it spans ('yz' is the vertical plane facing the arm, 'xy' is horizontal).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

AXES = {"x": 0, "y": 1, "z": 2}
PLANES = ("xy", "xz", "yz", "yx", "zx", "zy")


def plane_axes(plane: str) -> tuple[int, int]:
    """Indices of the (horizontal-in-plane, vertical-in-plane) axes of ``plane``."""
    if plane not in PLANES:
        raise ValueError(f"unknown plane {plane!r}, expected one of {list(PLANES)}")
    return AXES[plane[0]], AXES[plane[1]]


@dataclass(frozen=True)
class Hold:
    """Stay at ``point``."""

    point: FloatArray

    def position(self, t: float) -> FloatArray:
        return self.point.copy()


class Waypoints:
    """Through ``points`` (N×3) at ``t0 + times`` (N, strictly increasing from 0): a cubic
    spline with zero velocity at both ends, then a hold at the last point. A single point is a
    hold."""

    def __init__(self, points: FloatArray, times: FloatArray, t0: float) -> None:
        # imported here, not with the module: scipy.interpolate is a fifth of every node's
        # start-up, and only a path of waypoints needs it
        from scipy.interpolate import CubicSpline

        self.t0, self.duration = t0, float(times[-1])
        self.last = np.array(points[-1], dtype=float)
        self.spline = CubicSpline(times, points, bc_type="clamped") if len(times) > 1 else None

    def position(self, t: float) -> FloatArray:
        s = t - self.t0
        if self.spline is None or s >= self.duration:
            return self.last.copy()
        return np.asarray(self.spline(max(s, 0.0)), dtype=float)


@dataclass(frozen=True)
class PlanarCurve:
    """A closed curve u(φ), v(φ) in a plane through ``center``, φ = 2π (t − t0) / period."""

    center: FloatArray
    plane: str
    period: float
    t0: float
    axes: tuple[int, int] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", plane_axes(self.plane))
        if not self.period > 0:
            raise ValueError(f"period must be > 0, got {self.period}")

    def uv(self, phase: float) -> tuple[float, float]:
        raise NotImplementedError

    def position(self, t: float) -> FloatArray:
        u, v = self.uv(2.0 * np.pi * (t - self.t0) / self.period)
        p = self.center.copy()
        p[self.axes[0]] += u
        p[self.axes[1]] += v
        return p


@dataclass(frozen=True)
class FigureEight(PlanarCurve):
    """An upright eight ``width`` × ``height`` (paper: 0.4 m × 0.5 m), crossing at the centre."""

    width: float = 0.4
    height: float = 0.5

    def uv(self, phase: float) -> tuple[float, float]:
        return 0.5 * self.width * np.sin(2.0 * phase), 0.5 * self.height * np.sin(phase)


@dataclass(frozen=True)
class Circle(PlanarCurve):
    """A circle of ``radius``, starting on the first in-plane axis."""

    radius: float = 0.2

    def uv(self, phase: float) -> tuple[float, float]:
        return self.radius * np.cos(phase), self.radius * np.sin(phase)


@dataclass(frozen=True)
class Star(PlanarCurve):
    """Outline of a regular five-pointed star of outer ``radius``, at constant speed.

    Ten straight edges between the five tips and the five inner corners (inner radius
    r·cos 72°/cos 36°); the path starts at the top tip.
    """

    radius: float = 0.2
    vertices: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        inner = self.radius * np.cos(2 * np.pi / 5) / np.cos(np.pi / 5)
        angles = np.pi / 2 + np.arange(10) * np.pi / 5
        radii = np.where(np.arange(10) % 2 == 0, self.radius, inner)
        corners = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
        object.__setattr__(self, "vertices", np.vstack([corners, corners[:1]]))

    def uv(self, phase: float) -> tuple[float, float]:
        s = 10.0 * ((phase / (2.0 * np.pi)) % 1.0)  # edges are of equal length
        i = min(int(s), 9)
        a, b = self.vertices[i], self.vertices[i + 1]
        u, v = a + (s - i) * (b - a)
        return float(u), float(v)
