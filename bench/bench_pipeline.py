"""Realtime pipeline benchmark: every node's loop figures, CPU share and the end-to-end latency.

Runs ``fwgp_bringup figure_eight`` (sim, learner, IK, controller, commander, recorder as
processes) in real time and reads every node's /diagnostics and /proc CPU counters.
``--compare`` runs the executor loop and the drain loop side by side in one invocation and
prints their ratios; ``--lockstep`` measures the lockstep real-time factor.

    ./fwgp run bench.bench_pipeline --quick              # 10 s
    ./fwgp run bench.bench_pipeline --compare --duration 30 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.signals import SignalHandlerOptions

from fwgp_ros.bringup import Pipeline, load_pipeline

WARMUP = 3.0  # s: skip start-up (model files, discovery) in the figures
TICKS = os.sysconf("SC_CLK_TCK")
LOOP_NODES = ("wam_sim", "forward_model_learner", "ik_optimizer", "torque_controller",
              "trajectory_commander")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def run_variant(loop: str, duration: float, lockstep: bool, domain: int) -> dict[str, dict]:
    """Figures per node for one run of the pipeline."""
    with tempfile.TemporaryDirectory() as tmp:
        overrides = {n: [f"loop:={loop}"] for n in LOOP_NODES}
        overrides["mcap_recorder"] = [f"output:={Path(tmp) / 'bag'}"]
        specs = load_pipeline("figure_eight", lockstep=lockstep, overrides=overrides)
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        windows: dict[str, list[dict[str, str]]] = defaultdict(list)
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("bench_pipeline", context=context)
        measuring = [False]

        def on_diag(msg: DiagnosticArray) -> None:
            if measuring[0]:
                for status in msg.status:
                    windows[status.name.split(":")[0].split("/")[-1]].append(
                        {kv.key: kv.value for kv in status.values})

        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        with open(os.devnull, "w") as sink, Pipeline(specs, env=env, out=sink) as pipeline:
            end = time.monotonic() + WARMUP
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            cpu0 = {n: cpu_seconds(p.pid) for n, p in pipeline.procs.items()}
            t0 = time.monotonic()
            measuring[0] = True
            while time.monotonic() - t0 < duration and pipeline.dead() is None:
                executor.spin_once(timeout_sec=0.05)
            elapsed = time.monotonic() - t0
            cpu = {n: (cpu_seconds(p.pid) - cpu0[n]) / elapsed
                   for n, p in pipeline.procs.items() if p.poll() is None}
            dead = pipeline.exited()
        node.destroy_node()
        context.try_shutdown()
    if dead:
        raise RuntimeError(f"nodes died during the benchmark: {dead}")
    return {name: summarize(windows.get(name, []), cpu.get(name, float("nan")))
            for name in sorted(cpu)}


def summarize(windows: list[dict[str, str]], cpu: float) -> dict[str, float]:
    def values(key: str) -> np.ndarray:
        return np.array([float(w[key]) for w in windows if key in w] or [np.nan])

    ticks = values("ticks").sum()
    out = {
        "rate_hz": float(np.median(values("rate_hz"))),
        "period_p50_ms": float(np.median(values("period_p50_ms"))),
        "period_p99_ms": float(np.median(values("period_p99_ms"))),
        "period_max_ms": float(np.max(values("period_max_ms"))),
        "miss_pct": float(100 * values("deadline_misses").sum() / max(ticks, 1)),
        "cpu_pct": 100 * cpu,
    }
    for key in ("solve_p50_ms", "state_to_torque_p50_ms", "update_p50_us"):
        if key in (windows[0] if windows else {}):
            out[key] = float(np.median(values(key)))
    for key in ("solve_p99_ms", "state_to_torque_p99_ms", "state_to_torque_max_ms"):
        if key in (windows[0] if windows else {}):
            out[key] = float(np.max(values(key)) if key.endswith("max_ms")
                             else np.median(values(key)))
    if windows and "sequence_gaps" in windows[-1]:
        out["recorder_lost"] = float(windows[-1]["sequence_gaps"])
    if windows and "real_time_factor" in windows[-1]:
        out["real_time_factor"] = float(np.median(values("real_time_factor")))
    return out


def print_table(title: str, figures: dict[str, dict]) -> None:
    print(f"\n{title}")
    print(f"{'node':<22} {'Hz':>6} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'miss %':>7} "
          f"{'CPU %':>6}  other")
    for name, f in figures.items():
        other = "  ".join(f"{k}={v:.3g}" for k, v in f.items() if k not in (
            "rate_hz", "period_p50_ms", "period_p99_ms", "period_max_ms", "miss_pct", "cpu_pct"))
        print(f"{name:<22} {f['rate_hz']:6.1f} {f['period_p50_ms']:7.2f} {f['period_p99_ms']:7.2f}"
              f" {f['period_max_ms']:7.1f} {f['miss_pct']:7.2f} {f['cpu_pct']:6.1f}  {other}")
    total = sum(f["cpu_pct"] for f in figures.values())
    print(f"{'total CPU':<22} {total:.0f} % of one core ({total / 100:.2f} of 2 cores)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--quick", action="store_true", help="10 s")
    parser.add_argument("--compare", action="store_true", help="executor vs drain loop")
    parser.add_argument("--lockstep", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    duration = 10.0 if args.quick else args.duration
    variants = ("executor", "drain") if args.compare else ("drain",)
    results = {}
    for i, loop in enumerate(variants):
        results[loop] = run_variant(loop, duration, args.lockstep, 210 + i)
        print_table(f"loop: {loop}, {'lockstep' if args.lockstep else 'realtime'}, "
                    f"{duration:g} s", results[loop])
    if args.compare:
        print("\nratio drain / executor")
        for name in results["drain"]:
            a, b = results["executor"].get(name), results["drain"][name]
            if a:
                print(f"{name:<22} rate {b['rate_hz'] / a['rate_hz']:.2f}  "
                      f"CPU {b['cpu_pct'] / a['cpu_pct']:.2f}  "
                      f"p99 {b['period_p99_ms'] / a['period_p99_ms']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
