"""A run cut into what was commanded, so a report's figures belong to one shape each.

A bag of a real session holds several commands (an eight, a star, holds, a point, the eight
again) and tails where nothing was controlled (before the first torque command, after the
last joint command). One window for the whole bag mixes shapes and tails: the report's "final"
figure was the shutdown tangle and its "cycles" assumed one period across every shape. Here
each command that took over (``trajectory/status``) starts a segment that lasts until the
next; a periodic shape's window is its own period, counted from the command (the path's own
cycles); an aperiodic one (hold, point, path) gets the report's default window. The run's
controlled span (:func:`fwgp_ros.experiments.run_data.load_run`) bounds every segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwgp_ros.metrics import window_rmse

FloatArray = np.ndarray
WINDOW_SLACK = 0.005  # of a window: 50 ms of a 10 s cycle


@dataclass(frozen=True)
class Segment:
    command: dict[str, Any]  # the commander's description of what it accepted
    start: float  # s on the run's axis, when the command was accepted (or control began)
    end: float  # s, the next command or the end of control
    window: float  # s: the shape's period, or the default window if it has none
    origin: float  # s: where its windows are counted from (the command's time: the path's t0)

    @property
    def name(self) -> str:
        shape = str(self.command.get("shape", "no command"))
        period = self.command.get("period")
        return f"{shape} ({period:g} s)" if _is_number(period) and period > 0 else shape

    def windows(self) -> list[tuple[float, float]]:
        """The full windows [origin + k·window, origin + (k+1)·window) inside [start, end],
        within ``WINDOW_SLACK`` of a window (stamps of separate streams differ by a period)."""
        first = math.ceil((self.start - self.origin) / self.window - WINDOW_SLACK)
        last = math.floor((self.end - self.origin) / self.window + WINDOW_SLACK)
        return [(self.origin + k * self.window, self.origin + (k + 1) * self.window)
                for k in range(max(first, 0), last)]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def segments(commands: list[tuple[float, dict[str, Any]]], controlled: tuple[float, float],
             default_window: float) -> list[Segment]:
    """The run's segments: one per command that took over (``commands``: time, the
    commander's description), cut to the controlled span. Before the first command, or in a
    bag without any, the span is one segment without a command, of the default window."""
    begin, finish = controlled
    if finish <= begin:
        return []
    timed = sorted(((t, c) for t, c in commands if t < finish), key=lambda tc: tc[0])
    # the command in force when control began, and every later one
    in_force = [tc for tc in timed if tc[0] <= begin][-1:] + [tc for tc in timed if tc[0] > begin]
    if not in_force or in_force[0][0] > begin:
        in_force.insert(0, (begin, {}))
    out = []
    for i, (at, command) in enumerate(in_force):
        start = max(at, begin)
        end = in_force[i + 1][0] if i + 1 < len(in_force) else finish
        if end <= start:  # replaced at once (the start-up hold before the initial command)
            continue
        period = command.get("period")
        window = float(period) if _is_number(period) and period > 0 else default_window
        out.append(Segment(command, start, end, window, at))
    return out


def _mm_or_none(metres: float) -> float | None:
    """mm, or None where there was nothing to measure (JSON has no NaN)."""
    return 1e3 * metres if math.isfinite(metres) else None


def segment_figures(segment: Segment, t: FloatArray, err: FloatArray) -> dict[str, Any]:
    """RMSE [mm] of each of the segment's full windows, the last of them, and of the whole
    segment after its blend (None where a window or the segment has no samples)."""
    blend = segment.command.get("blend_s")
    settled = max(segment.start, segment.origin + (float(blend) if _is_number(blend) else 0.0))
    wins = [{"start": a, "end": b, "rmse_mm": _mm_or_none(window_rmse(t, err, a, b))}
            for a, b in segment.windows()]
    return {"name": segment.name, "command": segment.command, "start": segment.start,
            "end": segment.end, "window_s": segment.window, "windows": wins,
            "last_rmse_mm": wins[-1]["rmse_mm"] if wins else None,
            "rmse_mm": _mm_or_none(window_rmse(t, err, min(settled, segment.end), segment.end))}
