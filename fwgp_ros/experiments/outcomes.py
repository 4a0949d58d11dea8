"""The figures the paper reports, from one headless run: RMSE at given times, basis size,
bases added by a task switch and the time to recover from it, and for the ball where the
end-effector goes. Also their table.

Definitions (docs/experiments.md): the RMSE "at t" is over the window [t − window, t) —
one cycle of the path; recovery after a switch at t_s is the settling time: from t_s to the end t
of the last window [max(t_s, t − window), t), t ≥ t_s + 0.5 s, whose RMSE exceeds max(2 × the
RMSE of the cycle before the switch, 5 mm) (0 if none does; None if the run ends unsettled).
A whole cycle, not a shorter window: the star's corners give 0.5 s windows twice the cycle's
RMSE, so a shorter window would measure where in its cycle the run happens to end.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from fwgp_ros.experiments.closed_loop import Trace
from fwgp_ros.metrics import tracking_errors, window_rmse

if TYPE_CHECKING:
    from fwgp_ros.experiments.experiment import Experiment

RECOVERY_MIN = 0.5  # s, the shortest window after the switch
RECOVERY_FLOOR = 0.005  # m


def errors(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    return errors_of(trace, slice(None))


def errors_of(trace: Trace, rows: slice) -> tuple[np.ndarray, np.ndarray]:
    """The tracking errors of some rows (a run in progress has NaN rows after its last)."""
    c = trace.columns
    t = c["t"][rows].ravel()
    return tracking_errors(t + trace.lookahead, c["desired"][rows], t, c["actual"][rows])


def _basis_at(trace: Trace, t: float, key: str = "basis_size") -> int | None:
    values = [f[key] for at, f in trace.figures if at <= t + 1e-9 and key in f]
    return int(values[-1]) if values else None


def settling_time(t: np.ndarray, err: np.ndarray, switch: float, end: float, window: float,
                  threshold: float) -> float | None:
    """From ``switch`` to the end of the last window since it (at most ``window`` long) whose
    RMSE exceeds ``threshold``: 0 if none does, None if the last one does."""
    ends = np.arange(switch + RECOVERY_MIN, end + 1e-9, 0.05)
    above = [at for at in ends if window_rmse(t, err, max(switch, at - window), at) > threshold]
    if not above:
        return 0.0
    return None if above[-1] >= ends[-1] - 1e-9 else float(above[-1] - switch)


def summarise(exp: Experiment, trace: Trace) -> dict[str, Any]:
    t, err = errors(trace)
    end = float(trace.t[-1]) + trace.period if trace.t.size else 0.0
    out: dict[str, Any] = {
        "diverged": trace.diverged,
        "simulated_s": end,
        "wall_s": trace.wall_seconds,
        "real_time_factor": end / trace.wall_seconds if trace.wall_seconds else None,
        "rmse_at_mm": {f"{at:g}": (1e3 * window_rmse(t, err, at - exp.window, at)
                                   if at <= end + 1e-3 else None) for at in exp.rmse_at},
        "final_rmse_mm": 1e3 * window_rmse(t, err, end - exp.window, end),
        "basis_final": _basis_at(trace, end),
        "basis_at": {f"{at:g}": _basis_at(trace, at) for at in exp.rmse_at},
        "ik_step_ms_p50": float(1e3 * np.median(trace.ik_seconds)),
        "ik_step_ms_p99": float(1e3 * np.percentile(trace.ik_seconds, 99)),
    }
    if exp.switch is not None and exp.switch < end:
        before = window_rmse(t, err, exp.switch - exp.window, exp.switch)
        threshold = max(2.0 * before, RECOVERY_FLOOR)
        recovered = settling_time(t, err, exp.switch, end, exp.window, threshold)
        added_before = _basis_at(trace, exp.switch, "basis_added")
        added_after = _basis_at(trace, end, "basis_added")
        out["switch"] = {
            "at_s": exp.switch, "rmse_before_mm": 1e3 * before,
            "threshold_mm": 1e3 * threshold, "recovery_s": recovered,
            "bases_added": (added_after - added_before
                            if added_before is not None and added_after is not None else None)}
    if exp.tracked == "ball":
        out["end_effector"] = end_effector_vs_path(trace, exp.window)
    return out


def end_effector_vs_path(trace: Trace, window: float) -> dict[str, float]:
    """Over the last window: the flange's and the ball's mean height and mean distance from
    the desired path's centre axis (vertical through its mean point)."""
    last = trace.t >= trace.t[-1] - window
    centre = trace.desired[last].mean(axis=0)

    def stats(x: np.ndarray) -> tuple[float, float]:
        radial = np.linalg.norm(x[:, :2] - centre[:2], axis=1)
        return float(np.mean(x[:, 2] - centre[2])), float(np.mean(radial))

    ee_h, ee_r = stats(trace.end_effector[last])
    ball_h, ball_r = stats(trace.actual[last])
    path_r = float(np.mean(np.linalg.norm(trace.desired[last, :2] - centre[:2], axis=1)))
    return {"path_radius_m": path_r, "flange_height_m": ee_h, "flange_radius_m": ee_r,
            "ball_height_m": ball_h, "ball_radius_m": ball_r}


def mm_text(value: float | None) -> str:
    """A figure in mm for a table, '-' where there is none."""
    return "-" if value is None or not np.isfinite(value) else f"{value:.2f}"


def one_line(method: str, world: str, f: dict[str, Any]) -> str:
    at = ", ".join(f"{k} s: {mm_text(v)} mm" for k, v in f["rmse_at_mm"].items())
    state = f" DIVERGED ({f['diverged']})" if f["diverged"] else ""
    return (f"{method}/{world}: RMSE {at}; final {mm_text(f['final_rmse_mm'])} mm; "
            f"basis {f['basis_final']}; {f['real_time_factor']:.2f}x real time{state}")


def code_line(summary: dict[str, Any]) -> list[str]:
    """The lines naming the code a summary came from (none for one written before it did)."""
    return [f"Code: `{summary['code']}`.", ""] if summary.get("code") else []


def markdown(summary: dict[str, Any]) -> str:
    runs = summary["runs"]
    times = sorted({k for f in runs.values() for k in f["rmse_at_mm"]}, key=float)
    head = ["run", *(f"RMSE at {k} s [mm]" for k in times), "final RMSE [mm]", "basis",
            "switch: bases added", "switch: recovery [s]", "× real time", "diverged"]
    lines = [f"# {summary['experiment']} ({summary['duration_s']:g} s, seed {summary['seed']},"
             f" {summary['window_s']:g} s windows)", "", *code_line(summary),
             "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for name, f in runs.items():
        switch = f.get("switch", {})
        recovery = switch.get("recovery_s")
        cells = [name, *(mm_text(f["rmse_at_mm"].get(k)) for k in times),
                 mm_text(f["final_rmse_mm"]),
                 str(f["basis_final"] if f["basis_final"] is not None else "-"),
                 "-" if switch.get("bases_added") is None else str(switch["bases_added"]),
                 "-" if recovery is None else f"{recovery:.1f}",
                 f"{f['real_time_factor']:.2f}", f["diverged"] or "no"]
        lines.append("| " + " | ".join(cells) + " |")
    for name, f in runs.items():
        if "end_effector" in f:
            e = f["end_effector"]
            lines += ["", f"{name}: path radius {e['path_radius_m']:.3f} m; flange "
                      f"{e['flange_height_m']:+.3f} m above the path's centre at radius "
                      f"{e['flange_radius_m']:.3f} m; ball {e['ball_height_m']:+.3f} m at "
                      f"radius {e['ball_radius_m']:.3f} m"]
    return "\n".join(lines) + "\n"
