"""The joint reference q_d, q̇_d, q̈_d that the controller tracks, from a stream of IK targets.

The IK publishes one target θ_d per period, each stamped with the time it is meant for, but
delivery across processes jitters and sometimes skips. A target that comes with its velocity
θ̇_d (the analytic and LWPR IKs send one: the velocity they integrate the target with) is
taken as it is, and only the acceleration is estimated, from the velocities' stamped
differences, low-passed. A target without one gets its velocity estimated from the positions'
stamped differences, low-passed too (a target stream is a position signal: differentiating it
raw would amplify every ripple into a torque spike), at the cost of the filter's lag: on a
path of 4 s that lag was the larger part of the loop's error (docs/algorithms.md, "The joint
reference").

The reference is evaluated at the time of the state being controlled, before or after the
last target's stamp (a target is made one period ahead; a late one is behind): the controller
drives toward q_d(t), not q_d(t + lead). The filters' own lag (the velocity trails by
dt/2 + ``velocity_tau``) is not carried forward along the acceleration: exact on a smooth path,
it amplified a learned target stream's roughness (docs/algorithms.md, "The joint reference").

The filters and the evaluation are compiled, in numpy's order of operations (as the speed
guard's arithmetic is): the controller runs them every period.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit
from fwgp_ros.timing import restarted

FloatArray = NDArray[np.float64]


class JointReference:
    def __init__(
        self, velocity_tau: float, accel_tau: float, max_extrapolation: float, max_gap: float
    ) -> None:
        self.velocity_tau = velocity_tau
        self.accel_tau = accel_tau
        self.max_extrapolation = max_extrapolation
        self.max_gap = max_gap  # s: a longer gap restarts the estimate from rest
        self.reset()

    def reset(self) -> None:
        self.stamp: float | None = None
        self.target = np.zeros(0)
        self.velocity = np.zeros(0)
        self.accel = np.zeros(0)

    def takes(self, stamp: float) -> bool:
        """Whether :meth:`add` takes a target stamped ``stamp``."""
        return self.stamp is None or stamp > self.stamp or restarted(stamp, self.stamp)

    def add(self, stamp: float, target: FloatArray, velocity: FloatArray | None = None) -> bool:
        """Take a new target, with its velocity if the sender gives one; return False
        (ignored) if it is not newer than the last one (unless far older: its source
        restarted, and the estimate starts over)."""
        if not self.takes(stamp):
            return False
        target = np.asarray(target, dtype=float)
        if (velocity is not None and np.shape(velocity) != target.shape) or (
                self.stamp is not None and target.shape != self.target.shape):
            raise ValueError(f"a target of shape {target.shape} (velocity "
                             f"{np.shape(velocity)}) for a reference of {self.target.shape}")
        if self.stamp is not None and restarted(stamp, self.stamp):
            self.reset()
        if self.stamp is None or stamp - self.stamp > self.max_gap:
            self.velocity = np.zeros_like(target) if velocity is None else np.array(velocity)
            self.accel = np.zeros_like(target)
        else:
            dt = stamp - self.stamp
            if velocity is None:
                new_velocity = _low_passed_rate(self.velocity, target, self.target, dt,
                                                dt / (self.velocity_tau + dt))
            else:
                new_velocity = np.array(velocity, dtype=float)
            self.accel = _low_passed_rate(self.accel, new_velocity, self.velocity, dt,
                                          dt / (self.accel_tau + dt))
            self.velocity = new_velocity
        self.stamp = stamp
        self.target = np.array(target, dtype=float)
        return True

    def at(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q_d, q̇_d, q̈_d for a state stamped ``t`` (requires one target); ``t`` is at most
        ``max_extrapolation`` from the last target's stamp, either way."""
        if self.stamp is None:
            raise RuntimeError("JointReference.at() before the first target")
        h = min(max(t - self.stamp, -self.max_extrapolation), self.max_extrapolation)
        position, velocity = np.empty(self.target.shape[0]), np.empty(self.target.shape[0])
        _extrapolated(self.target, self.velocity, self.accel, h, position, velocity)
        return position, velocity, self.accel.copy()


@njit
def _low_passed_rate(filtered: FloatArray, value: FloatArray, previous: FloatArray, dt: float,
                     gain: float) -> FloatArray:
    """filtered + gain · ((value − previous) / dt − filtered): a new array."""
    out = np.empty(filtered.shape[0])
    for i in range(filtered.shape[0]):
        out[i] = filtered[i] + gain * ((value[i] - previous[i]) / dt - filtered[i])
    return out


@njit
def _extrapolated(target: FloatArray, velocity: FloatArray, accel: FloatArray, h: float,
                  position_out: FloatArray, velocity_out: FloatArray) -> None:
    """The reference ``h`` s after the last target's stamp, at constant acceleration."""
    half_h = 0.5 * h
    for i in range(target.shape[0]):
        velocity_out[i] = velocity[i] + h * accel[i]
        position_out[i] = target[i] + h * (velocity_out[i] - half_h * accel[i])
