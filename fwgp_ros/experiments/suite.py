"""A suite: many paths × seeds × methods × worlds through the headless runner, summarised.

A suite config (``config/experiments/generalisation.yaml``) is an experiment config whose
``cases`` map a name to one trajectory command (each with its own ``period``, which is the RMSE
window of that case) and whose ``seeds`` count the seeds of every case: one count, or one per
method (a slow baseline on fewer seeds). Each run is the experiment with that single command,
from t = 0, an untrained model and the case's seed. Runs go to a process pool (``--jobs``),
each written to ``summary.json`` as it finishes, and leave no bags (one run of the suite is one
run of ``fwgp_experiment`` with that case's command: rerun it there to get its bag). The
summary gives per case the median and the worst over the seeds; ``summary.json`` keeps every
run, with a fingerprint of what decides its figures (the code, :mod:`fwgp_ros.provenance`; the
node parameters in its world, the command, the seed, the durations, the method and the world),
so that ``--resume`` reruns only what is missing or was made by other code or configuration.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fwgp_ros.experiments.cases import Case
from fwgp_ros.experiments.closed_loop import World
from fwgp_ros.experiments.outcomes import code_line
from fwgp_ros.provenance import code_fingerprint, code_revision

if TYPE_CHECKING:
    from fwgp_ros.experiments.experiment import Experiment

Runner = Callable[["Experiment", str, World], dict[str, Any]]  # one run's figures


def case_experiment(exp: Experiment, case: Case, seed: int) -> Experiment:
    return replace(exp, name=case.name, commands=[(0.0, case.command)], window=case.period,
                   seed=seed, switch=None)


def fingerprint(exp: Experiment, method: str, world: World) -> str:
    """Equal for two runs whose figures must be equal: the same code (the runs are
    deterministic) and the same configuration."""
    exp = exp.in_world(world)
    decides = {"code": code_fingerprint(), "params": exp.params, "commands": exp.commands,
               "duration": exp.duration, "model": exp.model, "tracked": exp.tracked,
               "seed": exp.seed, "window": exp.window, "rmse_at": exp.rmse_at, "method": method,
               "world": asdict(world)}
    blob = json.dumps(decides, sort_keys=True, default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def finished_runs(out: Path) -> dict[str, dict[str, Any]]:
    """The runs of an earlier ``summary.json`` in ``out``, by fingerprint; none if unreadable."""
    try:
        runs = json.loads((out / "summary.json").read_text())["runs"]
        return {r["fingerprint"]: r for r in runs if isinstance(r.get("fingerprint"), str)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def run_suite(exp: Experiment, out: Path, runner: Runner, jobs: int | None = None,
              resume: bool = False) -> dict[str, Any]:
    """Every case × seed × method × world; summary.json, summary.md and rmse.png in ``out``.
    With ``resume``, the runs of ``out``'s summary.json whose fingerprint matches are kept."""
    out.mkdir(parents=True, exist_ok=True)
    cases = exp.cases
    keys, work, prints = [], [], []
    for case in cases:
        for seed in range(max(exp.seeds_of(m) for m in exp.methods)):
            for world in exp.worlds:
                for method in [m for m in exp.methods if seed < exp.seeds_of(m)]:
                    run_exp = case_experiment(exp, case, seed)
                    keys.append((case.name, seed, method, world.name))
                    work.append((run_exp, method, world))
                    prints.append(fingerprint(run_exp, method, world))
    finished = finished_runs(out) if resume else {}
    summary: dict[str, Any] = {
        "suite": exp.name, "code": code_revision(), "duration_s": exp.duration,
        "seeds": {m: exp.seeds_of(m) for m in exp.methods},
        "rmse_at": [f"{t:g}" for t in exp.rmse_at],
        "cases": {c.name: {"command": c.command, "window_s": c.period} for c in cases},
        "runs": [], "planned_runs": len(work),
    }
    todo = []
    for key, job, fp in zip(keys, work, prints, strict=True):
        if fp in finished:
            summary["runs"].append({**finished[fp], "case": key[0], "seed": key[1]})
        else:
            todo.append((key, job, fp))
    # Each run is written as it finishes: a suite stopped after an hour keeps that hour.
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        pending = {pool.submit(runner, *job): (key, fp) for key, job, fp in todo}
        for done in as_completed(pending):
            (c, s, m, w), fp = pending[done]
            summary["runs"].append({"case": c, "seed": s, "method": m, "world": w,
                                    "fingerprint": fp, **done.result()})
            (out / "summary.json").write_text(json.dumps(summary, indent=1))
    order = {key: i for i, key in enumerate(keys)}
    summary["runs"].sort(key=lambda r: order[(r["case"], r["seed"], r["method"], r["world"])])
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "summary.md").write_text(markdown(summary))
    plot(summary, out / "rmse.png")
    return summary


def _rmse(run: dict[str, Any], at: str) -> float:
    """RMSE [mm] at ``at``; a diverged run counts as lost (inf)."""
    value = run["rmse_at_mm"].get(at)
    return np.inf if run["diverged"] or value is None else float(value)


def table(summary: dict[str, Any]) -> dict[tuple[str, str, str, str], list[float]]:
    """(case, method, world, time) → the RMSE of every seed [mm]."""
    cells: dict[tuple[str, str, str, str], list[float]] = {}
    for run in summary["runs"]:
        for at in summary["rmse_at"]:
            key = (run["case"], run["method"], run["world"], at)
            cells.setdefault(key, []).append(_rmse(run, at))
    return cells


def markdown(summary: dict[str, Any]) -> str:
    cells = table(summary)
    methods = sorted({k[1] for k in cells})
    worlds = sorted({k[2] for k in cells})
    head = ["case", "window [s]"]
    for method in methods:
        for world in worlds:
            head += [f"{method} {world} {at} s: median / worst" for at in summary["rmse_at"]]
    seeds = ", ".join(f"{m} {n}" for m, n in summary["seeds"].items())
    lines = [f"# {summary['suite']}: {len(summary['cases'])} cases × seeds ({seeds}), "
             f"{summary['duration_s']:g} s each (RMSE [mm] over the case's period ending at the "
             "time; 'lost' = diverged)", "", *code_line(summary), "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for case, info in summary["cases"].items():
        row = [case, f"{info['window_s']:g}"]
        for method in methods:
            for world in worlds:
                for at in summary["rmse_at"]:
                    v = np.array(cells.get((case, method, world, at), [np.nan]))
                    row.append(f"{_mm(np.median(v))} / {_mm(v.max())}")
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "Over all cases and seeds:", ""]
    for method in methods:
        for world in worlds:
            for at in summary["rmse_at"]:
                found = [cells[k] for k in cells if k[1:] == (method, world, at)]
                if not found:
                    continue
                v = np.concatenate(found)
                lines.append(f"- {method} {world} at {at} s: median {_mm(np.median(v))}, "
                             f"worst {_mm(v.max())} mm, {int(np.sum(~np.isfinite(v)))} lost "
                             f"of {v.size}")
    return "\n".join(lines) + "\n"


def _mm(value: float) -> str:
    return "lost" if np.isinf(value) else ("-" if np.isnan(value) else f"{value:.2f}")


def plot(summary: dict[str, Any], path: Path) -> None:
    """Per case, every seed's RMSE at each time, one marker per method and world."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = table(summary)
    cases = list(summary["cases"])
    series = sorted({k[1:3] for k in cells})
    times = summary["rmse_at"]
    fig, axes = plt.subplots(1, len(times), figsize=(6 * len(times), 0.45 * len(cases) + 2),
                             sharey=True, squeeze=False)
    markers = "os^vD<>"
    for ax, at in zip(axes[0], times, strict=True):
        for j, (method, world) in enumerate(series):
            for i, case in enumerate(cases):
                v = np.array(cells.get((case, method, world, at), []))
                lost = ~np.isfinite(v)
                y = np.full(v.shape, i + 0.8 * (j + 0.5) / len(series) - 0.4)
                ax.scatter(np.where(lost, 1e3, v), y, s=14, marker=markers[j % len(markers)],
                           color=f"C{j}", label=f"{method} {world}" if i == 0 else None,
                           alpha=0.8)
        ax.set_xscale("log")
        ax.set_xlim(0.1, 1.5e3)
        ax.axvline(5.0, color="grey", lw=0.8, ls="--")
        ax.set_title(f"RMSE over the case's period ending at {at} s (1000 = lost)")
        ax.set_xlabel("RMSE [mm]")
        ax.grid(True, axis="x", which="both", alpha=0.3)
    axes[0][0].set_yticks(range(len(cases)), cases)
    axes[0][0].invert_yaxis()
    axes[0][-1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
