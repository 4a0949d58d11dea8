"""Squared-exponential covariance of joint configurations, with its input gradient.

k(a, b) = C · exp(−Σ_i (a_i − b_i)² / (2 w_i))

``w`` is a *squared* length scale (the paper writes exp(−‖θ1 − θ2‖²/2w)), in rad² for joint
inputs: a scalar gives the isotropic kernel, a vector of one ``w_i`` per input the ARD
(anisotropic) kernel of the paper's footnote 2. Like scikit-learn's kernels this is a small
object holding its hyper-parameters; models call it and never re-implement it. The
single-point methods (:meth:`cross`, :meth:`cross_and_gradient`) run the compiled kernel the GP
update and the inversion use (:mod:`fwgp_ros.models.sogp_jit`), so they trust their callers to
have validated shapes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fwgp_ros.models import sogp_jit

FloatArray = NDArray[np.float64]


class SquaredExponential:
    """SE kernel with amplitude ``C`` and squared length scale(s) ``w``."""

    name = "squared_exponential"

    def __init__(self, amplitude: float = 1.0, width: float | ArrayLike = 0.7) -> None:
        amplitude = float(amplitude)
        w = np.array(width, dtype=float)
        if not (np.isfinite(amplitude) and amplitude > 0.0):
            raise ValueError(f"amplitude C must be finite and > 0, got {amplitude}")
        if w.ndim > 1 or w.size == 0:
            raise ValueError(f"width w must be a scalar or a 1-D vector, got shape {w.shape}")
        if not (np.all(np.isfinite(w)) and np.all(w > 0.0)):
            raise ValueError(f"width w must be finite and > 0, got {w}")
        w.setflags(write=False)
        self.amplitude = amplitude
        self.width: FloatArray = w
        # Scalar for the isotropic kernel so that it broadcasts against any input dimension.
        inv_w = 1.0 / w
        self._neg_half_inv_w: float | FloatArray = -0.5 * (inv_w if w.ndim else float(inv_w))
        # 1/w_i per input for the compiled single-point path; sized on first use.
        self._inv_w: FloatArray = np.array(inv_w, ndmin=1)

    @property
    def is_ard(self) -> bool:
        """True when each input dimension has its own length scale."""
        return self.width.ndim == 1

    def check_input_dim(self, n: int) -> None:
        """Raise ValueError if an ARD width does not match ``n`` inputs."""
        if self.is_ard and self.width.shape != (n,):
            raise ValueError(f"ARD width has {self.width.size} entries, inputs have {n}")

    def __repr__(self) -> str:
        w = self.width.tolist()
        return f"SquaredExponential(amplitude={self.amplitude!r}, width={w!r})"

    def __call__(self, A: ArrayLike, B: ArrayLike | None = None) -> FloatArray:
        """Gram matrix K[i, j] = k(A[i], B[j]) of two point sets (N×n, M×n); B defaults to A."""
        A = np.atleast_2d(np.asarray(A, dtype=float))
        B = A if B is None else np.atleast_2d(np.asarray(B, dtype=float))
        if A.shape[1] != B.shape[1]:
            raise ValueError(f"input dimensions differ: {A.shape[1]} vs {B.shape[1]}")
        self.check_input_dim(A.shape[1])
        diff = A[:, None, :] - B[None, :, :]
        d2 = (diff * diff * self._neg_half_inv_w).sum(axis=-1)
        return self.amplitude * np.exp(d2)

    def diag(self, A: ArrayLike) -> FloatArray:
        """k(a, a) for each row of A: the SE kernel is stationary, so always C."""
        return np.full(np.atleast_2d(A).shape[0], self.amplitude)

    def inverse_widths(self, n: int) -> FloatArray:
        """1/w_i for each of n inputs, as the compiled kernels take it (cached: do not modify)."""
        if self._inv_w.shape != (n,):
            self.check_input_dim(n)
            self._inv_w = np.full(n, self._inv_w[0])  # isotropic
        return self._inv_w

    def cross(self, x: FloatArray, B: FloatArray) -> FloatArray:
        """k(x, B[j]) for one point x (n,) against a set B (m×n): shape (m,)."""
        x, B = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(B, dtype=float)
        k = np.empty(B.shape[0])
        sogp_jit.se_cross(self.amplitude, self.inverse_widths(x.shape[0]), B, B.shape[0], x, k)
        return k

    def cross_and_gradient(self, x: FloatArray, B: FloatArray) -> tuple[FloatArray, FloatArray]:
        """k(x, B) (m,) and its gradient w.r.t. x, dk(x, B[j])/dx_i = k_j (B[j,i] − x_i)/w_i."""
        x, B = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(B, dtype=float)
        k = self.cross(x, B)
        dk = np.empty(B.shape)
        sogp_jit.se_gradient(self.inverse_widths(x.shape[0]), B, B.shape[0], x, k, dk)
        return k, dk

    def gradient(self, x: FloatArray, B: FloatArray) -> FloatArray:
        """Gradient of k(x, B) w.r.t. the first input x: shape (m, n)."""
        return self.cross_and_gradient(x, B)[1]
