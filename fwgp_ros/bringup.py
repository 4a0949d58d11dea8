"""``fwgp_bringup``: start a named pipeline as separate OS processes, without ROS launch.

Each node's output is prefixed with its name. Ctrl-C or SIGTERM stops all of them; when one
dies the others are stopped too and the bring-up says which one and why. Children are tied to
the bring-up with PR_SET_PDEATHSIG, so even a SIGKILLed bring-up leaves no orphan.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import selectors
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from fwgp_ros.executables import COMPOSABLE, EXECUTABLES
from fwgp_ros.share import DataNotFoundError, config_dir
from fwgp_ros.signals import stop_on_signals
from fwgp_ros.yaml_mapping import read_mapping

PR_SET_PDEATHSIG = 1
# Started first, each waited for until it prints its first line, so that it looks for topics
# from the moment the loop's nodes create them: in lockstep a bag holds the run from t = 0 (time
# starts once the whole loop is up), in realtime from about 0.2 s after the simulator's start,
# before the commander's first point (measured on a quiet 2-core machine; a loaded one
# discovers later). Started with the rest, a recorder niced on two busy cores lost seconds.
RECORDERS = ("mcap_recorder",)
READY_TIMEOUT = 60.0  # s


class BringupError(ValueError):
    """The pipeline cannot be started as asked."""


def _die_with_parent() -> None:
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _child_setup(nice: int) -> Callable[[], None]:
    def setup() -> None:
        _die_with_parent()
        os.nice(nice)
    return setup


def signal_name(returncode: int) -> str:
    if returncode < 0:
        return f"killed by {signal.Signals(-returncode).name}"
    return f"exited with code {returncode}"


@dataclass
class NodeSpec:
    executable: str
    arguments: list[str]
    nice: int = 0  # scheduling priority: nodes off the control loop's critical path yield

    def argv(self) -> list[str]:
        """``python -P -m``: without the working directory on the import path, so that no file
        there can stand in for a module the node imports."""
        return [sys.executable, "-P", "-m", EXECUTABLES[self.executable], *self.arguments]


COMPOSED_LOOP = "fwgp_loop"  # the executable that runs the composable nodes in one process


def default_pipelines() -> Path:
    """The package's pipelines.yaml, source or installed; BringupError if it cannot be found."""
    try:
        return config_dir() / "pipelines.yaml"
    except DataNotFoundError as exc:
        raise BringupError(str(exc)) from exc


def pipeline_names(config: Path | None = None) -> list[str]:
    """The pipelines ``config`` (default: the package's pipelines.yaml) defines."""
    return sorted(read_mapping(config or default_pipelines(), "a pipelines file", BringupError))


def load_pipeline(
    name: str,
    config: Path | None = None,
    namespace: str = "",
    lockstep: bool = False,
    params_file: Path | None = None,
    overrides: dict[str, list[str]] | None = None,
    composed: bool = False,
) -> list[NodeSpec]:
    """The nodes of pipeline ``name`` with their ROS arguments; BringupError if malformed.
    ``config`` defaults to the package's pipelines.yaml (:mod:`fwgp_ros.share`). ``composed``:
    its composable nodes (simulator, commander, IK, controller) run as one ``fwgp_loop``
    process, the others (learner, recorder) as their own."""
    config = config or default_pipelines()
    pipelines = read_mapping(config, "a pipelines file", BringupError)
    if name not in pipelines:
        raise BringupError(f"unknown pipeline {name!r} in {config}; known: {sorted(pipelines)}")
    entry = pipelines[name]
    nodes = entry.get("nodes") if isinstance(entry, dict) else None
    if not isinstance(nodes, list) or not nodes:
        raise BringupError(f"pipeline {name!r} must list its 'nodes'")
    unknown = [n for n in nodes if n not in EXECUTABLES]
    if unknown:
        raise BringupError(f"pipeline {name!r} names unknown executables {unknown}")
    nice = entry.get("nice", {})
    if not isinstance(nice, dict) or any(
            n not in nodes or not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= 19
            for n, v in nice.items()):
        raise BringupError(f"pipeline {name!r}: 'nice' must map its nodes to integers 0…19")
    parameters = entry.get("parameters", {})
    if not isinstance(parameters, dict) or any(
            n not in nodes or not isinstance(v, dict)
            or any(isinstance(x, dict) for x in v.values()) for n, v in parameters.items()):
        raise BringupError(f"pipeline {name!r}: 'parameters' must map its nodes to mappings of "
                           "parameter values")
    params = params_file or (config.parent / entry["params"] if "params" in entry else None)
    if params is not None and not params.is_file():
        raise BringupError(f"parameter file {params} does not exist")
    ros_args = ["--ros-args"]
    if namespace.strip("/"):  # rcl takes only an absolute namespace ("robot1" is refused)
        ros_args += ["-r", f"__ns:=/{namespace.strip('/')}"]
    if params is not None:
        ros_args += ["--params-file", str(params)]
    settings = {node: [*([lockstep_override(node)] if lockstep else []),
                       *(f"{k}:={_yaml_value(v)}" for k, v in parameters.get(node, {}).items()),
                       *(overrides or {}).get(node, [])] for node in nodes}
    in_loop = [n for n in nodes if composed and n in COMPOSABLE]
    if in_loop and "wam_sim" not in in_loop:
        raise BringupError(f"pipeline {name!r}: a composed loop needs wam_sim")
    specs = []
    for node in nodes:
        if node not in in_loop:
            args = [*ros_args, *(a for setting in settings[node] for a in ("-p", setting))]
            specs.append(NodeSpec(node, args, nice.get(node, 0)))
        elif node == "wam_sim":  # the loop process takes the simulator's place
            # rcl's -p would set a parameter of every node in the process: one node's each
            per_node = [a for n in in_loop for setting in settings[n]
                        for a in ("--param", f"{n}:{setting.replace(':=', '=', 1)}")]
            specs.append(NodeSpec(COMPOSED_LOOP, ["--nodes", ",".join(in_loop), *per_node,
                                                *ros_args], min(nice.get(n, 0) for n in in_loop)))
    return specs


def lockstep_override(executable: str) -> str:
    """What ``--lockstep`` sets on a node: the simulator steps in lockstep, every other node
    runs on its /clock."""
    return "mode:=lockstep" if executable == "wam_sim" else "use_sim_time:=true"


def _yaml_value(value: Any) -> str:
    """``value`` as the YAML that ``-p name:=value`` reads back as the same type: JSON, so a
    string stays a string even when it looks like a number or a mapping."""
    return json.dumps(value)


@dataclass
class Pipeline:
    """Running processes of one pipeline; use as a context manager so they always stop."""

    specs: list[NodeSpec]
    env: dict[str, str] | None = None
    out: IO[str] = sys.stdout
    cwd: Path | None = None  # where the nodes run (relative output paths start there)
    procs: dict[str, subprocess.Popen[str]] = field(default_factory=dict)
    _threads: list[threading.Thread] = field(default_factory=list)

    def start(self) -> None:
        """Fork every node, a recorder first, then start the log relays: a fork with
        ``preexec_fn`` must not happen while this process runs other threads of its own."""
        width = max(len(s.executable) for s in self.specs)
        first = [s for s in self.specs if s.executable in RECORDERS]
        for spec in first + [s for s in self.specs if s not in first]:
            proc = subprocess.Popen(
                spec.argv(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                env=self.env, cwd=self.cwd, preexec_fn=_child_setup(spec.nice), bufsize=1,
                process_group=0,  # Ctrl-C reaches the bring-up only; it stops the nodes
            )
            self.procs[spec.executable] = proc
            if spec in first:
                self._await_first_line(proc, f"[{spec.executable:<{width}}] ")
        for name, proc in self.procs.items():
            prefix = f"[{name:<{width}}] "
            thread = threading.Thread(target=self._relay, args=(proc, prefix), daemon=True)
            thread.start()
            self._threads.append(thread)

    def _await_first_line(self, proc: subprocess.Popen[str], prefix: str) -> None:
        """Wait (at most READY_TIMEOUT) for the process's first line, which a recorder prints
        once its bag is open, so that the bag holds the run from its start."""
        assert proc.stdout is not None
        with selectors.DefaultSelector() as selector:
            selector.register(proc.stdout, selectors.EVENT_READ)
            if selector.select(READY_TIMEOUT):
                self.out.write(prefix + proc.stdout.readline())
                self.out.flush()

    def _relay(self, proc: subprocess.Popen[str], prefix: str) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            self.out.write(prefix + line)
            self.out.flush()

    def exited(self) -> dict[str, int]:
        """Return codes of the nodes that have exited."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def dead(self) -> tuple[str, int] | None:
        """(name, return code) of the first node that has exited, if any."""
        return next(iter(self.exited().items()), None)

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM every live node, SIGKILL what is still there after ``timeout`` seconds."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for name, proc in self.procs.items():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.out.write(f"[bringup] {name} ignored SIGTERM for {timeout} s: SIGKILL\n")
                proc.kill()
                proc.wait()
        for thread in self._threads:
            thread.join(timeout=1.0)

    def __enter__(self) -> Pipeline:
        self.start()
        return self

    def __exit__(self, *_: Any) -> None:
        self.stop()


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_bringup", description=__doc__.splitlines()[0])
    parser.add_argument("pipeline", help="pipeline name in the pipelines file")
    parser.add_argument("--pipelines", type=Path,
                        help="pipelines file (default: config/pipelines.yaml of the package)")
    parser.add_argument("--params", type=Path, help="parameter file instead of the pipeline's")
    parser.add_argument("--namespace", default="", help="ROS namespace (one per robot)")
    parser.add_argument("--lockstep", action="store_true",
                        help="sim in lockstep, the other nodes on /clock")
    parser.add_argument("--composed", action="store_true",
                        help="simulator, commander, IK and controller in one fwgp_loop process")
    parser.add_argument("--duration", type=float, default=0.0, help="stop after S s (0: never)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        specs = load_pipeline(args.pipeline, args.pipelines, args.namespace, args.lockstep,
                              args.params, composed=args.composed)
    except BringupError as exc:
        print(f"fwgp_bringup: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    pipeline = Pipeline(specs, env=os.environ.copy())
    print(f"[bringup] starting {', '.join(s.executable for s in specs)}", flush=True)
    started = time.monotonic()
    code = 0
    with pipeline:
        while not stop.wait(0.1):
            dead = pipeline.dead()
            if dead is not None:
                name, rc = dead
                print(f"[bringup] {name} {signal_name(rc)}: stopping the pipeline", flush=True)
                code = 1
                break
            if args.duration and time.monotonic() - started >= args.duration:
                break
    print("[bringup] all nodes stopped", flush=True)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
