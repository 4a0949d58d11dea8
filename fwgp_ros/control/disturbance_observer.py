"""The joint torques the controller's arm model does not explain, estimated from the motion.

A real arm loses torque in its cable drives (viscous and Coulomb friction) and its link masses
are known only roughly; computed torque alone then lags its reference, by 2.4 mm on the
figure eight in the realistic world even with the true kinematics (docs/algorithms.md). The
observer compares the torque sent over the last period with the torque the model says the
measured motion took (inverse dynamics at the last state, with the acceleration
differentiated from the two velocities), low-passes the difference with ``time_constant``
and the law adds the estimate, within a fraction of the torque limits. The filter is compiled,
in numpy's order of operations: it runs every period.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit
from fwgp_ros.vector_checks import clipped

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
        sent = explained = self.estimate
        gain = math.nan  # no update (a step that is not finite), only the clip
        if self._last is not None:
            last_stamp, last_q, last_qd, last_tau = self._last
            dt = stamp - last_stamp
            if 0.0 < dt <= self.max_gap:
                sent = last_tau
                explained = self.inverse_dynamics(last_q, last_qd, (qd - last_qd) / dt)
                gain = dt / (self.time_constant + dt)
        # clipped into the bound whether updated or not: also after a live change of it
        _filtered(self.estimate, sent, explained, gain, bound)
        return self.estimate.copy()

    def sent(self, stamp: float, q: FloatArray, qd: FloatArray, tau: FloatArray) -> None:
        """The torque commanded for that state, held until the next."""
        self._last = (stamp, q.copy(), qd.copy(), tau.copy())


@njit
def _filtered(estimate: FloatArray, sent: FloatArray, explained: FloatArray, gain: float,
              bound: FloatArray) -> None:
    """estimate += gain · (sent − explained − estimate) if that is finite everywhere, then
    estimate clipped into ±bound, in place."""
    n = estimate.shape[0]
    step = np.empty(n)
    finite = True
    for i in range(n):
        step[i] = gain * ((sent[i] - explained[i]) - estimate[i])
        finite &= math.isfinite(step[i])
    for i in range(n):
        if finite:
            estimate[i] += step[i]
        estimate[i] = clipped(estimate[i], -bound[i], bound[i])
