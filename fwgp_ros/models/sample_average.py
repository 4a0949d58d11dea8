"""The mean of the learner's (θ, x) samples over a window of sample time.

A payload that swings, the ball on its string, moves the tracked point about where the joints
put it at the pendulum's frequency. A model that learns each sample follows that swing, the IK
moves the flange to undo what the model now predicts, and, since the model learns it a little
later, the flange's motion then feeds the swing instead of damping it (docs/ball.md, "What
kept the ball swinging"). The mean over one swing period has no swing in it: a window of
length T averages away every motion of period T (and T/2, T/3, ...), and leaves slow motion,
what the model is for, nearly as it is. θ and x are averaged alike, so a pair still belongs to
one posture. A window of 0 passes each sample on, as the paper learns them.

The mean of all samples in the window also takes out much of any motion faster than the
window: of the fast ball circle's 1.6 Hz orbit, which the model must learn, a 0.9 s mean keeps
22 %. With ``pair``, only the newest sample and the one half a window before it are averaged:
a motion of period T (the window) is still taken out, and the orbit keeps 65 %
(|cos(π f T / 2)|).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
MAX_WINDOW = 10.0  # s
MAX_SAMPLES = 5000  # kept at most (10 s at 500 Hz), whatever the rate they come at
RESTART_GAP = 0.1  # s without samples (or the window, if longer) after which a mean starts anew


class SampleAverage:
    """Stamped samples in, their mean over the last ``window`` s out (of the newest
    MAX_SAMPLES at most), once the window is full; stamps that go back (a restarted source)
    or a gap longer than the window and RESTART_GAP start it afresh. Stamps are compared in
    whole nanoseconds: in seconds, t − window rounds either side of an earlier stamp, and the
    window would hold one sample more or less from one period to the next (exact for sim
    time, to a fraction of a microsecond for wall-clock stamps)."""

    def __init__(self, window: float, pair: bool = False) -> None:
        if not 0 <= window <= MAX_WINDOW:
            raise ValueError(f"window {window} s must be in [0, {MAX_WINDOW}]")
        self.window = window
        self.pair = pair
        self.window_ns = round((window / 2 if pair else window) * 1e9)  # the samples kept
        self.aged: tuple[FloatArray, FloatArray] | None = None  # newest to leave them
        self.gap_ns = max(self.window_ns, round(RESTART_GAP * 1e9))
        self.samples: deque[tuple[int, FloatArray, FloatArray]] = deque()
        self.theta_sum = np.zeros(0)
        self.x_sum = np.zeros(0)
        self.full = False
        self.restarts = 0

    def add(self, stamp: float, theta: FloatArray,
            x: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """The mean (θ, x) over (stamp − window, stamp] (with ``pair``: of this sample and the
        newest at or before stamp − window / 2), or None while the window fills."""
        if self.window == 0:
            return theta, x
        now = round(stamp * 1e9)
        if self.samples and not self.samples[-1][0] < now <= self.samples[-1][0] + self.gap_ns:
            self.restart()
        if not self.samples:
            self.theta_sum, self.x_sum = np.zeros_like(theta), np.zeros_like(x)
        self.theta_sum, self.x_sum = self.theta_sum + theta, self.x_sum + x  # shapes checked
        self.samples.append((now, theta.copy(), x.copy()))
        while self.samples[0][0] <= now - self.window_ns or len(self.samples) > MAX_SAMPLES:
            _, old_theta, old_x = self.samples.popleft()
            self.theta_sum -= old_theta
            self.x_sum -= old_x
            self.aged = old_theta, old_x
            self.full = True
        if not self.full:
            return None
        if self.pair and self.aged is not None:
            return (theta + self.aged[0]) / 2, (x + self.aged[1]) / 2
        n = len(self.samples)
        return self.theta_sum / n, self.x_sum / n

    def restart(self) -> None:
        self.samples.clear()
        self.aged = None
        self.full = False
        self.restarts += 1
