"""The joint target a differential IK integrates: held, speed-limited, kept inside the limits.

A step θ̇·dt faster than ``max_speed`` on some joint is scaled down as a whole (not clipped per
joint), so the target still moves in the commanded direction and the task-space path keeps its
shape, only slower; the feedback term of the IK makes up the lag afterwards. A non-finite
velocity leaves the target where it is. :attr:`velocity` is the velocity the target last moved
with (the step taken over its interval): what the controller feeds forward.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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
        step = qdot * dt
        if not np.all(np.isfinite(step)):
            self.non_finite += 1
            self.velocity = np.zeros(self.value.shape)
            return self.value
        ratio = float(np.max(np.abs(step) / (self.max_speed * dt)))
        if ratio > 1.0:
            step /= ratio
            self.speed_limited += 1
        moved = np.clip(self.value + step, self.lower, self.upper)
        self.velocity = (moved - self.value) / dt
        self.value = moved
        return self.value
