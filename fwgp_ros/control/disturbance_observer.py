"""The joint torques the controller's arm model does not explain, estimated from the motion.

A real arm loses torque in its cable drives (viscous and Coulomb friction) and its link masses
are known only roughly; computed torque alone then lags its reference, by 2.4 mm on the
figure eight in the realistic world even with the true kinematics (docs/control.md). The
observer compares the torque sent over the last period with the torque the model says the
measured motion took (inverse dynamics at the last state, with the acceleration
differentiated from the two velocities), low-passes the difference with ``time_constant``
and the law adds the estimate, within a fraction of the torque limits.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
MAX_GAP = 0.01  # s between two states beyond which their difference says nothing of the
# torque (a stall, a hold by the simulator, a restart): the estimate is kept, not updated


class DisturbanceObserver:
    """``inverse_dynamics(q, qd, qdd)`` is the controller's model."""

    def __init__(self, inverse_dynamics: Callable[[FloatArray, FloatArray, FloatArray],
                                                  FloatArray],
                 time_constant: float) -> None:
        self.inverse_dynamics = inverse_dynamics
        self.time_constant = time_constant
        self.estimate = np.zeros(7)
        self._last: tuple[float, FloatArray, FloatArray, FloatArray] | None = None

    def update(self, stamp: float, qd: FloatArray, bound: FloatArray) -> FloatArray:
        """The estimate [N m] for the state stamped ``stamp`` with velocities ``qd``, within
        ``±bound`` whatever the measurements do."""
        if self._last is None:
            return self.estimate
        last_stamp, last_q, last_qd, last_tau = self._last
        dt = stamp - last_stamp
        if not 0.0 < dt <= MAX_GAP:
            return self.estimate
        explained = self.inverse_dynamics(last_q, last_qd, (qd - last_qd) / dt)
        gain = dt / (self.time_constant + dt)
        self.estimate += gain * (last_tau - explained - self.estimate)
        np.clip(self.estimate, -bound, bound, out=self.estimate)
        return self.estimate

    def sent(self, stamp: float, q: FloatArray, qd: FloatArray, tau: FloatArray) -> None:
        """The torque commanded for that state, held until the next."""
        self._last = (stamp, q.copy(), qd.copy(), tau.copy())
