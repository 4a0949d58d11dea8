"""LWPR on its own: online error down to the noise level on a 1-D function and on the LWPR
paper's 2-D "cross"; the pieces (PLS, fields, forgetting, metric, bad input) by behaviour.

Bounds set from measurement (seeds 0-2): 1-D, 2000 samples: online MSE of the last 500
1.09-1.25 σ², noise-free nMSE 0.0015-0.0026. Cross, 12000 samples: online MSE of the last
2000 1.32-1.38 σ² (from 2.3-2.5 σ² in the first 2000), nMSE 0.020-0.025.
"""

from __future__ import annotations

import numpy as np
import pytest

from fwgp_ros.models.lwpr import LWPR

NOISE = 0.1


def cross(x: np.ndarray) -> np.ndarray:
    x1, x2 = x[..., 0], x[..., 1]
    return np.maximum.reduce([np.exp(-10 * x1**2), np.exp(-50 * x2**2),
                              1.25 * np.exp(-5 * (x1**2 + x2**2))])


def online_errors(model: LWPR, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Squared error of each prediction made just before learning that sample."""
    errors = np.empty(len(xs))
    for i, (x, y) in enumerate(zip(xs, ys)):
        errors[i] = np.sum((model.predict(x) - y) ** 2)
        model.update(x, y)
    return errors


def nmse(model: LWPR, xs: np.ndarray, truth: np.ndarray) -> float:
    pred = np.array([model.predict(x) for x in xs]).reshape(truth.shape)
    return float(np.mean((pred - truth) ** 2) / np.var(truth))


def test_sine_online_error_falls_to_the_noise_level() -> None:
    rng = np.random.default_rng(0)
    xs = rng.uniform(-2, 2, (2000, 1))
    ys = np.sin(2 * xs) + rng.normal(0, NOISE, xs.shape)
    model = LWPR(1, 1, 20.0)
    errors = online_errors(model, xs, ys)
    assert errors[-500:].mean() < 1.4 * NOISE**2
    grid = np.linspace(-2, 2, 101)[:, None]
    assert nmse(model, grid, np.sin(2 * grid)) < 0.01


def test_cross_online_error_falls_to_near_the_noise_level() -> None:
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1, 1, (12000, 2))
    ys = (cross(xs) + rng.normal(0, NOISE, len(xs)))[:, None]
    model = LWPR(2, 1, 50.0)
    errors = online_errors(model, xs, ys)
    assert errors[-2000:].mean() < 1.6 * NOISE**2
    assert errors[-2000:].mean() < 0.7 * errors[:2000].mean()
    g = np.linspace(-1, 1, 31)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    assert nmse(model, grid, cross(grid)) < 0.04
    assert model.rf["D"][: model.n_rf].mean(axis=0)[1, 1] > 50.0  # narrowed for the ridge


def test_linear_map_is_learned_by_one_field_with_projections_added() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 5))
    model = LWPR(5, 3, 1e-4, init_lambda=0.999, update_D=False)
    for _ in range(2000):
        x = rng.normal(size=5)
        model.update(x, a @ x)
    assert model.n_rf == 1
    assert np.all(model.rf["n_reg"][0] > 2)  # started with 2, added while they helped
    x = rng.normal(size=5)
    np.testing.assert_allclose(model.predict(x), a @ x, atol=0.05 * np.linalg.norm(a @ x))


def test_fields_are_created_where_none_is_active_and_overlaps_pruned() -> None:
    model = LWPR(1, 1, 100.0, w_prune=0.9, update_D=False)
    assert model.n_rf == 0
    np.testing.assert_array_equal(model.predict([0.0]), [0.0])  # untrained: 0
    model.update([0.0], [1.0])
    model.update([0.01], [1.0])  # w ≈ 1 > w_gen: no new field
    assert model.n_rf == 1
    model.update([1.0], [2.0])  # w = exp(-50) < w_gen
    assert model.n_rf == 2
    model.rf["c"][1] = 0.02  # move the second field onto the first: both above w_prune
    model.update([0.01], [1.0])
    assert model.n_rf == 1 and model.pruned == 1


def test_forgetting_anneals_towards_its_final_value() -> None:
    model = LWPR(1, 1, 1.0, init_lambda=0.9, final_lambda=0.999, tau_lambda=0.99)
    for x in np.linspace(-0.1, 0.1, 1000):
        model.update([x], [x])
    assert model.rf["lam"][0] == pytest.approx(0.999, abs=1e-5)


def test_metric_adaptation_narrows_a_too_wide_field() -> None:
    rng = np.random.default_rng(3)
    model = LWPR(1, 1, 0.5)  # one field over the whole of a sine it cannot fit linearly
    for x in rng.uniform(-2, 2, 3000):
        model.update([x], [np.sin(2 * x)])
    assert model.rf["D"][: model.n_rf, 0, 0].max() > 2.0


@pytest.mark.parametrize(("x", "y", "match"), [
    ([0.0, 1.0], [0.0], "shape"),
    ([np.nan], [0.0], "NaN or Inf"),
    ([0.0], [np.inf], "NaN or Inf"),
])
def test_bad_samples_raise_and_leave_the_model_unchanged(x, y, match: str) -> None:
    model = LWPR(1, 1, 1.0)
    model.update([0.5], [1.0])
    before = {k: v.copy() for k, v in model.rf.items()}
    with pytest.raises(ValueError, match=match):
        model.update(x, y)
    for k, v in model.rf.items():
        np.testing.assert_array_equal(v, before[k])


@pytest.mark.parametrize("kwargs", [
    {"init_D": 0.0}, {"init_D": [1.0, 2.0]}, {"init_alpha": 0.0}, {"init_lambda": 1.5},
    {"max_reg": 2}, {"ridge": -1.0},
])
def test_bad_construction_raises(kwargs: dict) -> None:
    args = {"init_D": 1.0, **kwargs}
    with pytest.raises(ValueError):
        LWPR(1, 1, **args)
