"""Tracking metrics: the error of the tracked point against the desired path at equal times."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def tracking_errors(
    t_desired: FloatArray, x_desired: FloatArray, t_actual: FloatArray, x_actual: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """‖x(t) − x_d(t)‖ [m] at each actual sample inside the desired stream's time span.

    The desired point is interpolated linearly at the actual sample's time: the streams come
    from different processes and their stamps never coincide exactly.
    """
    t_desired, t_actual = np.asarray(t_desired, float), np.asarray(t_actual, float)
    x_desired, x_actual = np.asarray(x_desired, float), np.asarray(x_actual, float)
    if t_desired.size < 2 or t_actual.size == 0:
        return np.zeros(0), np.zeros(0)
    order = np.argsort(t_desired, kind="stable")
    t_desired, x_desired = t_desired[order], x_desired[order]
    inside = (t_actual >= t_desired[0]) & (t_actual <= t_desired[-1])
    t = t_actual[inside]
    desired = np.stack([np.interp(t, t_desired, x_desired[:, i]) for i in range(3)], axis=1)
    return t, np.linalg.norm(x_actual[inside] - desired, axis=1)


def rmse(errors: FloatArray) -> float:
    errors = np.asarray(errors, float)
    return float(np.sqrt(np.mean(errors**2))) if errors.size else float("nan")


def window_rmse(t: FloatArray, errors: FloatArray, start: float, end: float) -> float:
    """RMSE of the errors with start ≤ t < end."""
    t = np.asarray(t, float)
    return rmse(np.asarray(errors)[(t >= start) & (t < end)])
