"""The headless runner: deterministic, its bags read back, bad configs refused before a run,
and the paper's ordering of the methods holds on a shortened experiment A."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fwgp_ros.experiments import experiment, outcomes
from fwgp_ros.experiments.experiment import (
    ExperimentError,
    build_loop,
    build_method,
    load_experiment,
)
from fwgp_ros.metrics import window_rmse
from fwgp_ros.provenance import code_revision
from fwgp_ros.share import experiments_dir

EXPERIMENT_DIR = experiments_dir()

# Headless, ideal world, 20-30 s: FWGP 3.2-9.1 mm over seeds 0-15 (seed 0: 3.2 mm), analytic
# 0.36 mm, LWPR 22 mm; the bound (seed 0 is run) is twice the worst seed's gap.
FWGP_OVER_ANALYTIC_BOUND = 0.018  # m


def short(name: str, duration: float) -> experiment.Experiment:
    exp = load_experiment(EXPERIMENT_DIR / f"{name}.yaml")
    return replace(exp, duration=duration, rmse_at=[t for t in exp.rmse_at if t <= duration])


def test_a_run_repeats_exactly_for_a_seed_and_differs_for_another() -> None:
    exp = short("figure_eight", 3.0)
    realistic = next(w for w in exp.worlds if w.name == "realistic")

    def trace(seed: int) -> np.ndarray:
        e = replace(exp, seed=seed)
        return build_loop(e, build_method(e, "fwgp"), realistic).run(e.duration, e.commands).q

    first, again, other = trace(1), trace(1), trace(2)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)


def test_the_bag_of_a_run_is_what_the_report_reads(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = experiment.main(["ball_slow", "--duration", "2", "--world", "realistic", "--quiet",
                            "-o", str(tmp_path)])
    assert code == 0
    out = tmp_path / "ball_slow"
    summary = (out / "summary.md").read_text()
    assert "fwgp/realistic" in summary and "ball" in summary
    assert json.loads((out / "summary.json").read_text())["code"] == code_revision()
    from fwgp_ros.experiments.report import main as report

    assert report([str(out / "fwgp_realistic"), "-o", str(tmp_path / "report"),
                   "--tracked", "ball", "--window", "1"]) == 0
    assert (tmp_path / "report" / "report.md").exists()
    # The same run again into the same folder is refused before it runs, not when its bag is
    # written after the run.
    summary_written = (out / "summary.json").stat().st_mtime_ns
    assert experiment.main(["ball_slow", "--duration", "2", "--world", "realistic", "--quiet",
                            "-o", str(tmp_path)]) == 2
    assert "fwgp_realistic already exists" in capsys.readouterr().err
    assert (out / "summary.json").stat().st_mtime_ns == summary_written


@pytest.mark.parametrize(("argv", "message"), [
    (["no_such_experiment"], "unknown experiment"),
    (["figure_eight", "--world", "moon"], "world(s) ['moon']"),
    (["figure_eight", "--duration", "-1"], "--duration must be > 0"),
    ([], "name an experiment"),
])
def test_bad_arguments_are_refused_before_anything_runs(argv, message, capsys,  # type: ignore[no-untyped-def]
                                                        tmp_path: Path) -> None:
    assert experiment.main([*argv, "-o", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(("change", "message"), [
    ("methods: [fwgp, rrt]", "unknown method(s) ['rrt']"),
    ("commands: [[0.0, '{shape: spiral}']]", "unknown shape"),
    ("duration: 0", "'duration' must be a number > 0"),
    ("worlds: [moon]", "unknown world 'moon'"),
    ("tracked: ball", "tracked 'ball' with model 'end_effector'"),
    ("colour: red", "unknown key(s) ['colour']"),
    ("seed: -1", "seed must be >= 0"),
    ("seed: abc", "invalid literal"),
    ("switch: -3", "switch must be in [0, duration)"),
    ("methods: []", "unknown method(s) none"),
    ("commands: [[abc, '{shape: star}']]", "could not convert"),
    ("commands: [[-1.0, '{shape: star}']]", "every command's time must be in [0, duration)"),
])
def test_a_bad_config_names_its_problem(change: str, message: str, tmp_path: Path) -> None:
    text = (EXPERIMENT_DIR / "figure_eight.yaml").read_text()
    key = change.split(":")[0]
    lines = [line for line in text.splitlines() if not line.startswith(f"{key}:")]
    if key == "commands":
        lines = [line for line in lines if not line.startswith("  - [")]
    config = tmp_path / "bad.yaml"
    config.write_text("\n".join(lines).replace("params: ..", f"params: {EXPERIMENT_DIR}/..")
                      .replace("figure_eight.yaml  #", "figure_eight.yaml\n#")
                      + f"\nworlds_file: {EXPERIMENT_DIR / 'worlds.yaml'}\n{change}\n")
    with pytest.raises(ExperimentError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):
        load_experiment(config)


def test_bad_node_parameters_are_refused_like_the_node_refuses_them(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("/**/ik_optimizer:\n  ros__parameters:\n    max_evals: -3\n")
    config = tmp_path / "exp.yaml"
    config.write_text(f"params: {params}\nworlds_file: {EXPERIMENT_DIR / 'worlds.yaml'}\n"
                      "duration: 1.0\n")
    with pytest.raises(ExperimentError, match="ik_optimizer: parameter 'max_evals' = -3"):
        load_experiment(config)


def test_fwgp_beats_lwpr_and_stays_near_the_analytic_baseline() -> None:
    """Shortened experiment A (30 s of the eight, ideal world): the paper's ordering."""
    exp = short("figure_eight", 30.0)
    ideal = next(w for w in exp.worlds if w.name == "ideal")
    last = {}
    for method in ("fwgp", "lwpr", "analytic"):
        trace = build_loop(exp, build_method(exp, method), ideal).run(exp.duration, exp.commands)
        assert not trace.diverged, f"{method}: {trace.diverged}"
        f = experiment.outcomes.summarise(exp, trace)
        last[method] = f["final_rmse_mm"] / 1e3
    print({k: f"{1e3 * v:.2f} mm" for k, v in last.items()})
    assert last["fwgp"] < last["lwpr"]
    assert last["fwgp"] - last["analytic"] < FWGP_OVER_ANALYTIC_BOUND


def test_a_world_may_set_node_parameters_and_they_are_validated(tmp_path: Path) -> None:
    exp = load_experiment(EXPERIMENT_DIR / "figure_eight.yaml")
    worlds = {w.name: w for w in exp.worlds}
    assert exp.in_world(worlds["realistic"]).params["lwpr_ik"]["velocity_filter_tau"] == 0.05
    assert exp.in_world(worlds["ideal"]).params["lwpr_ik"]["velocity_filter_tau"] == 0.0
    bad = tmp_path / "worlds.yaml"
    bad.write_text("ideal:\n  node_parameters:\n    lwpr_ik: {velocity_filter_tau: -1.0}\n")
    config = tmp_path / "exp.yaml"
    config.write_text(f"params: {EXPERIMENT_DIR / '..' / 'figure_eight.yaml'}\n"
                      f"worlds_file: {bad}\nduration: 1.0\n")
    with pytest.raises(ExperimentError, match="lwpr_ik: parameter 'velocity_filter_tau'"):
        load_experiment(config)


def test_an_experiment_sets_node_parameters_over_its_worlds(tmp_path: Path) -> None:
    """The ball's configs switch off the disturbance observer the realistic world adds."""
    for name in ("figure_eight", "ball_slow"):
        exp = load_experiment(EXPERIMENT_DIR / f"{name}.yaml")
        worlds = {w.name: w for w in exp.worlds}
        realistic = exp.in_world(worlds["realistic"]).params["torque_controller"]
        assert realistic["disturbance_time_constant"] == (0.05 if name == "figure_eight" else 0)
        assert exp.in_world(worlds["ideal"]).params["torque_controller"][
            "disturbance_time_constant"] == 0
    config = tmp_path / "exp.yaml"
    config.write_text(f"params: {EXPERIMENT_DIR / '..' / 'figure_eight.yaml'}\n"
                      f"worlds_file: {EXPERIMENT_DIR / 'worlds.yaml'}\nduration: 1.0\n"
                      "node_parameters: {torque_controller: {kp: [1.0]}}\n")
    with pytest.raises(ExperimentError, match="torque_controller: parameter 'kp'"):
        load_experiment(config)
    config.write_text(config.read_text().replace("torque_controller: {kp: [1.0]}",
                                                 "torque_control: {kp: [1.0]}"))
    with pytest.raises(ExperimentError, match=re.escape("unknown node(s) ['torque_control']")):
        load_experiment(config)


@pytest.mark.parametrize(("world", "message"), [
    ("joint_damping: [1, 2, 3]", "joint_damping must be 7 numbers"),
    ("mass_scale: [1, 1, 1, 0, 1, 1, 1]", "mass_scale must be 7 numbers"),
    ("measurement_noise_std: -1", "measurement_noise_std must be >= 0"),
    ("joint_dampin: [0, 0, 0, 0, 0, 0, 0]", "unknown key(s) ['joint_dampin']"),
    ("node_parameters: {ik_optimiser: {seed: 1}}", "unknown node(s) ['ik_optimiser']"),
])
def test_a_bad_world_names_its_problem(world: str, message: str, tmp_path: Path) -> None:
    worlds = tmp_path / "worlds.yaml"
    worlds.write_text(f"ideal:\n  {world}\n")
    config = tmp_path / "exp.yaml"
    config.write_text(f"params: {EXPERIMENT_DIR / '..' / 'figure_eight.yaml'}\n"
                      f"worlds_file: {worlds}\nduration: 1.0\n")
    with pytest.raises(ExperimentError, match=re.escape(message)):
        load_experiment(config)


def test_what_only_a_node_checks_is_refused_before_the_first_run(tmp_path: Path,
                                                                 capsys) -> None:  # type: ignore[no-untyped-def]
    params = tmp_path / "params.yaml"
    params.write_text("/**/ik_optimizer:\n  ros__parameters:\n    limit_margin: 5.0\n")
    config = tmp_path / "exp.yaml"
    config.write_text(f"params: {params}\nworlds_file: {EXPERIMENT_DIR / 'worlds.yaml'}\n"
                      "duration: 1.0\nmethods: [analytic, fwgp]\n")
    assert experiment.main([str(config), "-o", str(tmp_path / "out")]) == 2
    assert "fwgp in the ideal world" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# Experiment B, slow circle, 4 min, last turn: ideal seed 0, the one run here, 5.8 mm (seeds
# 0-7 in both worlds: 3.6-7.6 mm, docs/ball.md); learning each sample instead of the mean over
# the swing period it ended at 11.0 mm (seeds 0-7: 5.6-31.2 mm), and before the catch-up limit
# and lambda = 3e-4 every run at 255-354 mm.
BALL_SLOW_BOUND = 0.010  # m: half the target, so that a run learning the swing fails
STRING_LENGTH_TOLERANCE = 0.02  # m: the flange above the ball by the string's length


def test_fwgp_learns_the_slow_ball_circle_with_the_ball_hanging_below_the_flange() -> None:
    exp = load_experiment(EXPERIMENT_DIR / "ball_slow.yaml")
    ideal = next(w for w in exp.worlds if w.name == "ideal")
    f = experiment.run_figures(exp, "fwgp", ideal)
    last = f["rmse_at_mm"]["240"]
    e = f["end_effector"]
    print(f"ball RMSE over the last turn {last:.2f} mm; flange above the ball "
          f"{e['flange_height_m'] - e['ball_height_m']:.3f} m; basis {f['basis_final']}")
    assert not f["diverged"]
    assert last < 1e3 * BALL_SLOW_BOUND
    assert abs(e["flange_height_m"] - e["ball_height_m"] - 0.2) < STRING_LENGTH_TOLERANCE
    assert f["basis_final"] <= 25


def test_the_settling_time_is_judged_by_whole_cycles_not_by_where_a_cycle_ends() -> None:
    """A star's corners: 0.5 s of 12 mm in every 10 s cycle of 3 mm (a cycle's RMSE 3.9 mm)."""
    t = np.arange(0.0, 60.0, 0.002)
    corners = np.where(t % 10.0 > 9.5, 0.012, 0.003)
    transient = np.where(t < 20.0, 0.02, 0.0)  # 20 mm for the first 20 s after the switch
    err = np.hypot(corners, transient)
    settled = outcomes.settling_time(t, err, 0.0, 60.0, 10.0, 0.005)
    assert settled is not None and 20.0 < settled < 30.0  # within a cycle of its end
    assert outcomes.settling_time(t, corners, 0.0, 60.0, 10.0, 0.005) == 0.0
    assert outcomes.settling_time(t, corners, 0.0, 60.0, 10.0, 0.003) is None  # never below


PLAIN_LOOP_MM = {4.0: 0.126, 8.0: 0.031}  # a plain computed-torque loop, Kp 900 (issue's figures)


@pytest.mark.parametrize("period", sorted(PLAIN_LOOP_MM))
def test_the_loop_with_the_true_model_tracks_within_twice_a_plain_loop(period: float) -> None:
    """The analytic baseline (true kinematics and dynamics, ideal world) measures the loop
    itself: with each target's own velocity fed forward, not a low-passed estimate that trails
    it by 10 ms (1.10 and 0.28 mm before), it tracks the eight's third cycle within 2× of a
    plain single-process loop."""
    exp = load_experiment(EXPERIMENT_DIR / "figure_eight.yaml")
    world = exp.worlds[0]
    e = replace(exp.in_world(world), duration=3 * period,
                commands=[(0.0, f"{{shape: figure_eight, period: {period}}}")])
    trace = build_loop(e, build_method(e, "analytic"), world).run(
        e.duration, e.commands)
    t, err = outcomes.errors(trace)
    assert window_rmse(t, err, 2 * period, 3 * period) <= 2 * PLAIN_LOOP_MM[period] * 1e-3
