"""Sparse online Gaussian process regression after Csató & Opper (Neural Computation 14(3), 2002).

The posterior over f is the Csató–Opper parameterisation on a basis set B of m inputs:

    mean      μ(θ)  = k_B(θ)ᵀ α                      α: m×D
    variance  σ²(θ) = k(θ, θ) + k_B(θ)ᵀ C k_B(θ)     C: m×m
    Q = K_B⁻¹                                        used for the projections

Each sample (θ, x) is one Bayesian update with the Gaussian likelihood N(x; f(θ), σ_n²), giving
q = (x − μ(θ)) / (σ_n² + σ²(θ)) and r = −1 / (σ_n² + σ²(θ)). The novelty γ = k(θ, θ) − k_Bᵀ Q k_B is
the squared feature-space distance of θ from the span of the basis. If γ > ε_tol, θ joins the
basis (exact update); otherwise the update is projected onto the basis through ê = Q k_B, which
still improves α and C without growing the model — the point the paper stresses. Beyond
``max_size`` points the one with the lowest score ε_i = ‖α_i‖ / Q_ii (‖·‖ over the D outputs) is
removed and its contribution projected onto the others.

**Removal near the input** (``removal_floor``, beyond the paper). Csató–Opper's score keeps a
point that carries much of the mean where no other point is (small Q_ii), wherever it is, and
drops a new point beside others (large Q_ii) at once. A tracking arm that once wandered keeps a
basis spread over where it no longer goes, and cannot refine the map where it is: the slow ball
circle's realistic seed 2 ended at 49.4 mm with its 25 points spread over 1.7 rad of J3 and J5
(docs/ball.md). With a floor κ > 0 the score is ε_i (κ + k(θ, θ_i)/k(θ, θ))/(κ + 1): far from
the current input θ a point counts κ/(κ + 1) as much, so the basis follows the task while a
point near it is kept as before; a larger κ approaches the plain score. ``None``: the plain
score.

**Refining where the task dwells** (``refine_after``, beyond the paper). ε_tol sets how far
apart basis points lie, and with it how finely the model can resolve g: a slow, wide path can
be spanned to γ < ε_tol by a few points that still leave millimetres of error, and the basis
then stops growing far below ``max_size`` (the 20 s star of docs/generalisation.md: 11 points,
6 mm, for good). With ``refine_after`` N > 0, while the basis has room each N samples in a row
without a new point halve the novelty threshold, at most ``REFINEMENTS_MAX`` times; a full
basis replaces points at ε_tol itself, so a task that fills it (the ball) is not churned.

**Coordinates.** The recursion runs on the posterior of f *at the basis points*, m_B = K_B α
(m×D) and Σ_B = K_B + K_B C K_B (m×m); α = Q m_B and C = Q (Σ_B − K_B) Q are derived on demand.
This is the same algorithm — Csató's s = C k + ê is Q Σ_B ê, so the updates read
m_B += Σ_B ê qᵀ, Σ_B −= Σ_B ê êᵀ Σ_B / (σ_n² + σ²) — but in O(1) numbers: along a smooth path K_B
reaches cond ~1e9, so |C| ~ |Q| ~ 1e8, and the (α, C) recursion accumulates round-off until
k_Bᵀ C k_B exceeds the true (tiny) posterior variance and the updates diverge (measured on the
figure eight with ε_tol = 1e-3, σ_n² = 1e-4: NaN after ~4000 samples). In these coordinates the
paper's removal correction of α and C (φ(b_i) replaced by its projection onto the rest) is
exactly marginalisation: drop row and column i of m_B and Σ_B; Q gets the rank-one downdate
Q_rr − Q_ri Q_ir / Q_ii.

**One basis for all D outputs.** The seed uses one GP per task-space axis. With a Gaussian
likelihood whose noise σ_n² and kernel are shared by the axes, r — and hence every update of C and
Q — does not depend on the targets, and neither does γ: D separate GPs fed the same inputs hold
identical bases, C and Q, and differ only in their column of α. Sharing is therefore exact, not an
approximation, and it turns every update and prediction into one matrix operation over an m×D α
instead of D; the predictive variance is the same for all outputs. The one target-dependent step
is the removal score, which for D separate GPs could pick D different points; the shared model
scores a point by the norm of its α row over all outputs, so the basis stays common.

Numerical guards: an add raises ‖Q‖ by ‖w‖²/γ with w = [ê; −1]; when that exceeds
``Q_GROWTH_MAX`` / k(θ, θ), γ is at the level of the round-off of k_Bᵀ Q k_B (≈ eps·cond K_B) — a
γ ≤ 0 from round-off included — and θ takes the projected update instead. This bounds
cond(K_B) by about m²·Q_GROWTH_MAX (measured ≤ 1e8 on the figure eight), so Q stays accurate
without ever re-inverting K_B, and it makes near-duplicate inputs harmless; in effect ε_tol has a
floor of 1e-6·k(θ, θ). σ² is clamped to its analytic range [γ, k(θ, θ)]. Symmetric updates are
written as u uᵀ with u scaled by 1/√(·), exactly symmetric in floating point, so Σ_B and Q never
need re-symmetrising.

Arrays live in preallocated buffers of capacity ``max_size + 1``, updated in place by compiled
kernels (:mod:`fwgp_ros.models.sogp_jit`); a removed point is overwritten by the last one.

**State.** :meth:`SparseOnlineGP.state` holds the arrays the recursion runs on — the basis, m_B
(``M``), Σ_B (``S``) and Q — as they are, and α, C are derived from them by the same code on
both sides, so a model rebuilt from its state (a file, the ``fwgp/model`` message) predicts and
learns bit-identically to the original. A state of the older layout with α and C instead
(files of format 1, old bags) is converted, to within round-off.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.models import sogp_jit
from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.vector_checks import all_finite

FloatArray = NDArray[np.float64]

Q_GROWTH_MAX = 1e6
STATE_KEYS = (
    "basis",
    "M",
    "S",
    "Q",
    "amplitude",
    "width",
    "noise_var",
    "eps_tol",
    "max_size",
    "n_seen",
)
REFINEMENTS_MAX = 3  # the threshold refines to ε_tol / 8 at most


def check_vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    """``value`` as a contiguous float vector of shape (n,) (as the compiled kernels take it);
    ValueError naming the problem otherwise."""
    v = np.ascontiguousarray(value, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    if not all_finite(v):
        raise ValueError(f"{name} contains NaN or Inf: {v}")
    return v


class SparseOnlineGP:
    """Csató–Opper sparse online GP of a map R^n → R^D with a shared basis and Gaussian noise."""

    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        kernel: SquaredExponential | None = None,
        noise_var: float = 1e-4,
        eps_tol: float = 1e-2,
        max_size: int | None = 25,
        removal_floor: float | None = None,
        refine_after: int = 0,
    ) -> None:
        """``noise_var`` σ_n² [m²]; ``eps_tol`` novelty threshold; ``max_size=None``: no limit;
        ``removal_floor`` κ > 0 of the removal near the input, ``None``: the plain score;
        ``refine_after`` samples without a new point before the threshold halves (0: never)."""
        if int(input_dim) < 1 or int(output_dim) < 1:
            raise ValueError(f"dimensions must be >= 1, got {input_dim}, {output_dim}")
        if not (np.isfinite(noise_var) and noise_var > 0.0):
            raise ValueError(f"noise_var must be finite and > 0, got {noise_var}")
        if not (np.isfinite(eps_tol) and eps_tol >= 0.0):
            raise ValueError(f"eps_tol must be finite and >= 0, got {eps_tol}")
        if max_size is not None and int(max_size) < 1:
            raise ValueError(f"max_size must be >= 1 or None, got {max_size}")
        if removal_floor is not None and not (np.isfinite(removal_floor) and removal_floor > 0):
            raise ValueError(f"removal_floor must be finite and > 0 or None, got {removal_floor}")
        if int(refine_after) != refine_after or refine_after < 0:
            raise ValueError(f"refine_after must be an integer >= 0, got {refine_after}")
        self.kernel = SquaredExponential() if kernel is None else kernel
        self.kernel.check_input_dim(int(input_dim))
        self.input_dim = int(input_dim)
        self.output_dim = int(output_dim)
        self.noise_var = float(noise_var)
        self.eps_tol = float(eps_tol)
        self.max_size = None if max_size is None else int(max_size)
        self.removal_floor = None if removal_floor is None else float(removal_floor)
        self.refine_after = int(refine_after)
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget all data: empty basis, prior GP."""
        self._allocate(32 if self.max_size is None else min(32, self.max_size + 1))  # grows
        self._m = 0
        self.n_seen = 0
        self.refinements = 0  # times the novelty threshold was halved (refine_after)
        self.since_added = 0  # samples learned since the last new basis point
        self.n_added = 0  # points that ever entered the basis (not saved: a run statistic)
        self._invalidate()

    def _allocate(self, capacity: int) -> None:
        self._B = np.zeros((capacity, self.input_dim))
        self._M = np.zeros((capacity, self.output_dim))
        self._S = np.zeros((capacity, capacity))
        self._Q = np.zeros((capacity, capacity))

    def _grow(self) -> None:
        m, B, M, S, Q = self._m, self._B, self._M, self._S, self._Q
        self._allocate(2 * B.shape[0])
        self._B[:m], self._M[:m] = B[:m], M[:m]
        self._S[:m, :m], self._Q[:m, :m] = S[:m, :m], Q[:m, :m]

    def _invalidate(self) -> None:
        self._alpha_cache: FloatArray | None = None
        self._C_cache: FloatArray | None = None

    def _derived(self) -> tuple[FloatArray, FloatArray]:
        """(α, C), derived once per change of the model."""
        if self._alpha_cache is None or self._C_cache is None:
            self._alpha_cache, self._C_cache = sogp_jit.derive(self._Q, self._M, self._S, self._m)
        return self._alpha_cache, self._C_cache

    def _alpha(self) -> FloatArray:
        return self._derived()[0]

    def _C(self) -> FloatArray:
        return self._derived()[1]

    @property
    def size(self) -> int:
        """Number of basis points m."""
        return self._m

    @property
    def basis(self) -> FloatArray:
        """Basis inputs, m×n (a copy)."""
        return self._B[: self._m].copy()

    @property
    def alpha(self) -> FloatArray:
        """Mean weights α, m×D (a copy)."""
        return self._alpha().copy()

    @property
    def C(self) -> FloatArray:
        """Covariance correction C, m×m (a copy)."""
        return self._C().copy()

    @property
    def Q(self) -> FloatArray:
        """Inverse Gram matrix of the basis K_B⁻¹, m×m (a copy)."""
        return self._Q[: self._m, : self._m].copy()

    def state(self) -> dict[str, FloatArray]:
        """Everything that defines the model, as plain arrays (max_size 0 = unlimited,
        removal_floor -1 = the plain score)."""
        m = self._m
        return {
            "basis": self.basis,
            "M": self._M[:m].copy(),
            "S": self._S[:m, :m].copy(),
            "Q": self.Q,
            "amplitude": np.array(self.kernel.amplitude),
            "width": np.array(self.kernel.width),
            "noise_var": np.array(self.noise_var),
            "eps_tol": np.array(self.eps_tol),
            "max_size": np.array(0 if self.max_size is None else self.max_size),
            "n_seen": np.array(self.n_seen),
            "removal_floor": np.array(-1.0 if self.removal_floor is None else self.removal_floor),
            "refine_after": np.array(self.refine_after),
            "refinements": np.array(self.refinements),
            "since_added": np.array(self.since_added),
        }

    @classmethod
    def from_state(cls, state: Mapping[str, ArrayLike]) -> SparseOnlineGP:
        """A new model from :meth:`state` output (its arrays taken as they are); ValueError if
        incomplete or inconsistent. A state with ``alpha`` and ``C`` instead of ``M`` and ``S``
        (the older layout) is converted: m_B = K_B α, Σ_B = K_B + K_B C K_B. A state without
        ``removal_floor`` (older files and bags) keeps the plain score it learned with, one
        without ``refine_after`` never refines."""
        old_layout = "M" not in state and "S" not in state and {"alpha", "C"} <= state.keys()
        keys = [k for k in STATE_KEYS if not (old_layout and k in ("M", "S"))]
        keys += ["alpha", "C"] if old_layout else []
        missing = [key for key in keys if key not in state]
        if missing:
            raise ValueError(f"model state lacks {missing}")
        a = {key: np.asarray(state[key], dtype=float) for key in keys}
        for key, value in a.items():
            if not np.isfinite(value).all():
                raise ValueError(f"model state '{key}' contains NaN or Inf")
        floor = np.asarray(state.get("removal_floor", -1.0), dtype=float)
        if floor.size != 1 or not (float(floor) == -1.0 or 0.0 < float(floor) < math.inf):
            raise ValueError("model state 'removal_floor' must be one number > 0, or -1")
        refine = {}
        for key in ("refine_after", "refinements", "since_added"):
            value = np.asarray(state.get(key, 0), dtype=float)
            if value.size != 1 or not (0 <= float(value) < 2**53 and float(value) % 1 == 0):
                raise ValueError(f"model state '{key}' must be one integer >= 0")
            refine[key] = int(value)
        if refine["refinements"] > REFINEMENTS_MAX:
            raise ValueError(f"model state 'refinements' exceeds {REFINEMENTS_MAX}")
        for key in ("amplitude", "noise_var", "eps_tol", "max_size", "n_seen"):
            if a[key].size != 1:
                raise ValueError(f"model state '{key}' must be one number, has {a[key].size}")
        basis, Q = a["basis"], a["Q"]
        mean = a["alpha" if old_layout else "M"]
        if basis.ndim != 2 or mean.ndim != 2 or mean.shape[0] != basis.shape[0]:
            name = "alpha" if old_layout else "M"
            raise ValueError(f"basis {basis.shape} and {name} {mean.shape} do not match")
        m = basis.shape[0]
        for key in ("C" if old_layout else "S", "Q"):
            value = a[key]
            if value.shape != (m, m):
                raise ValueError(f"{key} must be {m}×{m}, got {value.shape}")
            if np.abs(value - value.T).max(initial=0.0) > 1e-9 * np.abs(value).max(initial=0.0):
                raise ValueError(f"{key} is not symmetric")
        max_size = int(a["max_size"])
        if max_size and m > max_size:
            raise ValueError(f"basis of {m} points exceeds max_size {max_size}")
        model = cls(
            basis.shape[1],
            mean.shape[1],
            SquaredExponential(float(a["amplitude"]), a["width"]),
            noise_var=float(a["noise_var"]),
            eps_tol=float(a["eps_tol"]),
            max_size=max_size or None,
            removal_floor=None if float(floor) == -1.0 else float(floor),
            refine_after=refine["refine_after"],
        )
        K = model.kernel(basis)
        if np.abs(Q @ K - np.eye(m)).max(initial=0.0) > 1e-3:
            raise ValueError("Q is not the inverse Gram matrix of the basis under this kernel")
        S = a["S"] if not old_layout else _posterior_at_basis(K, a["C"])
        while model._B.shape[0] <= m:
            model._grow()
        model._B[:m], model._M[:m] = basis, K @ mean if old_layout else mean
        model._S[:m, :m], model._Q[:m, :m] = S, Q
        model._m = m
        model.n_seen = int(a["n_seen"])
        model.refinements, model.since_added = refine["refinements"], refine["since_added"]
        return model

    # ---------------------------------------------------------------------------- update
    def update(self, theta: ArrayLike, x: ArrayLike, outlier_chi2: float = 0.0) -> bool:
        """Condition on one observation x (D,) of g(θ) at θ (n,); invalid input changes nothing.

        A novel θ (γ > ε_tol, within the Q growth guard) joins the basis; beyond ``max_size``
        the point with the lowest score ε_i = ‖α_i‖ / Q_ii (weighted near θ with a
        ``removal_floor``) is then removed (module docstring).
        With ``outlier_chi2`` > 0 an x whose squared residual ‖x − μ(θ)‖² exceeds that times
        σ_n² + σ²(θ) is refused and changes nothing; returns whether x was learned.
        """
        theta = check_vector("theta", theta, self.input_dim)
        x = check_vector("x", x, self.output_dim)
        if self._m == self._B.shape[0]:
            self._grow()
        eps_tol, refinements, since = self._refinement()
        m, added, refused = sogp_jit.update(
            self._B, self._M, self._S, self._Q, self._m, theta, x, self.kernel.amplitude,
            self._inv_w, self.noise_var, eps_tol,
            -1 if self.max_size is None else self.max_size, Q_GROWTH_MAX, outlier_chi2,
            -1.0 if self.removal_floor is None else self.removal_floor)
        if refused:
            return False
        self._m = m
        self.refinements, self.since_added = refinements, 0 if added else since + 1
        self.n_seen += 1
        self._invalidate()
        self.n_added += added
        return True

    def _refinement(self) -> tuple[float, int, int]:
        """The novelty threshold for the next sample and the (refinements, since_added) it
        implies: ε_tol, halved once per ``refine_after`` samples without a new point while the
        basis has room (module docstring); a full basis replaces at ε_tol."""
        refinements, since = self.refinements, self.since_added
        if not self.refine_after or (self.max_size is not None and self._m >= self.max_size):
            return self.eps_tol, refinements, since
        if since >= self.refine_after and refinements < REFINEMENTS_MAX:
            refinements, since = refinements + 1, 0
        return self.eps_tol * 0.5**refinements, refinements, since

    # ------------------------------------------------------------------------ prediction
    def predict(self, theta: ArrayLike) -> tuple[FloatArray, float]:
        """Predictive mean (D,) and latent variance σ²(θ) [same for every output] at θ (n,)."""
        mu, _, var, _ = self._predict(theta, jacobian=False, variance=True)
        return mu, var

    def predict_batch(self, thetas: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Predictive means (N×D) and variances (N,) at N inputs (N×n)."""
        X = np.ascontiguousarray(thetas, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.input_dim:
            raise ValueError(f"thetas must have shape (N, {self.input_dim}), got {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError("thetas contain NaN or Inf")
        alpha, C = self._derived()
        mu, var = np.empty((X.shape[0], self.output_dim)), np.empty(X.shape[0])
        sogp_jit.predict_batch(self._B[: self._m], alpha, C, self.kernel.amplitude,
                               self._inv_w, X, mu, var)
        return mu, var

    def mean_and_jacobian(self, theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """μ(θ) (D,) and its Jacobian dμ/dθ (D×n): the forward-model protocol of the inversion."""
        mu, jac, _, _ = self._predict(theta, jacobian=True, variance=False)
        return mu, jac

    def predict_with_gradients(
        self, theta: ArrayLike
    ) -> tuple[FloatArray, FloatArray, float, FloatArray]:
        """μ (D,), dμ/dθ (D×n), σ²(θ), dσ²/dθ (n,); dσ²/dθ = 2 (C k)ᵀ dk/dθ as k(θ, θ) = C."""
        return self._predict(theta, jacobian=True, variance=True)

    def _predict(
        self, theta: ArrayLike, jacobian: bool, variance: bool
    ) -> tuple[FloatArray, FloatArray, float, FloatArray]:
        theta = check_vector("theta", theta, self.input_dim)
        alpha, C = self._derived()
        n, D = self.input_dim, self.output_dim
        mu, jac, dvar = np.empty(D), np.empty((D, n) if jacobian else (0, 0)), np.empty(n)
        var = sogp_jit.predict(self._B[: self._m], alpha, C, self.kernel.amplitude,
                               self._inv_w, theta, mu, jac, dvar,
                               jacobian, variance)
        return mu, jac, var, dvar

    @property
    def _inv_w(self) -> FloatArray:
        return self.kernel.inverse_widths(self.input_dim)


def _posterior_at_basis(K: FloatArray, C: FloatArray) -> FloatArray:
    """Σ_B = K + K C K of the older (α, C) layout, projected onto the PSD cone (round-off of
    order cond(K_B)·eps may leave it slightly indefinite)."""
    S = K + K @ C @ K
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return (V * np.maximum(w, 0.0)) @ V.T
