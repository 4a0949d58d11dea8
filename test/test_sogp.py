"""Sparse online GP: exactness without sparsification, the paper's removal correction, gradients,
learning the WAM's forward kinematics from a 500 Hz stream, numerical robustness, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from gp_cases import assert_identical, learn, near_path, stream
from reference_cg import GpReference

from fwgp_ros.models.kernels import SquaredExponential
from fwgp_ros.models.sogp import REFINEMENTS_MAX, SparseOnlineGP


def assert_same_state(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.fixture(scope="module")
def trained() -> SparseOnlineGP:
    """A sparse model (basis full, removals done) learnt from one period of the stream."""
    return learn(SparseOnlineGP(7, 3, max_size=15), *stream(2000))


# --------------------------------------------------------------------------------- exactness
def test_without_sparsification_equals_exact_gp_regression_in_any_order() -> None:
    """ε_tol = 0 and no size limit: every sample joins the basis and the online recursion is the
    exact posterior. Inputs uniform in [−1, 1]^7 with w = 0.7 keep K well conditioned
    (cond ≈ 6e2, novelty of every point ≫ round-off) while points still correlate (k up to 0.9),
    so the comparison is meaningful; noise variance 0.05 keeps K + σ²I well conditioned too."""
    rng = np.random.default_rng(0)
    kernel, noise = SquaredExponential(1.0, 0.7), 0.05
    X = rng.uniform(-1.0, 1.0, (200, 7))
    Y = np.sin(X[:, :3]) + 0.1 * rng.normal(size=(200, 3))
    Xt = np.vstack([rng.uniform(-1.0, 1.0, (50, 7)), X[:10]])
    A = kernel(X) + noise * np.eye(200)
    Ks = kernel(Xt, X)
    mean = Ks @ np.linalg.solve(A, Y)
    var = kernel.amplitude - np.einsum("ij,ji->i", Ks, np.linalg.solve(A, Ks.T))
    for order in (np.arange(200), np.arange(200)[::-1], rng.permutation(200), rng.permutation(200)):
        gp = SparseOnlineGP(7, 3, kernel, noise_var=noise, eps_tol=0.0, max_size=None)
        learn(gp, X[order], Y[order])
        assert gp.size == 200 and gp.n_seen == 200
        m, v = gp.predict_batch(Xt)
        np.testing.assert_allclose(m, mean, rtol=0, atol=1e-8)
        np.testing.assert_allclose(v, var, rtol=0, atol=1e-8)
        np.testing.assert_allclose(
            gp.alpha, np.linalg.solve(A[np.ix_(order, order)], Y[order]), rtol=0, atol=1e-8
        )
        np.testing.assert_allclose(gp.Q, np.linalg.inv(kernel(X[order])), rtol=0, atol=1e-8)


def test_projected_update_of_repeated_inputs_is_exact_gp_regression() -> None:
    """A repeated input has γ = 0, so it takes the projected update; its projection is exact, so
    the model must still equal exact regression on all samples (repeats included)."""
    rng = np.random.default_rng(11)
    kernel, noise = SquaredExponential(1.0, 0.7), 0.05
    X = rng.uniform(-1.0, 1.0, (60, 7))
    X = np.vstack([X, X[rng.integers(60, size=90)]])
    Y = np.cos(X[:, 3:6]) + 0.1 * rng.normal(size=(150, 3))
    order = rng.permutation(150)  # a repeat may come before its first occurrence's twin
    Xt = rng.uniform(-1.0, 1.0, (40, 7))
    Ks = kernel(Xt, X)
    A = kernel(X) + noise * np.eye(150)
    gp = learn(
        SparseOnlineGP(7, 3, kernel, noise_var=noise, eps_tol=0.0, max_size=None),
        X[order],
        Y[order],
    )
    assert gp.size == 60
    m, v = gp.predict_batch(Xt)
    np.testing.assert_allclose(m, Ks @ np.linalg.solve(A, Y), rtol=0, atol=1e-8)
    var = kernel.amplitude - np.einsum("ij,ji->i", Ks, np.linalg.solve(A, Ks.T))
    np.testing.assert_allclose(v, var, rtol=0, atol=1e-8)


def test_shared_basis_equals_one_gp_per_output() -> None:
    """The seed's one GP per axis: same basis, C and Q; α of the shared model is their columns.
    (Without a size limit: the removal score is the one step that depends on the targets.)"""
    thetas, xs = stream(1500)
    shared = learn(SparseOnlineGP(7, 3, max_size=None), thetas, xs)
    assert shared.size > 10
    for axis in range(3):
        single = learn(SparseOnlineGP(7, 1, max_size=None), thetas, xs[:, axis : axis + 1])
        np.testing.assert_array_equal(single.basis, shared.basis)
        scale = np.abs(shared.C).max()
        np.testing.assert_allclose(single.C, shared.C, rtol=1e-9, atol=1e-9 * scale)
        np.testing.assert_allclose(single.Q, shared.Q, rtol=1e-12)
        np.testing.assert_allclose(
            single.alpha[:, 0],
            shared.alpha[:, axis],
            rtol=1e-9,
            atol=1e-9 * np.abs(shared.alpha).max(),
        )


def test_removal_applies_the_papers_correction_of_alpha_c_and_q() -> None:
    """With the basis full, a novel point makes m + 1; the point of lowest ‖α_i‖/Q_ii goes and
    α̂ = α_r − α_i Q_ri/Q_ii, Ĉ = C_r + C_ii Q_ri Q_riᵀ/Q_ii² − (Q_ri C_riᵀ + C_ri Q_riᵀ)/Q_ii,
    Q̂ = Q_r − Q_ri Q_riᵀ/Q_ii (Csató & Opper 2002)."""
    rng = np.random.default_rng(1)
    X, Y = rng.uniform(-1.0, 1.0, (9, 7)), rng.normal(size=(9, 3))
    unlimited = learn(SparseOnlineGP(7, 3, noise_var=0.05, max_size=None), X, Y)
    limited = learn(SparseOnlineGP(7, 3, noise_var=0.05, max_size=8), X, Y)
    assert unlimited.size == 9 and limited.size == 8
    alpha, C, Q = unlimited.alpha, unlimited.C, unlimited.Q
    i = int(np.argmin(np.linalg.norm(alpha, axis=1) / np.diag(Q)))
    r = np.delete(np.arange(9), i)
    q_ri, c_ri, q_ii = Q[r, i], C[r, i], Q[i, i]
    alpha_hat = alpha[r] - np.outer(q_ri, alpha[i]) / q_ii
    C_hat = (
        C[np.ix_(r, r)]
        + C[i, i] * np.outer(q_ri, q_ri) / q_ii**2
        - (np.outer(q_ri, c_ri) + np.outer(c_ri, q_ri)) / q_ii
    )
    Q_hat = Q[np.ix_(r, r)] - np.outer(q_ri, q_ri) / q_ii
    # The limited model keeps the same points, possibly in another order.
    perm = [int(np.flatnonzero((limited.basis == b).all(axis=1))[0]) for b in X[r]]
    np.testing.assert_allclose(limited.alpha[perm], alpha_hat, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(limited.C[np.ix_(perm, perm)], C_hat, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(limited.Q[np.ix_(perm, perm)], Q_hat, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Q_hat, np.linalg.inv(unlimited.kernel(X[r])), rtol=1e-9, atol=1e-12)


def test_removal_near_the_input_lets_the_basis_follow_the_task() -> None:
    """A full basis learned in one region, then a stream in another far from it: with the
    plain score the first region's points keep their place (each new point beside the others
    is the lowest-scoring one); with a removal floor they give way to the new region's."""
    rng = np.random.default_rng(4)

    def g(x: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(x[:, 0]), np.cos(x[:, 1]), x[:, 2]], axis=1)
    old = rng.uniform(-1.0, 1.0, (12, 7)) + np.r_[2.5, np.zeros(6)]  # where the arm was
    new = rng.uniform(-0.3, 0.3, (400, 7))  # where it is now, 2.5 rad away on J1
    results = {}
    for floor in (None, 0.1):
        gp = learn(SparseOnlineGP(7, 3, noise_var=1e-4, max_size=12, removal_floor=floor),
                   old, g(old))
        learn(gp, new, g(new))
        results[floor] = (int((gp.basis[:, 0] > 1.0).sum()),
                          float(np.abs(gp.predict_batch(new)[0] - g(new)).max()))
    # measured: 9 of the 12 old points kept by the plain score, 3 with the floor
    assert results[None][0] >= 6  # the plain score keeps most of the old region's points
    assert results[0.1][0] < results[None][0] / 2  # with the floor the basis moved
    assert results[0.1][1] < results[None][1]  # and predicts better there


def test_projected_update_still_learns_without_growing_the_basis() -> None:
    """Samples that are not novel change α and C (the paper's point), not the basis."""
    thetas, xs = stream(600)
    gp = learn(SparseOnlineGP(7, 3, eps_tol=0.5, max_size=None), thetas[:1], xs[:1])
    before = gp.alpha
    learn(gp, thetas[1:], xs[1:])
    assert gp.n_seen == 600
    grown = gp.size - 1
    assert grown < 10, "ε_tol = 0.5 should admit only a few points"
    assert not np.allclose(gp.alpha[:1], before)
    held_out = near_path(np.random.default_rng(2), 50, 0.0)
    err = np.linalg.norm(gp.predict_batch(held_out[0])[0] - held_out[1], axis=1).mean()
    first = SparseOnlineGP(7, 3, eps_tol=0.5, max_size=None)
    err_first = np.linalg.norm(first.predict_batch(held_out[0])[0] - held_out[1], axis=1).mean()
    assert err < 0.5 * err_first


# --------------------------------------------------------------------------------- gradients
def central_difference(f, theta: np.ndarray, h: float = 1e-5) -> np.ndarray:
    cols = []
    for i in range(theta.size):
        step = np.zeros_like(theta)
        step[i] = h
        cols.append((np.asarray(f(theta + step)) - np.asarray(f(theta - step))) / (2.0 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("width", [0.7, np.array([0.5, 0.9, 0.7, 1.2, 0.6, 0.8, 1.0])])
def test_predictive_gradients_match_central_differences(width: object) -> None:
    gp = learn(SparseOnlineGP(7, 3, SquaredExponential(1.0, width), max_size=15), *stream(2000))
    assert gp.size == 15
    rng = np.random.default_rng(4)
    for theta in near_path(rng, 5, 0.05)[0]:
        mean, jac, var, dvar = gp.predict_with_gradients(theta)
        m2, v2 = gp.predict(theta)
        np.testing.assert_allclose(mean, m2, rtol=1e-14)
        assert var == pytest.approx(v2, rel=1e-12)
        m3, j3 = gp.mean_and_jacobian(theta)
        np.testing.assert_array_equal(m3, mean)
        np.testing.assert_array_equal(j3, jac)
        fd_jac = central_difference(lambda t: gp.predict(t)[0], theta)
        assert np.linalg.norm(fd_jac - jac) <= 1e-6 * np.linalg.norm(jac)
    # The variance gradient is checked where the variance is well above round-off.
    for theta in near_path(rng, 5, 0.3)[0]:
        _, _, var, dvar = gp.predict_with_gradients(theta)
        assert var > 1e-4
        fd_var = central_difference(lambda t: gp.predict(t)[1], theta)
        assert np.linalg.norm(fd_var - dvar) <= 1e-6 * np.linalg.norm(dvar)


@pytest.mark.parametrize("width", [0.7, np.array([0.5, 0.9, 0.7, 1.2, 0.6, 0.8, 1.0])])
def test_compiled_prediction_matches_numpy(width: object) -> None:
    """μ, dμ/dθ, σ², dσ²/dθ of the compiled kernel against numpy on the same α, C and basis
    (test/reference_cg.py), to round-off scaled by |α|, |C| (the cancellation in kᵀα, kᵀCk)."""
    gp = learn(SparseOnlineGP(7, 3, SquaredExponential(1.0, width), max_size=25), *stream(4000))
    reference = GpReference(gp)
    a_scale, c_scale = np.abs(gp.alpha).sum(axis=0).max(), np.abs(gp.C).sum()
    for theta in near_path(np.random.default_rng(12), 50, 0.1)[0]:
        ours, ref = gp.predict_with_gradients(theta), reference.predict_with_gradients(theta)
        np.testing.assert_allclose(ours[0], ref[0], rtol=0, atol=1e-14 * a_scale)
        np.testing.assert_allclose(ours[1], ref[1], rtol=0, atol=1e-14 * a_scale)
        assert ours[2] == pytest.approx(ref[2], rel=0, abs=1e-14 * c_scale)
        np.testing.assert_allclose(ours[3], ref[3], rtol=0, atol=1e-14 * c_scale)


def test_batch_prediction_equals_pointwise(trained: SparseOnlineGP) -> None:
    thetas = near_path(np.random.default_rng(5), 20, 0.1)[0]
    means, variances = trained.predict_batch(thetas)
    for theta, mean, var in zip(thetas, means, variances, strict=True):
        m, v = trained.predict(theta)
        np.testing.assert_allclose(mean, m, rtol=1e-12, atol=1e-15)
        assert var == pytest.approx(v, rel=1e-9, abs=1e-12)


def test_empty_model_is_the_prior() -> None:
    gp = SparseOnlineGP(7, 3, SquaredExponential(2.0, 0.7))
    mean, var = gp.predict(np.zeros(7))
    np.testing.assert_array_equal(mean, np.zeros(3))
    assert var == 2.0
    mean, jac, var, dvar = gp.predict_with_gradients(np.zeros(7))
    assert jac.shape == (3, 7) and not jac.any() and not dvar.any()
    assert gp.size == 0 and gp.basis.shape == (0, 7) and gp.alpha.shape == (0, 3)


# ---------------------------------------------------------------------- learning the WAM's FK
def test_learns_wam_forward_kinematics_from_a_500hz_stream() -> None:
    """Three periods of the figure eight at 500 Hz: the basis stops growing well below its limit
    and the held-out error near the path falls as samples arrive (curve printed with -s)."""
    thetas, xs = stream(6000)
    held_thetas, held_xs = near_path(np.random.default_rng(6), 200, 0.005)
    gp = SparseOnlineGP(7, 3, max_size=25)
    sizes, errors = [], []
    for start in range(0, 6000, 500):
        learn(gp, thetas[start : start + 500], xs[start : start + 500])
        mean = gp.predict_batch(held_thetas)[0]
        sizes.append(gp.size)
        errors.append(float(np.linalg.norm(mean - held_xs, axis=1).mean()))
    print("samples  basis  held-out error [mm]")
    for i, (size, err) in enumerate(zip(sizes, errors, strict=True)):
        print(f"{500 * (i + 1):7d}  {size:5d}  {1e3 * err:8.2f}")
    assert max(sizes) <= 25
    assert sizes[-1] == sizes[len(sizes) // 2], "basis still growing after 1.5 periods"
    assert errors[-1] < 0.05 * errors[0]
    assert errors[-1] < 0.005  # 5 mm, 0.005 rad off the path
    assert all(b <= 1.05 * a for a, b in itertools.pairwise(errors[4:]))
    assert np.isfinite(gp.C).all() and np.isfinite(gp.alpha).all()


def test_q_stays_the_inverse_gram_matrix_through_many_removals() -> None:
    thetas, xs = stream(4000)
    rng = np.random.default_rng(7)
    gp = SparseOnlineGP(7, 3, max_size=10)
    learn(gp, thetas + rng.normal(0.0, 0.05, thetas.shape), xs)
    K = gp.kernel(gp.basis)
    assert np.linalg.cond(K) < 1e9
    np.testing.assert_allclose(gp.Q @ K, np.eye(gp.size), rtol=0, atol=1e-6)


# ---------------------------------------------------------------------- numerical robustness
def test_near_duplicate_and_duplicate_inputs_give_no_nan() -> None:
    """γ ≤ 0 from round-off and tiny γ are not novelty: no blow-up of Q, C or α."""
    rng = np.random.default_rng(8)
    gp = SparseOnlineGP(7, 3, noise_var=1e-8, eps_tol=0.0, max_size=None)
    base = rng.uniform(-1.0, 1.0, (3, 7))
    for _ in range(300):
        centre = base[rng.integers(3)]
        for scale in (0.0, 1e-12, 1e-9, 1e-6, 1e-4):
            theta = centre + scale * rng.normal(size=7)
            gp.update(theta, np.sin(theta[:3]))
    assert gp.size < 40
    for key, value in gp.state().items():
        assert np.isfinite(value).all(), key
    K = gp.kernel(gp.basis)
    np.testing.assert_allclose(gp.Q @ K, np.eye(gp.size), rtol=0, atol=1e-6)
    mean, var = gp.predict(base[0])
    np.testing.assert_allclose(mean, np.sin(base[0, :3]), atol=1e-3)
    assert 0.0 <= var < 1e-3


def test_tiny_noise_and_threshold_on_a_long_stream_stay_finite() -> None:
    """The configuration that made the (α, C) recursion diverge: it must stay finite and learn."""
    thetas, xs = stream(5000)
    gp = learn(SparseOnlineGP(7, 3, noise_var=1e-8, eps_tol=1e-6, max_size=25), thetas, xs)
    held_thetas, held_xs = near_path(np.random.default_rng(9), 100, 0.0)
    mean, var = gp.predict_batch(held_thetas)
    assert np.isfinite(mean).all() and np.isfinite(var).all()
    assert np.linalg.norm(mean - held_xs, axis=1).mean() < 0.01


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("theta", "x", "match"),
    [
        (np.full(7, np.nan), np.zeros(3), "theta contains NaN"),
        (np.r_[np.zeros(6), np.inf], np.zeros(3), "theta contains NaN or Inf"),
        (np.zeros(7), np.r_[0.0, np.nan, 0.0], "x contains NaN"),
        (np.zeros(7), np.r_[0.0, -np.inf, 0.0], "x contains"),
        (np.zeros(6), np.zeros(3), r"theta must have shape \(7,\)"),
        (np.zeros((7, 1)), np.zeros(3), r"theta must have shape"),
        (np.zeros(7), np.zeros(4), r"x must have shape \(3,\)"),
        (np.zeros(7), 1.0, r"x must have shape"),
    ],
)
def test_bad_samples_raise_and_leave_the_model_unchanged(
    trained: SparseOnlineGP, theta: np.ndarray, x: np.ndarray, match: str
) -> None:
    before = trained.state()
    with pytest.raises(ValueError, match=match):
        trained.update(theta, x)
    assert_same_state(before, trained.state())


def test_bad_prediction_inputs_raise(trained: SparseOnlineGP) -> None:
    for call in (trained.predict, trained.mean_and_jacobian, trained.predict_with_gradients):
        with pytest.raises(ValueError, match="theta"):
            call(np.r_[np.zeros(6), np.nan])
        with pytest.raises(ValueError, match="theta"):
            call(np.zeros(8))
    with pytest.raises(ValueError, match="thetas"):
        trained.predict_batch(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="thetas"):
        trained.predict_batch(np.full((2, 7), np.inf))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"noise_var": 0.0},
        {"noise_var": np.nan},
        {"eps_tol": -1.0},
        {"max_size": 0},
        {"removal_floor": -0.1},
        {"removal_floor": 0.0},
        {"input_dim": 0},
        {"kernel": SquaredExponential(1.0, np.ones(6))},
    ],
)
def test_bad_construction_raises(kwargs: dict) -> None:
    args = {"input_dim": 7, "output_dim": 3, **kwargs}
    with pytest.raises(ValueError):
        SparseOnlineGP(**args)


# ----------------------------------------------------------------------------------- state
def test_state_round_trip_is_bit_identical(trained: SparseOnlineGP) -> None:
    state = trained.state()
    assert {k: v.shape for k, v in state.items() if k in ("basis", "M", "S", "Q")} == {
        "basis": (15, 7),
        "M": (15, 3),
        "S": (15, 15),
        "Q": (15, 15),
    }
    copy = SparseOnlineGP.from_state(state)
    assert (copy.size, copy.n_seen, copy.max_size, copy.noise_var, copy.eps_tol,
            copy.removal_floor) == (trained.size, trained.n_seen, trained.max_size,
                                    trained.noise_var, trained.eps_tol, trained.removal_floor)
    thetas = near_path(np.random.default_rng(10), 30, 0.05)[0]
    assert_identical(copy, trained, thetas)
    # Learning continues from the copy exactly as from the original.
    more = stream(2300)
    original = SparseOnlineGP.from_state(state)
    learn(copy, *(s[2000:] for s in more))
    learn(original, *(s[2000:] for s in more))
    assert_identical(copy, original, thetas)


def test_removal_floor_survives_the_state_and_its_absence_is_the_plain_score() -> None:
    gp = learn(SparseOnlineGP(7, 3, max_size=15, removal_floor=0.1), *stream(2000))
    copy = SparseOnlineGP.from_state(gp.state())
    assert copy.removal_floor == 0.1
    more = stream(2300)
    for model in (gp, copy):
        learn(model, *(s[2000:] for s in more))
    thetas = near_path(np.random.default_rng(11), 30, 0.05)[0]
    assert_identical(copy, gp, thetas)  # removals after the copy chose the same points
    older = {k: v for k, v in gp.state().items() if k != "removal_floor"}
    assert SparseOnlineGP.from_state(older).removal_floor is None
    with pytest.raises(ValueError, match="removal_floor"):
        SparseOnlineGP.from_state({**gp.state(), "removal_floor": np.array(-0.5)})


def test_a_stalled_basis_refines_where_the_stream_dwells_and_a_full_one_does_not() -> None:
    """ε_tol = 0.1 spans the path with 14 points and then no sample is novel: the error stays
    at millimetres for good. Refining halves the threshold after 500 samples without a new
    point; measured: 15 points, 0.6 mm instead of 5.7 mm."""
    thetas, xs = stream(2000)  # one period of the path
    held_out = near_path(np.random.default_rng(3), 200, 0.0)
    results = {}
    for refine_after in (0, 500):
        gp = learn(SparseOnlineGP(7, 3, eps_tol=0.1, max_size=40, refine_after=refine_after),
                   thetas, xs)
        first_period = gp.size
        for _ in range(3):
            learn(gp, thetas, xs)
        error = float(np.abs(gp.predict_batch(held_out[0])[0] - held_out[1]).max())
        results[refine_after] = (first_period, gp.size, gp.refinements, error)
    plain, refined = results[0], results[500]
    assert plain[1] == plain[0] and plain[2] == 0  # stalled for good
    assert refined[1] > plain[1] and refined[2] == REFINEMENTS_MAX
    assert refined[3] < plain[3] / 3
    full = learn(SparseOnlineGP(7, 3, eps_tol=0.1, max_size=plain[0], refine_after=500),
                 thetas, xs)
    for _ in range(3):
        learn(full, thetas, xs)
    assert full.refinements == 0  # a full basis replaces at ε_tol: nothing to refine into


def test_the_refinement_survives_the_state_and_its_absence_never_refines() -> None:
    thetas, xs = stream(2000)
    gp = learn(SparseOnlineGP(7, 3, eps_tol=0.1, max_size=40, refine_after=500), thetas, xs)
    learn(gp, thetas[:1200], xs[:1200])  # mid-way: one refinement done, counting to the next
    assert gp.refinements >= 1 and gp.since_added > 0
    copy = SparseOnlineGP.from_state(gp.state())
    assert (copy.refine_after, copy.refinements, copy.since_added) == (
        500, gp.refinements, gp.since_added)
    for model in (gp, copy):
        learn(model, thetas, xs)
    assert_identical(copy, gp, near_path(np.random.default_rng(5), 30, 0.05)[0])
    older = {k: v for k, v in gp.state().items()
             if k not in ("refine_after", "refinements", "since_added")}
    assert SparseOnlineGP.from_state(older).refine_after == 0
    for key, bad in (("refine_after", -1), ("refinements", REFINEMENTS_MAX + 1),
                     ("since_added", 0.5), ("refinements", np.array([1, 2]))):
        with pytest.raises(ValueError, match=key):
            SparseOnlineGP.from_state({**gp.state(), key: np.array(bad)})


def test_older_alpha_c_state_is_converted(trained: SparseOnlineGP) -> None:
    """A state of the older layout (α and C, as files of format 1 and old bags hold) loads and
    predicts as the model it came from, to round-off."""
    state = {k: v for k, v in trained.state().items() if k not in ("M", "S")}
    state.update(alpha=trained.alpha, C=trained.C)
    old = SparseOnlineGP.from_state(state)
    thetas = near_path(np.random.default_rng(10), 30, 0.05)[0]
    for a, b in zip(old.predict_batch(thetas), trained.predict_batch(thetas), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_reset_forgets_everything(trained: SparseOnlineGP) -> None:
    gp = SparseOnlineGP.from_state(trained.state())
    gp.reset()
    assert gp.size == 0 and gp.n_seen == 0
    np.testing.assert_array_equal(gp.predict(np.zeros(7))[0], np.zeros(3))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda s: s.pop("Q"), "lacks"),
        (lambda s: s.__setitem__("M", s["M"][:-1]), "do not match"),
        (lambda s: s.__setitem__("S", s["S"][:, :-1]), "S must be"),
        (lambda s: s.__setitem__("S", s["S"] + np.triu(np.ones_like(s["S"]), 1)), "symmetric"),
        (lambda s: s.__setitem__("Q", 2.0 * s["Q"]), "inverse Gram"),
        (lambda s: s.__setitem__("width", np.array(0.3)), "inverse Gram"),
        (lambda s: s["M"].__setitem__((0, 0), np.nan), "NaN"),
        (lambda s: s.__setitem__("max_size", np.array(3)), "exceeds max_size"),
        (lambda s: s.__setitem__("noise_var", np.array(-1.0)), "noise_var"),
    ],
)
def test_from_state_rejects_inconsistent_states(
    trained: SparseOnlineGP, change, match: str
) -> None:
    state = trained.state()
    change(state)
    with pytest.raises(ValueError, match=match):
        SparseOnlineGP.from_state(state)
