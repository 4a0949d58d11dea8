"""The report's PNG plots, after the paper's figures.

- ``path_<label>.png``: desired vs actual path in the trajectory's plane during the first and
  the last full window of a commanded shape (Fig. 2(a)/(b), Fig. 3); with several shapes
  commanded, one ``path_<label>_<k>_<shape>.png`` each;
- ``heights_<label>.png`` (the ball tracked): flange and ball heights over time;
- ``rmse_over_time.png``: RMSE per window of each commanded shape's period, one colour per
  method, a dotted line where each command took over (as on every time plot);
- ``basis_size.png``: the GP's basis size over time;
- ``ik_solve_time.png``: histogram of the IK's per-window median and p99 solve times;
- ``rmse_bars.png``: RMSE per method at fixed times and at the end (Fig. 2(c)).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np

from fwgp_ros.experiments.run_data import RunData

AXES = {"x": 0, "y": 1, "z": 2}


def plane_axes(run: RunData, command: dict[str, Any] | None = None) -> tuple[int, int]:
    """The two axes of the commanded path's plane (``command``'s, else the run's last): its
    ``plane`` if known, else the two along which the desired path varies most."""
    plane = str((run.trajectory if command is None else command).get("plane", ""))
    if len(plane) == 2 and all(c in AXES for c in plane) and plane[0] != plane[1]:
        return AXES[plane[0]], AXES[plane[1]]
    spread = np.ptp(run.desired[:, 1:], axis=0)
    first, second = sorted(np.argsort(spread)[-2:])
    return int(first), int(second)


def _mark_commands(ax: Any, segments: list[dict[str, Any]], color: str = "0.4") -> None:
    """A dotted line where each command took over, its shape named above the axes."""
    for seg in segments:
        ax.axvline(seg["start"], color=color, ls=":", lw=0.9)
        ax.text(seg["start"], 1.01, seg["name"], transform=ax.get_xaxis_transform(),
                rotation=30, va="bottom", ha="left", fontsize=7, color=color, clip_on=False)


def _plottable(value: float | None) -> float:
    """A figure matplotlib draws as a gap where there is none."""
    return np.nan if value is None else value


Spans = list[tuple[str, float, float]]


def _spans(metrics: dict[str, Any]) -> list[tuple[str, dict[str, Any], Spans]]:
    """Per plotted segment: its name and its first and last full window (one if it has one)."""
    out = []
    for seg in metrics["segments"]:
        wins = seg["windows"]
        if not wins or seg["command"].get("shape") in ("hold", "point"):
            continue
        spans = [("first window", wins[0]["start"], wins[0]["end"])]
        if len(wins) > 1:
            spans.append(("last window", wins[-1]["start"], wins[-1]["end"]))
        out.append((seg["name"], seg["command"], spans))
    if not out:  # nothing commanded with a full window: the controlled span as a whole
        a, b = metrics["controlled_s"]
        out.append(("the run", {}, [("controlled span", a, b)]))
    return out


def _path(run: RunData, metrics: dict[str, Any], out: Path) -> list[str]:
    """Desired against actual in the path's plane, first and last window of each segment."""
    names = []
    plotted = _spans(metrics)
    for k, (segment, command, spans) in enumerate(plotted):
        a, b = plane_axes(run, command or None)
        fig, axes = plt.subplots(1, len(spans), figsize=(5 * len(spans), 5), squeeze=False)
        for ax, (title, start, stop) in zip(axes[0], spans):
            d = run.desired[(run.desired[:, 0] >= start) & (run.desired[:, 0] <= stop)]
            x = run.actual[(run.actual[:, 0] >= start) & (run.actual[:, 0] <= stop)]
            ax.plot(d[:, 1 + a], d[:, 1 + b], "k--", lw=1.2, label="desired")
            if run.flange.size:
                f = run.flange[(run.flange[:, 0] >= start) & (run.flange[:, 0] <= stop)]
                ax.plot(f[:, 1 + a], f[:, 1 + b], "C0", lw=0.8, label="flange")
            ax.plot(x[:, 1 + a], x[:, 1 + b], "C3", lw=1.0,
                    label="ball" if run.flange.size else "actual")
            begin = round(start, 1) + 0.0  # no "-0.0" for a window a stamp's offset early
            ax.set_title(f"{run.label}, {segment}:\n{title} ({begin:.1f}–{stop:.1f} s)",
                         fontsize=10)
            ax.set_xlabel(f"{'xyz'[a]} [m]")
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(f"{'xyz'[b]} [m]")
        axes[0][0].legend(loc="best")
        suffix = "" if len(plotted) == 1 else f"_{k + 1}_{safe_name(str(command.get('shape')))}"
        name = f"path_{safe_name(run.label)}{suffix}.png"
        _save(fig, out / name)
        names.append(name)
    return names


def _heights(run: RunData, metrics: dict[str, Any], out: Path) -> str:
    """Ball and flange height over time against the path's (the paper's Fig. 3 b)."""
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(run.desired[:, 0], run.desired[:, 3], "k--", lw=1.0, label="desired")
    ax.plot(run.flange[:, 0], run.flange[:, 3], "C0", lw=0.8, label="flange")
    ax.plot(run.actual[:, 0], run.actual[:, 3], "C3", lw=0.8, label="ball")
    _mark_commands(ax, metrics["segments"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"{run.label}: heights", pad=28)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    name = f"heights_{safe_name(run.label)}.png"
    _save(fig, out / name)
    return name


def _rmse_over_time(metrics: dict[str, dict[str, Any]], out: Path) -> str:
    """Each segment's windows (its shape's period), a step across each window."""
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for i, (label, m) in enumerate(metrics.items()):
        for j, seg in enumerate(m["segments"]):
            w = seg["windows"]
            if w:  # each window's RMSE drawn across the window
                ax.plot([t for x in w for t in (x["start"], x["end"])],
                        [_plottable(x["rmse_mm"]) for x in w for _ in range(2)], "-", lw=1.5,
                        color=f"C{i}", label=label if j == 0 else None)
        _mark_commands(ax, m["segments"], f"C{i}" if len(metrics) > 1 else "0.4")
    ax.set_yscale("log")
    ax.set_xlabel("time [s] (each line spans its window: the shape's period, else --window)")
    ax.set_ylabel("RMSE of the window [mm]")
    ax.set_title("Tracking error over time (dotted: a new command)", pad=28)
    ax.grid(alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    _save(fig, out / "rmse_over_time.png")
    return "rmse_over_time.png"


def _basis(runs: list[RunData], metrics: dict[str, dict[str, Any]], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, run in enumerate(runs):
        if len(run.basis):
            ax.step(run.basis[:, 0], run.basis[:, 1], where="post", color=f"C{i}",
                    label=run.label)
        _mark_commands(ax, metrics[run.label]["segments"], f"C{i}" if len(runs) > 1 else "0.4")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("basis size m")
    ax.set_title("Sparse GP basis size (fwgp/model)", pad=28)
    ax.grid(alpha=0.3)
    if any(len(r.basis) for r in runs):
        ax.legend()
    _save(fig, out / "basis_size.png")
    return "basis_size.png"


def _ik_hist(metrics: dict[str, dict[str, Any]], out: Path) -> str:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    values = [v for m in metrics.values() for v in m["ik_solve_time"].get("p99_ms", [])]
    values += [v for m in metrics.values() for v in m["ik_solve_time"].get("p50_ms", [])]
    bins = np.linspace(0.0, max(values), 30) if values else 10
    for i, (label, m) in enumerate(metrics.items()):
        ik = m["ik_solve_time"]
        if ik:
            ax.hist(ik["p50_ms"], bins=bins, alpha=0.6, color=f"C{i}", label=f"{label}: median")
            ax.hist(ik["p99_ms"], bins=bins, histtype="step", color=f"C{i}", lw=1.5,
                    label=f"{label}: p99")
    ax.set_xlabel("IK solve time per diagnostics window [ms]")
    ax.set_ylabel("windows")
    ax.set_title("IK solve time (per-window median and 99th percentile)")
    if values:
        ax.legend()
    _save(fig, out / "ik_solve_time.png")
    return "ik_solve_time.png"


def _bars(metrics: dict[str, dict[str, Any]], out: Path) -> str:
    times = [*sorted({k for m in metrics.values() for k in m["rmse_at_mm"] if k != "final"},
                     key=float), "final"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.8 / max(len(metrics), 1)
    for i, (label, m) in enumerate(metrics.items()):
        heights = [_plottable(m["rmse_at_mm"].get(t)) for t in times]
        ax.bar(np.arange(len(times)) + i * width, heights, width, label=label)
    ax.set_xticks(np.arange(len(times)) + 0.4 - width / 2)
    finals = {m["final_segment"] for m in metrics.values()}
    end = f"end: {finals.pop()}" if len(finals) == 1 and None not in finals else "end"
    ax.set_xticklabels([end if t == "final" else f"{t} s" for t in times])
    ax.set_ylabel("RMSE of the period ending then [mm]")
    ax.set_title("RMSE per method (over one period of the shape then commanded)")
    ax.legend()
    _save(fig, out / "rmse_bars.png")
    return "rmse_bars.png"


def write_plots(runs: list[RunData], metrics: dict[str, dict[str, Any]], out: Path) -> list[str]:
    """Write every plot into ``out``; return the file names."""
    names = [name for run in runs for name in _path(run, metrics[run.label], out)]
    names += [_heights(run, metrics[run.label], out) for run in runs if run.flange.size]
    return [*names, _rmse_over_time(metrics, out), _basis(runs, metrics, out),
            _ik_hist(metrics, out), _bars(metrics, out)]


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def safe_name(label: str) -> str:
    """``label`` as a file name's part."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)
