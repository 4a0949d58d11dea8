"""Learning that one wild sample cannot poison, and that still follows a real change.

A sample (θ, x) is refused when its squared residual against the model exceeds ``chi2`` times
the model's own predictive variance, ‖x − μ(θ)‖² > chi2 · (σ_n² + σ²(θ)). Where the model is
unsure (σ² ≈ C = 1 m² far from its data) nothing plausible is refused; where it is sure, with
the learner's σ_n² = 1e-4 m² and the default chi2 = 400, a residual beyond 0.2 m is: a glitch
or a forged sample, not the swinging ball. (chi2 = 50, 7 cm, refused samples of the ball while
it learned the slow circle and changed seed 0 from 7.6 to 10.6 mm; at 400 experiments A and B
are bit-identical with and without the test.) A refused sample changes nothing.

A steady change of the world (a new tool, a bumped sensor) looks like outliers at first; once
``persist`` samples in a row have been refused, the next ``persist`` samples are learned
without the test, so the model moves to the new world instead of refusing it for ever.
"""

from __future__ import annotations

from numpy.typing import ArrayLike

from fwgp_ros.models.sogp import SparseOnlineGP


class OutlierGate:
    def __init__(self, chi2: float, persist: int) -> None:
        """``chi2`` = 0 turns the test off; ``persist`` >= 1 samples."""
        if not (chi2 >= 0 and persist >= 1):
            raise ValueError(f"chi2 must be >= 0 and persist >= 1, got {chi2}, {persist}")
        self.chi2, self.persist = chi2, persist
        self.refused = 0  # samples refused, in all
        self.reopened = 0  # times persistent refusals opened the gate
        self._in_a_row = 0
        self._open_for = 0

    def learn(self, gp: SparseOnlineGP, theta: ArrayLike, x: ArrayLike) -> bool:
        """Update ``gp`` with (θ, x) unless refused; whether it learned. ValueError (from the
        GP) for invalid input."""
        if self._open_for > 0:
            self._open_for -= 1
            return gp.update(theta, x)
        if gp.update(theta, x, self.chi2):
            self._in_a_row = 0
            return True
        self.refused += 1
        self._in_a_row += 1
        if self._in_a_row >= self.persist:
            self._in_a_row, self._open_for = 0, self.persist
            self.reopened += 1
        return False
