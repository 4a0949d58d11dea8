"""Benchmark of ``wam_sim`` in real-time mode (not a test).

1. In-process, without ROS: the cost of one control period of physics (hold torque + WamSim.step
   with its four 0.5 ms sub-steps) and of building and CDR-serialising the period's messages.
2. ``wam_sim`` as its own process in realtime mode in a private ROS_DOMAIN_ID for ``--duration``
   s after a warm-up: the node's own loop figures from /diagnostics, and, independently, what
   arrives on joint_states here (arrival intervals, lost stamps, wall-clock lag of the stamps).

    python bench/bench_sim.py [--duration 10] [--json out.json]

Goals (issue 2): rate >= 499 Hz, p99 period <= 2.5 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from fwgp_ros.kinematics.wam_dh import JOINT_NAMES  # noqa: E402
from fwgp_ros.ros.messages import from_stamp, joint_state, point_stamped, to_stamp  # noqa: E402
from fwgp_ros.share import python_path_first  # noqa: E402
from sim_bridge.wam import CONTROL_PERIOD, WamSim  # noqa: E402

GOAL_RATE_HZ = 499.0
GOAL_P99_MS = 2.5
HOLD_DAMPING = np.array([10.0, 10.0, 5.0, 5.0, 0.5, 0.5, 0.05])  # wam_sim's default


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="measured seconds (10)")
    parser.add_argument("--warmup", type=float, default=1.0,
                        help="s after the first /diagnostics before measuring (1)")
    parser.add_argument("--model", choices=("end_effector", "ball"), default="end_effector")
    parser.add_argument("--steps", type=int, default=5000, help="in-process physics steps")
    parser.add_argument("--domain-id", type=int, default=201 + os.getpid() % 31,
                        help="ROS_DOMAIN_ID (default: 201..231 from the pid; tests use 100..199)")
    parser.add_argument("--qos", choices=("reliable", "best_effort"), default="reliable",
                        help="joint_states subscription here: reliable depth 200 (counts every "
                        "message) or best effort depth 1 (what the controller uses)")
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    return parser.parse_args(argv)


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def _summary_us(samples_ns: np.ndarray) -> dict[str, float]:
    us = samples_ns / 1e3
    return {"p50_us": _pct(us, 50), "p99_us": _pct(us, 99), "max_us": float(us.max())}


def measure_in_process(model: str, steps: int) -> dict[str, Any]:
    """Physics and message costs of one control period, measured here without ROS."""
    from rclpy.serialization import serialize_message

    sim = WamSim(model)
    sim.reset()
    for _ in range(200):  # warm caches and the allocator
        sim.step(sim.hold_torque(HOLD_DAMPING))
    hold = np.empty(steps, dtype=np.int64)
    step = np.empty(steps, dtype=np.int64)
    build = np.empty(steps, dtype=np.int64)
    serial = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(steps):
        t0 = clock()
        tau = sim.hold_torque(HOLD_DAMPING)
        t1 = clock()
        sim.step(tau)
        t2 = clock()
        # What WamSimNode.publish_state builds each period.
        stamp = to_stamp(sim.time)
        msgs = [joint_state(stamp, JOINT_NAMES, sim.positions, sim.velocities,
                            sim.applied_torque)]
        tool = sim.tool_position()
        msgs += [point_stamped(stamp, "wam_base", tool), point_stamped(stamp, "wam_base", tool)]
        if sim.has_ball:
            msgs.append(point_stamped(stamp, "wam_base", sim.ball_position()))
        t3 = clock()
        for m in msgs:
            serialize_message(m)
        t4 = clock()
        hold[i], step[i], build[i], serial[i] = t1 - t0, t2 - t1, t3 - t2, t4 - t3
    return {
        "model": model, "steps": steps, "substeps_per_period": sim.substeps,
        "hold_torque": _summary_us(hold), "physics_step": _summary_us(step),
        "physics_period": _summary_us(hold + step),
        "build_messages": _summary_us(build), "serialize_messages": _summary_us(serial),
        "period_work_total": _summary_us(hold + step + build + serial),
    }


def measure_node(args: argparse.Namespace) -> dict[str, Any]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    env = python_path_first(REPO)
    env["ROS_DOMAIN_ID"] = str(args.domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    cmd = [sys.executable, "-m", "sim_bridge.sim_node", "--ros-args", "-p", "mode:=realtime",
           "-p", f"model:={args.model}", "-p", "diagnostics_period:=1.0"]

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=args.domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bench_sim", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    recording = False
    arrivals: list[tuple[float, float, float]] = []  # (monotonic, wall, stamp)
    windows: list[dict[str, float]] = []
    first_diag: list[dict[str, float]] = []

    def on_joints(msg: JointState) -> None:
        if recording:
            arrivals.append((time.monotonic(), time.time(), from_stamp(msg.header.stamp)))

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "wam_sim" not in status.name:
                continue
            values = {}
            for kv in status.values:
                try:
                    values[kv.key] = float(kv.value)
                except ValueError:
                    pass
            (windows if recording else first_diag).append(values)

    if args.qos == "reliable":
        joints_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                                reliability=ReliabilityPolicy.RELIABLE)
    else:
        joints_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(JointState, "joint_states", on_joints, joints_qos)
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)

    sim = subprocess.Popen(cmd, cwd=REPO, env=env)
    exit_code: int | None = None
    stop_s = float("nan")
    try:
        give_up = time.monotonic() + 30.0
        while not first_diag:
            if sim.poll() is not None or time.monotonic() > give_up:
                raise RuntimeError(f"wam_sim did not come up (exit code {sim.poll()})")
            executor.spin_once(timeout_sec=0.1)
        warm_end = time.monotonic() + args.warmup
        while time.monotonic() < warm_end:
            executor.spin_once(timeout_sec=0.05)
        recording = True
        start = time.monotonic()
        end = start + args.duration
        while (now := time.monotonic()) < end:
            if sim.poll() is not None:
                raise RuntimeError(f"wam_sim exited early with code {sim.returncode}")
            executor.spin_once(timeout_sec=end - now)
        recording = False
        t_stop = time.monotonic()
        sim.send_signal(signal.SIGTERM)
        exit_code = sim.wait(timeout=5.0)
        stop_s = time.monotonic() - t_stop
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    return {"duration_s": args.duration, "domain_id": args.domain_id, "qos": args.qos,
            "exit_code": exit_code,
            "sigterm_to_exit_s": stop_s, "diagnostics": _diag_figures(windows),
            "joint_states": _arrival_figures(arrivals, args.duration)}


def _diag_figures(windows: list[dict[str, float]]) -> dict[str, float]:
    """Windows are 1 s each; percentiles cannot be merged, so report median and worst window."""
    if not windows:
        return {"windows": 0}
    col = {k: np.array([w.get(k, np.nan) for w in windows]) for k in windows[0]}
    ticks, span = col["ticks"].sum(), col["window_s"].sum()
    return {
        "windows": len(windows), "ticks": float(ticks), "span_s": float(span),
        "rate_hz": float(ticks / span),
        "period_p50_ms_median_window": float(np.median(col["period_p50_ms"])),
        "period_p99_ms_median_window": float(np.median(col["period_p99_ms"])),
        "period_p99_ms_worst_window": float(col["period_p99_ms"].max()),
        "period_max_ms": float(col["period_max_ms"].max()),
        "deadline_misses": float(col["deadline_misses"].sum()),
        "deadline_miss_pct": float(100.0 * col["deadline_misses"].sum() / max(ticks, 1)),
        "work_p50_us_median_window": float(np.median(col["work_p50_us"])),
        "work_p99_us_worst_window": float(col["work_p99_us"].max()),
        "real_time_factor_mean": float(np.mean(col["real_time_factor"])),
        "dropped_periods_total": float(col["dropped_periods"][-1]),
    }


def _arrival_figures(arrivals: list[tuple[float, float, float]], duration: float
                     ) -> dict[str, float]:
    if len(arrivals) < 2:
        return {"received": len(arrivals)}
    a = np.array(arrivals)
    intervals_ms = 1e3 * np.diff(a[:, 0])
    stamp_steps = np.rint(np.diff(a[:, 2]) / CONTROL_PERIOD)
    lag_ms = 1e3 * (a[:, 1] - a[:, 2])  # wall clock at arrival minus stamp
    return {
        "received": len(arrivals),
        "rate_hz": float((len(a) - 1) / (a[-1, 0] - a[0, 0])),
        "received_per_s": len(arrivals) / duration,
        "arrival_p50_ms": _pct(intervals_ms, 50), "arrival_p99_ms": _pct(intervals_ms, 99),
        "arrival_max_ms": float(intervals_ms.max()),
        "arrivals_over_2.5ms_pct": float(100.0 * np.mean(intervals_ms > GOAL_P99_MS)),
        "lost_stamps": float(np.clip(stamp_steps - 1, 0, None).sum()),
        "stamp_lag_p50_ms": _pct(lag_ms, 50), "stamp_lag_p99_ms": _pct(lag_ms, 99),
        "stamp_lag_max_ms": float(lag_ms.max()),
        "stamp_lag_growth_ms": float(lag_ms[-1] - lag_ms[0]),
    }


def print_table(res: dict[str, Any]) -> None:
    d, j, c = res["node"]["diagnostics"], res["node"]["joint_states"], res["in_process"]
    rows = [
        ("wam_sim loop (its /diagnostics)", "", ""),
        ("  rate [Hz]", f"{d['rate_hz']:.1f}", f">= {GOAL_RATE_HZ:g}"),
        ("  period p50 [ms] (median window)", f"{d['period_p50_ms_median_window']:.3f}", ""),
        ("  period p99 [ms] (median window)", f"{d['period_p99_ms_median_window']:.3f}",
         f"<= {GOAL_P99_MS:g}"),
        ("  period p99 [ms] (worst window)", f"{d['period_p99_ms_worst_window']:.3f}",
         f"<= {GOAL_P99_MS:g}"),
        ("  period max [ms]", f"{d['period_max_ms']:.2f}", ""),
        ("  deadline misses", f"{d['deadline_misses']:.0f} ({d['deadline_miss_pct']:.2f} %)",
         ""),
        ("  dropped periods", f"{d['dropped_periods_total']:.0f}", ""),
        ("  work p50 / p99 [µs]", f"{d['work_p50_us_median_window']:.0f} / "
         f"{d['work_p99_us_worst_window']:.0f}", ""),
        ("  real-time factor", f"{d['real_time_factor_mean']:.4f}", ""),
        ("joint_states seen by the bench", "", ""),
        ("  rate [Hz]", f"{j['rate_hz']:.1f}", ""),
        ("  arrival interval p50/p99/max [ms]",
         f"{j['arrival_p50_ms']:.3f} / {j['arrival_p99_ms']:.3f} / {j['arrival_max_ms']:.2f}",
         ""),
        ("  arrivals > 2.5 ms apart", f"{j['arrivals_over_2.5ms_pct']:.2f} %", ""),
        ("  lost stamps (gaps)", f"{j['lost_stamps']:.0f}", ""),
        ("  stamp lag p50/p99/max [ms]", f"{j['stamp_lag_p50_ms']:.2f} / "
         f"{j['stamp_lag_p99_ms']:.2f} / {j['stamp_lag_max_ms']:.2f}", ""),
        (f"one control period in-process ({c['model']}, {c['steps']} steps)", "p50 / p99 µs",
         ""),
    ]
    for key, label in (("hold_torque", "hold torque (gravity + damping)"),
                       ("physics_step", f"WamSim.step ({c['substeps_per_period']} sub-steps)"),
                       ("physics_period", "physics period (hold + step)"),
                       ("build_messages", "build messages"),
                       ("serialize_messages", "serialize messages (CDR)"),
                       ("period_work_total", "total")):
        rows.append((f"  {label}", f"{c[key]['p50_us']:.1f} / {c[key]['p99_us']:.1f}", ""))
    rows.append(("SIGTERM -> exit", f"{res['node']['sigterm_to_exit_s']:.3f} s, code "
                 f"{res['node']['exit_code']}", ""))
    width = max(len(r[0]) for r in rows)
    for name, value, goal in rows:
        print(f"{name:<{width}}  {value:>24}  {goal}")
    verdict = res["goals"]
    print(f"goals: rate {'met' if verdict['rate_met'] else 'MISSED'}, p99 period "
          f"{'met' if verdict['p99_met'] else 'MISSED'} (median window); load avg at start "
          f"{res['loadavg_start'][0]:.2f}, {os.cpu_count()} CPUs")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.duration <= 0 or args.steps <= 0:
        print("bench_sim: --duration and --steps must be > 0", file=sys.stderr)
        return 2
    res: dict[str, Any] = {"loadavg_start": list(os.getloadavg()), "cpus": os.cpu_count()}
    res["in_process"] = measure_in_process(args.model, args.steps)
    res["node"] = measure_node(args)
    d = res["node"]["diagnostics"]
    res["goals"] = {"rate_hz": GOAL_RATE_HZ, "p99_ms": GOAL_P99_MS,
                    "rate_met": bool(d.get("rate_hz", 0) >= GOAL_RATE_HZ),
                    "p99_met": bool(d.get("period_p99_ms_median_window", 1e9) <= GOAL_P99_MS)}
    print_table(res)
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
