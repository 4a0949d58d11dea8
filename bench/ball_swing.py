"""What keeps the ball swinging on the slow circle (docs/ball.md; a measurement, not a test).

Runs experiment B's slow circle headless to ``--until`` s, then on for ``--then`` s twice from
the same state (a run repeats exactly up to there): once as configured, once with the IK kept
on the model it has (the learner publishes no more snapshots). Prints, per 4 s window, the
ball's RMSE and its swing: the RMS of its horizontal offset from the flange about the window's
mean. A swing that dies with the model kept and lives on with it learning is fed through the
model; ``--average`` sets the learner's ``sample_average`` [s] (the config's if not given).

    ./fwgp run bench.ball_swing --seed 3 --world ideal --until 100 --then 24 --average 0
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from fwgp_ros.experiments.closed_loop import Trace
from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
from fwgp_ros.metrics import rmse, window_rmse
from fwgp_ros.share import experiments_dir

WINDOW = 4.0  # s


def run(seed: int, world_name: str, until: float, then: float, average: float | None,
        keep_model: bool) -> Trace:
    exp = load_experiment(experiments_dir() / "ball_slow.yaml")
    world = next(w for w in exp.worlds if w.name == world_name)
    e = replace(exp.in_world(world), seed=seed)
    if average is not None:
        learner = {**e.params["forward_model_learner"], "sample_average": average}
        e = replace(e, params={**e.params, "forward_model_learner": learner})
    method = build_method(e, "fwgp")
    loop = build_loop(e, method, world)
    loop.run(until, e.commands)
    if keep_model:
        method.learner.publish_period = math.inf  # type: ignore[attr-defined]
    return loop.run(then)


def windows(trace: Trace) -> list[tuple[float, float, float]]:
    """(start [s], ball RMSE [m], swing [m]) per window."""
    error = np.linalg.norm(trace.desired - trace.actual, axis=1)  # one stamp per row
    out = []
    for start in np.arange(trace.t[0], trace.t[-1] - 1e-9, WINDOW):
        m = (trace.t >= start) & (trace.t < start + WINDOW)
        offset = (trace.actual[m] - trace.end_effector[m])[:, :2]
        swing = np.linalg.norm(offset - offset.mean(axis=0), axis=1)
        out.append((float(start), window_rmse(trace.t, error, start, start + WINDOW),
                    rmse(swing)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--world", default="ideal")
    parser.add_argument("--until", type=float, default=100.0)
    parser.add_argument("--then", type=float, default=24.0)
    parser.add_argument("--average", type=float, default=None)
    args = parser.parse_args()
    runs = {label: windows(run(args.seed, args.world, args.until, args.then, args.average, keep))
            for label, keep in (("learning", False), ("model kept", True))}
    print(f"ball_slow, seed {args.seed}, {args.world}, sample_average "
          f"{'as configured' if args.average is None else args.average}: from {args.until:g} s")
    print("window [s]  | learning: RMSE, swing [mm] | model kept: RMSE, swing [mm]")
    for (start, *a), (_, *b) in zip(runs["learning"], runs["model kept"]):
        print(f"{start:6.0f}-{start + WINDOW:<4.0f} | {1e3 * a[0]:7.1f} {1e3 * a[1]:7.1f}"
              f"          | {1e3 * b[0]:7.1f} {1e3 * b[1]:7.1f}")


if __name__ == "__main__":
    main()
