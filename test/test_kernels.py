"""Squared-exponential kernel: values against the formula, input gradients against finite
differences, hyper-parameter validation."""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.models.kernels import SquaredExponential

RNG = np.random.default_rng(3)
ARD_WIDTH = np.array([0.3, 0.7, 1.1, 0.5, 2.0, 0.9, 0.4])
KERNELS = {
    "isotropic": SquaredExponential(),
    "isotropic_scaled": SquaredExponential(amplitude=2.5, width=0.4),
    "ard": SquaredExponential(amplitude=0.8, width=ARD_WIDTH),
}


def formula(kernel: SquaredExponential, a: np.ndarray, b: np.ndarray) -> float:
    w = np.broadcast_to(kernel.width, a.shape)
    return kernel.amplitude * np.exp(-sum((a[i] - b[i]) ** 2 / (2.0 * w[i]) for i in range(a.size)))


def test_defaults_are_the_papers() -> None:
    kernel = SquaredExponential()
    assert kernel.amplitude == 1.0
    assert float(kernel.width) == 0.7
    assert not kernel.is_ard


@pytest.mark.parametrize("name", KERNELS)
def test_gram_cross_and_diag_match_the_formula(name: str) -> None:
    kernel = KERNELS[name]
    A, B = RNG.normal(size=(5, 7)), RNG.normal(size=(4, 7))
    expected = np.array([[formula(kernel, a, b) for b in B] for a in A])
    np.testing.assert_allclose(kernel(A, B), expected, rtol=1e-13)
    np.testing.assert_allclose(kernel(A), kernel(A, A), rtol=0, atol=0)
    np.testing.assert_allclose(kernel.cross(A[0], B), expected[0], rtol=1e-13)
    np.testing.assert_array_equal(kernel.diag(A), np.full(5, kernel.amplitude))
    np.testing.assert_allclose(np.diag(kernel(A)), kernel.diag(A), rtol=1e-15)


def test_ard_with_equal_widths_is_the_isotropic_kernel() -> None:
    A, B = RNG.normal(size=(6, 7)), RNG.normal(size=(3, 7))
    iso = SquaredExponential(1.3, 0.6)
    ard = SquaredExponential(1.3, np.full(7, 0.6))
    assert ard.is_ard
    np.testing.assert_allclose(ard(A, B), iso(A, B), rtol=1e-14)
    np.testing.assert_allclose(ard.cross(A[0], B), iso.cross(A[0], B), rtol=1e-14)


@pytest.mark.parametrize("name", KERNELS)
def test_gradient_matches_central_differences(name: str) -> None:
    kernel = KERNELS[name]
    x, B = RNG.normal(size=7) * 0.5, RNG.normal(size=(9, 7)) * 0.5
    k, grad = kernel.cross_and_gradient(x, B)
    np.testing.assert_array_equal(k, kernel.cross(x, B))
    np.testing.assert_array_equal(grad, kernel.gradient(x, B))
    assert grad.shape == (9, 7)
    h = 1e-5
    fd = np.empty_like(grad)
    for i in range(7):
        step = np.zeros(7)
        step[i] = h
        fd[:, i] = (kernel.cross(x + step, B) - kernel.cross(x - step, B)) / (2.0 * h)
    assert np.linalg.norm(fd - grad) <= 1e-6 * np.linalg.norm(grad)


def test_gradient_is_the_papers_formula() -> None:
    """dk(θ1, θ2)/dθ1 = (1/w) k(θ1, θ2) (θ2 − θ1) for the isotropic kernel."""
    kernel = SquaredExponential(1.0, 0.7)
    x, b = RNG.normal(size=7), RNG.normal(size=7)
    grad = kernel.gradient(x, b[None, :])[0]
    np.testing.assert_allclose(grad, formula(kernel, x, b) * (b - x) / 0.7, rtol=1e-13)


@pytest.mark.parametrize(
    ("amplitude", "width"),
    [
        (0.0, 0.7),
        (-1.0, 0.7),
        (np.nan, 0.7),
        (1.0, 0.0),
        (1.0, -0.5),
        (1.0, np.inf),
        (1.0, [0.5, np.nan]),
        (1.0, [[0.5]]),
        (1.0, []),
    ],
)
def test_bad_hyperparameters_raise(amplitude: float, width: object) -> None:
    with pytest.raises(ValueError):
        SquaredExponential(amplitude, width)


def test_ard_width_must_match_the_input_dimension() -> None:
    kernel = SquaredExponential(1.0, ARD_WIDTH)
    kernel.check_input_dim(7)
    with pytest.raises(ValueError, match="7 entries"):
        kernel.check_input_dim(6)
    with pytest.raises(ValueError, match="input dimensions differ"):
        kernel(np.zeros((2, 7)), np.zeros((2, 6)))
