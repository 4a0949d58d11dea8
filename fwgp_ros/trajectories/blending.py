"""Switching from one path to another without a jump in the desired point."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class Path(Protocol):
    def position(self, t: float) -> FloatArray: ...


def min_jerk(s: float) -> float:
    """Smooth ramp 0 → 1 on s ∈ [0, 1] with zero velocity and acceleration at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass(frozen=True)
class Blend:
    """(1 − w) · old + w · new, with w a min-jerk ramp over ``duration`` from ``t_switch``.

    At the switch the point equals the old path's, so the desired stream is continuous; both
    paths keep moving during the blend, so its speed never exceeds theirs plus the crossfade.
    """

    old: Path
    new: Path
    t_switch: float
    duration: float

    def weight(self, t: float) -> float:
        if self.duration <= 0:
            return 1.0
        return min_jerk((t - self.t_switch) / self.duration)

    def done(self, t: float) -> bool:
        return t >= self.t_switch + self.duration

    def position(self, t: float) -> FloatArray:
        w = self.weight(t)
        if w >= 1.0:
            return self.new.position(t)
        return (1.0 - w) * self.old.position(t) + w * self.new.position(t)


def blend_duration(gap: float, max_speed: float, minimum: float) -> float:
    """Time to cross ``gap`` metres with a min-jerk ramp whose peak speed is ``max_speed``."""
    return max(minimum, 1.875 * gap / max_speed)  # min-jerk peak speed is 1.875 · gap / T


def distance(a: FloatArray, b: FloatArray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))
