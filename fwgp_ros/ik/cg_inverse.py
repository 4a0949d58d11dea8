"""Inverse kinematics by conjugate-gradient minimisation of a forward model (paper eq. 2 and 5).

    F(θ) = ‖x_d − μ(θ)‖² + λ·½‖θ − θ_rest‖²,   ∇F = −2 J(θ)ᵀ (x_d − μ(θ)) + λ (θ − θ_rest)

minimised by nonlinear conjugate gradient (Polak–Ribière+, Nocedal & Wright §5.2) from θ_current,
so that the solution stays on the branch the arm is on. The model is anything that maps θ to
(μ(θ), J(θ)) — the analytic DH kinematics or a learned GP — and one such call is one evaluation.

Line search: strong Wolfe conditions (c1 = 1e-4, c2 = 0.1, the value N&W recommend for CG) by
bracketing and cubic-interpolation zoom (N&W Algorithms 3.5/3.6). The first trial step is the
minimiser along d of the Gauss–Newton model of F, a0 = −∇Fᵀd / (2‖J d‖² + λ‖d‖²): it uses the J
of the current point, costs no evaluation, and on a near-linear least-squares problem usually
meets the Wolfe conditions at once, which is where the low evaluation counts come from.

Joint limits: an active-set method on the box. Joints at a bound whose gradient points out of
the box are held (their direction component is zero); each step is capped at the largest
feasible length along d, and when the cap is hit (a bound becomes active) or a joint is released,
CG restarts from the projected steepest descent. We chose this over projecting the path (which
breaks the Wolfe theory) and over a smooth reparametrisation θ = c + h·sin(u) (which distorts
the problem everywhere, also far from the limits where the WAM spends its time): inside the box
the iteration is plain PR+ CG, and no iterate can leave the box. The cap is only computed when a
trial step could reach a bound (tracked through the distance travelled from θ_current).

Tolerance: with λ > 0 the minimiser of F itself misses x_d by about λ‖θ − θ_rest‖/(2σ_min(J)),
≈ 2e-5 m for the WAM; below that CG would spend its evaluations trading residual for posture along
the null space of J. Hence the default ``tol`` of 5e-5 m (0.05 mm).

**Compiled.** The whole solve is one call of a numba kernel (:func:`solve_kernel`): at 500 Hz a
numpy CG spent ~90 % of its time in Python call overhead. The kernel evaluates the models it knows
itself — a :class:`KernelModel`: the GP mean, the GP mean with the variance penalty √β·σ(θ)
appended (:mod:`fwgp_ros.ik.variance_penalty`), the analytic DH kinematics
(:data:`true_kinematics`) — and calls back into Python (numba's object mode, ~5 µs an
evaluation) for any other :class:`ForwardModel` callable, so there is one algorithm for all.
The numpy original is the reference the tests hold this one to (``test/reference_cg.py``).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.jit import njit, objmode
from fwgp_ros.kinematics.wam_dh import DH_TABLE, JOINT_LOWER, JOINT_UPPER, THETA_REST, dh_forward
from fwgp_ros.models import sogp_jit
from fwgp_ros.models.sogp import check_vector

FloatArray = NDArray[np.float64]
Args = tuple[Any, ...]  # the kernel's model, point pool and problem, passed as numba tuples

C1 = 1e-4
C2 = 0.1

# Model kinds of the compiled evaluation.
GP_MEAN, GP_VARIANCE_PENALTY, DH_KINEMATICS, PYTHON_CALLABLE = 0, 1, 2, 3


class ForwardModel(Protocol):
    """x = g(θ): returns the task-space position (p,) and its Jacobian (p×n) at θ (n,).

    A model may append ``penalties`` residuals after the p task components (see
    :meth:`CGInverse.solve`): their target is 0; their squares add to F, not to the residual.
    """

    def __call__(self, theta: FloatArray, /) -> tuple[FloatArray, FloatArray]: ...


def _none() -> FloatArray:
    return np.empty((0, 0))


@dataclass(frozen=True, eq=False)
class KernelModel:
    """A forward model the compiled CG evaluates itself: its kind and the arrays it needs.

    GP kinds: ``basis`` (m×n), ``alpha`` (m×D), ``C`` (m×m), ``amplitude``, ``inv_w`` (n,) and
    ``scale`` = √β; the DH kind: ``table`` (the DH rows a, α, d, offset). Unused arrays are
    empty, so every kind has the one compiled signature. Callable as a :class:`ForwardModel`.
    """

    kind: int
    outputs: int  # rows of x: task components + penalties
    table: FloatArray = field(default_factory=_none)
    basis: FloatArray = field(default_factory=_none)
    alpha: FloatArray = field(default_factory=_none)
    C: FloatArray = field(default_factory=_none)
    amplitude: float = 0.0
    inv_w: FloatArray = field(default_factory=lambda: np.empty(0))
    scale: float = 0.0

    @property
    def inputs(self) -> int:
        return self.table.shape[0] if self.kind == DH_KINEMATICS else self.inv_w.shape[0]

    def __call__(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        theta = check_vector("theta", theta, self.inputs)
        x, J = np.empty(self.outputs), np.empty((self.outputs, self.inputs))
        evaluate(self.kind, self.table, self.basis, self.alpha, self.C, self.amplitude,
                 self.inv_w, self.scale, theta, x, J)
        return x, J


true_kinematics = KernelModel(DH_KINEMATICS, 3, table=DH_TABLE)
"""The analytic WAM flange position and Jacobian as a :class:`ForwardModel`."""


class IKResult(NamedTuple):
    """Outcome of one inversion; ``residual`` = ‖x_d − μ(θ)‖ [m] at the returned θ [rad].

    ``converged`` means a stopping test held (residual ≤ tol, or a stationary point of F on the
    box, e.g. for an unreachable target) before the evaluation budget ran out. A named tuple:
    made every period, a quarter of a frozen dataclass's cost.
    """

    theta: FloatArray
    n_evals: int
    residual: float
    converged: bool
    iterations: int


class CGInverse:
    """Bounded PR+ nonlinear CG for g⁻¹(x_d); configure once, call :meth:`solve` per cycle."""

    def __init__(
        self,
        lam: float = 1e-5,
        theta_rest: ArrayLike = THETA_REST,
        lower: ArrayLike = JOINT_LOWER,
        upper: ArrayLike = JOINT_UPPER,
        max_evals: int = 50,
        tol: float = 5e-5,
        gtol: float = 1e-12,
    ) -> None:
        """``tol`` on the residual [m]; ``gtol`` on ‖∇F‖ over the free joints [m²/rad]."""
        lower = np.asarray(lower, dtype=float)
        if lower.ndim != 1 or lower.size == 0:
            raise ValueError(f"lower must be a non-empty vector, got shape {lower.shape}")
        n = lower.shape[0]
        self._lower = check_vector("lower", lower, n)
        self._upper = check_vector("upper", upper, n)
        self._rest = check_vector("theta_rest", theta_rest, n)
        if not np.all(self._lower < self._upper):
            raise ValueError("every lower joint limit must be below its upper limit")
        if not (math.isfinite(lam) and lam >= 0.0):
            raise ValueError(f"lam must be finite and >= 0, got {lam}")
        if int(max_evals) < 1:
            raise ValueError(f"max_evals must be >= 1, got {max_evals}")
        if not (math.isfinite(tol) and tol >= 0.0 and math.isfinite(gtol) and gtol >= 0.0):
            raise ValueError(f"tol and gtol must be finite and >= 0, got {tol}, {gtol}")
        self.lam = float(lam)
        self.max_evals = int(max_evals)
        self.tol = float(tol)
        self.gtol = float(gtol)

    def solve(
        self,
        model: ForwardModel,
        x_desired: ArrayLike,
        theta_current: ArrayLike,
        penalties: int = 0,
        trust_radius: float = math.inf,
    ) -> IKResult:
        """Minimise F from θ_current (clipped into the limits); never leaves them, never NaN.

        ``penalties``: how many penalty residuals the model appends to x (e.g. √β·σ(θ)).
        ``trust_radius`` [rad]: the solution stays within it of θ_current on every joint — a
        learned model is only trusted near the data the arm is gathering (docs/algorithms.md).
        """
        args = self.arguments(model, x_desired, theta_current, penalties, trust_radius)
        return result(*calling_back(model, solve_kernel, args))

    def arguments(self, model: ForwardModel, x_desired: ArrayLike, theta_current: ArrayLike,
                  penalties: int, trust_radius: float) -> Args:
        """:func:`solve_kernel`'s arguments for :meth:`solve`'s, checked (ValueError)."""
        n = self._lower.shape[0]
        x_d = np.asarray(x_desired, dtype=float)
        if x_d.ndim != 1 or x_d.size == 0:
            raise ValueError(f"x_desired must be a non-empty vector, got shape {x_d.shape}")
        x_d = check_vector("x_desired", x_d, x_d.shape[0])
        theta0 = check_vector("theta_current", theta_current, n)
        if not trust_radius > 0:
            raise ValueError(f"trust_radius must be > 0, got {trust_radius}")
        if int(penalties) < 0:
            raise ValueError(f"penalties must be >= 0, got {penalties}")
        q = x_d.shape[0] + int(penalties)
        if isinstance(model, KernelModel):
            if (model.outputs, model.inputs) != (q, n):
                raise ValueError(f"model returned x ({model.outputs},), J ({model.outputs}, "
                                 f"{model.inputs}); expected ({q},), ({q}, {n})")
        else:
            model = _python_kind(q)
        return (model.kind, model.table, model.basis, model.alpha, model.C, model.amplitude,
                model.inv_w, model.scale, x_d, theta0, self._lower, self._upper,
                float(trust_radius), self._rest, self.lam, self.max_evals, self.tol, self.gtol,
                model.outputs)


def result(theta: FloatArray, evals: int, rr: float, converged: bool, iterations: int,
           *_: Any) -> IKResult:
    """The :class:`IKResult` of :func:`solve_kernel`'s outputs (and a caller's after them)."""
    if evals == 0:
        raise ValueError("forward model is not finite at theta_current")
    return IKResult(theta, evals, math.sqrt(rr), converged, iterations)


def calling_back(model: ForwardModel, kernel: Callable[..., Any], args: Args) -> Any:
    """``kernel(*args)``; if ``model`` is a Python callable, the one its evaluations call back
    (reentrant: a model may solve within its call)."""
    if isinstance(model, KernelModel):
        return kernel(*args)
    outer = getattr(_python_model, "model", None)
    _python_model.model = model
    try:
        return kernel(*args)
    finally:
        _python_model.model = outer


# ------------------------------------------------------------------------ compiled kernel
_python_model = threading.local()


@cache
def _python_kind(outputs: int) -> KernelModel:
    """The kernel's stand-in for a Python model of ``outputs`` rows (called back per evaluation)."""
    return KernelModel(PYTHON_CALLABLE, outputs)


def _call_python(theta: FloatArray, q: int) -> tuple[FloatArray, FloatArray]:
    """One evaluation of the Python model of the current solve, checked and made contiguous."""
    x, J = _python_model.model(theta)
    n = theta.shape[0]
    if np.shape(x) != (q,) or np.shape(J) != (q, n):
        raise ValueError(
            f"model returned x {np.shape(x)}, J {np.shape(J)}; expected ({q},), ({q}, {n})"
        )
    return np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(J, dtype=np.float64)


@njit
def evaluate(kind: int, table: FloatArray, basis: FloatArray, alpha: FloatArray,
             C: FloatArray, amplitude: float, inv_w: FloatArray, scale: float,
             theta: FloatArray, x: FloatArray, J: FloatArray) -> None:
    """x (q,) and J (q×n) of the model at θ."""
    if kind == DH_KINEMATICS:
        dh_forward(table, theta, x, J)
    elif kind == PYTHON_CALLABLE:
        with objmode(xp="float64[::1]", Jp="float64[:, ::1]"):
            xp, Jp = _call_python(theta, x.shape[0])
        x[:] = xp
        J[:, :] = Jp
    else:
        D = alpha.shape[1]
        dvar = np.empty(theta.shape[0])
        penalty = kind == GP_VARIANCE_PENALTY
        var = sogp_jit.predict(basis, alpha, C, amplitude, inv_w, theta, x[:D], J[:D], dvar,
                               True, penalty)
        if penalty:  # the residual √β·σ(θ), with target 0
            sigma = math.sqrt(max(var, 1e-12))
            x[D] = scale * sigma
            J[D, :] = (0.5 * scale / sigma) * dvar


@njit
def solve_kernel(kind: int, table: FloatArray, basis: FloatArray, alpha: FloatArray,
                 C: FloatArray, amplitude: float, inv_w: FloatArray, scale: float,
                 x_d: FloatArray, theta_start: FloatArray, limit_lo: FloatArray,
                 limit_hi: FloatArray, trust_radius: float, rest: FloatArray, lam: float,
                 max_evals: int, tol: float, gtol: float,
                 q: int) -> tuple[FloatArray, int, float, bool, int]:
    """The solve: (θ, evaluations, ‖r‖², converged, iterations); 0 evaluations: not finite at
    the start. Points live in 4 slots (current, bracket ends, trial) of the arrays below."""
    n = theta_start.shape[0]
    theta0 = np.minimum(np.maximum(theta_start, limit_lo), limit_hi)
    lo = np.maximum(limit_lo, theta0 - trust_radius)
    hi = np.minimum(limit_hi, theta0 + trust_radius)
    model = (kind, table, basis, alpha, C, amplitude, inv_w, scale)
    pool = (np.empty((4, n)), np.empty((4, n)), np.empty((4, q, n)), np.empty(4), np.empty(4),
            np.empty(4), np.zeros(1, np.int64))  # θ, ∇F, J, F, ‖r_task‖², ‖r‖², evaluations
    problem = (x_d, rest, lam, lo, hi, tol * tol, max_evals)
    TH, G, JJ, F, _, RRA, count = pool
    P = 0
    TH[P] = theta0
    _point(model, pool, problem, P)
    if not (math.isfinite(F[P]) and np.isfinite(G[P]).all()):
        return theta0, 0, math.inf, False, 0
    # Until a bound is touched every joint is free and ‖θ − θ0‖∞ < margin keeps θ in the box.
    margin = min((theta0 - lo).min(), (hi - theta0).min())
    moved = 0.0
    touching = margin <= 0.0
    free = _free(TH[P], G[P], lo, hi) if touching else np.ones(n)
    gf = G[P] * free
    gg = dot(gf, gf)
    d = -gf
    tol2, gtol2 = tol * tol, gtol * gtol
    iterations, since_restart = 0, 0
    converged = False
    while True:
        if RRA[P] <= tol2 or gg <= gtol2:
            converged = True
            break
        if count[0] >= max_evals:
            break
        iterations += 1
        gd = dot(G[P], d)
        if not gd < 0.0:  # PR+ lost descent: restart
            d, gd, since_restart = -gf, -gg, 0
        dd = dot(d, d)
        norm_d = math.sqrt(dd)
        Jd = JJ[P] @ d
        curv = 2.0 * dot(Jd, Jd) + lam * dd
        a0 = -gd / curv if curv > 0.0 else 1.0 / norm_d
        a_safe = 0.0 if touching else (margin - moved) / norm_d
        new, a, capped = _line_search(model, pool, problem, P, d, gd, a0, a_safe)
        if new < 0:
            if since_restart == 0:
                break  # no decrease even along steepest descent: as good as it gets
            d, since_restart = -gf, 0
            continue
        moved += a * norm_d
        had_free = touching  # ``free`` belongs to the current point
        touching = touching or capped
        changed = False
        if touching:
            new_free = _free(TH[new], G[new], lo, hi)
            changed = had_free and bool((new_free != free).any())
            free = new_free
        gf_new = G[new] * free
        gg_new = dot(gf_new, gf_new)
        since_restart += 1
        if capped or changed or since_restart >= n:
            d, since_restart = -gf_new, 0
        else:
            beta = max(0.0, (gg_new - dot(gf_new, gf)) / gg)
            d = beta * d - gf_new
        P, gf, gg = new, gf_new, gg_new
    return TH[P].copy(), count[0], pool[4][P], converged, iterations


@njit
def _point(model: Args, pool: Args, problem: Args, s: int) -> None:
    """Evaluate the model at θ of slot s: F, ∇F, ‖r‖² (task part; with penalties) and J.

    The stopping tests use ‖r‖² with penalties: with a penalty CG minimises all of F, since
    stopping as soon as the mean alone hits the target would ignore the penalty's pull.
    """
    kind, table, basis, alpha, C, amplitude, inv_w, scale = model
    TH, G, JJ, F, RR, RRA, count = pool
    x_d, rest, lam = problem[0], problem[1], problem[2]
    count[0] += 1
    theta, J = TH[s], JJ[s]
    q, p = J.shape[0], x_d.shape[0]
    r = np.empty(q)
    evaluate(kind, table, basis, alpha, C, amplitude, inv_w, scale, theta, r, J)
    rr = 0.0
    for i in range(q):  # r = x_d − x, the penalties' targets 0
        r[i] = -r[i] + x_d[i] if i < p else -r[i]
        if i < p:
            rr += r[i] * r[i]
    rr_all = rr
    for i in range(p, q):
        rr_all += r[i] * r[i]
    dd = 0.0
    for i in range(theta.shape[0]):
        dd += (theta[i] - rest[i]) * (theta[i] - rest[i])
    f = rr_all + 0.5 * lam * dd
    rJ = r @ J  # BLAS, as before: its order of additions is no plain loop's
    for i in range(theta.shape[0]):
        G[s, i] = lam * (theta[i] - rest[i]) - 2.0 * rJ[i]
    if not math.isfinite(f):  # a model failure is just a very bad point
        f, rr, rr_all = math.inf, math.inf, math.inf
    F[s], RR[s], RRA[s] = f, rr, rr_all


@njit
def dot(a: FloatArray, b: FloatArray) -> float:
    """a·b summed in index order: as OpenBLAS's x86-64 ddot adds vectors of under 16 (no fused
    multiply-add; measured bit-equal on the runner's problems), so the solve kept its bits."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit
def _free(theta: FloatArray, g: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """1.0 for joints free to move, 0.0 for joints at a bound with ∇F pointing outwards."""
    held = ((theta <= lo) & (g > 0.0)) | ((theta >= hi) & (g < 0.0))
    return (~held).astype(np.float64)


@njit
def _max_step(theta: FloatArray, d: FloatArray, lo: FloatArray, hi: FloatArray) -> float:
    """Largest a ≥ 0 with θ + a·d inside the box."""
    a = math.inf
    for i in range(d.shape[0]):
        if d[i] != 0.0:
            a = min(a, ((hi[i] if d[i] > 0.0 else lo[i]) - theta[i]) / d[i])
    return max(a, 0.0)


@njit
def _spare(a: int, b: int, c: int) -> int:
    """A slot none of the live points a, b, c holds."""
    for s in range(4):
        if s != a and s != b and s != c:
            return s
    return -1


@njit
def _trial(model: Args, pool: Args, problem: Args, P: int, s: int, d: FloatArray, a: float,
           a_max: float) -> float:
    """Evaluate θ_P + a·d into slot s; φ'(a) = ∇F·d (its F made inf if φ' is not finite)."""
    TH = pool[0]
    lo, hi = problem[3], problem[4]
    for i in range(d.shape[0]):
        TH[s, i] = TH[P, i] + a * d[i]
    if a >= a_max:  # land on the bound that capped the step (θ + a·d may round 1 ulp short)
        TH[s] = np.minimum(np.maximum(TH[s], lo), hi)
    _point(model, pool, problem, s)
    gd = dot(pool[1][s], d)
    if not math.isfinite(gd):
        pool[3][s] = math.inf
    return gd


@njit
def _line_search(model: Args, pool: Args, problem: Args, P: int, d: FloatArray, gd0: float,
                 a: float, a_safe: float) -> tuple[int, float, bool]:
    """Strong-Wolfe step along d: (slot of the new point, step, capped by a bound); slot −1
    if no decrease within the budget or d is blocked.

    Steps up to ``a_safe`` are known to be feasible; beyond, the cap a_max is computed once.
    A trial that meets the residual tolerance and sufficient decrease is accepted at once.
    """
    TH, F, RRA, count = pool[0], pool[3], pool[5], pool[6]
    lo, hi, tol2, max_evals = problem[3], problem[4], problem[5], problem[6]
    a_max = math.inf
    if a > a_safe:
        a_max = _max_step(TH[P], d, lo, hi)
        if a_max <= 0.0:
            return -1, 0.0, False
        a = min(a, a_max)
    prev_a, prev, prev_gd = 0.0, P, gd0
    while count[0] < max_evals:
        t = _spare(P, prev, P)
        gd = _trial(model, pool, problem, P, t, d, a, a_max)
        if F[t] > F[P] + C1 * a * gd0 or (prev != P and F[t] >= F[prev]):
            return _zoom(model, pool, problem, P, d, gd0, prev_a, prev, prev_gd, a, t, gd,
                         a_max)
        if abs(gd) <= -C2 * gd0 or RRA[t] <= tol2 or a >= a_max:
            return t, a, a >= a_max
        if gd >= 0.0:
            return _zoom(model, pool, problem, P, d, gd0, a, t, gd, prev_a, prev, prev_gd,
                         a_max)
        # φ' still negative: extrapolate along the secant of φ', at least doubling the step.
        grow = (a - prev_a) * gd / (prev_gd - gd) if prev_gd < gd else math.inf
        prev_a, prev, prev_gd = a, t, gd
        a += min(max(grow, a), 10.0 * a)
        if a > a_safe and a_max == math.inf:
            a_max = _max_step(TH[P], d, lo, hi)
        a = min(a, a_max)
    if prev == P:
        return -1, 0.0, False
    return prev, prev_a, False


@njit
def _zoom(model: Args, pool: Args, problem: Args, P: int, d: FloatArray, gd0: float,
          a_lo: float, s_lo: int, g_lo: float, a_hi: float, s_hi: int, g_hi: float,
          a_max: float) -> tuple[int, float, bool]:
    """N&W Algorithm 3.6: shrink [lo, hi] (lo: best Armijo point) by safeguarded cubics."""
    F, RRA, count = pool[3], pool[5], pool[6]
    tol2, max_evals = problem[5], problem[6]
    while count[0] < max_evals:
        if abs(a_hi - a_lo) <= 1e-12 * max(a_lo, a_hi):
            break  # the bracket has collapsed: no smaller step is left to try
        a = _cubic_min(a_lo, F[s_lo], g_lo, a_hi, F[s_hi], g_hi)
        t = _spare(P, s_lo, s_hi)
        gd = _trial(model, pool, problem, P, t, d, a, a_max)
        if F[t] > F[P] + C1 * a * gd0 or F[t] >= F[s_lo]:
            a_hi, s_hi, g_hi = a, t, gd
            continue
        if abs(gd) <= -C2 * gd0 or RRA[t] <= tol2:
            return t, a, False
        if gd * (a_hi - a_lo) >= 0.0:
            a_hi, s_hi, g_hi = a_lo, s_lo, g_lo
        a_lo, s_lo, g_lo = a, t, gd
    if s_lo == P:
        return -1, 0.0, False
    return s_lo, a_lo, a_lo >= a_max


@njit
def _cubic_min(a0: float, f0: float, g0: float, a1: float, f1: float, g1: float) -> float:
    """Minimiser of the cubic through (a, φ, φ') at a0 and a1, kept 10 % inside the interval."""
    lo, hi = min(a0, a1), max(a0, a1)
    width = hi - lo
    if math.isfinite(f1) and math.isfinite(g1):
        d1 = g0 + g1 - 3.0 * (f0 - f1) / (a0 - a1)
        disc = d1 * d1 - g0 * g1
        if disc >= 0.0:
            d2 = math.copysign(math.sqrt(disc), a1 - a0)
            denom = g1 - g0 + 2.0 * d2
            if denom != 0.0:
                a = a1 - (a1 - a0) * (g1 + d2 - d1) / denom
                if lo + 0.1 * width <= a <= hi - 0.1 * width:
                    return a
    return lo + 0.5 * width
