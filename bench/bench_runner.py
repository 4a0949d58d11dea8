"""Benchmark of the headless runner (``fwgp_experiment``'s loop; issue 16; not a test).

Experiment A's figure eight for ``--duration`` s of sim time per method and world, each run in
its own process: a 0.5 s run first (it loads the compiled kernels from their cache), then the
timed one. Prints × real time and, with ``--against REV``, the same runs of git revision REV
alternating with this tree's, their ratio (the median of each pair's), and whether the two
trees' traces are bit-identical (every column but the IK's own timing), so a speed-up that
changes a result shows. With ``--concurrent`` the two runs of a pair go at once, one a core:
the host's speed moves by up to 1.5 x within a minute, and two runs side by side in time meet
the same window, where runs one after the other may not.

    ./fwgp run bench.bench_runner --duration 60 --against HEAD~1 --repeat 7 --concurrent

Goals: FWGP >= 20 x real time, analytic >= 30 x.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from statistics import median
from typing import Any

REPO = Path(__file__).resolve().parent.parent
WARM_UP = 0.5  # s of sim time before the timed run


def one_run(tree: Path, method: str, world_name: str, duration: float) -> dict[str, Any]:
    """Time one run in this process, of ``tree``'s code (its process has it first on the path:
    imported before, the installed package would be measured whatever the tree)."""
    import fwgp_ros
    from fwgp_ros.experiments.experiment import build_loop, build_method, load_experiment
    from fwgp_ros.share import experiments_dir

    if not Path(fwgp_ros.__file__).resolve().is_relative_to(tree.resolve()):
        raise RuntimeError(f"measuring {fwgp_ros.__file__}, not the tree {tree}")

    exp = load_experiment(experiments_dir() / "figure_eight.yaml")
    world = next(w for w in exp.worlds if w.name == world_name)
    e = exp.in_world(world)
    build_loop(e, build_method(e, method), world).run(WARM_UP, e.commands)
    trace = build_loop(e, build_method(e, method), world).run(duration, e.commands)
    digest = hashlib.sha256()
    for key in sorted(trace.columns):
        if key != "ik_seconds":
            digest.update(key.encode() + trace.columns[key].tobytes())
    return {"wall_s": trace.wall_seconds, "rtf": duration / trace.wall_seconds,
            "digest": digest.hexdigest()[:16]}


def in_process(tree: Path, method: str, world: str, duration: float) -> dict[str, Any]:
    """One run in a process of its own, ``tree`` first on its path."""
    from fwgp_ros.share import python_path_first

    out = subprocess.run(
        [sys.executable, "-P", str(Path(__file__).resolve()), "--one", method, world,
         "--duration", str(duration), "--tree", str(tree)],
        check=True, capture_output=True, text=True, cwd=tree,
        env=python_path_first(tree))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="s of sim time per run")
    parser.add_argument("--methods", nargs="+", default=["fwgp", "analytic"])
    parser.add_argument("--worlds", nargs="+", default=["ideal", "realistic"])
    parser.add_argument("--against", metavar="REV", help="this tree vs git revision REV")
    parser.add_argument("--repeat", type=int, default=1, help="runs per variant")
    parser.add_argument("--concurrent", action="store_true",
                        help="with --against: each pair's two runs at once, one a core")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--one", nargs=2, metavar=("METHOD", "WORLD"), help=argparse.SUPPRESS)
    parser.add_argument("--tree", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one_run(args.tree, *args.one, args.duration)))
        return 0
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this": REPO}
        if args.against:  # not at the top: a --one run may be of a tree without it
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from bench_pipeline import checkout

            trees = {args.against: checkout(args.against, Path(tmp)), "this": REPO}
        for method in args.methods:
            for world in args.worlds:
                runs: dict[str, list[dict[str, Any]]] = {name: [] for name in trees}
                for _ in range(args.repeat):
                    with ThreadPoolExecutor(len(trees) if args.concurrent else 1) as pool:
                        done = pool.map(in_process, trees.values(), [method] * len(trees),
                                        [world] * len(trees), [args.duration] * len(trees))
                        for name, run in zip(trees, done):
                            runs[name].append(run)
                row = {name: {"rtf_median": median(r["rtf"] for r in rs),
                              "rtf": [round(r["rtf"], 2) for r in rs],
                              "digests": sorted({r["digest"] for r in rs})}
                       for name, rs in runs.items()}
                line = f"{method:9s} {world:10s}"
                for name, r in row.items():
                    line += f"  {name}: {r['rtf_median']:5.2f} x real time {r['rtf']}"
                if args.against:
                    pairs = [t["rtf"] / b["rtf"] for t, b in zip(runs["this"], runs[args.against])]
                    ratio = median(pairs)
                    same = row["this"]["digests"] == row[args.against]["digests"]
                    row["ratio"], row["pair_ratios"], row["identical"] = ratio, pairs, same
                    line += (f"  ratio {ratio:.2f} {[round(p, 2) for p in pairs]}  traces "
                             f"{'identical' if same else 'DIFFER'}")
                print(line, flush=True)
                results[f"{method}/{world}"] = row
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
