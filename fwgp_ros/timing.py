"""Absolute-deadline loop timing and its statistics, shared by every node's loop.

The VM stalls for tens of milliseconds at times, so loops keep absolute deadlines (no drift)
and count misses honestly: a period misses when its work ends after the next deadline.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np


class DeadlineClock:
    """Deadlines k·period after the start; after a lag of ``max_lag_periods`` it re-anchors."""

    def __init__(
        self,
        period: float,
        max_lag_periods: int = 25,
        now: Callable[[], float] = time.monotonic,
    ) -> None:
        if period <= 0:
            raise ValueError(f"period must be positive, got {period}")
        self.period = period
        self.max_lag_periods = max_lag_periods
        self._now = now
        self.deadline = now()
        self.dropped_periods = 0

    def remaining(self) -> float:
        """Seconds until the current deadline (negative when late)."""
        return self.deadline - self._now()

    def advance(self) -> None:
        """Move to the next deadline; drop the backlog if the loop fell too far behind."""
        self.deadline += self.period
        lag = self._now() - self.deadline
        if lag > self.max_lag_periods * self.period:
            skipped = int(lag // self.period)
            self.deadline += skipped * self.period
            self.dropped_periods += skipped


class LoopStats:
    """Per-window loop figures for /diagnostics: rate, period jitter, deadline misses, and the
    age of the input each tick acted on."""

    def __init__(self, period: float, now: Callable[[], float] = time.monotonic) -> None:
        self.period = period
        self._now = now
        self._start_window()

    def _start_window(self) -> None:
        self._window_start = self._now()
        self._last_tick: float | None = None
        self._intervals: list[float] = []
        self._work: list[float] = []
        self._input_ages: list[float] = []
        self._ticks = 0
        self._misses = 0

    def tick_started(self) -> float:
        now = self._now()
        if self._last_tick is not None:
            self._intervals.append(now - self._last_tick)
        self._last_tick = now
        self._ticks += 1
        return now

    def tick_finished(self, started: float, deadline: float) -> None:
        """``deadline`` is the start of this tick's slot; work must end within one period."""
        now = self._now()
        self._work.append(now - started)
        if now > deadline + self.period:
            self._misses += 1

    def input_age(self, age: float) -> None:
        """How old [s] the newest input was when a tick began (its stamp to the tick)."""
        self._input_ages.append(age)

    def summary(self) -> dict[str, float]:
        """Figures of the window since the last call, then start a new window."""
        elapsed = max(self._now() - self._window_start, 1e-9)
        intervals = np.asarray(self._intervals) if self._intervals else np.zeros(1)
        work = np.asarray(self._work) if self._work else np.zeros(1)
        figures = {
            "rate_hz": self._ticks / elapsed,
            "period_p50_ms": 1e3 * float(np.percentile(intervals, 50)),
            "period_p99_ms": 1e3 * float(np.percentile(intervals, 99)),
            "period_max_ms": 1e3 * float(intervals.max()),
            "work_p50_us": 1e6 * float(np.percentile(work, 50)),
            "work_p99_us": 1e6 * float(np.percentile(work, 99)),
            "deadline_misses": float(self._misses),
            "deadline_miss_pct": 100.0 * self._misses / max(self._ticks, 1),
            "ticks": float(self._ticks),
            "window_s": elapsed,
        }
        if self._input_ages:
            ages = 1e3 * np.asarray(self._input_ages)
            figures |= {"input_age_p50_ms": float(np.percentile(ages, 50)),
                        "input_age_p99_ms": float(np.percentile(ages, 99)),
                        "input_age_max_ms": float(ages.max())}
        last = self._last_tick
        self._start_window()
        self._last_tick = last
        return figures


RESTART_JUMP = 1.0  # s
STAMP_TOLERANCE = 1e-6  # s: stamps this close are the same instant (float sums of periods)


def stamp_parts(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of a ``builtin_interfaces/Time`` for ``seconds``."""
    sec = math.floor(seconds)
    return sec, min(round((seconds - sec) * 1e9), 999_999_999)


def stamp_seconds(sec: int, nanosec: int) -> float:
    """The seconds a stamp reads as: every node reads them so, and the headless loop too."""
    return sec + 1e-9 * nanosec


def as_stamped(seconds: float) -> float:
    """``seconds`` as a node reads it back from a stamp (to the nanosecond, in its last bits
    what the nodes compute with), so that the headless loop computes what they compute."""
    return stamp_seconds(*stamp_parts(seconds))


def elapsed(stamp: float, since: float, interval: float) -> bool:
    """At least ``interval`` s from ``since`` to ``stamp``, read to :data:`STAMP_TOLERANCE`:
    stamps made by summing periods and stamps read from nanoseconds differ in the last bits,
    and an exact comparison at a multiple of the period would decide by those bits."""
    return stamp - since >= interval - STAMP_TOLERANCE


def restarted(stamp: float, newest: float) -> bool:
    """A stamp this far behind the newest one: its source restarted (or the newest one was
    bogus, far in the future). Start over from it, rather than drop every later message."""
    return stamp < newest - RESTART_JUMP


T = TypeVar("T")


class StampedHistory(Generic[T]):
    """The last ``size`` values of a stream, for "the value in force at t": the newest one
    stamped at or before it. A stamp not after the newest starts a new timeline (a restarted
    source), so values of the old one are never paired with the new."""

    def __init__(self, size: int = 64) -> None:  # 0.128 s at 500 Hz: more than any IK lead
        self._items: deque[tuple[float, T]] = deque(maxlen=size)

    def add(self, stamp: float, value: T) -> None:
        if self._items and stamp <= self._items[-1][0]:
            self._items.clear()
        self._items.append((stamp, value))

    def at(self, t: float) -> tuple[float, T] | None:
        """(stamp, value) in force at ``t`` (to :data:`STAMP_TOLERANCE`); None if none is."""
        for stamp, value in reversed(self._items):
            if stamp <= t + STAMP_TOLERANCE:
                return stamp, value
        return None

    def value_at(self, t: float) -> T | None:
        found = self.at(t)
        return None if found is None else found[1]

    def clear(self) -> None:
        self._items.clear()


class TokenBucket:
    """At most ``rate`` events a second on average, bursts of up to ``rate`` (at least one):
    what a node accepts from a topic anyone may flood."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.capacity = max(rate, 1.0)
        self.tokens = self.capacity
        self.last: float | None = None

    def take(self, now: float) -> bool:
        """Whether an event at ``now`` [s, monotonic] is within the budget (and spend it)."""
        if self.last is not None:
            self.tokens = min(self.capacity, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True
