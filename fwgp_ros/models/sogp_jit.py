"""Compiled kernels of the sparse online GP (:mod:`fwgp_ros.models.sogp` documents the algebra).

The 500 Hz update and the inversion's model evaluations are a few hundred flops each on m ≈ 25
points; as numpy calls they cost tens of µs of call overhead, compiled they cost about one.
Loops over ``[:m]`` make every result independent of the buffers' capacity, so a model rebuilt
from its state computes bit-identically to the one it was saved from.

``inv_w`` is 1/w per input (an isotropic width repeated): the SE kernel is
k(a, b) = C·exp(−Σ_i (a_i − b_i)² / (2 w_i)).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit

FloatArray = NDArray[np.float64]


@njit
def se_cross(
    amplitude: float, inv_w: FloatArray, B: FloatArray, m: int, x: FloatArray, k: FloatArray
) -> None:
    """k[j] = k(x, B[j]) for j < m."""
    n = x.shape[0]
    for j in range(m):
        s = 0.0
        for i in range(n):
            d = B[j, i] - x[i]
            s += d * d * (-0.5 * inv_w[i])
        k[j] = amplitude * math.exp(s)


@njit
def se_gradient(
    inv_w: FloatArray, B: FloatArray, m: int, x: FloatArray, k: FloatArray, dk: FloatArray
) -> None:
    """dk[j, i] = ∂k(x, B[j])/∂x_i = k_j (B[j,i] − x_i)/w_i, from the values k of se_cross."""
    for j in range(m):
        for i in range(x.shape[0]):
            dk[j, i] = (B[j, i] - x[i]) * inv_w[i] * k[j]


@njit
def predict(
    B: FloatArray,
    alpha: FloatArray,
    C: FloatArray,
    amplitude: float,
    inv_w: FloatArray,
    x: FloatArray,
    mu: FloatArray,
    J: FloatArray,
    dvar: FloatArray,
    jacobian: bool,
    variance: bool,
) -> float:
    """μ(x) into ``mu``; with ``jacobian`` dμ/dx into ``J``; with ``variance`` σ²(x) (returned,
    clamped at 0) and dσ²/dx = 2 (C k)ᵀ dk/dx into ``dvar`` (0 where σ² ≤ 0). B is m×n."""
    m, n, D = B.shape[0], x.shape[0], alpha.shape[1]
    k = np.empty(m)
    se_cross(amplitude, inv_w, B, m, x, k)
    for d in range(D):
        s = 0.0
        for j in range(m):
            s += k[j] * alpha[j, d]
        mu[d] = s
    Ck = np.empty(m)
    var = 0.0
    if variance:
        kCk = 0.0
        for a in range(m):
            s = 0.0
            for b in range(m):
                s += C[a, b] * k[b]
            Ck[a] = s
            kCk += k[a] * s
        var = max(amplitude + kCk, 0.0)
        for i in range(n):
            dvar[i] = 0.0
    if jacobian:
        for d in range(D):
            for i in range(n):
                J[d, i] = 0.0
    if not (jacobian or var > 0.0):
        return var
    for j in range(m):
        for i in range(n):
            g = (B[j, i] - x[i]) * inv_w[i] * k[j]
            if jacobian:
                for d in range(D):
                    J[d, i] += alpha[j, d] * g
            if var > 0.0:
                dvar[i] += Ck[j] * g
    if var > 0.0:
        for i in range(n):
            dvar[i] *= 2.0
    return var


@njit
def predict_batch(
    B: FloatArray,
    alpha: FloatArray,
    C: FloatArray,
    amplitude: float,
    inv_w: FloatArray,
    X: FloatArray,
    mu: FloatArray,
    var: FloatArray,
) -> None:
    """:func:`predict` (mean and variance) at each row of X (N×n), into mu (N×D) and var (N,)."""
    empty = np.empty((0, 0))
    dvar = np.empty(X.shape[1])
    for r in range(X.shape[0]):
        var[r] = predict(B, alpha, C, amplitude, inv_w, X[r], mu[r], empty, dvar, False, True)


@njit
def derive(Q: FloatArray, M: FloatArray, S: FloatArray, m: int) -> tuple[FloatArray, FloatArray]:
    """α = Q m_B (m×D) and C = Q Σ_B Q − Q (m×m, symmetrised) from the first m rows/columns."""
    D = M.shape[1]
    alpha = np.zeros((m, D))
    for a in range(m):
        for b in range(m):
            for d in range(D):
                alpha[a, d] += Q[a, b] * M[b, d]
    SQ = np.zeros((m, m))
    for a in range(m):
        for c in range(m):
            s = S[a, c]
            for b in range(m):
                SQ[a, b] += s * Q[c, b]
    C = np.empty((m, m))
    for a in range(m):
        for b in range(m):
            s = 0.0
            for c in range(m):
                s += Q[a, c] * SQ[c, b]
            C[a, b] = s - Q[a, b]
    for a in range(m):
        for b in range(a):
            c = 0.5 * (C[a, b] + C[b, a])
            C[a, b] = c
            C[b, a] = c
    return alpha, C


@njit
def update(
    B: FloatArray,
    M: FloatArray,
    S: FloatArray,
    Q: FloatArray,
    m: int,
    theta: FloatArray,
    x: FloatArray,
    amplitude: float,
    inv_w: FloatArray,
    noise_var: float,
    eps_tol: float,
    max_size: int,
    q_growth_max: float,
    outlier_chi2: float,
    removal_floor: float,
) -> tuple[int, bool, bool]:
    """One observation x of g(θ), in place on the buffers (capacity > m); the new basis size,
    whether θ was added, and whether x was refused (nothing changed) because its squared
    residual exceeds ``outlier_chi2`` (> 0) times the predictive variance σ_n² + σ²(θ).
    ``max_size`` < 0: no limit. ``removal_floor`` κ > 0 weights each (squared) removal score by
    ((κ + k(θ, θ_i)/k(θ, θ)) / (κ + 1))², so that a point far from θ goes first; < 0: the plain
    score."""
    D = x.shape[0]
    kxx = amplitude
    k = np.empty(m)
    se_cross(amplitude, inv_w, B, m, theta, k)
    e_hat = np.empty(m)
    gamma = kxx
    ee = 0.0
    for a in range(m):
        s = 0.0
        for b in range(m):
            s += Q[a, b] * k[b]
        e_hat[a] = s
        gamma -= k[a] * s
        ee += s * s
    u = np.empty(m + 1)
    ev = 0.0
    for a in range(m):
        s = 0.0
        for b in range(m):
            s += S[a, b] * e_hat[b]
        u[a] = s
        ev += e_hat[a] * s
    s2 = min(max(gamma, 0.0) + max(ev, 0.0), kxx)
    u[m] = s2
    denom = noise_var + s2
    mean = np.zeros(D)
    for a in range(m):
        for d in range(D):
            mean[d] += e_hat[a] * M[a, d]
    if outlier_chi2 > 0.0:
        r2 = 0.0
        for d in range(D):
            r2 += (x[d] - mean[d]) ** 2
        if r2 > outlier_chi2 * denom:
            return m, False, True
    q = (x - mean) / denom
    scale = 1.0 / math.sqrt(denom)
    if m and (gamma <= eps_tol or (1.0 + ee) > q_growth_max / kxx * gamma):
        _observe(M, S, u, q, scale, m)  # projected update: the basis stays
        return m, False, False
    # Append θ with its prior (mean, covariance u = [Σ_B ê; σ²]), then observe it exactly.
    m1 = m + 1
    B[m, :] = theta
    M[m, :] = mean
    for a in range(m1):
        S[m, a] = u[a]
        S[a, m] = u[a]
        Q[m, a] = 0.0
        Q[a, m] = 0.0
    _observe(M, S, u, q, scale, m1)
    # Q grows by the block inverse: Q += w wᵀ/γ with w = [ê; −1].
    w = np.empty(m1)
    r = 1.0 / math.sqrt(gamma)
    for a in range(m):
        w[a] = e_hat[a] * r
    w[m] = -r
    for a in range(m1):
        for b in range(m1):
            Q[a, b] += w[a] * w[b]
    if 0 <= max_size < m1:
        weight = np.ones(m1)  # the new point's: k(θ, θ)/k(θ, θ) = 1
        if removal_floor >= 0.0:  # in (0, 1], so no κ overflows; κ → ∞: the plain score
            for a in range(m):
                weight[a] = ((removal_floor + k[a] / kxx) / (removal_floor + 1.0)) ** 2
        _remove_lowest_score(B, M, S, Q, m1, weight)
        return m, True, False
    return m1, True, False


@njit
def _observe(M: FloatArray, S: FloatArray, u: FloatArray, q: FloatArray, scale: float,
             m: int) -> None:
    """m_B += u qᵀ, Σ_B −= (u·scale)(u·scale)ᵀ on the first m points (u = Σ_B ê, scale 1/√·)."""
    for a in range(m):
        for d in range(q.shape[0]):
            M[a, d] += u[a] * q[d]
    v = u[:m] * scale
    for a in range(m):
        for b in range(m):
            S[a, b] -= v[a] * v[b]


@njit
def _remove_lowest_score(B: FloatArray, M: FloatArray, S: FloatArray, Q: FloatArray,
                         m: int, weight: FloatArray) -> None:
    """Drop the point with the lowest weight_i·‖α_i‖²/Q_ii²: marginalise it out of m_B and
    Σ_B, downdate Q by Q_ri Q_ir / Q_ii; the last point takes its place."""
    best, i = np.inf, 0
    for a in range(m):
        norm2 = 0.0
        for d in range(M.shape[1]):
            s = 0.0
            for b in range(m):
                s += Q[a, b] * M[b, d]
            norm2 += s * s
        score = weight[a] * norm2 / (Q[a, a] * Q[a, a])
        if score < best:
            best, i = score, a
    col = Q[:m, i] * (1.0 / math.sqrt(Q[i, i]))
    for a in range(m):
        for b in range(m):
            Q[a, b] -= col[a] * col[b]
    last = m - 1
    if i == last:
        return
    B[i, :] = B[last, :]
    M[i, :] = M[last, :]
    for X in (S, Q):
        for a in range(m):
            X[i, a] = X[last, a]
        for a in range(m):
            X[a, i] = X[a, last]
