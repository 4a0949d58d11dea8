"""Compiled tests on small vectors, for the checks every control period makes, and the few
pieces of arithmetic that the compiled control code shares (a clip, a bounded step, the
largest ratio to a bound).

On a 7-vector a numpy reduction (``.all()``, ``.any()``, ``.max()``, ``v @ v``) costs 3–6 µs of
dispatch, a compiled loop about 1 µs; the headless loop makes about fifteen such tests a
period. Each test returns a decision, never a value the loop computes with, so a run is the
same to the bit with either (but for a value within an ulp of a bound: the loop's sums and
differences round differently from numpy's); :func:`clipped` returns numpy's value exactly. The
callers pass float64 vectors of matching lengths (numba checks no bounds).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fwgp_ros.jit import njit

FloatArray = NDArray[np.float64]


@njit
def clipped(x: float, lo: float, hi: float) -> float:
    """np.minimum(np.maximum(x, lo), hi) of one value, as numpy rounds it: a NaN (of x or a
    bound) propagates, a tie of signed zeros gives the bound, lo > hi gives hi."""
    m = x if (x > lo or x != x) else lo
    return m if (m < hi or m != m) else hi


@njit
def stepped(start: float, target: float, step: float) -> float:
    """start moved toward target by at most ``step``: start + clip(target − start, ±step)."""
    return start + clipped(target - start, -step, step)


@njit
def largest_ratio(v: FloatArray, bounds: FloatArray) -> float:
    """max_i |v_i| / bounds_i over the entries of ``bounds`` (``v`` may go on: the arm's dofs
    come first), at least 0 (a NaN ratio is passed over)."""
    ratio = 0.0
    for i in range(bounds.shape[0]):
        ratio = max(ratio, abs(v[i]) / bounds[i])
    return ratio


@njit
def all_finite(v: FloatArray) -> bool:
    """No NaN and no Inf in ``v``."""
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@njit
def all_within(v: FloatArray, lower: FloatArray, upper: FloatArray) -> bool:
    """lower ≤ v ≤ upper everywhere (False for a NaN)."""
    for i in range(v.shape[0]):
        if not (lower[i] <= v[i] <= upper[i]):
            return False
    return True


@njit
def any_abs_above(v: FloatArray, bound: FloatArray) -> bool:
    """|v_i| > bound_i somewhere (a NaN is not above)."""
    for i in range(v.shape[0]):
        if abs(v[i]) > bound[i]:
            return True
    return False


@njit
def max_abs_difference(a: FloatArray, b: FloatArray) -> float:
    """max_i |a_i − b_i|, NaN if any difference is NaN (as numpy's ``max`` gives)."""
    worst = 0.0
    for i in range(a.shape[0]):
        d = abs(a[i] - b[i])
        if d != d:
            return d
        worst = max(worst, d)
    return worst


@njit
def finite_within_radius(x: FloatArray, radius: float) -> bool:
    """x finite and ‖x‖ ≤ radius."""
    total = 0.0
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
        total += x[i] * x[i]
    return total <= radius * radius


def _compile() -> None:
    """Compile (or load from the disk cache) every test at import, so that the first control
    period does not pay for it (an empty cache costs seconds, beyond every input timeout)."""
    v = np.zeros(3)
    clipped(0.0, 0.0, 0.0)
    stepped(0.0, 0.0, 0.0)
    largest_ratio(v, v + 1.0)
    all_finite(v)
    all_within(v, v, v)
    any_abs_above(v, v)
    max_abs_difference(v, v)
    finite_within_radius(v, 1.0)


_compile()
