"""``fwgp_report``: metrics and plots of recorded runs, one bag per method.

For each bag, over its controlled span (:func:`~fwgp_ros.experiments.run_data.load_run`: no
start-up or shutdown tail): the tracking RMSE of the tracked point against the desired path per
segment of what was commanded (:mod:`fwgp_ros.experiments.segments`), each shape over windows of
its own period; the final RMSE (the last segment's last full window, named); the basis size
over time, IK solve-time statistics and every node's loop rate and deadline misses (from
/diagnostics). Writes
``report.json``, ``report.md`` and the PNG plots of :mod:`fwgp_ros.experiments.plots` to OUT.

    fwgp_report BAG [BAG ...] -o OUT [--labels GP,LWPR] [--window 5] [--tracked end_effector]
                [--video [mp4|gif]] [--video-speed 1] [--video-fps 30]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.experiments.outcomes import mm_text
from fwgp_ros.experiments.plots import safe_name, write_plots
from fwgp_ros.experiments.run_data import RunData, load_run
from fwgp_ros.experiments.segments import segment_figures, segments
from fwgp_ros.experiments.video import (
    MAX_GIF_FRAMES,
    VideoError,
    frame_count,
    frames,
    write_video,
)
from fwgp_ros.metrics import rmse, tracking_errors, window_rmse

BAR_TIMES = (20.0, 240.0)  # s: the paper's Fig. 2(c) compares methods after 20 s and 4 min


def errors(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    return tracking_errors(run.desired[:, 0], run.desired[:, 1:], run.actual[:, 0],
                           run.actual[:, 1:])


def _float(values: dict[str, str], key: str) -> float | None:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return None


def node_figures(run: RunData) -> dict[str, dict[str, float]]:
    """Median loop rate, deadline misses and their share per node, from its diagnostics."""
    out = {}
    for name, entries in sorted(run.diagnostics.items()):
        rates = [r for _, v in entries if (r := _float(v, "rate_hz")) is not None]
        misses = sum(_float(v, "deadline_misses") or 0.0 for _, v in entries)
        ticks = sum(_float(v, "ticks") or 0.0 for _, v in entries)
        if rates:
            out[name] = {"rate_hz_median": float(np.median(rates)), "deadline_misses": misses,
                         "ticks": ticks, "deadline_miss_pct": 100.0 * misses / max(ticks, 1.0)}
    return out


def ik_figures(run: RunData) -> dict[str, Any]:
    """IK solve times [ms]: the per-window medians and 99th percentiles the IK reports."""
    entries = next((e for n, e in run.diagnostics.items() if n.endswith("ik_optimizer")), [])
    p50 = [x for _, v in entries if (x := _float(v, "solve_p50_ms")) is not None
           and (_float(v, "solves") or 1.0) > 0]
    p99 = [x for _, v in entries if (x := _float(v, "solve_p99_ms")) is not None]
    if not p50:
        return {}
    return {"windows": len(p50), "median_of_p50_ms": float(np.median(p50)),
            "max_p50_ms": float(np.max(p50)), "median_of_p99_ms": float(np.median(p99)),
            "max_p99_ms": float(np.max(p99)), "p50_ms": p50, "p99_ms": p99}


def controlled_errors(run: RunData) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The tracking errors inside the run's controlled span (:func:`load_run`; the whole
    tracking stream when the bag has no joint commands), and that span."""
    t, err = errors(run)
    span = run.controlled or ((float(t[0]), float(t[-1])) if t.size else (0.0, 0.0))
    inside = (t >= span[0]) & (t <= span[1])
    return t[inside], err[inside], span


def _bar(parts: list[dict[str, Any]], t: np.ndarray, err: np.ndarray, at: float) -> float | None:
    """RMSE [mm] of the window of the segment in force at ``at`` ending then (the paper's bars
    at 20 s and 4 min: one period of the shape), None if no segment covers it."""
    part = next((p for p in parts if p["start"] < at <= p["end"] + 1e-9), None)
    if part is None:
        return None
    value = window_rmse(t, err, at - part["window_s"], at)
    return 1e3 * value if math.isfinite(value) else None


def run_metrics(run: RunData, window: float, period: float | None) -> dict[str, Any]:
    """The run's figures; ``window`` (or ``period``) is that of a segment without a period."""
    t, err, span = controlled_errors(run)
    parts = [segment_figures(s, t, err)
             for s in segments(run.commands, span, period or window)]
    last = next((p for p in reversed(parts) if p["last_rmse_mm"] is not None), None)
    whole = 1e3 * rmse(err) if t.size else None
    final = last["last_rmse_mm"] if last else whole
    basis = run.basis
    at_times = {f"{at:g}": _bar(parts, t, err, at) for at in BAR_TIMES if at <= span[1] + 1e-9}
    return {
        "duration_s": run.duration,
        "controlled_s": list(span),
        "samples": int(t.size),
        "rmse_mm": whole,
        "final_rmse_mm": final,
        "final_segment": last["name"] if last else None,
        "rmse_at_mm": {**at_times, "final": final},
        "segments": parts,
        "basis_size": {"final": int(basis[-1, 1]) if len(basis) else None,
                       "max": int(basis[:, 1].max()) if len(basis) else None},
        "ik_solve_time": ik_figures(run),
        "nodes": node_figures(run),
        "trajectory": run.trajectory,
    }


def render_video(run: RunData, metrics: dict[str, Any], args: argparse.Namespace) -> str:
    """video_<label>.<format> of one run; its name and frame count, for the log."""
    name = f"video_{safe_name(run.label)}.{args.video}"
    images = frames(run, args.video_fps, args.video_speed, metrics["segments"])
    n = write_video(args.output / name, images, args.video_fps)
    return f"{name}: {n} frames"


def check_video(runs: list[RunData], args: argparse.Namespace) -> None:
    """VideoError before anything is rendered: no joint states, or a GIF too long to hold."""
    for run in runs:
        n = frame_count(run, args.video_fps, args.video_speed)
        if args.video == "gif" and n > MAX_GIF_FRAMES:
            raise VideoError(f"{run.label}: a GIF of {n} frames (at most {MAX_GIF_FRAMES}): "
                             "raise --video-speed or use --video mp4")


def markdown(report: dict[str, Any]) -> str:
    runs = report["runs"]
    lines = [f"# Tracking report ({report['window_s']:g} s windows where a shape has no period)",
             "", "| method | controlled [s] | final RMSE [mm] (of) | RMSE, whole span [mm] | "
             "basis size | IK solve p50 / p99 [ms] |", "|---|---|---|---|---|---|"]
    for label, m in runs.items():
        ik = m["ik_solve_time"]
        ik_text = (f"{ik['median_of_p50_ms']:.3f} / {ik['max_p99_ms']:.3f}" if ik else "-")
        a, b = m["controlled_s"]
        of = f" ({m['final_segment']}, last full window)" if m["final_segment"] else ""
        lines.append(f"| {label} | {a:.1f}–{b:.1f} | {mm_text(m['final_rmse_mm'])}{of} | "
                     f"{mm_text(m['rmse_mm'])} | {m['basis_size']['final']} | {ik_text} |")
    for label, m in runs.items():
        lines += ["", f"## {label}", "", "What was commanded, each shape over windows of its own "
                  "period (counted from its command):", "",
                  "| segment | from–to [s] | window [s] | RMSE after the blend [mm] | "
                  "first / last full window [mm] | windows |", "|---|---|---|---|---|---|"]
        for p in m["segments"]:
            wins = p["windows"]
            ends = (f"{mm_text(wins[0]['rmse_mm'])} / {mm_text(wins[-1]['rmse_mm'])}" if wins
                    else "-")
            lines.append(f"| {p['name']} | {p['start']:.1f}–{p['end']:.1f} | "
                         f"{p['window_s']:g} | {mm_text(p['rmse_mm'])} | {ends} | {len(wins)} |")
        for p in m["segments"]:
            if p["windows"]:
                lines += ["", f"{p['name']} from {p['start']:.1f} s, RMSE per window [mm]: "
                          + ", ".join(mm_text(w["rmse_mm"]) for w in p["windows"])]
        lines += ["", "| node | rate [Hz] | deadline misses | miss % |", "|---|---|---|---|"]
        lines += [f"| {n} | {f['rate_hz_median']:.1f} | {f['deadline_misses']:.0f} | "
                  f"{f['deadline_miss_pct']:.2f} |" for n, f in m["nodes"].items()]
    lines += ["", "Plots: " + ", ".join(f"![{p}]({p})" for p in report["plots"]), ""]
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_report", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", type=Path, nargs="+", help="bag folders, one per method")
    parser.add_argument("-o", "--output", type=Path, required=True, help="report folder")
    parser.add_argument("--force", action="store_true",
                        help="replace the report already in the folder")
    parser.add_argument("--labels", help="comma-separated method names (default: bag names)")
    parser.add_argument("--window", type=float, default=5.0, help="RMSE window [s] (5)")
    parser.add_argument("--period", type=float,
                        help="window [s] of a commanded shape without a period (default: "
                        "--window)")
    parser.add_argument("--tracked", default="end_effector",
                        choices=("end_effector", "ball", "measured"),
                        help="task_space/<tracked> is compared with task_space/desired")
    parser.add_argument("--namespace", default="", help="the robot's namespace in the bags")
    parser.add_argument("--video", nargs="?", const="mp4", choices=("mp4", "gif"),
                        help="also render each bag's arm offscreen to video_<label>.mp4 (or "
                        ".gif)")
    parser.add_argument("--video-speed", type=float, default=1.0,
                        help="run seconds per video second (1)")
    parser.add_argument("--video-fps", type=float, default=30.0, help="video frame rate (30)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    labels = args.labels.split(",") if args.labels else [b.name for b in args.bags]
    problem = None
    if len(labels) != len(args.bags) or len(set(labels)) != len(labels):
        problem = f"--labels needs {len(args.bags)} distinct names, got {labels}"
    elif not (args.window > 0 and math.isfinite(args.window)):
        problem = f"--window must be > 0, got {args.window}"
    elif args.period is not None and not args.period > 0:
        problem = f"--period must be > 0, got {args.period}"
    elif not (args.video_speed > 0 and math.isfinite(args.video_speed)
              and 1 <= args.video_fps <= 120):
        problem = (f"--video-speed must be > 0 and --video-fps 1-120, got {args.video_speed}, "
                   f"{args.video_fps}")
    elif (args.output / "report.json").exists() and not args.force:
        problem = f"{args.output} holds a report; --force replaces it"
    if problem:
        print(f"fwgp_report: {problem}", file=sys.stderr)
        return 2
    try:
        runs = [load_run(BagReader(bag), label, args.tracked, args.namespace, bool(args.video))
                for bag, label in zip(args.bags, labels)]
        args.output.mkdir(parents=True, exist_ok=True)
        metrics = {run.label: run_metrics(run, args.window, args.period) for run in runs}
        plots = write_plots(runs, metrics, args.output)
        report = {"bags": [str(b) for b in args.bags], "window_s": args.window,
                  "tracked": args.tracked, "runs": metrics, "plots": plots}
        (args.output / "report.json").write_text(json.dumps(report, indent=2, allow_nan=False))
        (args.output / "report.md").write_text(markdown(report))
    except (BagError, OSError) as exc:
        print(f"fwgp_report: {exc}", file=sys.stderr)
        return 1
    for run in runs:
        if run.malformed:
            print(f"fwgp_report: {run.label}: skipped {run.malformed} messages that do not "
                  "decode as their topic's type", file=sys.stderr)
    for label, m in metrics.items():
        of = f" ({m['final_segment']})" if m["final_segment"] else ""
        print(f"{label}: final {mm_text(m['final_rmse_mm'])} mm{of}, whole span "
              f"{mm_text(m['rmse_mm'])} mm, basis {m['basis_size']['final']}")
    print(f"fwgp_report: wrote report.json, report.md and {len(plots)} plots to {args.output}")
    if args.video:  # after the report: a machine that cannot render still gets it
        try:
            check_video(runs, args)
            for run in runs:
                print(f"fwgp_report: {render_video(run, metrics[run.label], args)}")
        except (VideoError, OSError) as exc:
            print(f"fwgp_report: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
