"""Pipeline benchmark: every node's loop figures, CPU share, input age and end-to-end latency.

Runs ``fwgp_bringup figure_eight`` (sim, learner, IK, controller, commander, recorder as
processes) in real time (or ``--lockstep``) and reads every node's /diagnostics and its /proc
CPU counters. Side by side, alternating ``--repeat`` times in one invocation:
``--compare loop`` (executor vs drain loop), ``--compare nice`` (all nodes at one priority vs
the pipeline's ``nice``), ``--compare composition`` (separate processes vs the ``fwgp_loop``
process: simulator, commander, IK and controller in one), ``--against REV`` (this tree vs git
revision REV).

    ./fwgp run bench.bench_pipeline --quick              # 10 s
    ./fwgp run bench.bench_pipeline --lockstep --against HEAD~1 --repeat 3 --json out.json
    ./fwgp run bench.bench_pipeline --compare composition --repeat 3   # issue 17's targets
    ./fwgp run bench.bench_pipeline --composed --against HEAD~1 --repeat 3
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.signals import SignalHandlerOptions

from fwgp_ros.bringup import Pipeline, load_pipeline
from fwgp_ros.share import python_path_first, udp_loopback_env

WARMUP = 5.0  # s: skip start-up (model files, discovery, lockstep: the loop closing)
TICKS = os.sysconf("SC_CLK_TCK")
LOOP_NODES = ("wam_sim", "forward_model_learner", "ik_optimizer", "torque_controller",
              "trajectory_commander")
REPO = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Variant:
    label: str
    loop: str = "drain"
    nice: bool = True  # the pipeline's per-node priorities
    tree: Path = REPO  # source tree the nodes run from
    env: tuple[tuple[str, str], ...] = ()  # extra environment of every node
    params: tuple[tuple[str, str], ...] = ()  # (node, "name:=value") overrides
    composed: bool = False  # simulator, commander, IK and controller in one fwgp_loop process


COMPARISONS = {
    "loop": (Variant("executor", loop="executor"), Variant("drain")),
    "nice": (Variant("equal", nice=False), Variant("nice")),
    "publication": (Variant("synchronous"), Variant(
        "asynchronous", env=(("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS"),))),
    "transport": (Variant("shm"), Variant("udp", env=tuple(udp_loopback_env().items()))),
    "pipelining": (Variant("sequential"), Variant(
        "pipelined", params=(("torque_controller", "lockstep_pipelined:=true"),))),
    "clock": (Variant("clock_500Hz", params=(("wam_sim", "clock_period:=0.0"),)),
              Variant("clock_100Hz")),
    "model_rate": (Variant("model_50Hz"), Variant(
        "model_10Hz", params=(("forward_model_learner", "model_publish_period:=0.1"),))),
    "composition": (Variant("separate"), Variant("composed", composed=True)),
}


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def run_variant(variant: Variant, duration: float, lockstep: bool, domain: int) -> dict:
    """Figures per node for one run of the pipeline."""
    with tempfile.TemporaryDirectory() as tmp:
        overrides = {n: [f"loop:={variant.loop}"] for n in LOOP_NODES}
        overrides["mcap_recorder"] = [f"output:={Path(tmp) / 'bag'}"]
        for node, override in variant.params:
            overrides[node].append(override)
        specs = load_pipeline("figure_eight", config=variant.tree / "config" / "pipelines.yaml",
                              lockstep=lockstep, overrides=overrides, composed=variant.composed)
        if not variant.nice:
            specs = [dataclasses.replace(s, nice=0) for s in specs]
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
               "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **dict(variant.env)}
        if variant.tree != REPO:
            env = python_path_first(variant.tree, env)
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
        with (open(os.devnull, "w") as sink,
              Pipeline(specs, env=env, out=sink, cwd=variant.tree) as pipeline):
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
    # per node (its diagnostics) and per process (its CPU): fwgp_loop holds several nodes
    return {name: summarize(windows.get(name, []), cpu.get(name, float("nan")))
            for name in sorted(set(cpu) | (set(windows) & set(LOOP_NODES)))}


def summarize(windows: list[dict[str, str]], cpu: float) -> dict[str, float]:
    """One node's figures over its 1-s diagnostics windows: rates and p50s are medians over
    the windows, p99s and maxima the worst window's (the windows hold no raw samples); a p99
    also as the median window's (``…_p99_typical_ms``: a second without a host stall)."""
    def values(key: str) -> np.ndarray:
        return np.array([float(w[key]) for w in windows if key in w] or [np.nan])

    ticks = values("ticks").sum()
    out = {
        "rate_hz": float(np.median(values("rate_hz"))),
        "period_p50_ms": float(np.median(values("period_p50_ms"))),
        "period_p99_ms": float(np.max(values("period_p99_ms"))),
        "period_max_ms": float(np.max(values("period_max_ms"))),
        "miss_pct": float(100 * values("deadline_misses").sum() / max(ticks, 1)),
        "cpu_pct": 100 * cpu,
    }
    keys = set().union(*windows) if windows else set()
    for key in sorted(keys):
        if key.endswith(("_p50_ms", "_p50_us")) and not key.startswith("period"):
            out[key] = float(np.median(values(key)))
        elif key.endswith(("_p99_ms", "_max_ms")) and not key.startswith("period"):
            out[key] = float(np.max(values(key)))
            if key.endswith("_p99_ms"):
                out[key.replace("_p99_ms", "_p99_typical_ms")] = float(np.median(values(key)))
    if "sequence_gaps" in keys:
        out["recorder_lost"] = float(windows[-1]["sequence_gaps"])
    if "real_time_factor" in keys:
        out["real_time_factor"] = float(np.median(values("real_time_factor")))
    return out


MAIN_COLUMNS = ("rate_hz", "period_p50_ms", "period_p99_ms", "period_max_ms", "miss_pct",
                "cpu_pct", "input_age_p50_ms", "input_age_p99_ms")


def print_table(title: str, figures: dict[str, dict]) -> None:
    print(f"\n{title}")
    print(f"{'node':<22} {'Hz':>6} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'miss %':>7} "
          f"{'CPU %':>6} {'age p50':>7} {'age p99':>7}  other")
    for name, f in figures.items():
        other = "  ".join(f"{k}={v:.3g}" for k, v in f.items() if k not in MAIN_COLUMNS)
        print(f"{name:<22} {f['rate_hz']:6.1f} {f['period_p50_ms']:7.2f} {f['period_p99_ms']:7.2f}"
              f" {f['period_max_ms']:7.1f} {f['miss_pct']:7.2f} {f['cpu_pct']:6.1f}"
              f" {f.get('input_age_p50_ms', np.nan):7.2f} {f.get('input_age_p99_ms', np.nan):7.2f}"
              f"  {other}")
    total = 100 * total_cpu(figures)
    print(f"{'total CPU':<22} {total:.0f} % of one core ({total / 100:.2f} of 2 cores)")


def total_cpu(figures: dict[str, dict]) -> float:
    """Cores, over the processes (a node inside fwgp_loop has no CPU figure of its own)."""
    return float(np.nansum([f["cpu_pct"] for f in figures.values()])) / 100


def print_ratios(base: Variant, new: Variant, runs: dict[str, list[dict]]) -> None:
    """Ratios new / base, per repetition (each pair ran back to back)."""
    print(f"\nratio {new.label} / {base.label}, per pair of runs")
    for a, b in zip(runs[base.label], runs[new.label], strict=True):
        parts = [f"cores {total_cpu(a):.2f} → {total_cpu(b):.2f}"]
        for label, key in (("", "state_to_torque_p99_ms"),
                           (" (typical second)", "state_to_torque_p99_typical_ms")):
            latency = [f.get("torque_controller", {}).get(key) for f in (a, b)]
            if None not in latency:
                parts.append(f"state→torque p99{label} {latency[0]:.2f} → {latency[1]:.2f} ms")
        if "real_time_factor" in b.get("wam_sim", {}):
            rtf_a, rtf_b = (f["wam_sim"]["real_time_factor"] for f in (a, b))
            parts.append(f"RTF {rtf_a:.3f} → {rtf_b:.3f} ({rtf_b / rtf_a:.2f})")
        parts.append("miss % " + " ".join(
            f"{name.split('_')[0]} {a[name]['miss_pct']:.2f}→{b[name]['miss_pct']:.2f}"
            for name in b if name in a and name in LOOP_NODES))
        print("  " + "  ".join(parts))


def print_targets(figures: dict[str, dict], lockstep: bool) -> None:
    """Issue 17's targets for the composed loop, met or not, in this run."""
    loop = [figures[n] for n in LOOP_NODES if n in figures]
    if lockstep:
        rtf = figures["wam_sim"].get("real_time_factor", float("nan"))
        checks = [(f"real-time factor {rtf:.2f} ≥ 3", rtf >= 3)]
    else:
        rate = float(np.min([f["rate_hz"] for f in loop]))  # nan (no reports) fails
        miss = float(np.max([f["miss_pct"] for f in loop]))
        p99 = figures["torque_controller"].get("state_to_torque_p99_ms", float("nan"))
        cores = total_cpu(figures)
        checks = [(f"every loop node, learner too, ≥ 499.9 Hz (lowest {rate:.1f})",
                   rate >= 499.9),
                  (f"misses ≤ 0.1 % (worst {miss:.2f} %)", miss <= 0.1),
                  (f"state → torque p99 ≤ 2 ms ({p99:.2f})", p99 <= 2.0),
                  (f"≤ 1.2 cores ({cores:.2f})", cores <= 1.2)]
    print("targets: " + "; ".join(f"{text} {'yes' if ok else 'NO'}" for text, ok in checks))


def checkout(rev: str, into: Path) -> Path:
    """The tree of git revision ``rev`` under ``into`` (no worktree bookkeeping)."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def compile_kernels(tree: Path) -> Path:
    """Fill the compile cache for ``tree``'s kernels (keyed by their files' paths): else each
    node of the first run compiles them at once, ~30 s of both cores, and that run measures
    the compiler (1.98 cores, the IK silent), not the pipeline."""
    subprocess.run([sys.executable, "-P", "-c", "from fwgp_ros.warm_up import warm_up; warm_up()"],
                   check=True, cwd=tree, env=python_path_first(tree))
    return tree


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--quick", action="store_true", help="10 s")
    parser.add_argument("--compare", choices=sorted(COMPARISONS))
    parser.add_argument("--against", metavar="REV", help="this tree vs git revision REV")
    parser.add_argument("--repeat", type=int, default=1, help="pairs of side-by-side runs")
    parser.add_argument("--lockstep", action="store_true")
    parser.add_argument("--composed", action="store_true",
                        help="with --against or alone: the fwgp_loop process")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    duration = 10.0 if args.quick else args.duration
    with tempfile.TemporaryDirectory() as tmp:
        if args.against:
            variants: tuple[Variant, ...] = (
                Variant(args.against, tree=compile_kernels(checkout(args.against, Path(tmp))),
                        composed=args.composed),
                Variant("this", composed=args.composed))
        elif args.compare:
            variants = COMPARISONS[args.compare]
        else:
            variants = (Variant("drain", composed=args.composed),)
        runs: dict[str, list[dict]] = {v.label: [] for v in variants}
        mode = "lockstep" if args.lockstep else "realtime"
        for repetition in range(args.repeat if len(variants) > 1 else 1):
            for i, variant in enumerate(variants):
                figures = run_variant(variant, duration, args.lockstep, 210 + i)
                runs[variant.label].append(figures)
                print_table(f"{variant.label}, {mode}, {duration:g} s, run {repetition + 1}",
                            figures)
                if variant.composed:
                    print_targets(figures, args.lockstep)
    if len(variants) == 2:
        print_ratios(*variants, runs)
    if args.json:
        args.json.write_text(json.dumps(runs, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
