"""The joint target a differential IK integrates: held, speed-limited, kept inside the limits.

A step θ̇·dt faster than ``max_speed`` on some joint is scaled down as a whole (not clipped per
joint), so the target still moves in the commanded direction and the task-space path keeps its
shape, only slower; the feedback term of the IK makes up the lag afterwards. A non-finite
velocity leaves the target where it is. :attr:`velocity` is the velocity the target last moved
with (the step taken over its interval): what the controller feeds forward. The step is one
compiled call, in numpy's order of operations.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit
from fwgp_ros.vector_checks import all_finite, clipped, largest_ratio

FloatArray = NDArray[np.float64]


class JointTarget:
    def __init__(self, max_speed: FloatArray, lower: FloatArray, upper: FloatArray) -> None:
        self.max_speed = np.asarray(max_speed, dtype=float)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if not (np.all(self.max_speed > 0) and np.all(self.lower < self.upper)):
            raise ValueError("max_speed must be > 0 and lower < upper on every joint")
        self.value: FloatArray | None = None
        self.velocity = np.zeros(self.max_speed.shape)  # rad/s of the last step
        self.speed_limited = 0  # steps scaled down by max_speed
        self.non_finite = 0  # steps refused for a NaN or Inf velocity

    def hold(self, q: FloatArray) -> FloatArray:
        """The target to hold: ``q`` at the first call, then the last target."""
        if self.value is None:
            self.value = np.array(q, dtype=float)
            self.velocity = np.zeros(self.value.shape)
        return self.value

    def stop(self) -> None:
        """The target stays where it is (a restart of the desired stream): no velocity."""
        self.velocity = np.zeros(self.max_speed.shape)

    def integrate(self, qdot: FloatArray, dt: float) -> FloatArray:
        """Move the target by ``qdot``·``dt`` within the speed and joint limits."""
        assert self.value is not None, "integrate() before hold()"
        qdot = np.asarray(qdot, dtype=float)
        if qdot.shape != self.value.shape:  # the kernel checks no bounds
            raise ValueError(f"a velocity of shape {qdot.shape} for {self.value.shape} joints")
        moved, velocity = np.empty(self.value.shape), np.zeros(self.value.shape)
        outcome = _integrated(self.value, qdot, dt, self.max_speed, self.lower, self.upper, moved,
                              velocity)
        self.velocity = velocity
        if outcome == NON_FINITE:
            self.non_finite += 1
            return self.value
        self.speed_limited += outcome == SPEED_LIMITED
        self.value = moved
        return self.value


MOVED, SPEED_LIMITED, NON_FINITE = 0, 1, 2


@njit
def _integrated(value: FloatArray, qdot: FloatArray, dt: float, max_speed: FloatArray,
                lower: FloatArray, upper: FloatArray, moved: FloatArray,
                velocity: FloatArray) -> int:
    """The step into ``moved`` and its velocity into ``velocity``; MOVED, SPEED_LIMITED or
    NON_FINITE (nothing written)."""
    step = qdot * dt
    if not all_finite(step):
        return NON_FINITE
    ratio = largest_ratio(step, max_speed * dt)
    for i in range(value.shape[0]):
        if ratio > 1.0:
            step[i] /= ratio
        moved[i] = clipped(value[i] + step[i], lower[i], upper[i])
        velocity[i] = (moved[i] - value[i]) / dt
    return SPEED_LIMITED if ratio > 1.0 else MOVED
