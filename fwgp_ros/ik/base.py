"""The one interface every IK method offers the loop (headless runner and nodes alike).

Per control period the loop hands the method what the robot did (:meth:`IKMethod.observe`) and
asks it for the joint target of the latest desired point (:meth:`IKMethod.step`); the target
and its velocity (:meth:`IKMethod.velocity`) go to the joint controller. Times are the stamps
of the samples (sim or robot time), never wall-clock time, so a method behaves the same in
lockstep, real time and the headless loop.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class IKMethod(Protocol):
    def observe(self, t: float, q: FloatArray, qd: FloatArray, x: FloatArray) -> None:
        """One sample of the robot's own motion at time ``t`` [s]: joints ``q`` [rad], joint
        velocities ``qd`` [rad/s] and the measured tracked point ``x`` [m]. Learning methods
        learn from it; the others may ignore it."""
        ...

    def step(self, x_desired: FloatArray, q: FloatArray, t: float) -> FloatArray:
        """The joint target θ_d [rad] (7,) for ``x_desired`` [m] stamped ``t`` [s], the arm
        being at ``q``. A repeated or older ``t`` returns the current target unchanged."""
        ...

    def hold(self, q: FloatArray) -> FloatArray:
        """The target while the method cannot act: ``q`` at the first call, then the last
        target (so holding never jumps)."""
        ...

    def velocity(self) -> FloatArray | None:
        """θ̇_d [rad/s] (7,) the last target moves with along the path, which the controller
        feeds forward (zeros while holding); estimated from the targets' differences it would
        lag behind them by its filter's time constant. None: the method has no velocity of its
        own that is better than that estimate."""
        ...

    def figures(self) -> dict[str, float]:
        """Method-specific numbers for /diagnostics and traces (e.g. receptive fields)."""
        ...
