"""The fast ball circle over seeds, gathered for the docs: each ``fwgp_experiment ball_fast
--seed N`` run's summary as written, and the ball's RMSE over the last full turn from each
run's bag, the last window of ``fwgp_report BAG --tracked ball --window 0.62``'s figures.

    python -m fwgp_ros.experiments.ball_fast_seeds RUN_FOLDER... -o docs/results

RUN_FOLDER is a ``ball_fast`` output folder (``summary.json`` and a bag per run). Writes
``ball_fast_seeds.{json,md}`` and ``ball_fast_seeds_last_turn.{json,md}``, figures as computed:
the docs' tables are checked against them (``test/test_documented_figures.py``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.experiments.report import run_metrics
from fwgp_ros.experiments.run_data import load_run

TURN = 0.62  # s: one turn of the fast circle, the report's window


def last_turn(bag: Path) -> dict[str, Any]:
    """The last full window of the ball's error in ``bag``."""
    metrics = run_metrics(load_run(BagReader(bag), bag.name, "ball", "", False), TURN, None)
    windows = [w for part in metrics["segments"] for w in part["windows"]
               if w["rmse_mm"] is not None]
    last = windows[-1]
    return {"window_start_s": last["start"], "window_end_s": last["end"],
            "rmse_mm": last["rmse_mm"], "windows": len(windows)}


def gather(folders: list[Path]) -> tuple[dict[str, Any], dict[str, Any], str]:
    """(the summaries by seed, the last turns by world/seed, the summaries' Markdown)."""
    summaries: dict[str, Any] = {}
    turns: dict[str, Any] = {}
    texts = []
    for folder in folders:
        summary = json.loads((folder / "summary.json").read_text())
        seed = str(summary["seed"])
        summaries[seed] = summary
        texts.append("#" + (folder / "summary.md").read_text())
        for run in summary["runs"]:
            method, world = run.split("/")
            turns[f"{world}/{seed}"] = last_turn(folder / f"{method}_{world}")
    return summaries, dict(sorted(turns.items(), key=lambda kv: kv[0].split("/")[::-1])), \
        "\n".join(texts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="ball_fast output folders")
    parser.add_argument("-o", "--output", type=Path, required=True, help="results folder")
    args = parser.parse_args(argv)
    try:
        summaries, turns, text = gather(args.runs)
    except (BagError, OSError, KeyError, ValueError) as exc:
        print(f"ball_fast_seeds: {exc}", file=sys.stderr)
        return 1
    seeds = sorted(summaries, key=int)
    codes = sorted({s["code"] for s in summaries.values()})
    span = f"seeds {seeds[0]}-{seeds[-1]}"
    out = args.output
    (out / "ball_fast_seeds.json").write_text(json.dumps(summaries, indent=1))
    (out / "ball_fast_seeds.md").write_text(
        f"# ball_fast, {span} (each seed's fwgp_experiment summary.md, as written)\n\n{text}")
    source = (f"fwgp_report BAG --tracked ball --window {TURN} on the bags of "
              f"docs/results/ball_fast_seeds.md (code {', '.join(codes)}); the last full "
              "window of each")
    (out / "ball_fast_seeds_last_turn.json").write_text(
        json.dumps({"source": source, "runs": turns}, indent=1))
    rows = [f"| {k.split('/')[0]} | {k.split('/')[1]} | {v['window_start_s']:.3f}–"
            f"{v['window_end_s']:.3f} | {v['rmse_mm']:.1f} |" for k, v in turns.items()]
    (out / "ball_fast_seeds_last_turn.md").write_text(
        f"# ball_fast, {span}: the ball's RMSE over the last full turn\n\n"
        f"`fwgp_report BAG --tracked ball --window {TURN}` on each run's bag of "
        f"[ball_fast_seeds.md](ball_fast_seeds.md) (code `{', '.join(codes)}`); the last full "
        "window, as `python -m fwgp_ros.experiments.ball_fast_seeds` computed it.\n\n"
        "| world | seed | window [s] | ball RMSE [mm] |\n|---|---|---|---|\n"
        + "\n".join(rows) + "\n")
    print(f"ball_fast_seeds: wrote {len(summaries)} summaries and {len(turns)} last turns to "
          f"{out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
