"""The README's main demo: the whole pipeline, each node its own process, learning the
figure eight from an untrained model while it tracks it.

Every ``--window`` seconds it prints the elapsed time, the RMSE of the last window and the
basis size: a live view, timed from the first sample this process saw. At the end each node's
rate and deadline misses, then the tracking figures from the run's bag (``fwgp_report``'s,
per window of the commanded shape's period from its command), so that every tracking figure
of the summary can be recomputed from the bag.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from fwgp_ros.bringup import BringupError, Pipeline, load_pipeline, signal_name
from fwgp_ros.experiments import report
from fwgp_ros.experiments.outcomes import mm_text
from fwgp_ros.metrics import tracking_errors, window_rmse
from fwgp_ros.ros.messages import from_stamp
from fwgp_ros.ros.periodic import DrainedByOwner, drain
from fwgp_ros.signals import stop_on_signals

ALL = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class Monitor:
    """Collects the desired and actual streams and every node's diagnostics.

    The two 500 Hz streams are drained in batches (no executor callback per message), so
    watching the pipeline costs little of the CPU whose rates the demo reports.
    """

    def __init__(self, node: rclpy.node.Node, tracked: str) -> None:
        self.desired: list[tuple[float, float, float, float]] = []
        self.actual: list[tuple[float, float, float, float]] = []
        self.diagnostics: dict[str, list[dict[str, str]]] = defaultdict(list)
        group = DrainedByOwner()
        self.streams = [
            (node.create_subscription(PointStamped, topic, _never, ALL, callback_group=group),
             lambda m, rows=rows: rows.append(_row(m)))
            for topic, rows in (("task_space/desired", self.desired),
                                (f"task_space/{tracked}", self.actual))
        ]
        node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, 100)

    def drain(self) -> None:
        for sub, keep in self.streams:
            drain(sub, keep)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            name = status.name.split(":")[0].lstrip("/")
            self.diagnostics[name].append({kv.key: kv.value for kv in status.values})

    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        if len(self.desired) < 2 or not self.actual:
            return np.zeros(0), np.zeros(0)
        d, a = np.array(self.desired), np.array(self.actual)
        return tracking_errors(d[:, 0], d[:, 1:], a[:, 0], a[:, 1:])

    def elapsed(self) -> float:
        return self.actual[-1][0] - self.actual[0][0] if self.actual else 0.0

    def latest(self, node: str, key: str) -> str:
        for name, values in self.diagnostics.items():
            if name.endswith(node) and values and key in values[-1]:
                return values[-1][key]
        return "-"


def _never(_msg: PointStamped) -> None:
    """The executor never runs the drained streams."""


def _row(msg: PointStamped) -> tuple[float, float, float, float]:
    return from_stamp(msg.header.stamp), msg.point.x, msg.point.y, msg.point.z


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_demo", description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds to run (60)")
    parser.add_argument("--pipeline", default="figure_eight", help="pipeline to run")
    parser.add_argument("--pipelines", type=Path,
                        help="pipelines file (default: config/pipelines.yaml of the package)")
    parser.add_argument("--lockstep", action="store_true",
                        help="sim in lockstep: simulated seconds, independent of the CPU")
    parser.add_argument("--composed", action="store_true",
                        help="simulator, commander, IK and controller in one fwgp_loop process")
    parser.add_argument("--window", type=float, default=5.0, help="progress window [s]")
    parser.add_argument("--tracked", choices=("end_effector", "ball"), default="end_effector")
    parser.add_argument("--no-data-timeout", type=float, default=30.0,
                        help="give up when the tracked point has not arrived after S wall s")
    parser.add_argument("--bag", type=Path, default=None,
                        help="bag folder the recorder writes (default fwgp_demo_<date>-<time>)")
    return parser.parse_args(argv)


def summarize(monitor: Monitor) -> None:
    if not monitor.actual:
        print("summary: no tracking data received")
        return
    print(f"{'node':<24} {'rate Hz':>8} {'misses':>8} {'miss %':>7}")
    for name, windows in sorted(monitor.diagnostics.items()):
        rates = [float(w["rate_hz"]) for w in windows if "rate_hz" in w]
        misses = sum(float(w.get("deadline_misses", 0)) for w in windows)
        ticks = sum(float(w.get("ticks", 0)) for w in windows)
        if rates:
            print(f"{name:<24} {np.median(rates):8.1f} {misses:8.0f} "
                  f"{100 * misses / max(ticks, 1):7.2f}")
    ik = next((w for n, w in monitor.diagnostics.items() if n.endswith("ik_optimizer")), [])
    if ik:
        p50 = np.median([float(w["solve_p50_ms"]) for w in ik])
        p99 = max(float(w["solve_p99_ms"]) for w in ik)
        print(f"IK solve time: median {p50:.3f} ms, p99 {p99:.3f} ms; "
              f"basis size {monitor.latest('forward_model_learner', 'basis_size')}")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.duration <= 0 or args.window <= 0:
        print("fwgp_demo: --duration and --window must be > 0", file=sys.stderr)
        return 2
    bag = args.bag or Path(time.strftime("fwgp_demo_%Y%m%d-%H%M%S"))
    try:
        specs = load_pipeline(args.pipeline, args.pipelines, lockstep=args.lockstep,
                              overrides={"mcap_recorder": [f"output:={bag}"]},
                              composed=args.composed)
    except BringupError as exc:
        print(f"fwgp_demo: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    code = 0
    started = time.monotonic()
    with Pipeline(specs, env=os.environ.copy()) as pipeline:  # forks before rclpy's threads
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("fwgp_demo")
        monitor = Monitor(node, args.tracked)
        print("live, as the demo's own subscriptions see it (t from its first tracked point); "
              "the bag's report, which starts when the recorder does, follows at the end",
              flush=True)
        try:
            shown = 0.0
            while not stop.is_set():
                rclpy.spin_once(node, timeout_sec=0.05)
                monitor.drain()
                if not monitor.actual and time.monotonic() - started > args.no_data_timeout:
                    print(f"fwgp_demo: no task_space/{args.tracked} after "
                          f"{args.no_data_timeout:g} s"
                          " (does the pipeline's wam_sim have that point?)", file=sys.stderr)
                    code = 1
                    break
                dead = pipeline.dead()
                if dead is not None:
                    print(f"fwgp_demo: {dead[0]} {signal_name(dead[1])}", file=sys.stderr)
                    code = 1
                    break
                elapsed = monitor.elapsed()
                if elapsed >= shown + args.window:
                    shown += args.window
                    t, err = monitor.errors()
                    rmse = window_rmse(t - t[0], err, shown - args.window, shown) if t.size else 0
                    print(f"t={shown:6.1f} s  RMSE(last {args.window:g} s) {1e3 * rmse:7.2f} mm  "
                          f"basis {monitor.latest('forward_model_learner', 'basis_size'):>3}  "
                          f"wall {time.monotonic() - started:6.1f} s", flush=True)
                if elapsed >= args.duration:
                    break
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    summarize(monitor)
    if (bag / "metadata.yaml").is_file():
        print(f"bag: {bag}")
        if report.main([str(bag), "-o", str(bag / "report"), "--tracked", args.tracked]) == 0:
            print_windows(json.loads((bag / "report" / "report.json").read_text()))
            print(f"report: {bag / 'report' / 'report.md'} (plots beside it)")
    return code


def print_windows(report_json: dict[str, Any]) -> None:
    """Each commanded segment's window RMSEs, as the bag's report has them."""
    for run in report_json["runs"].values():
        for part in run["segments"]:
            values = ", ".join(mm_text(w["rmse_mm"]) for w in part["windows"]) or "none full"
            print(f"from the bag, {part['name']} from {part['start']:.1f} s: RMSE per "
                  f"{part['window_s']:g} s window [mm]: {values}")


if __name__ == "__main__":
    raise SystemExit(main())
