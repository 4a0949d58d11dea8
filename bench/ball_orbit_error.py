"""Not a timing: where a fast-circle run's ball misses its circle. For each bag, over its last
turn and its last ten, the RMS of the ball's error split along the desired point's radius from
the circle's centre, along its path, and in height, and the mean radii of the flange and the
ball, and the time shift of the desired circle that fits the ball best (docs/ball.md, "Why the
ball circles too wide"). Usage: ball_orbit_error.py BAG [BAG ...]."""

from __future__ import annotations

import argparse

import numpy as np

from fwgp_ros.bag.reader import BagReader
from fwgp_ros.experiments.run_data import RunData, load_run
from fwgp_ros.metrics import rmse

SHIFT_MAX = 0.15  # s: a quarter of a turn either way


def at(stream: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A stream of rows (t [s], x, y, z) interpolated at the times ``t``."""
    return np.stack([np.interp(t, stream[:, 0], stream[:, k]) for k in (1, 2, 3)], axis=1)


def split(run: RunData, span: float) -> dict[str, float]:
    """The last ``span`` s: the error's radial, tangential and height RMS [m], the radii [m]."""
    t = run.actual[:, 0]
    keep = t >= t[-1] - span
    t, b = t[keep], run.actual[keep, 1:]
    d, f = at(run.desired, t), at(run.flange, t)
    centre = d.mean(axis=0)
    radial = (d - centre)[:, :2]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    tangent = np.stack([-radial[:, 1], radial[:, 0]], axis=1)
    error = b - d
    # the desired circle shifted in time: how much of the error is a lag (or lead) of the ball
    shifts = np.arange(-SHIFT_MAX, SHIFT_MAX + 1e-9, 0.001)
    shifted = [rmse(np.linalg.norm(b - at(run.desired, t - tau), axis=1)) for tau in shifts]
    best = int(np.argmin(shifted))
    return {
        "best_shift": float(shifts[best]),
        "shifted": shifted[best],
        "total": rmse(np.linalg.norm(error, axis=1)),
        "radial": rmse((error[:, :2] * radial).sum(axis=1)),
        "tangential": rmse((error[:, :2] * tangent).sum(axis=1)),
        "height": rmse(error[:, 2]),
        "ball_radius": float(np.linalg.norm((b - centre)[:, :2], axis=1).mean()),
        "flange_radius": float(np.linalg.norm((f - centre)[:, :2], axis=1).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+")
    parser.add_argument("--turn", type=float, default=0.62, help="s a turn")
    args = parser.parse_args()
    print("bag | span | ball RMSE [mm]: total, radial, tangential, height | radius [m]: "
          "flange, ball | best shift of the desired circle [ms]: RMSE there [mm]")
    for folder in args.bags:
        run = load_run(BagReader(folder), folder, tracked="ball")
        for turns in (1, 10):
            s = split(run, turns * args.turn)
            print(f"{folder} | last {turns} | {1e3 * s['total']:.1f}, {1e3 * s['radial']:.1f}, "
                  f"{1e3 * s['tangential']:.1f}, {1e3 * s['height']:.1f} | "
                  f"{s['flange_radius']:.3f}, {s['ball_radius']:.3f} | "
                  f"{1e3 * s['best_shift']:+.0f}: {1e3 * s['shifted']:.1f}")


if __name__ == "__main__":
    main()
