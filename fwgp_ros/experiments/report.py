"""``fwgp_report``: metrics and plots of recorded runs, one bag per method.

For each bag: the tracking RMSE of the tracked point against the desired path per window and
per trajectory cycle, the final RMSE (last full window), the basis size over time, IK solve-time
statistics and every node's loop rate and deadline misses (from /diagnostics). Writes
``report.json``, ``report.md`` and the PNG plots of :mod:`fwgp_ros.experiments.plots` to OUT.

    fwgp_report BAG [BAG ...] -o OUT [--labels GP,LWPR] [--window 5] [--tracked end_effector]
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
from fwgp_ros.experiments.plots import write_plots
from fwgp_ros.experiments.run_data import RunData, load_run
from fwgp_ros.metrics import rmse, tracking_errors, window_rmse

BAR_TIMES = (20.0, 240.0)  # s: the paper's Fig. 2(c) compares methods after 20 s and 4 min


def errors(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    return tracking_errors(run.desired[:, 0], run.desired[:, 1:], run.actual[:, 0],
                           run.actual[:, 1:])


def windows(t: np.ndarray, err: np.ndarray, length: float) -> list[dict[str, float]]:
    """RMSE [mm] of each full window [k·length, (k+1)·length) of the run."""
    n = math.floor((t[-1] if t.size else 0.0) / length + 1e-9)
    return [{"start": k * length, "end": (k + 1) * length,
             "rmse_mm": 1e3 * window_rmse(t, err, k * length, (k + 1) * length)}
            for k in range(n)]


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


def run_metrics(run: RunData, window: float, period: float | None) -> dict[str, Any]:
    t, err = errors(run)
    period = period or run.trajectory.get("period")
    wins = windows(t, err, window)
    cycles = windows(t, err, float(period)) if period else []
    basis = run.basis
    at_times = {f"{at:g}": 1e3 * window_rmse(t, err, at - window, at)
                for at in BAR_TIMES if t.size and at <= t[-1] + 1e-9}
    return {
        "duration_s": run.duration,
        "samples": int(t.size),
        "rmse_mm": 1e3 * rmse(err),
        "final_rmse_mm": wins[-1]["rmse_mm"] if wins else 1e3 * rmse(err),
        "rmse_at_mm": {**at_times, "final": wins[-1]["rmse_mm"] if wins else 1e3 * rmse(err)},
        "windows": wins,
        "cycle_period_s": period,
        "cycles": cycles,
        "basis_size": {"final": int(basis[-1, 1]) if len(basis) else None,
                       "max": int(basis[:, 1].max()) if len(basis) else None,
                       "at_window_ends": [int(basis[basis[:, 0] <= w["end"], 1][-1])
                                          if np.any(basis[:, 0] <= w["end"]) else 0
                                          for w in wins] if len(basis) else []},
        "ik_solve_time": ik_figures(run),
        "nodes": node_figures(run),
        "trajectory": run.trajectory,
    }


def markdown(report: dict[str, Any]) -> str:
    runs = report["runs"]
    lines = [f"# Tracking report ({report['window_s']:g} s windows)", "",
             "| method | duration [s] | RMSE [mm] | final RMSE [mm] | basis size | "
             "IK solve p50 / p99 [ms] |", "|---|---|---|---|---|---|"]
    for label, m in runs.items():
        ik = m["ik_solve_time"]
        ik_text = (f"{ik['median_of_p50_ms']:.3f} / {ik['max_p99_ms']:.3f}" if ik else "-")
        lines.append(f"| {label} | {m['duration_s']:.1f} | {m['rmse_mm']:.2f} | "
                     f"{m['final_rmse_mm']:.2f} | {m['basis_size']['final']} | {ik_text} |")
    for label, m in runs.items():
        lines += ["", f"## {label}", "", "| window [s] | RMSE [mm] |", "|---|---|"]
        lines += [f"| {w['start']:g}–{w['end']:g} | {w['rmse_mm']:.2f} |" for w in m["windows"]]
        if m["cycles"]:
            lines += ["", f"RMSE per cycle of {m['cycle_period_s']:g} s [mm]: "
                      + ", ".join(f"{c['rmse_mm']:.2f}" for c in m["cycles"])]
        lines += ["", "| node | rate [Hz] | deadline misses | miss % |", "|---|---|---|---|"]
        lines += [f"| {n} | {f['rate_hz_median']:.1f} | {f['deadline_misses']:.0f} | "
                  f"{f['deadline_miss_pct']:.2f} |" for n, f in m["nodes"].items()]
    lines += ["", "Plots: " + ", ".join(f"![{p}]({p})" for p in report["plots"]), ""]
    return "\n".join(lines)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_report", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", type=Path, nargs="+", help="bag folders, one per method")
    parser.add_argument("-o", "--output", type=Path, required=True, help="report folder")
    parser.add_argument("--labels", help="comma-separated method names (default: bag names)")
    parser.add_argument("--window", type=float, default=5.0, help="RMSE window [s] (5)")
    parser.add_argument("--period", type=float,
                        help="trajectory period [s] (default: from trajectory/status)")
    parser.add_argument("--tracked", default="end_effector",
                        choices=("end_effector", "ball", "measured"),
                        help="task_space/<tracked> is compared with task_space/desired")
    parser.add_argument("--namespace", default="", help="the robot's namespace in the bags")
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
    if problem:
        print(f"fwgp_report: {problem}", file=sys.stderr)
        return 2
    try:
        runs = [load_run(BagReader(bag), label, args.tracked, args.namespace)
                for bag, label in zip(args.bags, labels)]
        args.output.mkdir(parents=True, exist_ok=True)
        metrics = {run.label: run_metrics(run, args.window, args.period) for run in runs}
        plots = write_plots(runs, metrics, args.output)
        report = {"bags": [str(b) for b in args.bags], "window_s": args.window,
                  "tracked": args.tracked, "runs": metrics, "plots": plots}
        (args.output / "report.json").write_text(json.dumps(report, indent=2))
        (args.output / "report.md").write_text(markdown(report))
    except (BagError, OSError) as exc:
        print(f"fwgp_report: {exc}", file=sys.stderr)
        return 1
    for label, m in metrics.items():
        print(f"{label}: RMSE {m['rmse_mm']:.2f} mm, final {m['final_rmse_mm']:.2f} mm, "
              f"basis {m['basis_size']['final']}")
    print(f"fwgp_report: wrote report.json, report.md and {len(plots)} plots to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
