"""One IK step per control period: the target rate-limited, and excited while the model is poor.

A poor early model can ask for a bad posture, but the target moves towards it at most
``max_step`` per period (the joint speed limits × the period), so it never jumps.

**Excitation.** A forward model learns only from the postures the arm visits, and with the SE
kernel every gradient the inversion follows (of μ, of σ², of the rest term) lies in the span of
θ_b − θ over the basis points θ_b and θ_rest. Started at θ_current, CG never leaves the affine
hull of the data; when the arm tracks its targets exactly (the ideal world) the data never leave
it either, and the model, right along the path it has seen and blind across it, cannot find the
way to x_d (docs/generalisation.md: an eight in the xz plane stayed at 200 mm, the arm on a
curve of joint space). Closed-loop identification needs persistent excitation. While the model's
own residual at its solution, ‖x_d − μ(θ*)‖, exceeds ``exploration_residual`` (the model says it
cannot reach x_d), a seeded smooth random signal is added to the solution: per joint, white
noise through two first-order lags of time constant ``exploration_tau``, scaled to a stationary
std of ``exploration_std`` at twice that residual and growing with it up to
``exploration_max_gain`` times that, so a model far off its target moves the arm far enough
for new basis points, while its speed and acceleration stay far below the arm's limits (and,
slow, it does not pump a hanging ball, whose own frequency is 1.1 Hz). Once the model reaches
its targets it is off and costs no accuracy. The next inversion starts from the joints minus
the excitation applied, so it never accumulates into a random walk of the null space
(measured: 32 bases added in 30 s instead of 1993). It also moves the untrained arm off its
single basis point, the stationary point where CG cannot start.

A period is one compiled call (:func:`_step`): the solve, the step toward its solution, the
catch-up limit and the excitation, in the order of operations the numpy code had (its J·step
through numba's BLAS, SciPy's OpenBLAS, which gave numpy's bits on every product measured),
so runs repeated to the bit across the change.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.ik.cg_inverse import (
    CGInverse,
    ForwardModel,
    IKResult,
    calling_back,
    dot,
    evaluate,
    result,
    solve_kernel,
)
from fwgp_ros.jit import njit
from fwgp_ros.normals import BlockNormals
from fwgp_ros.vector_checks import clipped, max_abs_difference, stepped

FloatArray = NDArray[np.float64]


class RateLimitedIK:
    def __init__(
        self,
        solver: CGInverse,
        max_step: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        period: float,
        exploration_std: float = 0.02,
        exploration_tau: float = 1.0,
        exploration_residual: float = 0.01,
        exploration_max_gain: float = 3.0,
        seed: int = 0,
        trust_radius: float = math.inf,
        catch_up_speed: float = math.inf,
    ) -> None:
        if not (exploration_std >= 0 and exploration_tau > 0 and exploration_residual > 0
                and exploration_max_gain >= 1 and period > 0):
            raise ValueError("exploration_std must be >= 0; exploration_tau, "
                             "exploration_residual and period > 0; exploration_max_gain >= 1")
        if not (catch_up_speed > 0 and trust_radius > 0):
            raise ValueError("catch_up_speed and trust_radius must be > 0 (inf: no limit)")
        self.solver = solver
        self.max_step = np.asarray(max_step, dtype=float)
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.residual_on = exploration_residual
        self.max_gain = exploration_max_gain
        rho = math.exp(-period / exploration_tau)
        self.rho = rho
        # Double pole at ρ: var = drive² (1 − ρ)² (1 + ρ²) / (1 − ρ²)³ for x ← ρx + (1 − ρ)u.
        self.drive = exploration_std * math.sqrt((1 - rho * rho) ** 3 / (1 + rho * rho)) / (1 - rho)
        self.trust_radius = trust_radius
        self.catch_up = catch_up_speed * period  # m per period beyond the desired point's step
        self.x_previous: FloatArray | None = None
        self.nominal: FloatArray | None = None  # the target without the excitation
        self.white_noise = BlockNormals(seed, self.max_step.shape[0])
        self.noise = np.zeros(self.max_step.shape)  # the first lag's state
        self.excitation = np.zeros(self.max_step.shape)  # the second lag's state [rad]
        self.applied = np.zeros(self.max_step.shape)  # what the last target carried [rad]
        self.target: FloatArray | None = None
        self.excited_steps = 0

    def hold(self, q: FloatArray) -> FloatArray:
        """The target to hold: the posture found at the first call, then the last target —
        unless the joints are farther from it than one trust region (the arm was reset or
        moved by hand): then the posture they are in, so the arm is not dragged back."""
        if self.target is None or max_abs_difference(q, self.target) > self.trust_radius:
            self.target = np.array(q, dtype=float)
            self.nominal = self.x_previous = None
            self.applied = np.zeros(self.target.shape)
        return self.target

    def step(
        self, model: ForwardModel, x_desired: FloatArray, q: FloatArray, penalties: int = 0,
        share: float = 1.0,
    ) -> IKResult:
        """Invert ``model`` at ``x_desired`` from the current joints ``q``; move the target
        by at most ``share`` periods' step (the periods its stamp is after the last target's;
        one exactly in lockstep and headless, whose runs must repeat to the bit)."""
        share = max(share, 0.0)
        max_step = self.max_step if share == 1.0 else self.max_step * share
        allowed = self.catch_up if share == 1.0 else self.catch_up * share
        start = self.hold(q)
        nominal = start - self.applied if self.nominal is None else self.nominal
        solve = self.solver.arguments(model, x_desired, q - self.applied, penalties,
                                      self.trust_radius)
        previous = _NONE if self.x_previous is None else self.x_previous
        out = tuple(np.empty(start.shape[0]) for _ in range(3))  # nominal, applied, target
        outputs = calling_back(model, _step, (
            solve, nominal, max_step, allowed, previous, self.noise, self.excitation,
            self.white_noise.upcoming(), self.rho, self.drive, self.residual_on, self.max_gain,
            start, self.lower, self.upper, *out))
        solved = result(*outputs)  # ValueError, nothing changed, if the model is not finite
        self.white_noise.draw()
        self.x_previous = np.array(x_desired, dtype=float)
        self.excited_steps += outputs[-1] > 0.0
        self.nominal, self.applied, self.target = out
        return solved


_NONE = np.empty(0)  # no previous desired point


@njit
def _step(solve: tuple[Any, ...], nominal: FloatArray, max_step: FloatArray, allowed: float,
          previous: FloatArray, noise: FloatArray, excitation: FloatArray, white: FloatArray,
          rho: float, drive: float, residual_on: float, max_gain: float, start: FloatArray,
          lower: FloatArray, upper: FloatArray, nominal_out: FloatArray,
          applied_out: FloatArray, target_out: FloatArray
          ) -> tuple[FloatArray, int, float, bool, int, float]:
    """One period in one call: the inversion (:func:`solve_kernel`'s outputs, then the
    excitation's gain), the step toward its solution within ``max_step`` and the catch-up
    limit (``allowed`` m beyond the desired point's own step; inf: none), and
    :func:`_advance`. Nothing changes if the model is not finite at the start (0
    evaluations)."""
    theta, evals, rr, converged, iterations = solve_kernel(*solve)
    if evals == 0:
        return theta, evals, rr, converged, iterations, 0.0
    step = _clipped_difference(theta, nominal, max_step)
    if math.isfinite(allowed):
        x_desired = solve[8]
        p = x_desired.shape[0]
        if previous.shape[0] == p:
            dx = x_desired - previous
            allowed += math.sqrt(dot(dx, dx))
        x, J = np.empty(solve[18]), np.empty((solve[18], nominal.shape[0]))
        evaluate(*solve[:8], nominal, x, J)
        moved_by = J[:p] @ step  # BLAS (SciPy's OpenBLAS): numpy's bits, measured
        moved = math.sqrt(dot(moved_by, moved_by))
        if moved > allowed:
            step *= allowed / moved
    gain = math.sqrt(rr) / residual_on - 1.0  # clamped to [0, max_gain] as Python's max, min
    if 0.0 > gain:
        gain = 0.0
    if max_gain < gain:
        gain = max_gain
    _advance(nominal, step, noise, excitation, white, rho, drive, gain, start, max_step,
             lower, upper, nominal_out, applied_out, target_out)
    return theta, evals, rr, converged, iterations, gain


@njit
def _clipped_difference(theta: FloatArray, nominal: FloatArray,
                        max_step: FloatArray) -> FloatArray:
    """clip(θ − nominal, −max_step, max_step)."""
    out = np.empty(theta.shape[0])
    for i in range(theta.shape[0]):
        out[i] = clipped(theta[i] - nominal[i], -max_step[i], max_step[i])
    return out


@njit
def _advance(nominal: FloatArray, step: FloatArray, noise: FloatArray, excitation: FloatArray,
             white: FloatArray, rho: float, drive: float, gain: float, start: FloatArray,
             max_step: FloatArray, lower: FloatArray, upper: FloatArray,
             nominal_out: FloatArray, applied_out: FloatArray, target_out: FloatArray) -> None:
    """The nominal target moved by ``step``; the excitation's two lags one period on (in
    place); the target: the nominal one plus ``gain`` times the excitation, within the limits
    and ``max_step`` of ``start``."""
    for i in range(nominal.shape[0]):
        nominal_out[i] = nominal[i] + step[i]
        noise[i] = noise[i] * rho + drive * white[i]
        excitation[i] = excitation[i] * rho + (1.0 - rho) * noise[i]
        applied_out[i] = gain * excitation[i]
        goal = clipped(nominal_out[i] + applied_out[i], lower[i], upper[i])
        target_out[i] = stepped(start[i], goal, max_step[i])
