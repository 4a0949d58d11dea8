"""Benchmark of ``mcap_recorder`` inside the full pipeline (not a test).

Starts ``fwgp_bringup figure_eight`` (which includes the recorder) in a private ROS_DOMAIN_ID,
lets it run for ``--duration`` s, stops it with SIGINT and then reports:

- messages lost per topic: every DDS publisher numbers its samples, the recorder stores that
  number as the MCAP message sequence, so on a topic with one publisher the lost messages
  between the first and the last recorded one are (last − first + 1) − recorded;
- the recorder's CPU share (% of one core) while the pipeline ran, next to every node's and
  the whole machine's.

    python bench/bench_recorder.py [--duration 30] [--json out.json]

Goals (issue 5): 0 lost on every topic; an early prototype measured ≈ 45 % of a core for 5 topics.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

from fwgp_ros.share import python_path_first

REPO = Path(__file__).resolve().parent.parent
TICK = os.sysconf("SC_CLK_TCK")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=30.0, help="measured seconds (30)")
    parser.add_argument("--warmup", type=float, default=5.0, help="s before measuring CPU (5)")
    parser.add_argument("--domain-id", type=int, default=201 + os.getpid() % 31,
                        help="ROS_DOMAIN_ID (default: 201..231 from the pid; tests use 100..199)")
    parser.add_argument("--keep", type=Path, help="keep the bag here (default: a temp folder)")
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    return parser.parse_args(argv)


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def machine_busy() -> tuple[float, float]:
    """(busy, total) jiffies of all cores since boot."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


def pipeline_children(parent: int) -> dict[str, int]:
    """node module -> pid of the bring-up's children."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == parent and b"-m" in cmd:
            found[cmd[cmd.index(b"-m") + 1].decode().rsplit(".", 1)[-1]] = int(entry.name)
    return found


def losses(bag: Path) -> dict[str, dict[str, Any]]:
    """Per topic: recorded messages, publishers, and lost ones from the sequence numbers."""
    mcap = next(bag.glob("*.mcap"))
    seqs: dict[str, list[int]] = {}
    with mcap.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            seqs.setdefault(channel.topic, []).append(message.sequence)
        offers = {c.topic: yaml.safe_load(c.metadata.get("offered_qos_profiles") or "[]")
                  for c in summary.channels.values()}
    out = {}
    for topic, s in sorted(seqs.items()):
        entry: dict[str, Any] = {"recorded": len(s), "publishers": len(offers.get(topic, []))}
        if entry["publishers"] == 1:
            entry["lost"] = max(s) - min(s) + 1 - len(set(s))
            entry["duplicates"] = len(s) - len(set(s))
        out[topic] = entry
    return out


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    bag = args.keep or work / "bag"
    params = yaml.safe_load((REPO / "config" / "figure_eight.yaml").read_text())
    params["/**/mcap_recorder"]["ros__parameters"]["output"] = str(bag)
    params_file = work / "params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    env = {**python_path_first(REPO), "ROS_DOMAIN_ID": str(args.domain_id),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    log = (work / "pipeline.log").open("w")
    proc = subprocess.Popen([sys.executable, "-m", "fwgp_ros.bringup", "figure_eight",
                             "--params", str(params_file)], env=env, stdout=log,
                            stderr=subprocess.STDOUT)
    try:
        time.sleep(args.warmup)
        nodes = pipeline_children(proc.pid)
        if "recorder_node" not in nodes:
            print(f"bench_recorder: pipeline did not start: {sorted(nodes)}; see {log.name}")
            return 1
        before = {n: cpu_seconds(p) for n, p in nodes.items()}
        busy0, total0 = machine_busy()
        started = time.monotonic()
        time.sleep(args.duration)
        elapsed = time.monotonic() - started
        cpu = {n: 100 * (cpu_seconds(p) - before[n]) / elapsed for n, p in nodes.items()}
        busy1, total1 = machine_busy()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        log.close()
    per_topic = losses(bag)
    figures = {
        "duration_s": elapsed, "domain_id": args.domain_id,
        "cpu_percent_of_one_core": cpu,
        "machine_busy_percent_of_all_cores": 100 * (busy1 - busy0) / max(total1 - total0, 1),
        "topics": per_topic, "bag": str(bag),
    }
    print(f"{'topic':<30} {'recorded':>9} {'pubs':>5} {'lost':>6}")
    for topic, e in per_topic.items():
        print(f"{topic:<30} {e['recorded']:9d} {e['publishers']:5d} {e.get('lost', '-'):>6}")
    print("CPU [% of one core] over "
          f"{elapsed:.1f} s: " + ", ".join(f"{n} {c:.1f}" for n, c in sorted(cpu.items())))
    print(f"machine: {figures['machine_busy_percent_of_all_cores']:.1f} % of all cores busy")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
