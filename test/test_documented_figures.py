"""The published experiment A figures are the committed code's: the short seed-0 case (the
RMSE of the eight's cycle ending at 20 s, FWGP and the analytic baseline, both worlds) is run
again and compared with the table in docs/experiments.md; the tables of the longer runs
(experiment A's 300 s, the generalisation suite, the ball's tables in docs/ball.md and the
README) must say what their committed summaries say."""

from __future__ import annotations

import json
import re
import statistics
from dataclasses import replace
from pathlib import Path

import pytest

from fwgp_ros.experiments import experiment
from fwgp_ros.experiments.experiment import load_experiment
from fwgp_ros.share import experiments_dir

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs" / "experiments.md"
RESULTS = REPO / "docs" / "results" / "figure_eight.json"  # fwgp_experiment's own summary
RUN_S = 20.0  # the table's first row: the runner is causal, so 20 s of the 300 s run
# The runner repeats exactly on one machine; another CPU's vector width rounds numpy's sums
# differently and early learning amplifies that (compiled against numpy code: 2 %).
TOLERANCE = 0.1
ROUNDING = 0.005  # mm: the table has two decimals (the analytic baseline's 0.02 mm is 2 of them)


def documented(row: str, doc: Path = DOCS, start: str = "## Experiment A") -> dict[str, float]:
    """Column header → figure of one row of experiment A's table in ``doc``."""
    text = doc.read_text()
    section = text[text.index(start):]
    lines = [line for line in section.splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == row:
            return {h: float(c) for h, c in zip(header[1:], cells[1:])
                    if re.fullmatch(r"[\d.]+", c)}
    raise AssertionError(f"no row {row!r} in {DOCS}")


def table_rows(section: str, unbold: bool = False) -> dict[str, list[str]]:
    """First cell → the other cells, for each Markdown table row in ``section`` (``unbold``:
    without the ** of a highlighted figure)."""
    def cell(text: str) -> str:
        return text.strip().strip("*") if unbold else text.strip()

    return {cells[0]: cells[1:] for line in section.splitlines() if line.startswith("| ")
            for cells in [[cell(c) for c in line.strip("|").split("|")]]}


@pytest.mark.parametrize("method", ["fwgp", "analytic"])
@pytest.mark.parametrize("world", ["ideal", "realistic"])
def test_the_documented_20_s_figure_is_what_the_code_gives(method: str, world: str) -> None:
    exp = load_experiment(experiments_dir() / "figure_eight.yaml")
    exp = replace(exp, duration=RUN_S, rmse_at=[RUN_S], switch=None,
                  commands=[c for c in exp.commands if c[0] < RUN_S])
    name = {"fwgp": "FWGP", "analytic": "analytic"}[method]
    published = documented("after 20 s")[f"{name} {world}"]
    measured = experiment.run_figures(exp, method, next(w for w in exp.worlds
                                                        if w.name == world))["rmse_at_mm"]
    got = measured[f"{RUN_S:g}"]
    print(f"\n{name} {world}: {got:.2f} mm, documented {published:.2f} mm")
    assert got == pytest.approx(published, rel=TOLERANCE, abs=ROUNDING)


def test_every_figure_of_the_tables_is_the_published_runner_output() -> None:
    """The full 300 s run is too long for CI: its summary is committed, and the typed tables
    (docs and README) must say what it says."""
    runs = json.loads(RESULTS.read_text())["runs"]
    names = {"fwgp": "FWGP", "lwpr": "LWPR", "analytic": "analytic"}
    rows = {"after 20 s": lambda r: r["rmse_at_mm"]["20"],
            "after 4 min": lambda r: r["rmse_at_mm"]["240"],
            "star: RMSE of its 6th cycle, 290–300 s": lambda r: r["final_rmse_mm"]}
    for row, figure in rows.items():
        table = documented(row)
        for run, result in runs.items():
            method, world = run.split("/")
            assert table[f"{names[method]} {world}"] == round(figure(result), 2), (row, run)
    for row in ("after 20 s", "after 4 min"):
        assert documented(row, REPO / "README.md", "## Results") == documented(row), row
    text = DOCS.read_text()
    section = text[text.index("## Experiment A"):]
    section = section[:section.index("\n\n", section.index("\n| "))]  # its first table
    rows = table_rows(section)
    fwgp = [runs[f"fwgp/{w}"] for w in ("ideal", "realistic")]
    assert rows["bases after 4 min (at the end)"][:2] == [
        f"{r['basis_at']['240']} ({r['basis_final']})" for r in fwgp]
    assert rows["star (240–300 s): bases added"][:2] == [
        str(r["switch"]["bases_added"]) for r in fwgp]
    columns = rows[""]  # the header row: "FWGP ideal", ...
    settling = rows["star: settling time (below max(2 × the last eight's RMSE, 5 mm))"]
    for run, result in runs.items():
        method, world = run.split("/")
        cell = settling[columns.index(f"{names[method]} {world}")]
        assert cell.startswith(f"{result['switch']['recovery_s']:.1f} s"), (cell, run)


def test_the_generalisation_tables_are_the_published_suite_output() -> None:
    """The suite takes core-hours: its summary is committed, and the per-case table of
    docs/generalisation.md (FWGP's median / worst over its seeds, LWPR's seed 0, after 4 min)
    must say what it says."""
    runs = json.loads((REPO / "docs" / "results" / "generalisation.json").read_text())["runs"]
    text = (REPO / "docs" / "generalisation.md").read_text()
    section = text[text.index("Per case after 4 min"):]
    rows = table_rows(section)
    cases = sorted({r["case"] for r in runs})
    for case in cases:
        cells = []
        for world in ("ideal", "realistic"):
            fwgp = sorted(r["rmse_at_mm"]["240"] for r in runs if r["case"] == case
                          and r["method"] == "fwgp" and r["world"] == world)
            lwpr = [r["rmse_at_mm"]["240"] for r in runs if r["case"] == case
                    and r["method"] == "lwpr" and r["world"] == world]
            cells += [f"{statistics.median(fwgp):.2f} / {fwgp[-1]:.2f}", f"{lwpr[0]:.1f}"]
        assert rows[case] == cells, case


def test_the_slow_ball_table_is_the_published_suite_output() -> None:
    """docs/ball.md's per-seed table of the slow circle (and its column learning each sample)
    must say what the committed summaries of the two suites say."""
    results = REPO / "docs" / "results"

    def runs(name: str) -> dict[str, dict]:  # type: ignore[type-arg]
        return {f"{r['world']} {r['seed']}": r
                for r in json.loads((results / name).read_text())["runs"]}

    now, each_sample = runs("ball_slow_seeds.json"), runs("ball_slow_seeds_each_sample.json")
    text = (REPO / "docs" / "ball.md").read_text()
    section = text[text.index("## Results: the slow circle"):text.index("## The basis budget")]
    rows = {name: cells for name, cells in table_rows(section, unbold=True).items()
            if name in now}
    assert sorted(rows) == sorted(now)
    for name, r in now.items():
        e = r["end_effector"]
        assert rows[name] == [
            f"{r['rmse_at_mm']['24']:.1f}", f"{r['rmse_at_mm']['240']:.1f}",
            str(r["basis_final"]), f"{e['flange_height_m'] - e['ball_height_m']:.3f}",
            f"{e['flange_radius_m']:.3f} / {e['ball_radius_m']:.3f}",
            f"{each_sample[name]['rmse_at_mm']['240']:.1f}"], name


def test_the_fast_ball_table_is_the_published_runs_output() -> None:
    """docs/ball.md's per-seed table of the fast circle must say what the committed summaries
    of its four runs say, and its last turns what the reports of their bags say."""
    seeds = json.loads((REPO / "docs" / "results" / "ball_fast_seeds.json").read_text())
    last = json.loads((REPO / "docs" / "results" / "ball_fast_seeds_last_turn.json").read_text())
    text = (REPO / "docs" / "ball.md").read_text()
    section = text[text.index("## Results: the fast circle"):
                   text.index("The analyses below are of the runs before")]
    rows = table_rows(section, unbold=True)
    for seed, summary in seeds.items():
        for run, r in summary["runs"].items():
            world = run.split("/")[1]
            cells = rows[f"{world} {seed}"]
            got = [c.replace(" (lost)", "").strip("*") for c in cells[:3]]
            assert got == [f"{r['rmse_at_mm'][t]:.1f}" for t in ("20", "240", "1200")], (
                world, seed)
            assert cells[3] == f"{last['runs'][f'{world}/{seed}']['rmse_mm']:.1f}"
            assert cells[4] == str(r["basis_final"])
            e = r["end_effector"]
            assert cells[5].replace("−", "-") == (
                f"{e['flange_height_m']:+.3f}, {e['flange_radius_m']:.3f}")


def test_the_readme_ball_table_is_the_published_output() -> None:
    """The README's experiment B table: the slow circle's seed 0 and its range over the seeds
    from the suite's summary, the fast circle's last turns from the reports of its bags."""
    results = REPO / "docs" / "results"
    slow = json.loads((results / "ball_slow_seeds.json").read_text())["runs"]
    last = json.loads((results / "ball_fast_seeds_last_turn.json").read_text())["runs"]
    text = (REPO / "README.md").read_text()
    rows = table_rows(text[text.index("Experiment B"):])
    for column, world in enumerate(("ideal", "realistic")):
        figures = {r["seed"]: r["rmse_at_mm"]["240"] for r in slow if r["world"] == world}
        assert rows["slow circle (24 s a turn), 4 min, seed 0"][column] == f"{figures[0]:.1f}"
        assert rows["slow circle, seeds 0–7"][column] == (
            f"{min(figures.values()):.1f}–{max(figures.values()):.1f}")
        fast = [f"{last[f'{world}/{s}']['rmse_mm']:.1f}" for s in range(4)]
        documented = rows["fast circle (0.62 s a turn), 20 min, seeds 0–3"][column]
        assert documented.replace(" (lost)", "").split(", ") == fast, world


def summary(name: str) -> dict:
    return json.loads((REPO / "docs" / "results" / f"{name}.json").read_text())


def flowing(text: str) -> str:
    """``text`` with its line breaks and runs of spaces as single spaces."""
    return re.sub(r"\s+", " ", text)


def fwgp_range(runs: list[dict], world: str, at: str) -> tuple[float, float, float, int]:
    """(best, median, worst, count above 10 mm) of FWGP's RMSE at ``at`` s in ``world``."""
    rmse = sorted(r["rmse_at_mm"][at] for r in runs if r["method"] == "fwgp"
                  and r["world"] == world)
    return rmse[0], statistics.median(rmse), rmse[-1], sum(x > 10.0 for x in rmse)


def readme_claims() -> list[tuple[str, str]]:
    """(page, sentence) for the figures the README's (and some docs') prose states, each
    sentence filled in from the committed summaries."""
    eight = summary("figure_eight")["runs"]
    seeds = summary("figure_eight_seeds")["runs"]
    general = summary("generalisation")["runs"]
    lo_i, med_i, hi_i, _ = fwgp_range(seeds, "ideal", "30")
    lo_r, med_r, hi_r, over_r = fwgp_range(seeds, "realistic", "30")
    fwgp = [r["rmse_at_mm"]["240"] for r in general if r["method"] == "fwgp"]
    lwpr = [r["rmse_at_mm"]["240"] for r in general if r["method"] == "lwpr"]
    medians = [statistics.median(r["rmse_at_mm"]["240"] for r in general
                                 if r["method"] == "fwgp" and r["world"] == w)
               for w in ("ideal", "realistic")]
    lwpr_4min = [eight[f"lwpr/{w}"]["rmse_at_mm"]["240"] for w in ("ideal", "realistic")]
    floor = summary("loop_floor")["third_cycle"]
    return [
        ("README.md", f"FWGP ends its sixth cycle at {eight['fwgp/ideal']['final_rmse_mm']:.1f} "
         f"mm (ideal) and {eight['fwgp/realistic']['final_rmse_mm']:.1f} mm (realistic)"
         + (f", below {eight['fwgp/ideal']['switch']['threshold_mm']:g} mm from its first"
            if all(eight[f"fwgp/{w}"]["switch"]["recovery_s"] == 0.0
                   for w in ("ideal", "realistic")) else ", settling after")),
        ("README.md", f"Over {len(seeds) // 2} seeds the cycle 20–30 s spans {lo_i:.1f}–"
         f"{hi_i:.1f} mm (ideal) and {lo_r:.1f}–{hi_r:.1f} mm (realistic; "
         f"{['no', 'one', 'two', 'three'][over_r]} seed{'s' * (over_r != 1)} above 10 mm)"),
        ("README.md", f"spans {lo_i:.1f}–{hi_i:.1f} mm ideal (median {med_i:.1f}) and "
         f"{lo_r:.1f}–{hi_r:.1f} mm realistic (median {med_r:.1f})"),
        ("README.md", f"median {medians[0]:.2f} mm (ideal) and {medians[1]:.2f} mm (realistic), "
         f"all {len(fwgp)} runs at or below 5 mm (the worst {max(fwgp):.2f} mm)"),
        ("README.md", f"LWPR (seed 0, both worlds) ends at {min(lwpr):.1f}–{max(lwpr):.1f} mm"),
        ("README.md", f"`lwpr_ik` stays at {min(lwpr_4min):.1f}–{max(lwpr_4min):.1f} mm after "
         "4 min of the eight"),
        ("docs/experiments.md", "on the default eight " + " / ".join(
            f"{floor['default'][p]['rmse_mm']:.3f}" for p in ("4", "8", "10", "20"))
         + " mm at periods 4 / 8 / 10 / 20 s"),
        ("docs/experiments.md", f"the default eight at 2 s ({floor['default']['2']['rmse_mm']:.1f}"
         f" mm, the controller's speed clamp acting in "
         f"{floor['default']['2']['speed_limited_periods']} periods)"),
        ("docs/experiments.md", f"at 2 and 4 s ({floor['tall']['2']['rmse_mm']:.1f} and "
         f"{floor['tall']['4']['rmse_mm']:.1f} mm; {floor['tall']['2']['speed_limited_periods']}"
         f" and {floor['tall']['4']['speed_limited_periods']} periods; "
         f"{floor['tall']['8']['rmse_mm']:.3f} mm at 8 s)"),
        ("docs/experiments.md", f"commit {summary('loop_floor')['code']}"),
        ("README.md", "All results above come from the headless runner on commit " + " and ".join(
            sorted({summary(name)["code"] for name in ("figure_eight", "figure_eight_seeds",
                                                        "generalisation", "ball_slow_seeds")}
                   | {s["code"] for s in summary("ball_fast_seeds").values()}))),
    ]


@pytest.mark.parametrize(("page", "sentence"), readme_claims())
def test_the_prose_says_what_the_summaries_say(page: str, sentence: str) -> None:
    assert sentence in flowing((REPO / page).read_text()), f"{page} lacks: {sentence}"
