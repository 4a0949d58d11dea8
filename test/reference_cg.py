"""Independent references the compiled kernels are tested against (and benchmarked against in
bench/bench_gp.py): the numpy CG inversion the compiled one replaced, the numpy DH kinematics,
and the GP's prediction and its gradients in plain numpy from the public α, C and basis.

The CG is the algorithm of :mod:`fwgp_ros.ik.cg_inverse` (its docstring explains it), written
with numpy calls and one Python call of the model per evaluation; the compiled solver must make
the same evaluations and reach the same iterates (to round-off) on the same problems.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.ik.cg_inverse import C1, C2, ForwardModel, IKResult
from fwgp_ros.kinematics.wam_dh import DH_TABLE, JOINT_LOWER, JOINT_UPPER, THETA_REST
from fwgp_ros.models.sogp import SparseOnlineGP, check_vector

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------- kinematics
def dh_transform(a: float, alpha: float, d: float, theta: float) -> FloatArray:
    """Homogeneous transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_frames(theta: FloatArray) -> list[FloatArray]:
    """Transforms of frames 0..7 in frame 0 (eight 4x4 matrices)."""
    frames = [np.eye(4)]
    for (a, alpha, d, offset), q in zip(DH_TABLE, theta, strict=True):
        frames.append(frames[-1] @ dh_transform(a, alpha, d, q + offset))
    return frames


def dh_kinematics(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Flange position and its 3×7 Jacobian (column i: z_{i−1} × (p − o_{i−1}))."""
    frames = link_frames(theta)
    p = frames[-1][:3, 3]
    jac = np.empty((3, 7))
    for i in range(7):
        z, o = frames[i][:3, 2], frames[i][:3, 3]
        jac[:, i] = np.cross(z, p - o)
    return p.copy(), jac


# ------------------------------------------------------------------------------------ GP
class GpReference:
    """μ, dμ/dθ, σ², dσ²/dθ of a sparse GP from its public basis, α and C, in numpy; as a
    forward model (with √β·σ appended for β > 0) like the compiled kinds."""

    def __init__(self, gp: SparseOnlineGP, beta: float = 0.0) -> None:
        self.kernel, self.B, self.alpha, self.C = gp.kernel, gp.basis, gp.alpha, gp.C
        self.inv_w = 1.0 / np.broadcast_to(gp.kernel.width, (gp.input_dim,))
        self.scale = math.sqrt(beta)

    def predict_with_gradients(
        self, theta: FloatArray
    ) -> tuple[FloatArray, FloatArray, float, FloatArray]:
        k = self.kernel(theta, self.B)[0]
        dk = (self.B - theta) * self.inv_w * k[:, None]
        Ck = self.C @ k
        var = self.kernel.amplitude + k @ Ck
        if var <= 0.0:
            return k @ self.alpha, self.alpha.T @ dk, 0.0, np.zeros(theta.shape[0])
        return k @ self.alpha, self.alpha.T @ dk, var, 2.0 * (Ck @ dk)

    def __call__(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        mu, jac, var, dvar = self.predict_with_gradients(theta)
        if not self.scale:
            return mu, jac
        sigma = math.sqrt(max(var, 1e-12))
        return np.append(mu, self.scale * sigma), np.vstack([jac, 0.5 * self.scale / sigma * dvar])


# ------------------------------------------------------------------------------------ CG
@dataclass(slots=True)
class _Point:
    """θ with everything one evaluation gave: F, ∇F, ‖r‖² (task part; with penalties), J.

    The stopping tests use ``rr_all``: with a penalty CG minimises all of F, since stopping
    as soon as the mean alone hits the target would ignore the penalty's pull.
    """

    theta: FloatArray
    f: float
    g: FloatArray
    rr: float
    rr_all: float
    J: FloatArray


@dataclass(slots=True)
class _Step:
    """An accepted line-search step: the new point, its length, and whether a bound capped it."""

    point: _Point
    a: float
    capped: bool


class _Objective:
    """F and ∇F of one inversion problem, counting model evaluations against the budget."""

    def __init__(self, model: ForwardModel, x_d: FloatArray, rest: FloatArray, lam: float) -> None:
        self.model, self.x_d, self.rest, self.lam = model, x_d, rest, lam
        self.evals = 0

    def __call__(self, theta: FloatArray) -> _Point:
        self.evals += 1
        x, J = self.model(theta)
        return self.point(theta, x, J)

    def point(self, theta: FloatArray, x: FloatArray, J: FloatArray) -> _Point:
        r = -x
        p = self.x_d.shape[0]
        r[:p] += self.x_d
        dt = theta - self.rest
        rr = float(r[:p] @ r[:p])
        rr_all = float(r @ r)
        f = rr_all + 0.5 * self.lam * float(dt @ dt)
        g = self.lam * dt - 2.0 * (r @ J)
        if not math.isfinite(f):  # a model failure is just a very bad point
            return _Point(theta, math.inf, g, math.inf, math.inf, J)
        return _Point(theta, f, g, rr, rr_all, J)


class ReferenceCG:
    """The numpy PR+ CG the compiled one replaced, line for line (module docstring)."""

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
        self._limit_lo = check_vector("lower", lower, n)
        self._limit_hi = check_vector("upper", upper, n)
        self._lo, self._hi = self._limit_lo, self._limit_hi  # the box of the current solve
        self._rest = check_vector("theta_rest", theta_rest, n)
        if not np.all(self._lo < self._hi):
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
        n = self._limit_lo.shape[0]
        x_d = np.asarray(x_desired, dtype=float)
        if x_d.ndim != 1 or x_d.size == 0:
            raise ValueError(f"x_desired must be a non-empty vector, got shape {x_d.shape}")
        x_d = check_vector("x_desired", x_d, x_d.shape[0])
        theta0 = np.clip(check_vector("theta_current", theta_current, n), self._limit_lo,
                         self._limit_hi)
        if not trust_radius > 0:
            raise ValueError(f"trust_radius must be > 0, got {trust_radius}")
        self._lo = np.maximum(self._limit_lo, theta0 - trust_radius)
        self._hi = np.minimum(self._limit_hi, theta0 + trust_radius)
        x, J = model(theta0)
        q = x_d.shape[0] + int(penalties)
        if np.shape(x) != (q,) or np.shape(J) != (q, n):
            raise ValueError(
                f"model returned x {np.shape(x)}, J {np.shape(J)}; expected ({q},), ({q}, {n})"
            )
        obj = _Objective(model, x_d, self._rest, self.lam)
        obj.evals = 1
        p = obj.point(theta0, x, J)
        if not (math.isfinite(p.f) and np.isfinite(p.g).all()):
            raise ValueError("forward model is not finite at theta_current")
        # Until a bound is touched every joint is free and ‖θ − θ0‖∞ < margin keeps θ in the box.
        margin = float(min((theta0 - self._lo).min(), (self._hi - theta0).min()))
        moved = 0.0
        touching = margin <= 0.0
        free = self._free(p) if touching else None
        gf = p.g * free if touching else p.g
        gg = float(gf @ gf)
        d = -gf
        tol2, gtol2 = self.tol**2, self.gtol**2
        iterations, since_restart = 0, 0
        converged = False
        while True:
            if p.rr_all <= tol2 or gg <= gtol2:
                converged = True
                break
            if obj.evals >= self.max_evals:
                break
            iterations += 1
            gd = float(p.g @ d)
            if not gd < 0.0:  # PR+ lost descent: restart
                d, gd, since_restart = -gf, -gg, 0
            dd = float(d @ d)
            norm_d = math.sqrt(dd)
            Jd = p.J @ d
            curv = 2.0 * float(Jd @ Jd) + self.lam * dd
            a0 = -gd / curv if curv > 0.0 else 1.0 / norm_d
            a_safe = 0.0 if touching else (margin - moved) / norm_d
            step = self._line_search(obj, p, d, gd, a0, a_safe)
            if step is None:
                if since_restart == 0:
                    break  # no decrease even along steepest descent: as good as it gets
                d, since_restart = -gf, 0
                continue
            moved += step.a * norm_d
            touching = touching or step.capped
            new = step.point
            if touching:
                new_free = self._free(new)
                changed = free is not None and bool((new_free != free).any())
                gf_new = new.g * new_free
            else:
                new_free, changed, gf_new = None, False, new.g
            gg_new = float(gf_new @ gf_new)
            since_restart += 1
            if step.capped or changed or since_restart >= n:
                d, since_restart = -gf_new, 0
            else:
                beta = max(0.0, (gg_new - float(gf_new @ gf)) / gg)
                d = beta * d - gf_new
            p, free, gf, gg = new, new_free, gf_new, gg_new
        return IKResult(p.theta, obj.evals, math.sqrt(p.rr), converged, iterations)

    # ------------------------------------------------------------------------------ parts
    def _free(self, p: _Point) -> FloatArray:
        """1.0 for joints free to move, 0.0 for joints at a bound with ∇F pointing outwards."""
        held = ((p.theta <= self._lo) & (p.g > 0.0)) | ((p.theta >= self._hi) & (p.g < 0.0))
        return (~held).astype(float)

    def _max_step(self, theta: FloatArray, d: FloatArray) -> float:
        """Largest a ≥ 0 with θ + a·d inside the box."""
        room = np.where(d > 0.0, self._hi - theta, self._lo - theta)
        steps = np.divide(room, d, out=np.full(d.shape, np.inf), where=d != 0.0)
        return max(float(steps.min()), 0.0)

    def _line_search(
        self, obj: _Objective, p: _Point, d: FloatArray, gd0: float, a: float, a_safe: float
    ) -> _Step | None:
        """Strong-Wolfe step along d; None if no decrease within the budget or d is blocked.

        Steps up to ``a_safe`` are known to be feasible; beyond, the cap a_max is computed once.
        A trial that meets the residual tolerance and sufficient decrease is accepted at once.
        """
        tol2 = self.tol**2
        a_max = math.inf
        if a > a_safe:
            a_max = self._max_step(p.theta, d)
            if a_max <= 0.0:
                return None
            a = min(a, a_max)
        prev_a, prev, prev_gd = 0.0, p, gd0
        while obj.evals < self.max_evals:
            trial = self._trial(obj, p, d, a, a_max)
            gd = float(trial.g @ d)
            if not math.isfinite(gd):
                trial.f = math.inf
            if trial.f > p.f + C1 * a * gd0 or (prev is not p and trial.f >= prev.f):
                return self._zoom(obj, p, d, gd0, (prev_a, prev, prev_gd), (a, trial, gd), a_max)
            if abs(gd) <= -C2 * gd0 or trial.rr_all <= tol2 or a >= a_max:
                return _Step(trial, a, a >= a_max)
            if gd >= 0.0:
                return self._zoom(obj, p, d, gd0, (a, trial, gd), (prev_a, prev, prev_gd), a_max)
            # φ' still negative: extrapolate along the secant of φ', at least doubling the step.
            grow = (a - prev_a) * gd / (prev_gd - gd) if prev_gd < gd else math.inf
            prev_a, prev, prev_gd = a, trial, gd
            a += min(max(grow, a), 10.0 * a)
            if a > a_safe and a_max == math.inf:
                a_max = self._max_step(p.theta, d)
            a = min(a, a_max)
        return None if prev is p else _Step(prev, prev_a, False)

    def _zoom(
        self,
        obj: _Objective,
        p: _Point,
        d: FloatArray,
        gd0: float,
        lo: tuple[float, _Point, float],
        hi: tuple[float, _Point, float],
        a_max: float,
    ) -> _Step | None:
        """N&W Algorithm 3.6: shrink [lo, hi] (lo: best Armijo point) by safeguarded cubics."""
        tol2 = self.tol**2
        while obj.evals < self.max_evals:
            (a_lo, p_lo, g_lo), (a_hi, p_hi, g_hi) = lo, hi
            if abs(a_hi - a_lo) <= 1e-12 * max(a_lo, a_hi):
                break  # the bracket has collapsed: no smaller step is left to try
            a = _cubic_min(a_lo, p_lo.f, g_lo, a_hi, p_hi.f, g_hi)
            trial = self._trial(obj, p, d, a, a_max)
            gd = float(trial.g @ d)
            if not math.isfinite(gd):
                trial.f = math.inf
            if trial.f > p.f + C1 * a * gd0 or trial.f >= p_lo.f:
                hi = (a, trial, gd)
                continue
            if abs(gd) <= -C2 * gd0 or trial.rr_all <= tol2:
                return _Step(trial, a, False)
            if gd * (a_hi - a_lo) >= 0.0:
                hi = lo
            lo = (a, trial, gd)
        a_lo, p_lo, _ = lo
        return None if p_lo is p else _Step(p_lo, a_lo, a_lo >= a_max)

    def _trial(self, obj: _Objective, p: _Point, d: FloatArray, a: float, a_max: float) -> _Point:
        theta = p.theta + a * d
        if a >= a_max:  # land exactly on the bound that capped the step
            np.clip(theta, self._lo, self._hi, out=theta)
        return obj(theta)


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
