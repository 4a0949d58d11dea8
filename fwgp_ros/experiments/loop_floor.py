"""The loop's own floor: the analytic baseline (true kinematics and dynamics, ideal world)
tracks a figure eight as well as the loop allows, so its error at each speed is the floor under
every learned method's. RMSE of the third cycle at each period, written for the docs.

    python -m fwgp_ros.experiments.loop_floor -o docs/results

Writes ``loop_floor.{json,md}`` with the commit they came from; the docs' figures are checked
against them (``test/test_documented_figures.py``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from fwgp_ros.experiments import outcomes
from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
from fwgp_ros.metrics import window_rmse
from fwgp_ros.provenance import code_revision
from fwgp_ros.share import experiments_dir

PERIODS = (2.0, 4.0, 8.0, 10.0, 20.0)  # s a cycle
# The default eight, and one 0.5 m tall and 0.4 m wide in front of the arm.
SHAPES = {"default": "{shape: figure_eight, period: %g}",
          "tall": "{shape: figure_eight, period: %g, center: [0.55, 0.0, 0.2], "
                  "size: [0.5, 0.4], plane: zy}"}
CYCLES = 3  # the RMSE of the last, after two to settle


def third_cycle(shape: str, period: float) -> dict[str, float]:
    """The third cycle's RMSE [mm], and how many periods of the run the controller clamped to
    the joint speed limits (where a limit, not the loop, sets the error)."""
    exp = load_experiment(experiments_dir() / "figure_eight.yaml")
    world = next(w for w in exp.worlds if w.name == "ideal")
    e = replace(exp.in_world(world), duration=CYCLES * period,
                commands=[(0.0, SHAPES[shape] % period)])
    loop = build_loop(e, build_method(e, "analytic"), world)
    t, err = outcomes.errors(loop.run(e.duration, e.commands))
    return {"rmse_mm": 1e3 * window_rmse(t, err, (CYCLES - 1) * period, CYCLES * period),
            "speed_limited_periods": loop.tracker.law.speed_limited_periods}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, required=True, help="results folder")
    args = parser.parse_args(argv)
    if not args.output.is_dir():
        print(f"loop_floor: {args.output} is not a folder", file=sys.stderr)
        return 1
    runs = {shape: {f"{p:g}": third_cycle(shape, p) for p in PERIODS} for shape in SHAPES}
    result: dict[str, Any] = {"code": code_revision(), "method": "analytic", "world": "ideal",
                              "commands": SHAPES, "third_cycle": runs}
    (args.output / "loop_floor.json").write_text(json.dumps(result, indent=1))
    head = " | ".join(f"{p:g} s" for p in PERIODS)
    rows = [f"| {shape} | " + " | ".join(
        f"{v['rmse_mm']:.3f}" + (f" ({v['speed_limited_periods']})"
                                 if v["speed_limited_periods"] else "")
        for v in by.values()) + " |" for shape, by in runs.items()]
    (args.output / "loop_floor.md").write_text(
        "# The loop's floor: the analytic baseline, ideal world, RMSE of the third cycle [mm]\n\n"
        "In brackets: the periods of the run whose acceleration the controller clamped to the "
        "joint speed limits.\n\n"
        f"Code: `{result['code']}`. Shapes: " + "; ".join(f"{k} `{v}`" for k, v in
                                                         SHAPES.items()) + ".\n\n"
        f"| eight | {head} |\n|---|{'---|' * len(PERIODS)}\n" + "\n".join(rows) + "\n")
    print((args.output / "loop_floor.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
