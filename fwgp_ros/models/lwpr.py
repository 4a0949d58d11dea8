"""Locally weighted projection regression, LWPR (Vijayakumar, D'Souza & Schaal, Neural
Computation 17, 2005), written from the paper.

**Model.** K receptive fields (RFs), each a centre c, a distance metric D = MᵀM (M upper
triangular) and a local linear model fitted by incremental partial least squares (PLS). An
input x activates RF k with w_k = exp(−½ (x − c_k)ᵀ D_k (x − c_k)); the prediction is the
normalised weighted sum ŷ = Σ w_k ŷ_k(x) / Σ w_k over the RFs with w_k > ``w_cutoff``.

**Incremental PLS** (the paper's table of updates), per RF with forgetting factor λ, for a
sample (x, y) of weight w:

    W ← λW + w,  x₀ ← (λW_old x₀ + w x)/W,  β₀ ← (λW_old β₀ + w y)/W
    z₁ = x − x₀,  res₁ = y − β₀;  for r = 1..R:
      u_r ← λu_r + w z_r res_r,    s_r = z_rᵀu_r/‖u_r‖
      SS_r ← λSS_r + w s_r²,  SR_r ← λSR_r + w s_r res_r,  SZ_r ← λSZ_r + w z_r s_r
      β_r = SR_r/SS_r,  p_r = SZ_r/SS_r,  z_{r+1} = z_r − s_r p_r,  res_{r+1} = res_r − s_r β_r

The local prediction replays the projections: ŷ_k = β₀ + Σ_r β_r s_r. An RF starts with
``init_n_reg`` projections (at most ``max_reg``) and gains one, up to ``max_reg``, while the
last one still cuts the weighted mean squared residual, MSE_R/MSE_{R−1} < ``add_threshold``.

**Distance metric.** Stochastic gradient descent M ← M − α ∂J/∂M on the paper's leave-one-out
cost J = (1/W) Σ_i w_i Σ_r e_cv,r,i² + (γ/N) Σ D_ij², with e_cv = e/(1 − w s²/SS) the PRESS
residual of projection r. Through w = exp(−½vᵀMᵀMv), ∂w/∂M = −w (Mv)vᵀ, and for the newest
point (our derivation for one univariate regression per projection, holding u_r, x₀ and β₀
fixed, as the paper does):

    ∂J/∂w = Σ_r −E_r/W² + (e_cv,r² − 2 P_r s_r e_r H_r − 2 P_r² s_r² R_r)/W,   P_r = 1/SS_r,
    E ← λE + w e_cv²,   H ← λH + w s e_cv/(1 − h),   R ← λR + w² s² e_cv²/(1 − h)

(e is the fitted residual, H and R summarise the earlier points); the penalty adds
(w/W)(4γ/N) M D. Only the upper triangle of M is learned (its diagonal with ``diag_only``).

**RF creation and pruning.** A sample that activates no RF above ``w_gen`` becomes the centre
of a new RF with metric ``init_D``. When a sample activates two or more RFs above ``w_prune``,
the one with the largest det D (the narrowest, the least needed) is removed; ``w_prune`` = 1,
the default, never prunes.

**Forgetting.** Each RF's λ is annealed on its own updates, λ ← τλ + (1 − τ)λ_final, from
``init_lambda`` (the seed paper's 0.99 for the IK) towards ``final_lambda``.

**Simplifications, honestly.**
- Multiple outputs share the RFs (centres, metrics, activations, creation and pruning); each
  output has its own PLS projections inside each RF, and the metric descends the sum of the
  outputs' costs. (The paper's formulation is per output; sharing costs 1/n_out of the metric
  work and keeps one partition of the input space, which is what the IK wants.)
- No meta-learning of α (the paper's optional IDBD step). α starts at ``init_alpha`` and is
  only ever halved, by our own guard: a step that would change M by more than 10 % (Frobenius
  norm) is shrunk to 10 % and that RF's α halved, so a large α cannot blow a metric up.
- Our guards for tiny data: a projection enters the metric's cost, and the next projection
  may be added, only once the forgetting-weighted weight it has seen exceeds ``min_data``;
  an RF moves its metric only once its W does; 1 − h is floored at 1e-3.
- When a projection is added, the residual statistics of the one before it restart too, so
  that the next MSE_R/MSE_{R−1} compares the same samples (older errors are larger).
- Optional ridge (ours, 0 = plain LWPR): β_r = SR_r/(SS_r + ρW_r), p_r = SZ_r/(SS_r + ρW_r),
  i.e. a prior spread ρ per unit weight in every projection. A fresh RF fed by a smooth
  stream has seen almost no spread along its later projections; unshrunk, their β_r are huge
  and any query off the data extrapolates wildly.
- No confidence intervals, no second-order (Hessian) terms, no RF-level error pruning.

Inputs and outputs are divided by ``norm_in`` / ``norm_out`` before anything else, so
``init_D`` and the costs are in normalised units. The RF arrays are preallocated buffers that
double when full; an update touches only the RFs with w > ``w_cutoff`` (gathered, updated
together as one batch, scattered back).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.models.sogp import check_vector

FloatArray = NDArray[np.float64]

STEP_FRACTION = 0.1  # largest relative change of M in one metric step
MIN_ONE_MINUS_H = 1e-3
TINY = 1e-12  # SS below this: the projection has seen no spread yet
# Statistics per RF, output and projection: the fit's first, then the leave-one-out ones.
STATS = ("SS", "SR", "MSE", "WR", "E", "H", "R")
SS, SR, MSE, WR, E, H, R = range(len(STATS))
N_FIT = 4


class LWPR:
    def __init__(
        self,
        n_in: int,
        n_out: int,
        init_D: float | Sequence[float],
        *,
        init_alpha: float = 250.0,
        penalty: float = 1e-6,
        w_gen: float = 0.1,
        w_prune: float = 1.0,
        w_cutoff: float = 1e-3,
        init_lambda: float = 0.999,
        final_lambda: float = 0.99999,
        tau_lambda: float = 0.9999,
        add_threshold: float = 0.5,
        init_n_reg: int = 2,
        max_reg: int | None = None,
        min_data: float = 10.0,
        ridge: float = 0.0,
        update_D: bool = True,
        diag_only: bool = False,
        norm_in: float | Sequence[float] = 1.0,
        norm_out: float | Sequence[float] = 1.0,
    ) -> None:
        if n_in < 1 or n_out < 1:
            raise ValueError(f"n_in and n_out must be >= 1, got {n_in}, {n_out}")
        self.n_in, self.n_out = n_in, n_out
        self.init_D = _per_dim("init_D", init_D, n_in)
        self.norm_in = _per_dim("norm_in", norm_in, n_in)
        self.norm_out = _per_dim("norm_out", norm_out, n_out)
        self.max_reg = n_in if max_reg is None else max_reg
        if not (1 <= self.max_reg <= n_in and init_n_reg >= 1):
            raise ValueError(f"need 1 <= max_reg ({self.max_reg}) <= n_in ({n_in}) and "
                             f"init_n_reg ({init_n_reg}) >= 1")
        for name, value in (("init_alpha", init_alpha), ("w_gen", w_gen),
                            ("w_cutoff", w_cutoff), ("add_threshold", add_threshold)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not (0 <= penalty and min_data >= 0 and ridge >= 0 and w_prune > 0):
            raise ValueError("penalty, min_data and ridge must be >= 0, w_prune > 0")
        for name, value in (("init_lambda", init_lambda), ("final_lambda", final_lambda),
                            ("tau_lambda", tau_lambda)):
            if not 0 < value <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {value}")
        self.init_alpha, self.penalty = init_alpha, penalty
        self.w_gen, self.w_prune, self.w_cutoff = w_gen, w_prune, w_cutoff
        self.init_lambda, self.final_lambda, self.tau_lambda = init_lambda, final_lambda, tau_lambda
        self.add_threshold, self.min_data, self.ridge = add_threshold, min_data, ridge
        self.init_n_reg = min(init_n_reg, self.max_reg)
        self.update_D = update_D
        self.metric_mask = np.eye(n_in) if diag_only else np.triu(np.ones((n_in, n_in)))
        self.n_rf = 0
        self.n_seen = 0
        self.pruned = 0
        self.rf: dict[str, np.ndarray] = {}
        self._grow(16)

    # storage ----------------------------------------------------------------------------
    def _grow(self, capacity: int) -> None:
        d, o, r = self.n_in, self.n_out, self.max_reg
        shapes = {"c": (d,), "M": (d, d), "D": (d, d), "alpha": (), "lam": (), "W": (),
                  "x0": (d,), "b0": (o,), "n_reg": (o,), "U": (o, r, d), "SZ": (o, r, d),
                  "S": (o, r, len(STATS))}
        grown = {k: np.zeros((capacity, *s), dtype=int if k == "n_reg" else float)
                 for k, s in shapes.items()}
        for k, v in self.rf.items():
            grown[k][: self.n_rf] = v[: self.n_rf]
        self.rf = grown

    def _add_rf(self, xn: FloatArray) -> int:
        if self.n_rf == len(self.rf["c"]):
            self._grow(2 * self.n_rf)
        k = self.n_rf
        for v in self.rf.values():
            v[k] = 0
        self.rf["c"][k] = xn
        self.rf["M"][k] = np.diag(np.sqrt(self.init_D))
        self.rf["D"][k] = np.diag(self.init_D)
        self.rf["alpha"][k] = self.init_alpha
        self.rf["lam"][k] = self.init_lambda
        self.rf["n_reg"][k] = self.init_n_reg
        self.n_rf += 1
        return k

    def _remove_rf(self, k: int) -> None:
        last = self.n_rf - 1
        for v in self.rf.values():
            v[k] = v[last]
        self.n_rf = last
        self.pruned += 1

    # learning ---------------------------------------------------------------------------
    def _activations(self, xn: FloatArray) -> FloatArray:
        k = self.n_rf
        v = xn - self.rf["c"][:k]
        mv = np.einsum("kij,kj->ki", self.rf["M"][:k], v)
        return np.exp(-0.5 * np.einsum("ki,ki->k", mv, mv))

    def update(self, x: ArrayLike, y: ArrayLike) -> None:
        """Learn one sample (x, y); ValueError (model unchanged) for a bad shape or NaN."""
        xn = check_vector("x", x, self.n_in) / self.norm_in
        yn = check_vector("y", y, self.n_out) / self.norm_out
        self.n_seen += 1
        w = self._activations(xn)
        active = np.flatnonzero(w > self.w_cutoff)
        if active.size:
            self._update_rfs(active, w[active], xn, yn)
        if self.n_rf == 0 or w.max() < self.w_gen:
            k = self._add_rf(xn)
            self._update_rfs(np.array([k]), np.ones(1), xn, yn)
            return
        overlapping = np.flatnonzero(w > self.w_prune)
        if overlapping.size > 1:
            diag = np.abs(np.diagonal(self.rf["M"][overlapping], axis1=1, axis2=2))
            self._remove_rf(int(overlapping[np.argmax(np.log(diag).sum(axis=1))]))

    def _update_rfs(self, idx: np.ndarray, w: FloatArray, xn: FloatArray, yn: FloatArray) -> None:
        g = {k: v[idx] for k, v in self.rf.items()}
        lam, w_old = g["lam"], g["W"]
        W = lam * w_old + w
        g["x0"] = ((lam * w_old)[:, None] * g["x0"] + w[:, None] * xn) / W[:, None]
        g["b0"] = ((lam * w_old)[:, None] * g["b0"] + w[:, None] * yn) / W[:, None]
        z = np.repeat((xn - g["x0"])[:, None, :], self.n_out, axis=1)  # (A, O, d)
        res = yn - g["b0"]  # (A, O)
        lw, wo = lam[:, None], w[:, None]
        lw3, wo3 = lw[..., None], wo[..., None]
        w1 = W[:, None]
        dJ_dw = np.zeros(idx.size)
        for r in range(int(g["n_reg"].max())):
            m = g["n_reg"] > r
            old = g["S"][:, :, r]  # (A, O, len(STATS))
            u = lw3 * g["U"][:, :, r] + (wo * res)[..., None] * z
            s = _projection(z, u)
            ss = lw * old[..., SS] + wo * s * s
            inv_ss = self._inverse_ss(ss, lw * old[..., WR] + wo)
            beta = (lw * old[..., SR] + wo * s * res) * inv_ss
            sz = lw3 * g["SZ"][:, :, r] + (wo * s)[..., None] * z
            e = res - beta * s
            one_minus_h = np.maximum(1.0 - wo * s * s * inv_ss, MIN_ONE_MINUS_H)
            e_cv = e / one_minus_h
            inc = np.stack((s * s, s * res, e * e, np.ones_like(s), e_cv * e_cv,
                            s * e_cv / one_minus_h, wo * (s * e_cv) ** 2 / one_minus_h), axis=-1)
            new = lw3 * old + wo3 * inc
            counted = m & (new[..., WR] > self.min_data)  # the metric's statistics start here
            grad_w = (-new[..., E] / w1 + e_cv * e_cv - 2 * inv_ss * s * e * old[..., H]
                      - 2 * (inv_ss * s) ** 2 * old[..., R]) / w1
            dJ_dw += np.where(counted, grad_w, 0.0).sum(axis=1)
            keep = np.concatenate((np.repeat(m[..., None], N_FIT, axis=2),
                                   np.repeat(counted[..., None], len(STATS) - N_FIT, axis=2)),
                                  axis=2)
            g["S"][:, :, r] = np.where(keep, new, old)
            g["U"][:, :, r] = np.where(m[..., None], u, g["U"][:, :, r])
            g["SZ"][:, :, r] = np.where(m[..., None], sz, g["SZ"][:, :, r])
            z = z - s[..., None] * (sz * inv_ss[..., None])
            res = e
        g["W"] = W
        self._add_projections(g)
        if self.update_D:
            self._update_metrics(g, dJ_dw, w, xn)
        g["lam"] = self.tau_lambda * lam + (1.0 - self.tau_lambda) * self.final_lambda
        for k, v in self.rf.items():
            v[idx] = g[k]

    def _add_projections(self, g: dict[str, np.ndarray]) -> None:
        n = g["n_reg"]
        a, o = np.ogrid[: n.shape[0], : n.shape[1]]
        last, prev = n - 1, np.maximum(n - 2, 0)
        mse_prev = g["S"][a, o, prev, MSE]
        grow = ((n < self.max_reg) & (n >= 2) & (g["S"][a, o, last, WR] > self.min_data)
                & (mse_prev > 0) & (g["S"][a, o, last, MSE] < self.add_threshold * mse_prev))
        if grow.any():
            # Restart the old last projection's error with the new one, so that the next
            # comparison is over the same samples (older errors are larger while learning).
            ga, go = np.nonzero(grow)
            g["S"][ga, go, last[grow], MSE] = 0.0
            g["n_reg"] = n + grow

    def _update_metrics(
        self, g: dict[str, np.ndarray], dJ_dw: FloatArray, w: FloatArray, xn: FloatArray
    ) -> None:
        M, W = g["M"], g["W"]
        v = xn - g["c"]
        mv = np.einsum("aij,aj->ai", M, v)
        grad = (-w * dJ_dw)[:, None, None] * mv[:, :, None] * v[:, None, :]
        grad += (w / W * 4.0 * self.penalty / self.n_in)[:, None, None] * (M @ g["D"])
        step = g["alpha"][:, None, None] * grad * self.metric_mask
        step[W <= self.min_data] = 0.0
        size = np.linalg.norm(step, axis=(1, 2))
        limit = STEP_FRACTION * np.linalg.norm(M, axis=(1, 2))
        too_big = size > limit
        step[too_big] *= (limit[too_big] / size[too_big])[:, None, None]
        g["alpha"] = np.where(too_big, 0.5 * g["alpha"], g["alpha"])
        g["M"] = M - step
        g["D"] = np.einsum("aki,akj->aij", g["M"], g["M"])

    def _inverse_ss(self, ss: FloatArray, wr: FloatArray) -> FloatArray:
        """1/(SS + ρ·W_r), the ridge-shrunk inverse spread of a projection (0 if none yet)."""
        shrunk = ss + self.ridge * wr
        return np.divide(1.0, shrunk, out=np.zeros_like(shrunk), where=ss > TINY)

    # prediction -------------------------------------------------------------------------
    def predict(self, x: ArrayLike) -> FloatArray:
        """ŷ(x); zeros where no RF is active (an untrained model predicts 0)."""
        xn = check_vector("x", x, self.n_in) / self.norm_in
        w = self._activations(xn)
        idx = np.flatnonzero(w > self.w_cutoff)
        if idx.size == 0:
            return np.zeros(self.n_out)
        rf = self.rf
        n_reg = rf["n_reg"][idx]
        z = np.repeat((xn - rf["x0"][idx])[:, None, :], self.n_out, axis=1)
        y = rf["b0"][idx].copy()
        for r in range(int(n_reg.max())):
            stats = rf["S"][idx, :, r]
            inv_ss = self._inverse_ss(stats[..., SS], stats[..., WR])
            s = np.where(n_reg > r, _projection(z, rf["U"][idx, :, r]), 0.0)
            y += stats[..., SR] * inv_ss * s
            z -= s[..., None] * (rf["SZ"][idx, :, r] * inv_ss[..., None])
        wa = w[idx]
        return (wa @ y) / wa.sum() * self.norm_out


def _projection(z: FloatArray, u: FloatArray) -> FloatArray:
    """s = zᵀu/‖u‖ over the last axis (0 where u = 0)."""
    norm = np.sqrt(np.einsum("...d,...d->...", u, u))
    return np.einsum("...d,...d->...", z, u) / np.where(norm > 0, norm, 1.0)


def _per_dim(name: str, value: float | Sequence[float], n: int) -> FloatArray:
    v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(v) & (v > 0)):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return v
