"""Benchmark of the sparse online GP and the CG inversion (issue 3; not a test).

1. One GP update at basis sizes m = 15, 25, 40 (the default budget) and 50 once the basis is
   full (learnt from the figure eight with joint jitter): on the 500 Hz figure-eight stream,
   the steady state of the paper's task (mostly projected updates), and the novel samples of
   more jittered data on their own (add a point, remove the lowest score).
2. One inversion of the GP at the same sizes: the tracking step (x_d = μ of the next 2 ms sample,
   warm start at the current one) and the test's problem (θ* = θ_current + U(±0.05 rad)), by the
   compiled solver and, side by side on the same problems, by the numpy reference it replaced
   (test/reference_cg.py: the numpy CG on a numpy GP), with the largest difference of their
   solutions and the fraction of problems solved in the same number of evaluations.
3. Our CG against scipy.optimize.minimize(method="CG") on the same problems (true DH kinematics
   and the m = 25 GP): evaluations and time, scipy counted up to its first evaluation within
   the same tolerance, all in this run.
4. The learning curve of the test: basis size and held-out error against samples.

    python bench/bench_gp.py [--problems 500] [--json out.json] [--profile]

Goals at m = 25 (issue 16's): update p50 <= 15 µs; inversion p50 <= 30 µs and p99 <= 100 µs
tracking, p50 <= 50 µs on the ±0.05 rad problem; the reference's evaluations and iterates (1e-10).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
for path in (REPO, REPO / "test"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from gp_cases import (  # noqa: E402
    RATE,
    Problem,
    around_rest,
    flange_positions,
    joint_path,
    learn,
    near_path,
    on_path,
    problems,
    scipy_cg,
    stream,
)
from reference_cg import GpReference, ReferenceCG  # noqa: E402

from fwgp_ros.ik.cg_inverse import CGInverse, true_kinematics  # noqa: E402
from fwgp_ros.ik.variance_penalty import inverted_model  # noqa: E402
from fwgp_ros.kinematics.wam_dh import forward_kinematics  # noqa: E402
from fwgp_ros.models.sogp import SparseOnlineGP  # noqa: E402

SIZES = (15, 25, 40, 50)
GOAL_UPDATE_US = 15.0
GOAL_TRACKING_US = (30.0, 100.0)  # p50, p99
GOAL_PERTURBED_US = 50.0  # p50
SOLVER = CGInverse()
REFERENCE = ReferenceCG()
Cases = list[tuple[np.ndarray, np.ndarray]]


def percentiles(samples: list[float]) -> dict[str, float]:
    a = np.asarray(samples)
    return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99))}


def jittered_stream(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The figure-eight stream with U(±0.1 rad) joint jitter, enough novelty to fill any basis."""
    thetas = stream(n)[0] + np.random.default_rng(seed).uniform(-0.1, 0.1, (n, 7))
    return thetas, flange_positions(thetas)


def full_model(m: int) -> SparseOnlineGP:
    """A GP whose basis of m points is full."""
    gp = learn(SparseOnlineGP(7, 3, max_size=m), *jittered_stream(4000, m))
    assert gp.size == m
    return gp


def novelty(gp: SparseOnlineGP, theta: np.ndarray) -> float:
    """γ = k(θ, θ) − k_Bᵀ Q k_B from the public model (novel: γ > ε_tol, then add + remove)."""
    k = gp.kernel.cross(theta, gp.basis)
    return gp.kernel.amplitude - k @ gp.Q @ k


def time_updates(
    gp: SparseOnlineGP, thetas: np.ndarray, xs: np.ndarray, novel_only: bool
) -> dict[str, Any]:
    """Median / p99 [µs] of gp.update over a stream (or over its novel samples only)."""
    learn(SparseOnlineGP.from_state(gp.state()), thetas[:500], xs[:500])  # warm up
    times = []
    for theta, x in zip(thetas, xs, strict=True):
        keep = not novel_only or novelty(gp, theta) > gp.eps_tol
        t0 = time.perf_counter()
        gp.update(theta, x)
        dt = 1e6 * (time.perf_counter() - t0)
        if keep:
            times.append(dt)
    return {**percentiles(times), "n": len(times)}


def time_inversions(solver: Any, model: Callable, cases: Cases) -> tuple[list, dict[str, Any]]:
    """The results and the figures of one solver on the cases."""
    times, results = [], []
    for x_d, theta in cases:
        t0 = time.perf_counter()
        results.append(solver.solve(model, x_d, theta))
        times.append(1e6 * (time.perf_counter() - t0))
    evals = [r.n_evals for r in results]
    residuals = np.array([r.residual for r in results])
    return results, {"us": percentiles(times), "evals": percentiles(evals),
                     "within_0.1mm": float(np.mean(residuals < 1e-4))}


def bench_inversions(gp: SparseOnlineGP, cases: Cases) -> dict[str, Any]:
    """The compiled solver on the compiled GP against the numpy reference on the numpy GP."""
    time_inversions(SOLVER, inverted_model(gp, 0.0)[0], cases[:20])  # warm up
    ours, compiled = time_inversions(SOLVER, inverted_model(gp, 0.0)[0], cases)
    theirs, reference = time_inversions(REFERENCE, GpReference(gp), cases)
    return {
        **compiled,
        "reference": reference,
        "time_ratio_median": reference["us"]["median"] / compiled["us"]["median"],
        "same_evals": float(np.mean([a.n_evals == b.n_evals for a, b in zip(ours, theirs)])),
        "max_theta_diff": float(max(np.abs(a.theta - b.theta).max() for a, b in zip(ours, theirs))),
    }


def tracking_cases(gp: SparseOnlineGP, n: int) -> Cases:
    """x_d = μ(θ(t + 2 ms)) from θ(t): one control period of the figure eight."""
    t = np.random.default_rng(1).uniform(0.0, 4.0, n)
    now, then = joint_path(t), joint_path(t + 1.0 / RATE)
    return [(gp.predict(b)[0], a) for a, b in zip(now, then, strict=True)]


def perturbed_cases(cases: list[Problem]) -> Cases:
    return [(c.x_desired, c.theta_current) for c in cases]


def compare_with_scipy(model: Callable, cases: list[Problem]) -> dict[str, Any]:
    ours_t, ours_e, theirs_t, theirs_e = [], [], [], []
    for case in cases:
        t0 = time.perf_counter()
        ours_e.append(SOLVER.solve(model, case.x_desired, case.theta_current).n_evals)
        t1 = time.perf_counter()
        theirs_e.append(scipy_cg(model, case, SOLVER.tol))
        t2 = time.perf_counter()
        ours_t.append(1e6 * (t1 - t0))
        theirs_t.append(1e6 * (t2 - t1))
    ours, theirs = percentiles(ours_t), percentiles(theirs_t)
    return {
        "ours_us": ours,
        "scipy_us": theirs,
        "ours_evals": percentiles(ours_e),
        "scipy_evals": percentiles(theirs_e),
        "time_ratio_median": ours["median"] / theirs["median"],
        "evals_ratio_total": float(np.sum(ours_e) / np.sum(theirs_e)),
        "fraction_ours_le_scipy": float(np.mean(np.array(ours_e) <= np.array(theirs_e))),
    }


def learning_curve() -> list[dict[str, float]]:
    thetas, xs = stream(6000)
    held_thetas, held_xs = near_path(np.random.default_rng(6), 200, 0.005)
    gp = SparseOnlineGP(7, 3, max_size=25)
    curve = []
    for start in range(0, 6000, 500):
        learn(gp, thetas[start : start + 500], xs[start : start + 500])
        err = np.linalg.norm(gp.predict_batch(held_thetas)[0] - held_xs, axis=1).mean()
        curve.append({"samples": start + 500, "basis": gp.size, "error_mm": 1e3 * float(err)})
    return curve


def profile_inversion(gp: SparseOnlineGP, cases: Cases) -> str:
    """Where the Python side of the compiled inversion spends its time."""
    model = inverted_model(gp, 0.0)[0]
    profiler = cProfile.Profile()
    profiler.enable()
    for x_d, theta in cases:
        SOLVER.solve(model, x_d, theta)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(12)
    return out.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=500, help="inversion problems per case")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--profile", action="store_true", help="cProfile the m = 25 inversion")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    figures: dict[str, Any] = {"sizes": {}}
    path = stream(6000)
    models = {}
    for m in SIZES:
        gp = models[m] = full_model(m)
        figures["sizes"][m] = {
            "update": time_updates(gp, path[0][2000:], path[1][2000:], novel_only=False),
            "update_add_remove": time_updates(
                SparseOnlineGP.from_state(gp.state()), *jittered_stream(3000, 100 + m), True
            ),
            "inversion_tracking": bench_inversions(gp, tracking_cases(gp, args.problems)),
            "inversion_perturbed": bench_inversions(
                gp,
                perturbed_cases(
                    problems(rng, args.problems, on_path, lambda t, gp=gp: gp.predict(t)[0])
                ),
            ),
        }
    gp25 = models[25]
    figures["vs_scipy"] = {
        "dh": compare_with_scipy(
            true_kinematics, problems(rng, args.problems, around_rest, forward_kinematics)
        ),
        "gp_m25": compare_with_scipy(
            inverted_model(gp25, 0.0)[0],
            problems(rng, args.problems, on_path, lambda t: gp25.predict(t)[0]),
        ),
    }
    figures["learning_curve"] = learning_curve()
    report(figures)
    if args.profile:
        print(profile_inversion(gp25, tracking_cases(gp25, args.problems)))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


def report(figures: dict[str, Any]) -> None:
    def pair(d: dict[str, float], fmt: str = ".0f") -> str:
        return f"{d['median']:{fmt}} / {d['p99']:{fmt}}"

    print("GP update [µs], median / p99")
    print(f"{'m':>3} | {'update':>13} | {'add+remove':>13}")
    for m, row in figures["sizes"].items():
        print(f"{m:>3} | {pair(row['update'], '.1f'):>13} | {pair(row['update_add_remove']):>13}")
    print("\nGP inversion [µs] and evaluations, median / p99: compiled vs numpy reference")
    print(f"{'m':>3} {'problem':>9} | {'compiled':>11} {'evals':>7} | {'reference':>11} "
          f"{'evals':>7} | {'speed-up':>8} | same evals | max |Δθ|")
    for m, row in figures["sizes"].items():
        for name in ("tracking", "perturbed"):
            c = row[f"inversion_{name}"]
            r = c["reference"]
            print(f"{m:>3} {name:>9} | {pair(c['us']):>11} {pair(c['evals']):>7} | "
                  f"{pair(r['us']):>11} {pair(r['evals']):>7} | {c['time_ratio_median']:7.1f}x"
                  f" | {100 * c['same_evals']:9.1f}% | {c['max_theta_diff']:.1e}")
    m25 = figures["sizes"][25]
    tr, pe = m25["inversion_tracking"], m25["inversion_perturbed"]
    print(
        f"goals at m = 25: update p50 {m25['update']['median']:.1f} µs (<= {GOAL_UPDATE_US:.0f});"
        f" tracking p50 {tr['us']['median']:.0f} µs (<= {GOAL_TRACKING_US[0]:.0f}), p99 "
        f"{tr['us']['p99']:.0f} µs (<= {GOAL_TRACKING_US[1]:.0f}); ±0.05 rad p50 "
        f"{pe['us']['median']:.0f} µs (<= {GOAL_PERTURBED_US:.0f}); reference's evaluations on "
        f"{100 * min(tr['same_evals'], pe['same_evals']):.1f} % of the problems, iterates within "
        f"{max(tr['max_theta_diff'], pe['max_theta_diff']):.1e} rad"
    )
    print("\nours vs scipy CG, same problems (θ* = θ_current + U(±0.05 rad), tol 0.05 mm)")
    for name, c in figures["vs_scipy"].items():
        print(
            f"  {name:>6}: evals median {c['ours_evals']['median']:.0f} vs "
            f"{c['scipy_evals']['median']:.0f} (total ratio {c['evals_ratio_total']:.2f}, "
            f"ours <= scipy on {100 * c['fraction_ours_le_scipy']:.1f} %), time median "
            f"{c['ours_us']['median']:.0f} vs {c['scipy_us']['median']:.0f} µs "
            f"(ratio {c['time_ratio_median']:.2f})"
        )
    print("\nlearning curve (figure eight at 500 Hz, max_size 25, held-out ±0.005 rad off path)")
    print("  samples  basis  error [mm]")
    for row in figures["learning_curve"]:
        print(f"  {row['samples']:7d}  {row['basis']:5d}  {row['error_mm']:10.2f}")


if __name__ == "__main__":
    main()
