"""What forged pairs still do to the learner after its outlier gate (issue 14; not a test).

The learner's core (its GP and outlier gate, built from its schema and the figure eight's
parameter file) learns the figure eight's joint path at 500 Hz: clean pairs, then pairs whose
point is offset along x (a forged sensor within the gate's reach), then clean pairs again, then
wild pairs 1 m off in random directions (a forger's scatter, which must never open the gate).
Prints the model's mean error along x at the path's postures after each phase.

    ./fwgp run bench.bench_poisoning [--clean 10000] [--forged 2000] [--offset 0.05] [--after 8000]
        [--wild 2000]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
from gp_cases import flange_positions, joint_path  # noqa: E402

from fwgp_ros import builders  # noqa: E402
from fwgp_ros.experiments.learn_offline import learner_parameters  # noqa: E402

RATE = 500.0  # Hz


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clean", type=int, default=10_000, help="clean pairs first")
    parser.add_argument("--forged", type=int, default=2_000, help="then forged pairs")
    parser.add_argument("--offset", type=float, default=0.05, help="their offset along x [m]")
    parser.add_argument("--after", type=int, default=8_000, help="then clean pairs again")
    parser.add_argument("--wild", type=int, default=2_000, help="then pairs 1 m off, scattered")
    args = parser.parse_args()
    p = learner_parameters(REPO / "config" / "figure_eight.yaml")
    gp, gate = builders.sparse_gp(p), builders.outlier_gate(p)
    probe = joint_path(np.linspace(0.0, 10.0, 200, endpoint=False))
    truth = flange_positions(probe)
    k = 0

    rng = np.random.default_rng(0)

    def along_x(n: int, offset: float) -> np.ndarray:
        return np.tile([offset, 0.0, 0.0], (n, 1))

    def scattered(n: int, _offset: float) -> np.ndarray:
        d = rng.normal(size=(n, 3))
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def feed(n: int, offset: float, offsets=along_x) -> int:  # type: ignore[no-untyped-def]
        nonlocal k
        thetas = joint_path(np.arange(k, k + n) / RATE)
        xs = flange_positions(thetas) + offsets(n, offset)
        learned = sum(gate.learn(gp, theta, x) for theta, x in zip(thetas, xs, strict=True))
        k += n
        return learned

    def bias_mm() -> float:
        return 1e3 * float(np.mean(gp.predict_batch(probe)[0][:, 0] - truth[:, 0]))

    for label, n, offset, offsets in (
            ("clean", args.clean, 0.0, along_x),
            (f"forged (+{1e3 * args.offset:g} mm in x)", args.forged, args.offset, along_x),
            ("clean again", args.after, 0.0, along_x),
            ("wild (1 m, scattered)", args.wild, 0.0, scattered)):
        learned = feed(n, offset, offsets)
        print(f"{label:28s} {n:6d} pairs, {learned:6d} learned: mean error along x "
              f"{bias_mm():7.2f} mm, basis {gp.size}, refused so far {gate.refused}")


if __name__ == "__main__":
    main()
