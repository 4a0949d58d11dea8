"""A suite: many paths × seeds × methods × worlds through the headless runner, summarised.

A suite config (``config/experiments/generalisation.yaml``) is an experiment config whose
``cases`` map a name to one trajectory command (each with its own ``period``, which is the RMSE
window of that case) and whose ``seeds`` count the seeds of every case. Each run is the
experiment with that single command, from t = 0, an untrained model and the case's seed. Runs
go to a process pool (``--jobs``), each written to ``summary.json`` as it finishes, and leave
no bags (one run of the suite is one run of ``fwgp_experiment`` with that case's command: rerun
it there to get its bag). The summary gives per case the median and the worst over the seeds;
``summary.json`` keeps every run.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fwgp_ros.experiments.cases import Case
from fwgp_ros.experiments.closed_loop import World

if TYPE_CHECKING:
    from fwgp_ros.experiments.experiment import Experiment

Runner = Callable[["Experiment", str, World], dict[str, Any]]  # one run's figures


def case_experiment(exp: Experiment, case: Case, seed: int) -> Experiment:
    return replace(exp, name=case.name, commands=[(0.0, case.command)], window=case.period,
                   seed=seed, switch=None)


def run_suite(exp: Experiment, out: Path, runner: Runner,
              jobs: int | None = None) -> dict[str, Any]:
    """Every case × seed × method × world; summary.json, summary.md and rmse.png in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    cases = exp.cases
    keys, work = [], []
    for case in cases:
        for seed in range(exp.seeds):
            for world in exp.worlds:
                for method in exp.methods:
                    keys.append((case.name, seed, method, world.name))
                    work.append((case_experiment(exp, case, seed), method, world))
    summary: dict[str, Any] = {
        "suite": exp.name, "duration_s": exp.duration, "seeds": exp.seeds,
        "rmse_at": [f"{t:g}" for t in exp.rmse_at],
        "cases": {c.name: {"command": c.command, "window_s": c.period} for c in cases},
        "runs": [], "planned_runs": len(work),
    }
    # Each run is written as it finishes: a suite stopped after an hour keeps that hour.
    with ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
        pending = {pool.submit(runner, *job): key for key, job in zip(keys, work, strict=True)}
        for done in as_completed(pending):
            c, s, m, w = pending[done]
            summary["runs"].append({"case": c, "seed": s, "method": m, "world": w,
                                    **done.result()})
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
    lines = [f"# {summary['suite']}: {len(summary['cases'])} cases × {summary['seeds']} seeds, "
             f"{summary['duration_s']:g} s each (RMSE [mm] over the case's period ending at the "
             "time; 'lost' = diverged)", "", "| " + " | ".join(head) + " |",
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
