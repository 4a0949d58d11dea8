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

Arrays live in preallocated buffers of capacity ``max_size + 1``, so the 500 Hz update allocates
only a few small temporaries; a removed point is overwritten by the last one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.models.kernels import SquaredExponential

FloatArray = NDArray[np.float64]

Q_GROWTH_MAX = 1e6
STATE_KEYS = (
    "basis",
    "alpha",
    "C",
    "Q",
    "amplitude",
    "width",
    "noise_var",
    "eps_tol",
    "max_size",
    "n_seen",
)


def check_vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    """``value`` as a float vector of shape (n,); ValueError naming the problem otherwise."""
    v = np.asarray(value, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    if not (math.isfinite(v @ v) or np.isfinite(v).all()):  # v @ v: one call on the hot path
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
    ) -> None:
        """``noise_var`` σ_n² [m²]; ``eps_tol`` novelty threshold; ``max_size=None``: no limit."""
        if int(input_dim) < 1 or int(output_dim) < 1:
            raise ValueError(f"dimensions must be >= 1, got {input_dim}, {output_dim}")
        if not (np.isfinite(noise_var) and noise_var > 0.0):
            raise ValueError(f"noise_var must be finite and > 0, got {noise_var}")
        if not (np.isfinite(eps_tol) and eps_tol >= 0.0):
            raise ValueError(f"eps_tol must be finite and >= 0, got {eps_tol}")
        if max_size is not None and int(max_size) < 1:
            raise ValueError(f"max_size must be >= 1 or None, got {max_size}")
        self.kernel = SquaredExponential() if kernel is None else kernel
        self.kernel.check_input_dim(int(input_dim))
        self.input_dim = int(input_dim)
        self.output_dim = int(output_dim)
        self.noise_var = float(noise_var)
        self.eps_tol = float(eps_tol)
        self.max_size = None if max_size is None else int(max_size)
        self.reset()

    # ----------------------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget all data: empty basis, prior GP."""
        self._allocate(32 if self.max_size is None else min(32, self.max_size + 1))  # grows
        self._m = 0
        self.n_seen = 0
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

    def _alpha(self) -> FloatArray:
        if self._alpha_cache is None:
            m = self._m
            self._alpha_cache = self._Q[:m, :m] @ self._M[:m]
        return self._alpha_cache

    def _C(self) -> FloatArray:
        if self._C_cache is None:
            m = self._m
            Q = self._Q[:m, :m]
            C = Q @ (self._S[:m, :m] @ Q) - Q
            self._C_cache = 0.5 * (C + C.T)
        return self._C_cache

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
        """Everything that defines the model, as plain arrays (max_size 0 = unlimited)."""
        return {
            "basis": self.basis,
            "alpha": self.alpha,
            "C": self.C,
            "Q": self.Q,
            "amplitude": np.array(self.kernel.amplitude),
            "width": np.array(self.kernel.width),
            "noise_var": np.array(self.noise_var),
            "eps_tol": np.array(self.eps_tol),
            "max_size": np.array(0 if self.max_size is None else self.max_size),
            "n_seen": np.array(self.n_seen),
        }

    @classmethod
    def from_state(cls, state: Mapping[str, ArrayLike]) -> SparseOnlineGP:
        """A new model from :meth:`state` output; ValueError if incomplete or inconsistent.

        m_B = K_B α and Σ_B = K_B + K_B C K_B are rebuilt (Σ_B projected onto the PSD cone, as
        round-off of order cond(K_B)·eps may leave it slightly indefinite).
        """
        missing = [key for key in STATE_KEYS if key not in state]
        if missing:
            raise ValueError(f"model state lacks {missing}")
        a = {key: np.asarray(state[key], dtype=float) for key in STATE_KEYS}
        for key, value in a.items():
            if not np.isfinite(value).all():
                raise ValueError(f"model state '{key}' contains NaN or Inf")
        basis, alpha, C, Q = a["basis"], a["alpha"], a["C"], a["Q"]
        for key in ("amplitude", "noise_var", "eps_tol", "max_size", "n_seen"):
            if a[key].size != 1:
                raise ValueError(f"model state '{key}' must be one number, has {a[key].size}")
        if basis.ndim != 2 or alpha.ndim != 2 or alpha.shape[0] != basis.shape[0]:
            raise ValueError(f"basis {basis.shape} and alpha {alpha.shape} do not match")
        m = basis.shape[0]
        for key, value in (("C", C), ("Q", Q)):
            if value.shape != (m, m):
                raise ValueError(f"{key} must be {m}×{m}, got {value.shape}")
            if np.abs(value - value.T).max(initial=0.0) > 1e-9 * np.abs(value).max(initial=0.0):
                raise ValueError(f"{key} is not symmetric")
        max_size = int(a["max_size"])
        if max_size and m > max_size:
            raise ValueError(f"basis of {m} points exceeds max_size {max_size}")
        model = cls(
            basis.shape[1],
            alpha.shape[1],
            SquaredExponential(float(a["amplitude"]), a["width"]),
            noise_var=float(a["noise_var"]),
            eps_tol=float(a["eps_tol"]),
            max_size=max_size or None,
        )
        K = model.kernel(basis)
        if np.abs(Q @ K - np.eye(m)).max(initial=0.0) > 1e-3:
            raise ValueError("Q is not the inverse Gram matrix of the basis under this kernel")
        S = K + K @ C @ K
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        while model._B.shape[0] <= m:
            model._grow()
        model._B[:m], model._M[:m] = basis, K @ alpha
        model._S[:m, :m], model._Q[:m, :m] = (V * np.maximum(w, 0.0)) @ V.T, Q
        model._m = m
        model.n_seen = int(a["n_seen"])
        return model

    # ---------------------------------------------------------------------------- update
    def update(self, theta: ArrayLike, x: ArrayLike) -> None:
        """Condition on one observation x (D,) of g(θ) at θ (n,); invalid input changes nothing."""
        theta = check_vector("theta", theta, self.input_dim)
        x = check_vector("x", x, self.output_dim)
        m, kxx = self._m, self.kernel.amplitude
        self.n_seen += 1
        self._invalidate()
        M, S = self._M[:m], self._S[:m, :m]
        k = self.kernel.cross(theta, self._B[:m])
        e_hat = self._Q[:m, :m] @ k
        gamma = kxx - k @ e_hat
        v = S @ e_hat
        s2 = min(max(gamma, 0.0) + max(e_hat @ v, 0.0), kxx)
        denom = self.noise_var + s2
        mean = e_hat @ M
        q = (x - mean) / denom
        if m and (gamma <= self.eps_tol or (1.0 + e_hat @ e_hat) > Q_GROWTH_MAX / kxx * gamma):
            M += v[:, None] * q
            u = v * (1.0 / math.sqrt(denom))
            S -= u[:, None] * u
            return
        self._add(theta, e_hat, gamma, np.append(v, s2), mean, q, denom)
        if self.max_size is not None and self._m > self.max_size:
            self._remove_lowest_score()

    def _add(
        self,
        theta: FloatArray,
        e_hat: FloatArray,
        gamma: float,
        u: FloatArray,
        mean: FloatArray,
        q: FloatArray,
        denom: float,
    ) -> None:
        """Append θ with its prior (mean, cov u = [Σ_B ê; σ²]), then observe it exactly.

        Q grows by the block inverse: Q += w wᵀ/γ with w = [ê; −1].
        """
        m = self._m
        if m == self._B.shape[0]:
            self._grow()
        m1 = m + 1
        B, M, S, Q = self._B, self._M, self._S, self._Q
        B[m] = theta
        M[m] = mean
        S[m, :m1] = u
        S[:m, m] = u[:m]
        Q[m, :m1] = 0.0
        Q[:m, m] = 0.0
        M[:m1] += u[:, None] * q
        u = u * (1.0 / math.sqrt(denom))
        S[:m1, :m1] -= u[:, None] * u
        w = np.append(e_hat, -1.0) * (1.0 / math.sqrt(gamma))
        Q[:m1, :m1] += w[:, None] * w
        self._m = m1
        self.n_added += 1

    def _remove_lowest_score(self) -> None:
        """Drop the basis point with the lowest ‖α_i‖/Q_ii (marginalise it out of m_B, Σ_B)."""
        m = self._m
        Q = self._Q[:m, :m]
        alpha = Q @ self._M[:m]
        q_diag = np.diag(Q)
        i = int(np.argmin(np.einsum("ij,ij->i", alpha, alpha) / (q_diag * q_diag)))
        q_col = Q[:, i] * (1.0 / math.sqrt(Q[i, i]))
        Q -= q_col[:, None] * q_col
        last = m - 1
        if i != last:
            self._B[i] = self._B[last]
            self._M[i] = self._M[last]
            for X in (self._S[:m, :m], Q):
                X[i, :] = X[last, :]
                X[:, i] = X[:, last]
        self._m = last
        self._invalidate()

    # ------------------------------------------------------------------------ prediction
    def predict(self, theta: ArrayLike) -> tuple[FloatArray, float]:
        """Predictive mean (D,) and latent variance σ²(θ) [same for every output] at θ (n,)."""
        theta = check_vector("theta", theta, self.input_dim)
        k = self.kernel.cross(theta, self._B[: self._m])
        var = self.kernel.amplitude + k @ self._C() @ k
        return k @ self._alpha(), max(var, 0.0)

    def predict_batch(self, thetas: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Predictive means (N×D) and variances (N,) at N inputs (N×n)."""
        X = np.asarray(thetas, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.input_dim:
            raise ValueError(f"thetas must have shape (N, {self.input_dim}), got {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError("thetas contain NaN or Inf")
        K = self.kernel(X, self._B[: self._m])
        var = self.kernel.amplitude + np.einsum("ij,ij->i", K @ self._C(), K)
        return K @ self._alpha(), np.maximum(var, 0.0)

    def mean_and_jacobian(self, theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """μ(θ) (D,) and its Jacobian dμ/dθ (D×n): the forward-model protocol of the inversion."""
        theta = check_vector("theta", theta, self.input_dim)
        alpha = self._alpha()
        k, dk = self.kernel.cross_and_gradient(theta, self._B[: self._m])
        return k @ alpha, alpha.T @ dk

    def predict_with_gradients(
        self, theta: ArrayLike
    ) -> tuple[FloatArray, FloatArray, float, FloatArray]:
        """μ (D,), dμ/dθ (D×n), σ²(θ), dσ²/dθ (n,); dσ²/dθ = 2 (C k)ᵀ dk/dθ as k(θ, θ) = C."""
        theta = check_vector("theta", theta, self.input_dim)
        alpha = self._alpha()
        k, dk = self.kernel.cross_and_gradient(theta, self._B[: self._m])
        Ck = self._C() @ k
        var = self.kernel.amplitude + k @ Ck
        if var <= 0.0:
            return k @ alpha, alpha.T @ dk, 0.0, np.zeros(self.input_dim)
        return k @ alpha, alpha.T @ dk, var, 2.0 * (Ck @ dk)
