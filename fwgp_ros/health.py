"""Diagnostics levels from documented thresholds (docs/architecture.md, "Diagnostics").

Why thresholds: a 500 Hz Python loop sharing its cores with the pipeline's other processes
wakes late often without tracking suffering, and "any miss = WARN" (or even 1 %) made
``/diagnostics`` yellow in most of a healthy run's messages, so a monitor said nothing (the
measurement behind the default: docs/architecture.md). Now:

- OK: nothing below applies.
- WARN: more than ``diagnostics_miss_warn`` (default 25 %) of a realtime window's ticks missed
  their deadline (lockstep ticks have none); or a node's own warning, such as a stale input
  it holds through (no recent command, no model yet).
- ERROR: an input rejected as invalid in the window (a NaN, a wrong length, an unusable
  model: its sender breaks the topic's contract; each is also logged as an error).

ROS-free, so that the levels are tested without a graph.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
DEFAULT_MISS_WARN = 0.25  # fraction of a window's ticks: late in one period of four


class Error(str):
    """A problem of level ERROR; a plain ``str`` problem is a WARN."""

    __slots__ = ()


def level(problems: Sequence[str]) -> int:
    if any(isinstance(p, Error) for p in problems):
        return ERROR
    return WARN if problems else OK


def loop_problems(figures: Mapping[str, float], lockstep: bool, miss_warn: float) -> list[str]:
    """The loop's WARN, if more than ``miss_warn`` of the window's ticks (``LoopStats``
    figures) missed their deadline in realtime."""
    ticks, misses = figures["ticks"], figures["deadline_misses"]
    if lockstep or ticks <= 0 or misses <= miss_warn * ticks:
        return []
    return [f"{int(misses)} of {int(ticks)} ticks missed their deadline "
            f"({100.0 * misses / ticks:.1f} % > {100.0 * miss_warn:g} %)"]


def rejected_problems(rejected: Mapping[str, int]) -> list[str]:
    """The ERROR for the inputs rejected in the window, by counter (e.g. ``bad_states``)."""
    counts = {k: n for k, n in rejected.items() if n}
    if not counts:
        return []
    detail = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    return [Error(f"invalid input rejected: {detail}")]
