"""Learning that one wild sample cannot poison, and that still follows a real change.

A sample (θ, x) is refused when its squared residual against the model exceeds ``chi2`` times
the model's own predictive variance, ‖x − μ(θ)‖² > chi2 · (σ_n² + σ²(θ)). Where the model is
unsure (σ² ≈ C = 1 m² far from its data) nothing plausible is refused; where it is sure, with
the learner's σ_n² = 1e-4 m² and the default chi2 = 400, a residual beyond 0.2 m is: a glitch
or a forged sample, not the swinging ball. (chi2 = 50, 7 cm, refused samples of the ball while
it learned the slow circle and changed seed 0 from 7.6 to 10.6 mm; at 400 experiments A and B
are bit-identical with and without the test.) A refused sample changes nothing.

A steady change of the world (a new tool, a bumped sensor) looks like outliers at first. Once
the last ``persist`` samples of a run of refusals *agree* — their residuals' mean r̄ is at
least ``STEADY`` times their RMS, a shift rather than scatter — the next ``persist`` samples are
tested against the model shifted by r̄ instead (‖x − μ(θ) − r̄‖² against the same bound), so the
model moves to the new world instead of refusing it for ever, while wild samples stay refused.
Refusals that scatter (junk, or a forger's alternating offsets) never open the test.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from fwgp_ros.models.sogp import SparseOnlineGP

STEADY = 0.5  # |mean residual| / RMS residual of a run of refusals that is a shift


class OutlierGate:
    def __init__(self, chi2: float, persist: int) -> None:
        """``chi2`` = 0 turns the test off; ``persist`` >= 1 samples."""
        if not (chi2 >= 0 and persist >= 1):
            raise ValueError(f"chi2 must be >= 0 and persist >= 1, got {chi2}, {persist}")
        self.chi2, self.persist = chi2, persist
        self.refused = 0  # samples refused, in all
        self.reopened = 0  # times a steady run of refusals shifted the test
        self._run: deque[np.ndarray] = deque(maxlen=persist)  # residuals of refusals in a row
        self._shift = np.zeros(0)  # r̄ while the shifted test lasts
        self._shifted_for = 0

    def learn(self, gp: SparseOnlineGP, theta: ArrayLike, x: ArrayLike) -> bool:
        """Update ``gp`` with (θ, x) unless refused; whether it learned. ValueError (from the
        GP) for invalid input."""
        shifted = self._shifted_for > 0
        if shifted:
            self._shifted_for -= 1
            if self._agrees_with_shift(gp, theta, x):
                return gp.update(theta, x)
        if gp.update(theta, x, self.chi2):
            self._run.clear()
            return True
        self.refused += 1
        if not shifted:
            self._refused_in_a_row(gp.predict(theta)[0], x)
        return False

    def _agrees_with_shift(self, gp: SparseOnlineGP, theta: ArrayLike, x: ArrayLike) -> bool:
        mu, var = gp.predict(theta)
        r = np.asarray(x, dtype=float) - mu - self._shift
        return float(r @ r) <= self.chi2 * (gp.noise_var + var)

    def _refused_in_a_row(self, mu: np.ndarray, x: ArrayLike) -> None:
        """Keep the last ``persist`` residuals of the run; once they are a shift, test
        against it for the next ``persist`` samples."""
        self._run.append(np.asarray(x, dtype=float) - mu)
        if len(self._run) < self.persist:
            return
        run = np.array(self._run)
        mean, rms = run.mean(axis=0), np.sqrt((run * run).sum(axis=1).mean())
        if np.linalg.norm(mean) >= STEADY * rms:
            self._shift, self._shifted_for = mean, self.persist
            self._run.clear()
            self.reopened += 1
