"""The joint torques the controller's arm model does not explain, estimated from the motion.

A real arm loses torque in its cable drives (viscous and Coulomb friction) and its link masses
are known only roughly; computed torque alone then lags its reference, by 2.4 mm on the
figure eight in the realistic world even with the true kinematics (docs/algorithms.md). The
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


class DisturbanceObserver:
    """``inverse_dynamics(q, qd, qdd)`` is the controller's model. Two states more than
    ``max_gap`` [s] apart say nothing of the torque between them (a stall, the simulator's own
    hold): the estimate is kept, not updated."""

    def __init__(self, inverse_dynamics: Callable[[FloatArray, FloatArray, FloatArray],
                                                  FloatArray],
                 time_constant: float, max_gap: float) -> None:
        self.inverse_dynamics = inverse_dynamics
        self.time_constant = time_constant
        self.max_gap = max_gap
        self.estimate = np.zeros(7)
        self._last: tuple[float, FloatArray, FloatArray, FloatArray] | None = None

    def reset(self) -> None:
        """Forget: after the arm was not under this controller (a restart, a stop), what was
        estimated before may not hold."""
        self.estimate = np.zeros(7)
        self._last = None

    def update(self, stamp: float, qd: FloatArray, bound: FloatArray) -> FloatArray:
        """The estimate [N m] for the state stamped ``stamp`` with velocities ``qd``, within
        ``±bound`` whatever the measurements do (a copy)."""
        if self._last is not None:
            last_stamp, last_q, last_qd, last_tau = self._last
            dt = stamp - last_stamp
            if 0.0 < dt <= self.max_gap:
                explained = self.inverse_dynamics(last_q, last_qd, (qd - last_qd) / dt)
                step = dt / (self.time_constant + dt) * (last_tau - explained - self.estimate)
                if np.isfinite(step).all():
                    self.estimate += step
        np.clip(self.estimate, -bound, bound, out=self.estimate)  # also after a live change
        return self.estimate.copy()

    def sent(self, stamp: float, q: FloatArray, qd: FloatArray, tau: FloatArray) -> None:
        """The torque commanded for that state, held until the next."""
        self._last = (stamp, q.copy(), qd.copy(), tau.copy())
