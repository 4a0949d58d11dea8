"""What forged pairs still do to the learner after its outlier gate (issue 14; not a test).

The learner's core (its GP and outlier gate, built from its schema and the figure eight's
parameter file) learns the figure eight's joint path at 500 Hz: clean pairs, then pairs whose
point is offset along x (a forged sensor within the gate's reach), then clean pairs again.
Prints the model's mean error along x at the path's postures after each phase.

    ./fwgp run bench.bench_poisoning [--clean 10000] [--forged 2000] [--offset 0.05] [--after 8000]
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
    args = parser.parse_args()
    p = learner_parameters(REPO / "config" / "figure_eight.yaml")
    gp, gate = builders.sparse_gp(p), builders.outlier_gate(p)
    probe = joint_path(np.linspace(0.0, 10.0, 200, endpoint=False))
    truth = flange_positions(probe)
    k = 0

    def feed(n: int, offset: float) -> int:
        nonlocal k
        thetas = joint_path(np.arange(k, k + n) / RATE)
        xs = flange_positions(thetas) + np.array([offset, 0.0, 0.0])
        learned = sum(gate.learn(gp, theta, x) for theta, x in zip(thetas, xs, strict=True))
        k += n
        return learned

    def bias_mm() -> float:
        return 1e3 * float(np.mean(gp.predict_batch(probe)[0][:, 0] - truth[:, 0]))

    for label, n, offset in (("clean", args.clean, 0.0),
                             (f"forged (+{1e3 * args.offset:g} mm in x)", args.forged, args.offset),
                             ("clean again", args.after, 0.0)):
        learned = feed(n, offset)
        print(f"{label:28s} {n:6d} pairs, {learned:6d} learned: mean error along x "
              f"{bias_mm():7.2f} mm, basis {gp.size}, refused so far {gate.refused}")


if __name__ == "__main__":
    main()
