"""The generalisation suite: the runner's suites, and FWGP on paths it was not tuned on
(docs/generalisation.md)."""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest

from fwgp_ros import provenance
from fwgp_ros.experiments import experiment, suite
from fwgp_ros.experiments.cases import Case
from fwgp_ros.experiments.experiment import load_experiment, run_figures
from fwgp_ros.experiments.suite import case_experiment
from fwgp_ros.provenance import code_revision
from fwgp_ros.share import SOURCE_ROOT, experiments_dir

EXPERIMENT_DIR = experiments_dir()

SUITE = EXPERIMENT_DIR / "generalisation.yaml"
# The three cases an earlier release lost for good in the ideal world (202, 168 and 170 mm at
# 20 s), run for their first 20 s, seed 0 (8.6, 8.7 and 10.4 mm; docs/results/generalisation.json).
# Over the suite's 8 seeds, both worlds, they span 3.1-17.5, 1.7-10.9 and 9.9-67.1 mm (the
# ideal world, which this test runs: 3.1-9.9, 3.7-9.3 and 10.4-67.1): each bound lies above
# its case's worst seed, so another CPU's round-off, which moves a run like another seed, stays
# inside it, and below half the lost figure, so a case lost again fails.
REGRESSION_BOUNDS_MM = {"eight_xz_right": 60.0, "eight_xz_small_fast": 40.0,
                        "circle_xz_far": 80.0}


def tiny_suite(path: Path, body: str) -> Path:
    """A suite config in ``path`` with the package's node parameters and worlds."""
    path.write_text(f"params: {EXPERIMENT_DIR.parent / 'figure_eight.yaml'}\n"
                    f"worlds_file: {EXPERIMENT_DIR / 'worlds.yaml'}\n" + body)
    return path


def test_a_suite_runs_every_case_and_seed_and_writes_its_table_and_plot(tmp_path: Path) -> None:
    config = tiny_suite(
        tmp_path / "tiny.yaml",
        "duration: 2.0\nrmse_at: [2.0]\nmethods: [fwgp, analytic]\nworlds: [ideal]\nseeds: 2\n"
        "cases:\n  a: '{shape: circle, radius: 0.05, period: 1.0}'\n"
        "  b: '{shape: figure_eight, size: [0.1, 0.1], plane: xz, period: 2.0}'\n")
    assert experiment.main([str(config), "-o", str(tmp_path), "--quiet", "--jobs", "2"]) == 0
    summary = json.loads((tmp_path / "tiny" / "summary.json").read_text())
    runs = {(r["case"], r["seed"], r["method"]) for r in summary["runs"]}
    assert runs == {(c, s, m) for c in "ab" for s in (0, 1) for m in ("fwgp", "analytic")}
    assert summary["planned_runs"] == len(summary["runs"]) == 8  # written as each finished
    assert [(r["case"], r["seed"]) for r in summary["runs"]][::2] == [
        ("a", 0), ("a", 1), ("b", 0), ("b", 1)]  # then put in the planned order
    assert experiment.main([str(config), "-o", str(tmp_path / "x"), "--jobs", "0"]) == 2
    assert summary["cases"]["a"]["window_s"] == 1.0  # each case's window is its own period
    table = (tmp_path / "tiny" / "summary.md").read_text()
    assert "| a | 1 |" in table and "| b | 2 |" in table
    assert (tmp_path / "tiny" / "rmse.png").stat().st_size > 10_000


def test_a_resumed_suite_runs_only_what_is_missing_or_configured_otherwise(
        tmp_path: Path) -> None:
    def config(period: float) -> Path:
        return tiny_suite(
            tmp_path / "tiny.yaml",
            "duration: 1.0\nrmse_at: [1.0]\nmethods: [analytic, fwgp]\nworlds: [ideal]\n"
            "seeds: {analytic: 2, fwgp: 1}\n"
            f"cases:\n  a: '{{shape: circle, radius: 0.05, period: {period}}}'\n"
            "  b: '{shape: circle, radius: 0.05, period: 0.5}'\n")

    def runs() -> list[dict]:
        return json.loads((tmp_path / "tiny" / "summary.json").read_text())["runs"]

    def figures(found: list[dict]) -> list[tuple]:  # not the wall-clock ones
        return [(r["case"], r["seed"], r["method"], r["fingerprint"], r["rmse_at_mm"])
                for r in found]

    args = ["-o", str(tmp_path), "--quiet", "--jobs", "1"]
    assert experiment.main([str(config(1.0)), *args]) == 0
    first = runs()
    assert [(r["case"], r["seed"], r["method"]) for r in first] == [
        (c, s, m) for c in "ab" for s, m in ((0, "analytic"), (0, "fwgp"), (1, "analytic"))]
    # a stopped suite: drop one run and mark another as made with another configuration
    kept = {"fingerprint": "0" * 16, **{k: v for k, v in first[1].items() if k != "fingerprint"}}
    (tmp_path / "tiny" / "summary.json").write_text(json.dumps(
        {"runs": [first[0], {**kept, "rmse_at_mm": {"1": -1.0}}, *first[3:]]}))
    assert experiment.main([str(config(1.0)), *args, "--resume"]) == 0
    assert figures(runs()) == figures(first)  # deterministic: the two reruns equal
    # a changed case is rerun, the unchanged one kept
    (tmp_path / "tiny" / "summary.json").write_text(json.dumps(
        {"runs": [{**r, "rmse_at_mm": {"1": -float(i + 1)}} for i, r in enumerate(first)]}))
    assert experiment.main([str(config(0.8)), *args, "--resume"]) == 0
    assert [r["rmse_at_mm"]["1"] < 0 for r in runs()] == [False] * 3 + [True] * 3
    assert "seeds (analytic 2, fwgp 1)" in (tmp_path / "tiny" / "summary.md").read_text()
    assert experiment.main(
        [str(EXPERIMENT_DIR / "figure_eight.yaml"), "-o", str(tmp_path), "--resume"]) == 2


def test_a_suite_names_its_code_and_a_resume_with_other_code_runs_everything_again(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure must name the code it came from, and ``--resume`` must never keep a run made
    by other code (the fingerprint holds the configuration; the code is part of it)."""
    config = tiny_suite(tmp_path / "tiny.yaml",
                        "duration: 0.5\nrmse_at: [0.5]\nmethods: [analytic]\nworlds: [ideal]\n"
                        "seeds: 1\ncases:\n  a: '{shape: circle, radius: 0.05, period: 0.5}'\n")
    args = ["-o", str(tmp_path), "--quiet", "--jobs", "1"]
    summary_file = tmp_path / "tiny" / "summary.json"
    assert experiment.main([str(config), *args]) == 0
    summary = json.loads(summary_file.read_text())
    assert summary["code"] == code_revision()
    assert f"Code: `{code_revision()}`" in (tmp_path / "tiny" / "summary.md").read_text()
    marked = [{**r, "rmse_at_mm": {"0.5": -1.0}} for r in summary["runs"]]
    summary_file.write_text(json.dumps({**summary, "runs": marked}))
    monkeypatch.setattr(suite, "code_revision", lambda: "another")
    monkeypatch.setattr(suite, "code_fingerprint", lambda: "another code")
    assert experiment.main([str(config), *args, "--resume"]) == 0
    rerun = json.loads(summary_file.read_text())
    assert rerun["code"] == "another"
    assert all(r["rmse_at_mm"]["0.5"] >= 0 for r in rerun["runs"])


def test_a_git_failure_gives_a_fingerprint_that_matches_no_run(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: str) -> bytes:
        raise subprocess.TimeoutExpired("git", 10.0)

    monkeypatch.setattr(provenance, "_git", broken)
    monkeypatch.setattr(provenance, "_in_git", lambda: True)
    try:
        for cached in (provenance.code_fingerprint, provenance.code_revision):
            cached.cache_clear()
        first = provenance.code_fingerprint()
        provenance.code_fingerprint.cache_clear()
        assert first.startswith("unknown-") and provenance.code_fingerprint() != first
        assert provenance.code_revision().startswith("fwgp_ros ")
    finally:
        for cached in (provenance.code_fingerprint, provenance.code_revision):
            cached.cache_clear()


def test_the_code_revision_is_the_checkouts_commit_marked_when_it_has_changes() -> None:
    if not (SOURCE_ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout: the revision is the package version")

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True,
                              text=True, check=True).stdout

    commit = git("rev-parse", "HEAD").strip()
    code_revision.cache_clear()  # the tree may have changed since the session began
    revision = code_revision()
    assert commit.startswith(revision.split("+")[0]) and len(revision.split("+")[0]) >= 7
    assert ("+dirty." in revision) == bool(git("diff", "HEAD", "--stat"))


@pytest.mark.parametrize(("change", "message"), [
    ("cases: {a: '{shape: circle}'}", "must give its period"),
    ("cases: {a: '{shape: blob, period: 3}'}", "unknown shape"),
    ("cases: []", "'cases' must map"),
    ("cases: {a: '{shape: circle, period: 3}'}\nseeds: 0", "seeds must be >= 1"),
    ("cases: {a: '{shape: circle, period: 3}'}\nseeds: {lwpr: 2}", "one per method"),
    ("cases: {a: '{shape: circle, period: 3}'}\nseeds: 2.5", "seeds must be >= 1"),
])
def test_a_bad_suite_names_its_problem(change: str, message: str, tmp_path: Path) -> None:
    config = tiny_suite(tmp_path / "bad.yaml", f"duration: 1.0\n{change}\n")
    with pytest.raises(experiment.ExperimentError, match=message):
        load_experiment(config)


@pytest.mark.parametrize(("argv", "message"), [
    (["--method", "analytic"], "name no count for ['analytic']: give --seeds N"),
    (["--seed", "3"], "give --seeds N, not --seed"),
])
def test_a_suite_refuses_options_it_cannot_honour(argv: list[str], message: str,
                                                  tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert experiment.main(["generalisation", *argv, "-o", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before anything ran


def case(name: str) -> Case:
    return next(c for c in load_experiment(SUITE).cases if c.name == name)


@pytest.mark.parametrize("name", sorted(REGRESSION_BOUNDS_MM))
def test_fwgp_finds_its_way_on_paths_that_used_to_trap_it(name: str) -> None:
    """The cases the previous release lost for good in the ideal world (docs/generalisation.md:
    168-202 mm for ever, the arm on a curve of joint space), seed 0, their first 20 s."""
    exp = replace(case_experiment(load_experiment(SUITE), case(name), 0), duration=20.0,
                  rmse_at=[20.0])
    ideal = next(w for w in exp.worlds if w.name == "ideal")
    f = run_figures(exp, "fwgp", ideal)
    print(f"{name}: RMSE at 20 s {f['rmse_at_mm']['20']:.2f} mm, bound "
          f"{REGRESSION_BOUNDS_MM[name]} mm")
    assert not f["diverged"]
    assert f["rmse_at_mm"]["20"] < REGRESSION_BOUNDS_MM[name]


SUITE_TARGET_MM = 5.0  # every case, every seed, both worlds, after 4 min (issue 12)


def test_the_run_a_budget_of_25_points_left_above_5_mm_ends_within_the_target() -> None:
    """eight_xz_right, realistic, seed 1, 4 min: 6.72 mm with a budget of 25 basis points
    (commit c0dc89b), 2.17 mm with the default 40 (docs/generalisation.md, "The basis budget";
    docs/results/generalisation.json). The suite's worst run of its last draw, so a default that
    loses the budget's margin fails here."""
    exp = case_experiment(load_experiment(SUITE), case("eight_xz_right"), 1)
    realistic = next(w for w in exp.worlds if w.name == "realistic")
    f = run_figures(exp, "fwgp", realistic)
    print(f"eight_xz_right, realistic, seed 1: {f['rmse_at_mm']['240']:.2f} mm after 4 min, "
          f"{f['basis_final']} bases")
    assert not f["diverged"]
    assert f["rmse_at_mm"]["240"] <= SUITE_TARGET_MM


def test_a_basis_that_stops_growing_below_its_budget_is_refined() -> None:
    """The slow star in the realistic world, seed 0 (docs/generalisation.md, "Refining"): with
    the novelty threshold fixed its basis stops at 11 points, far below its budget, and its
    RMSE at 60 s is 7.35 mm (5.97 at 120 s); refined, 17 points and 1.62 mm (1.08 at 120 s).
    The bound, about twice the refined figure and half the stalled one, tells the two apart."""
    exp = replace(case_experiment(load_experiment(SUITE), case("star_yz_left"), 0),
                  duration=60.0, rmse_at=[60.0])
    realistic = next(w for w in exp.worlds if w.name == "realistic")
    f = run_figures(exp, "fwgp", realistic)
    print(f"star_yz_left, realistic: {f['rmse_at_mm']['60']:.2f} mm, {f['basis_final']} bases")
    assert not f["diverged"]
    assert f["basis_final"] > 11
    assert f["rmse_at_mm"]["60"] < 3.5
