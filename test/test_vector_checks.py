"""The compiled vector tests decide as numpy's reductions do, NaN and Inf included."""

from __future__ import annotations

import numpy as np

from fwgp_ros.vector_checks import (
    all_finite,
    all_within,
    any_abs_above,
    finite_within_radius,
    max_abs_difference,
)


def vectors() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    cases = [rng.normal(0.0, 2.0, 7) for _ in range(200)]
    for bad in (np.nan, np.inf, -np.inf, 1e200):
        for i in (0, 3, 6):
            v = rng.normal(0.0, 2.0, 7)
            v[i] = bad
            cases.append(v)
    return cases


@np.errstate(invalid="ignore", over="ignore")  # inf − inf, 1e200², on purpose
def test_each_test_agrees_with_numpy() -> None:
    lower, upper = np.full(7, -2.0), np.full(7, 2.5)
    bound = np.linspace(0.5, 3.5, 7)
    for v in vectors():
        other = v[::-1].copy()
        assert all_finite(v) == bool(np.isfinite(v).all())
        assert all_within(v, lower, upper) == bool(((v >= lower) & (v <= upper)).all())
        assert any_abs_above(v, bound) == bool((np.abs(v) > bound).any())
        expected = np.abs(v - other).max()
        got = max_abs_difference(v, other)
        assert got == expected or (np.isnan(got) and np.isnan(expected))
        for radius in (1.0, 4.0, 1e300):
            assert finite_within_radius(v, radius) == bool(
                np.isfinite(v).all() and v @ v <= radius * radius)
