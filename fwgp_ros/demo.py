"""The README's main demo: start ``wam_sim`` as its own process and report what it achieves.

For now the arm holds its rest posture in real time; the learner, IK and controller join this
demo as they land.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.signals import SignalHandlerOptions

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_demo", description=__doc__)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds to run (10)")
    parser.add_argument("--config", type=Path, default=CONFIG_DIR / "figure_eight.yaml",
                        help="ROS parameter file for the nodes")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.duration <= 0:
        print("fwgp_demo: --duration must be > 0", file=sys.stderr)
        return 2
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_bridge.sim_node", "--ros-args", "--params-file",
         str(args.config)],
        env=os.environ.copy(),
    )
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fwgp_demo")
    figures: list[dict[str, str]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if "wam_sim" in status.name:
                figures.append({kv.key: kv.value for kv in status.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    stopped = False

    def stop(*_: object) -> None:
        nonlocal stopped
        stopped = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    start = time.monotonic()
    shown = 0
    try:
        while not stopped and time.monotonic() - start < args.duration:
            if sim.poll() is not None:
                print(f"fwgp_demo: wam_sim exited with code {sim.returncode}", file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.1)
            if len(figures) > shown:
                shown = len(figures)
                f = figures[-1]
                print(f"t={time.monotonic() - start:5.1f} s  wam_sim {float(f['rate_hz']):6.1f} Hz"
                      f"  p99 period {float(f['period_p99_ms']):5.2f} ms"
                      f"  misses {f['deadline_misses']:>4}  RTF {float(f['real_time_factor']):.3f}",
                      flush=True)
    finally:
        sim.send_signal(signal.SIGTERM)
        try:
            sim.wait(timeout=5)
        except subprocess.TimeoutExpired:
            sim.kill()
        node.destroy_node()
        rclpy.try_shutdown()
    if not figures:
        print("fwgp_demo: no diagnostics from wam_sim", file=sys.stderr)
        return 1
    rates = [float(f["rate_hz"]) for f in figures]
    print(f"summary: {len(figures)} windows, mean rate {sum(rates) / len(rates):.1f} Hz, "
          f"min {min(rates):.1f} Hz")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
