"""CG inversion: accuracy, branch and evaluation count on the true DH kinematics and on a learnt
GP (against scipy's CG on the same problems), joint limits, unreachable targets, bad input; the
compiled solver against the numpy CG it replaced."""

from __future__ import annotations

import numpy as np
import pytest
from gp_cases import Problem, around_rest, learn, on_path, problems, scipy_cg, stream
from reference_cg import GpReference, ReferenceCG, dh_kinematics

from fwgp_ros.ik.cg_inverse import CGInverse, IKResult, true_kinematics
from fwgp_ros.ik.variance_penalty import inverted_model
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER, THETA_REST, forward_kinematics
from fwgp_ros.models.sogp import SparseOnlineGP

SOLVER = CGInverse(max_evals=20)  # the budget ik_optimizer runs with


@pytest.fixture(scope="module")
def gp() -> SparseOnlineGP:
    return learn(SparseOnlineGP(7, 3, max_size=25), *stream(4000))


def check_inversions(model, cases: list[Problem]) -> None:
    """≥ 99 % within 0.1 mm inside the budget, on the branch of θ_current, and in no more
    evaluations than scipy's CG needs to first reach the same tolerance."""
    ours, theirs = [], []
    results: list[IKResult] = []
    for case in cases:
        result = SOLVER.solve(model, case.x_desired, case.theta_current)
        results.append(result)
        ours.append(result.n_evals)
        theirs.append(scipy_cg(model, case, SOLVER.tol))
    residual = np.array([r.residual for r in results])
    assert np.mean(residual < 1e-4) >= 0.99
    assert max(ours) <= SOLVER.max_evals
    for case, result in zip(cases, results, strict=True):
        assert np.all(result.theta >= JOINT_LOWER) and np.all(result.theta <= JOINT_UPPER)
        # Same branch: the elbow keeps its sign and the solution is no farther than θ*.
        assert np.sign(result.theta[3]) == np.sign(case.theta_current[3])
        step = np.linalg.norm(result.theta - case.theta_current)
        assert step <= 1.5 * np.linalg.norm(case.theta_star - case.theta_current)
    ours_, theirs_ = np.array(ours), np.array(theirs)
    print(f"evals: ours median {np.median(ours_)}, scipy median {np.median(theirs_)}")
    assert ours_.sum() <= theirs_.sum()
    assert np.median(ours_) <= np.median(theirs_)
    assert np.mean(ours_ <= theirs_) >= 0.95


def test_inverts_the_true_kinematics() -> None:
    check_inversions(
        true_kinematics, problems(np.random.default_rng(0), 1000, around_rest, forward_kinematics)
    )


def test_inverts_a_learnt_gp(gp: SparseOnlineGP) -> None:
    cases = problems(np.random.default_rng(1), 1000, on_path, lambda t: gp.predict(t)[0])
    check_inversions(inverted_model(gp, 0.0)[0], cases)


def test_converges_to_a_stationary_point_when_tolerance_is_zero() -> None:
    """tol = 0: F is minimised to ‖∇F‖ ≤ gtol, and ∇F there is what the minimiser must satisfy."""
    solver = CGInverse(tol=0.0, gtol=1e-9, max_evals=2000)
    theta0 = THETA_REST + 0.1
    x_d = forward_kinematics(theta0 + 0.05)
    result = solver.solve(true_kinematics, x_d, theta0)
    assert result.converged and result.residual < 1e-4
    x, J = true_kinematics(result.theta)
    grad = solver.lam * (result.theta - THETA_REST) - 2.0 * (x_d - x) @ J
    assert np.linalg.norm(grad) <= 1e-9


# ------------------------------------------------------------------------------ limits
def test_unreachable_target_gives_the_best_bounded_solution() -> None:
    theta0 = THETA_REST.copy()
    x_d = np.array([3.0, 0.0, 0.0])  # 3 m from the shoulder; the arm reaches 0.55 + 0.30 + 0.06
    result = SOLVER.solve(true_kinematics, x_d, theta0)
    assert np.isfinite(result.theta).all() and np.isfinite(result.residual)
    assert np.all(result.theta >= JOINT_LOWER) and np.all(result.theta <= JOINT_UPPER)
    assert result.residual == pytest.approx(np.linalg.norm(x_d - forward_kinematics(result.theta)))
    assert result.residual < np.linalg.norm(x_d - forward_kinematics(theta0))
    assert result.residual < 3.0 - 0.90  # stretched out towards x_d
    assert result.n_evals <= SOLVER.max_evals


def test_bounds_hold_and_a_target_beyond_a_limit_stops_at_it() -> None:
    """Straighten the elbow past its lower limit: joint 4 ends on the bound, others converge."""
    lower = JOINT_LOWER.copy()
    lower[3] = 1.5
    solver = CGInverse(lower=lower, max_evals=200, tol=0.0, gtol=1e-10)
    theta0 = THETA_REST.copy()
    target = THETA_REST.copy()
    target[3] = 1.2
    result = solver.solve(true_kinematics, forward_kinematics(target), theta0)
    assert np.all(result.theta >= lower) and np.all(result.theta <= JOINT_UPPER)
    assert result.theta[3] == lower[3]
    x, J = true_kinematics(result.theta)
    grad = solver.lam * (result.theta - THETA_REST) - 2.0 * (forward_kinematics(target) - x) @ J
    assert grad[3] > 0.0  # F would fall further below the bound: a KKT point of the box
    assert result.residual < np.linalg.norm(forward_kinematics(target) - forward_kinematics(theta0))


def test_start_outside_the_limits_is_clipped_into_them() -> None:
    theta0 = THETA_REST.copy()
    theta0[3] = JOINT_UPPER[3] + 0.2
    result = SOLVER.solve(true_kinematics, forward_kinematics(THETA_REST), theta0)
    assert np.all(result.theta >= JOINT_LOWER) and np.all(result.theta <= JOINT_UPPER)
    assert result.residual < 1e-4


def test_budget_is_respected() -> None:
    solver = CGInverse(max_evals=3)
    result = solver.solve(true_kinematics, forward_kinematics(THETA_REST + 0.3), THETA_REST)
    assert result.n_evals <= 3 and not result.converged


def test_model_failing_away_from_the_start_gives_no_nan() -> None:
    """A model that returns NaN beyond 0.02 rad is treated as bad there, not propagated."""
    theta0 = THETA_REST.copy()

    def fragile(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, J = true_kinematics(theta)
        if np.abs(theta - theta0).max() > 0.02:
            return np.full(3, np.nan), np.full((3, 7), np.nan)
        return x, J

    result = SOLVER.solve(fragile, forward_kinematics(theta0 + 0.2), theta0)
    assert np.isfinite(result.theta).all() and np.isfinite(result.residual)
    assert np.abs(result.theta - theta0).max() <= 0.02


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("x_d", "theta", "match"),
    [
        (np.array([0.5, np.nan, 0.3]), THETA_REST, "x_desired contains NaN"),
        (np.array([0.5, np.inf, 0.3]), THETA_REST, "x_desired contains"),
        (np.zeros((3, 1)), THETA_REST, "x_desired must be a non-empty vector"),
        (np.zeros(2), THETA_REST, "model returned"),
        (np.zeros(3), np.r_[THETA_REST[:6], np.nan], "theta_current contains NaN"),
        (np.zeros(3), THETA_REST[:6], r"theta_current must have shape \(7,\)"),
    ],
)
def test_bad_input_raises(x_d: np.ndarray, theta: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SOLVER.solve(true_kinematics, x_d, theta)


def test_model_not_finite_at_the_start_raises() -> None:
    with pytest.raises(ValueError, match="not finite"):
        SOLVER.solve(lambda t: (np.full(3, np.nan), np.zeros((3, 7))), np.zeros(3), THETA_REST)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lam": -1.0},
        {"lam": np.nan},
        {"max_evals": 0},
        {"tol": -1.0},
        {"gtol": np.inf},
        {"lower": JOINT_UPPER},
        {"theta_rest": np.zeros(6)},
        {"lower": np.zeros((7, 1))},
    ],
)
def test_bad_configuration_raises(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        CGInverse(**kwargs)


def test_trust_radius_keeps_the_solution_near_the_current_joints() -> None:
    far = THETA_REST + np.array([0.5, -0.3, 0.4, -0.5, 0.6, 0.3, 0.0])
    target = forward_kinematics(far)
    free = CGInverse().solve(true_kinematics, target, THETA_REST)
    assert np.abs(free.theta - THETA_REST).max() > 0.1
    bounded = CGInverse().solve(true_kinematics, target, THETA_REST, trust_radius=0.1)
    assert np.abs(bounded.theta - THETA_REST).max() <= 0.1 + 1e-12
    assert bounded.residual < np.linalg.norm(target - forward_kinematics(THETA_REST))
    again = CGInverse().solve(true_kinematics, target, bounded.theta, trust_radius=0.1)
    assert again.residual < bounded.residual  # each solve may move a radius further


def test_penalty_residuals_add_to_f_but_not_to_the_residual() -> None:
    def penalized(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, J = true_kinematics(theta)
        return np.append(x, 0.1 * theta[0]), np.vstack([J, 0.1 * np.eye(7)[0]])

    target = forward_kinematics(THETA_REST + 0.05)
    result = CGInverse(tol=0.0, max_evals=200).solve(penalized, target, THETA_REST, penalties=1)
    plain = CGInverse(tol=0.0, max_evals=200).solve(true_kinematics, target, THETA_REST)
    assert abs(result.theta[0]) < abs(plain.theta[0])  # the penalty pulls θ₀ to 0
    x, _ = true_kinematics(result.theta)
    assert result.residual == pytest.approx(np.linalg.norm(target - x), rel=1e-9)
    with pytest.raises(ValueError, match="model returned"):
        CGInverse().solve(penalized, target, THETA_REST)  # penalties not declared


# ---------------------------------------------------------- the compiled solver vs numpy's
def reference_cases(gp: SparseOnlineGP, kind: str) -> tuple[object, object, int, list[Problem]]:
    """(compiled model, numpy reference model, penalties, problems) of one kind of model.

    With the variance penalty the reference CG inverts the compiled model itself: σ² = C + kᵀ C k
    cancels to ~1e-8 of |C| ~ 1e8, so two summation orders of kᵀ C k differ by ~1e-10 in √β·σ
    and CG amplifies that along the flat null space. The prediction itself is checked against
    numpy in test_sogp.py, to that conditioning."""
    rng = np.random.default_rng(11)
    if kind == "dh":
        return true_kinematics, dh_kinematics, 0, problems(rng, 300, around_rest,
                                                           forward_kinematics)
    beta = 1e-4 if kind == "gp_penalty" else 0.0
    compiled, penalties = inverted_model(gp, beta)
    return (compiled, compiled if beta else GpReference(gp), penalties,
            problems(rng, 300, on_path, lambda t: gp.predict(t)[0]))


def recording(model, points: list[np.ndarray]):
    """``model`` as a Python callable that records every θ it is evaluated at."""
    def call(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points.append(np.array(theta))
        return model(theta)
    return call


@pytest.mark.parametrize("kind", ["dh", "gp", "gp_penalty"])
@pytest.mark.parametrize("settings", [{"max_evals": 20}, {"max_evals": 10, "trust_radius": 0.02}])
def test_compiled_solver_makes_the_numpy_references_evaluations(
    gp: SparseOnlineGP, kind: str, settings: dict
) -> None:
    """Same evaluation counts, iterations and outcome, and the same iterates to 1e-10, as the
    numpy CG it replaced (test/reference_cg.py) on numpy models; every evaluated θ compared
    through recording callables (the compiled CG's Python path) on a part of the problems.

    With a tight trust box a few problems may part: a capped step θ + a·d can round one ulp
    short of its bound in one implementation and not in the other, which then holds the joint
    an iteration earlier (the algorithm's own branch, kept as it was); at most 1 % of them."""
    compiled, reference, penalties, cases = reference_cases(gp, kind)
    budget = {"max_evals": settings["max_evals"]}
    radius = settings.get("trust_radius", np.inf)
    ours_solver, ref_solver = CGInverse(**budget), ReferenceCG(**budget)
    parted = 0
    for i, case in enumerate(cases):
        args = (case.x_desired, case.theta_current, penalties, radius)
        ours, ref = ours_solver.solve(compiled, *args), ref_solver.solve(reference, *args)
        same = (ours.n_evals, ours.iterations, ours.converged) == (
            ref.n_evals, ref.iterations, ref.converged)
        if not (same and np.abs(ours.theta - ref.theta).max() <= 1e-10):
            parted += 1
            continue
        assert ours.residual == pytest.approx(ref.residual, rel=1e-6, abs=1e-12)
        if i % 10 == 0:
            seen, seen_ref = [], []
            ours_solver.solve(recording(compiled, seen), *args)
            ref_solver.solve(recording(reference, seen_ref), *args)
            assert len(seen) == len(seen_ref) == ref.n_evals
            np.testing.assert_allclose(seen, seen_ref, rtol=0, atol=1e-10)
    assert parted <= (0 if np.isinf(radius) else len(cases) // 100), parted
