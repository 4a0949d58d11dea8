"""The simulator's noise on the measured point, ROS-free: one implementation for ``wam_sim``
and the headless runner.

Gaussian, one draw per simulated state however often the state is published: a state
republished while lockstep waits for its first command keeps its noise, so a run's noise
stream does not depend on how long its processes took to start, and is the runner's for the
same seed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.normals import BlockNormals

FloatArray = NDArray[np.float64]


class MeasurementNoise:
    def __init__(self, seed: int) -> None:
        self.normals = BlockNormals(seed, 3)
        self.noise = np.zeros(3)
        self.time = float("nan")
        self.std = 0.0

    def of_state(self, sim_time: float, std: float) -> FloatArray:
        """The noise [m] of the state at ``sim_time`` [s], drawn with ``std`` [m] (> 0)."""
        if self.time != sim_time or self.std != std:
            self.noise = std * self.normals.draw()  # what rng.normal(0, std, 3) gives
            self.time, self.std = sim_time, std
        return self.noise
