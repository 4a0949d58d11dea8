"""``fwgp_experiment``: run the paper's experiments headless, one process per run, no middleware.

An experiment config (``config/experiments/*.yaml``) names the node parameter file, the
trajectory commands and their times, the duration, the methods and the worlds. Every
(method, world) pair runs the same core objects the nodes run (:mod:`fwgp_ros.builders`),
built from the same parameter file, and writes a bag that ``fwgp_report`` reads; the runs'
figures go to ``summary.json`` and ``summary.md``. Everything is checked before the first run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fwgp_ros import builders
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.experiments import outcomes
from fwgp_ros.experiments.cases import Case, ExperimentError, load_cases
from fwgp_ros.experiments.closed_loop import ClosedLoop, Trace, World
from fwgp_ros.experiments.progress import Progress
from fwgp_ros.experiments.report import run_metrics
from fwgp_ros.experiments.run_data import load_run
from fwgp_ros.experiments.suite import run_suite
from fwgp_ros.experiments.trace_bag import write_trace_bag
from fwgp_ros.ik.base import IKMethod
from fwgp_ros.ik.fwgp import FwgpIK
from fwgp_ros.kinematics.wam_dh import JOINT_LOWER, JOINT_UPPER
from fwgp_ros.parameters import ParameterError, resolve
from fwgp_ros.provenance import code_revision
from fwgp_ros.ros.model_msg import model_to_msg
from fwgp_ros.schemas import params_of
from fwgp_ros.schemas.loop import LOOP_PARAMS
from fwgp_ros.schemas.trajectory_commander import shape_defaults
from fwgp_ros.share import DataNotFoundError, experiments_dir
from fwgp_ros.trajectories.commander import CommandError, TrajectoryCommander
from fwgp_ros.yaml_mapping import read_mapping
from sim_bridge.wam import WamSim, model_path

METHODS = {"fwgp": "ik_optimizer", "lwpr": "lwpr_ik", "analytic": "analytic_ik"}


@dataclass
class Experiment:
    name: str
    params: dict[str, dict[str, Any]]  # node name → its validated parameters
    duration: float
    commands: list[tuple[float, str]]
    methods: list[str]
    worlds: list[World]
    model: str = "end_effector"
    tracked: str = "end_effector"
    seed: int = 0
    window: float = 10.0  # s, RMSE window (one cycle of the path)
    rmse_at: list[float] = field(default_factory=list)  # window ends reported [s]
    switch: float | None = None  # s, the task switch whose recovery is measured
    cases: list[Case] = field(default_factory=list)  # a suite's paths (fwgp_ros.experiments.suite)
    # a suite's seeds per case and method: 0 … n − 1 (one count for all, or per method)
    seeds: int | dict[str, int] = 1
    # world name → node → its parameters there (the world's node_parameters applied)
    world_params: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)

    def seeds_of(self, method: str) -> int:
        return self.seeds[method] if isinstance(self.seeds, dict) else self.seeds

    def in_world(self, world: World) -> Experiment:
        """This experiment with the node parameters of ``world``."""
        return replace(self, params=self.world_params.get(world.name, self.params))


def node_parameters(path: Path) -> dict[str, dict[str, Any]]:
    """The ``ros__parameters`` of every node section of a parameter file, by node name."""
    raw = read_mapping(path, "a ROS 2 parameter file", ExperimentError)
    return {key.split("/")[-1]: (section or {}).get("ros__parameters", {})
            for key, section in raw.items() if isinstance(section, dict)}


WORLD_VECTORS = {"joint_damping": 0.0, "joint_friction": 0.0, "mass_scale": 1.0}


def load_worlds(path: Path) -> dict[str, tuple[World, dict[str, dict[str, Any]]]]:
    """Each world, with the node parameters a user of that robot would set differently."""
    raw = read_mapping(path, "a worlds file", ExperimentError)
    worlds = {}
    for name, w in raw.items():
        where = f"{path}: world {name!r}"
        w = w or {}
        if not isinstance(w, dict):
            raise ExperimentError(f"{where}: not a mapping")
        if unknown := sorted(set(w) - {"measurement_noise_std", "node_parameters",
                                       *WORLD_VECTORS}):
            raise ExperimentError(f"{where}: unknown key(s) {unknown}")
        noise = w.get("measurement_noise_std", 0.0)
        if not (isinstance(noise, int | float) and math.isfinite(noise) and noise >= 0):
            raise ExperimentError(f"{where}: measurement_noise_std must be >= 0, got {noise!r}")
        vectors = {}
        for key, default in WORLD_VECTORS.items():
            v = w.get(key, [default] * 7)
            ok = (isinstance(v, list) and len(v) == 7
                  and all(isinstance(x, int | float) and math.isfinite(x) for x in v))
            if not ok or min(v) < 0 or (key == "mass_scale" and min(v) <= 0):
                raise ExperimentError(f"{where}: {key} must be 7 numbers >= 0 (mass_scale > 0),"
                                      f" got {v!r}")
            vectors[key] = tuple(float(x) for x in v)
        overrides = w.get("node_parameters", {}) or {}
        if not isinstance(overrides, dict) or not all(isinstance(v, dict)
                                                      for v in overrides.values()):
            raise ExperimentError(f"{where}: node_parameters must map node names to mappings")
        worlds[name] = (World(name, float(noise), **vectors), overrides)
    return worlds


def _node_params(files: dict[str, dict[str, Any]], name: str) -> dict[str, Any]:
    """Validated like the node validates them (its schema in :mod:`fwgp_ros.schemas`)."""
    try:
        return resolve((*LOOP_PARAMS, *params_of(name)), files.get(name, {}), name)
    except ParameterError as exc:
        raise ExperimentError(str(exc)) from exc


def load_experiment(path: Path) -> Experiment:
    """The experiment in ``path``, checked; ExperimentError says what is wrong."""
    raw = read_mapping(path, "an experiment", ExperimentError)
    known = {"params", "worlds_file", "duration", "commands", "methods", "worlds", "model",
             "tracked", "seed", "window", "rmse_at", "switch", "description", "cases", "seeds",
             "node_parameters"}
    if unknown := sorted(set(raw) - known):
        raise ExperimentError(f"{path}: unknown key(s) {unknown}")
    try:
        return _experiment(path, raw)
    except (TypeError, ValueError) as exc:  # a value of the wrong kind somewhere
        if isinstance(exc, ExperimentError):
            raise
        raise ExperimentError(f"{path}: {exc}") from exc


def _experiment(path: Path, raw: dict[str, Any]) -> Experiment:
    files = node_parameters(path.parent / raw.get("params", "../figure_eight.yaml"))
    nodes = ("wam_sim", "torque_controller", "trajectory_commander", "forward_model_learner",
             *METHODS.values())
    own = _overrides(raw.get("node_parameters", {}), nodes, f"{path}: node_parameters")

    def layered(world: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """The parameter file, then what the world's user sets, then the experiment's own
        setup (a payload, say), validated like the node validates them."""
        changed = {n: {**files.get(n, {}), **world.get(n, {}), **own.get(n, {})} for n in nodes}
        return {n: _node_params(changed, n) for n in nodes}

    params = layered({})
    worlds = load_worlds(path.parent / raw.get("worlds_file", "worlds.yaml"))
    exp = Experiment(
        name=path.stem, params=params, duration=_number(raw, "duration", path),
        commands=[(float(at), str(text)) for at, text in raw.get("commands", [])],
        methods=list(raw.get("methods", ["fwgp"])),
        worlds=[], model=str(raw.get("model", "end_effector")),
        tracked=str(raw.get("tracked", "end_effector")), seed=int(raw.get("seed", 0)),
        window=float(raw.get("window", 10.0)),
        rmse_at=[float(x) for x in raw.get("rmse_at", [])],
        switch=float(raw["switch"]) if raw.get("switch") is not None else None,
        cases=load_cases(raw["cases"], path) if "cases" in raw else [],
        seeds=raw.get("seeds", 1))
    for name in raw.get("worlds", ["ideal"]):
        if name not in worlds:
            raise ExperimentError(f"{path}: unknown world {name!r}, expected one of "
                                  f"{sorted(worlds)}")
        world, overrides = worlds[name]
        exp.worlds.append(world)
        exp.world_params[name] = layered(_overrides(overrides, nodes, f"{path}: world {name!r}"))
    check(exp, path)
    return exp


def _overrides(raw: Any, nodes: tuple[str, ...], where: str) -> dict[str, dict[str, Any]]:
    """Node name → parameters, only for the nodes an experiment runs."""
    if not isinstance(raw, dict) or not all(isinstance(v, dict) for v in raw.values()):
        raise ExperimentError(f"{where}: node parameters must map node names to mappings")
    if bad := sorted(set(raw) - set(nodes)):
        raise ExperimentError(f"{where} sets parameters of unknown node(s) {bad}, expected "
                              f"some of {list(nodes)}")
    return raw


def _number(raw: dict[str, Any], key: str, path: Path) -> float:
    value = raw.get(key)
    if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise ExperimentError(f"{path}: '{key}' must be a number > 0, got {value!r}")
    return float(value)


def check(exp: Experiment, path: Path) -> None:
    """Everything a run could trip over, before the first one starts."""
    bad = [m for m in exp.methods if m not in METHODS]
    if bad or not exp.methods:
        raise ExperimentError(f"{path}: unknown method(s) {bad or 'none'}, expected some of "
                              f"{sorted(METHODS)}")
    if exp.seed < 0:
        raise ExperimentError(f"{path}: seed must be >= 0, got {exp.seed}")
    if exp.switch is not None and not 0 <= exp.switch < exp.duration:
        raise ExperimentError(f"{path}: switch must be in [0, duration), got {exp.switch}")
    if any(not 0 <= at < exp.duration for at, _ in exp.commands):
        raise ExperimentError(f"{path}: every command's time must be in [0, duration)")
    try:
        model_path(exp.model)
    except ValueError as exc:
        raise ExperimentError(f"{path}: {exc}") from exc
    if exp.tracked not in ("end_effector", "ball") or (exp.tracked == "ball"
                                                       and exp.model != "ball"):
        raise ExperimentError(f"{path}: tracked {exp.tracked!r} with model {exp.model!r}")
    if not exp.window > 0 or any(not 0 < t <= exp.duration for t in exp.rmse_at):
        raise ExperimentError(f"{path}: window must be > 0 and every rmse_at in (0, duration]")
    commander = TrajectoryCommander(np.array([0.55, 0.0, 0.25]),
                                    shape_defaults(exp.params["trajectory_commander"]))
    counts = exp.seeds.values() if isinstance(exp.seeds, dict) else [exp.seeds]
    if any(type(n) is not int or n < 1 for n in counts) or (
            isinstance(exp.seeds, dict) and set(exp.seeds) != set(exp.methods)):
        raise ExperimentError(f"{path}: seeds must be >= 1, one count or one per method "
                              f"{exp.methods}, got {exp.seeds!r}")
    for at, text in [*exp.commands, *((0.0, case.command) for case in exp.cases)]:
        try:
            commander.command(text, at)
        except CommandError as exc:
            raise ExperimentError(f"{path}: command {text!r} at {at} s: {exc}") from exc


def check_builds(exp: Experiment) -> None:
    """Build every run of ``exp`` once: what only a node's constructor checks (a kernel width of
    the wrong length, a margin leaving no joint range, a rate the physics cannot step) fails
    here, before the first run, instead of after earlier runs have finished."""
    for world in exp.worlds:
        e = exp.in_world(world)
        q0 = np.array(e.params["wam_sim"]["initial_positions"])
        if np.any(q0 < JOINT_LOWER) or np.any(q0 > JOINT_UPPER):
            raise ExperimentError(f"{exp.name}: wam_sim initial_positions outside the limits")
        for method in exp.methods:
            try:
                build_loop(e, build_method(e, method), world)
            except ValueError as exc:
                raise ExperimentError(f"{exp.name}: {method} in the {world.name} world: "
                                      f"{exc}") from exc


def build_method(exp: Experiment, method: str) -> IKMethod:
    """The method's core objects, built from its node's parameters as the node builds them."""
    p = {**exp.params[METHODS[method]], "seed": exp.seed}  # the run's seed seeds everything
    lower = JOINT_LOWER + p["limit_margin"]
    upper = JOINT_UPPER - p["limit_margin"]
    period = 1.0 / exp.params["wam_sim"]["rate_hz"]
    if method == "analytic":
        return builders.analytic_ik(p, lower, upper)
    if method == "lwpr":
        return builders.lwpr_ik(p, lower, upper)
    learner = exp.params["forward_model_learner"]
    return FwgpIK(builders.online_learner(learner, builders.sparse_gp(learner)),
                  builders.fwgp_solver(p, period, lower, upper), p["variance_penalty"])


def build_loop(exp: Experiment, method: IKMethod, world: World) -> ClosedLoop:
    sim_p, ctl = exp.params["wam_sim"], exp.params["torque_controller"]
    sim = WamSim(exp.model, 1.0 / sim_p["rate_hz"], np.array(sim_p["torque_limits"]),
                 np.array(world.joint_damping), np.array(world.joint_friction),
                 sim_p["string_damping"])
    sim.reset(np.array(sim_p["initial_positions"]))
    tracker = builders.joint_tracker(ctl, sim.control_period, np.array(world.mass_scale))
    loop = ClosedLoop(method, sim, tracker, TrajectoryCommander(
        np.zeros(3), shape_defaults(exp.params["trajectory_commander"])),
        exp.tracked, world.measurement_noise_std, exp.seed,
        exp.params["trajectory_commander"]["lookahead"], ctl["lockstep_pipelined"])
    loop.commander = TrajectoryCommander(loop.tracked_point(), loop.commander.defaults)
    return loop


def run_figures(exp: Experiment, method: str, world: World) -> dict[str, Any]:
    """One run's figures, without a bag (a suite's run)."""
    e = exp.in_world(world)
    trace = build_loop(e, build_method(e, method), world).run(e.duration, e.commands)
    return outcomes.summarise(e, trace)


@dataclass
class RunResult:
    method: str
    world: str
    trace: Trace
    bag: Path
    figures: dict[str, Any]


def run_one(exp: Experiment, method: str, world: World, out: Path, quiet: bool) -> RunResult:
    exp = exp.in_world(world)
    ik = build_method(exp, method)
    loop = build_loop(exp, ik, world)
    models: list[tuple[float, Any]] = []
    bar = Progress(f"{exp.name} {method} {world.name}", exp.duration, quiet)

    def progress(t: float, trace: Trace) -> None:
        if isinstance(ik, FwgpIK):
            models.append((t, model_to_msg(ik.learner.gp, t)))
        bar.update(t, trace)

    trace = loop.run(exp.duration, exp.commands, progress=progress)
    bar.done(trace)
    ball = None
    if exp.model == "ball":
        ball = trace.actual if exp.tracked == "ball" else None
    folder = run_folder(out, method, world)
    write_trace_bag(folder, trace, METHODS[method], models, ball)
    figures = outcomes.summarise(exp, trace)
    return RunResult(method, world.name, trace, folder, figures)


def run(exp: Experiment, out: Path, methods: list[str], worlds: list[World],
        quiet: bool = False) -> list[RunResult]:
    """Run each (method, world); the summary is rewritten after every run, so a sweep that is
    stopped keeps the figures of the runs it finished."""
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"experiment": exp.name, "code": code_revision(),
                               "duration_s": exp.duration,
                               "seed": exp.seed, "window_s": exp.window, "runs": {}}
    results = []
    for world in worlds:
        for method in methods:
            r = run_one(exp, method, world, out, quiet)
            results.append(r)
            # The bag must read back as a run: the report's own figure of it (its "final" is
            # the last commanded shape's last full period).
            metrics = run_metrics(load_run(BagReader(r.bag), f"{method}_{world.name}",
                                           exp.tracked), exp.window, None)
            summary["runs"][f"{method}/{world.name}"] = {
                **r.figures, "report_final_rmse_mm": metrics["final_rmse_mm"]}
            (out / "summary.json").write_text(json.dumps(summary, indent=2))
            (out / "summary.md").write_text(outcomes.markdown(summary))
    return results


def run_folder(out: Path, method: str, world: World) -> Path:
    """Where one run's bag goes."""
    return out / f"{method}_{world.name}"


def existing_bags(exp: Experiment, out: Path) -> list[Path]:
    """The run folders of ``exp`` already in ``out``: refused before a run, not after it."""
    folders = [run_folder(out, m, w) for w in exp.worlds for m in exp.methods]
    return [f for f in folders if f.exists()]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="fwgp_experiment", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiments", nargs="*",
                        help="names in the package's config/experiments, or paths to configs")
    parser.add_argument("--all", action="store_true", help="every experiment in the folder")
    parser.add_argument("--method", action="append", choices=sorted(METHODS),
                        help="only this method (repeatable; default: the config's)")
    parser.add_argument("--world", action="append",
                        help="only this world (repeatable; default: the config's)")
    parser.add_argument("--duration", type=float, help="override the duration [s]")
    parser.add_argument("--seed", type=int, help="override the seed")
    parser.add_argument("--seeds", type=int,
                        help="a suite: override its number of seeds (of every method)")
    parser.add_argument("--jobs", type=int, help="a suite: parallel runs (default: all cores)")
    parser.add_argument("--resume", action="store_true",
                        help="a suite: keep the runs of the output's summary.json that match "
                             "this configuration, run the rest")
    parser.add_argument("-o", "--output", type=Path, default=Path("fwgp_experiments"),
                        help="results folder; one subfolder per experiment")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def known_experiments() -> tuple[Path, list[str]]:
    """The package's experiment folder and the names in it; ExperimentError if none is found
    (an empty list would only say "expected one of []")."""
    try:
        folder = experiments_dir()
    except DataNotFoundError as exc:
        raise ExperimentError(str(exc)) from exc
    names = sorted(p.stem for p in folder.glob("*.yaml") if p.stem != "worlds")
    if not names:
        raise ExperimentError(f"no experiment configs in {folder}")
    return folder, names


def resolve_path(name: str) -> Path:
    path = Path(name)
    if path.suffix in (".yaml", ".yml") and path.exists():
        return path
    folder, known = known_experiments()
    candidate = folder / f"{name}.yaml"
    if candidate.exists():
        return candidate
    raise ExperimentError(f"unknown experiment {name!r} in {folder}, expected one of {known} or "
                          "a path")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    names = args.experiments
    try:
        if args.all:
            names = known_experiments()[1]
        if args.all and args.experiments:
            raise ExperimentError("name experiments or give --all, not both")
        if not names:
            raise ExperimentError("name an experiment, or --all")
        if args.jobs is not None and args.jobs < 1:
            raise ExperimentError(f"--jobs must be >= 1, got {args.jobs}")
        experiments = [load_experiment(resolve_path(n)) for n in names]
        for exp in experiments:
            if args.duration is not None:
                if not args.duration > 0:
                    raise ExperimentError(f"--duration must be > 0, got {args.duration}")
                exp.duration = args.duration
                exp.rmse_at = [t for t in exp.rmse_at if t <= args.duration]
            if args.seed is not None:
                if exp.cases:
                    raise ExperimentError(f"{exp.name}: a suite runs seeds 0 … n − 1 of every "
                                          "case: give --seeds N, not --seed")
                exp.seed = args.seed
            if args.seeds is not None:
                if not exp.cases or args.seeds < 1:
                    raise ExperimentError(f"{exp.name}: --seeds needs a suite and >= 1")
                exp.seeds = args.seeds
            if args.resume and not exp.cases:
                raise ExperimentError(f"{exp.name}: --resume needs a suite")
            if args.world:
                known = {w.name: w for w in exp.worlds}
                if bad := [w for w in args.world if w not in known]:
                    raise ExperimentError(f"{exp.name}: world(s) {bad} not in its config "
                                          f"{sorted(known)}")
                exp.worlds = [known[w] for w in args.world]
            if args.method:
                exp.methods = list(args.method)
                if isinstance(exp.seeds, dict) and (missing := [
                        m for m in exp.methods if m not in exp.seeds]):
                    raise ExperimentError(f"{exp.name}: its seeds name no count for "
                                          f"{missing}: give --seeds N")
            check_builds(exp)
            if not exp.cases and (taken := existing_bags(exp, args.output / exp.name)):
                raise ExperimentError(f"{exp.name}: {taken[0]} already exists (bags are never "
                                      "overwritten): remove it or choose another --output")
    except ExperimentError as exc:
        print(f"fwgp_experiment: {exc}", file=sys.stderr)
        return 2
    for exp in experiments:
        if exp.cases:
            run_suite(exp, args.output / exp.name, run_figures, args.jobs, args.resume)
            print(f"fwgp_experiment: {exp.name}: summary.md and rmse.png in "
                  f"{args.output / exp.name}")
            continue
        results = run(replace(exp), args.output / exp.name, exp.methods, exp.worlds, args.quiet)
        for r in results:
            print(outcomes.one_line(r.method, r.world, r.figures))
        print(f"fwgp_experiment: {exp.name}: bags and summary.md in {args.output / exp.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
