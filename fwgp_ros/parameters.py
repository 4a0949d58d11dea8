"""Parameter schemas and their checks, ROS-free so that the headless runner and the docs
read them without rclpy; :mod:`fwgp_ros.ros.params` declares them on a node."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

Check = Callable[[Any], str | None]

# Why a parameter is read-only: every parameter that is not ``live`` names one of these keys;
# its descriptor says the reason (``ros2 param describe``), the docs' tables the key.
BUILT, LEARNT, SAFETY, TIMING = "built", "learnt", "safety", "timing"
WIRING, ONCE, SEED, COMMAND_DEFAULTS = "wiring", "once", "seed", "defaults"
READ_ONLY_REASONS = {
    BUILT: "the node built its solver, filter or model from it at startup",
    LEARNT: "what the model has learnt so far depends on it",
    SAFETY: "a safety bound or watchdog: nothing on the ROS domain may loosen it while the arm "
            "runs",
    TIMING: "it sets the node's timing (mode, timers, waits) at startup",
    WIRING: "it names a topic, frame, file or robot model the node set up at startup",
    ONCE: "used once, when the run starts",
    SEED: "it seeds a random stream at startup, so that a run repeats",
    COMMAND_DEFAULTS: "a default of a command's missing fields, checked and built at startup",
}


def read_only(reason: str) -> str:
    """A read-only parameter's descriptor text."""
    return f"read-only: {READ_ONLY_REASONS[reason]}; restart the node to change it"


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    checks: tuple[Check, ...] = ()
    live: bool = False  # settable at runtime (the node must then apply it: ``on_change``)
    fixed: str = ""  # why it is not live: a key of READ_ONLY_REASONS

    def __post_init__(self) -> None:
        if self.live == (self.fixed in READ_ONLY_REASONS):
            raise ValueError(f"parameter '{self.name}': either live or fixed for one of "
                             f"{sorted(READ_ONLY_REASONS)}")


def declared_range(p: Param) -> tuple[float, float] | None:
    """The closed interval a scalar number's checks imply, for its descriptor (``ros2 param
    describe`` shows it; rclpy refuses values outside it). The checks stay the judge: a
    ``positive`` value's range starts at 0, which the check still refuses."""
    if not _finite(p.default):
        return None
    bounds = [RANGES[c] for c in p.checks if c in RANGES]
    if not bounds:
        return None
    return max(b[0] for b in bounds), min(b[1] for b in bounds)


def checked(p: Param, value: Any, where: str) -> Any:
    for check in p.checks:
        problem = check(value)
        if problem:
            raise ParameterError(f"{where}parameter '{p.name}' = {value!r}: {problem}")
    return value


LARGEST = sys.float_info.max
RANGES: dict[Check, tuple[float, float]] = {}  # a check → the closed interval it implies
OPEN_BELOW: set[Check] = set()  # the checks whose interval excludes its lower end
ELEMENTS: dict[Check, str] = {}  # an array's check → what it demands, as text


def finite(v: Any) -> str | None:
    return None if _finite(v) else "must be a finite number"


def positive(v: Any) -> str | None:
    return None if _finite(v) and v > 0 else "must be a finite number > 0"


def non_negative(v: Any) -> str | None:
    return None if _finite(v) and v >= 0 else "must be a finite number >= 0"


def at_least_one(v: Any) -> str | None:
    return None if _finite(v) and v >= 1 else "must be a finite number >= 1"


def fraction(v: Any) -> str | None:
    return None if _finite(v) and 0 <= v <= 1 else "must be a number in [0, 1]"


def npz_path(v: Any) -> str | None:
    """A model file's path: an ``.npz``, so a live path cannot name a script or a config."""
    return None if isinstance(v, str) and v.endswith(".npz") and len(v) > 4 else (
        "must be the path of a .npz file")


def one_of(*options: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else f"must be one of {list(options)}"

    return check


def length(n: int) -> Check:
    def check(v: Any) -> str | None:
        return None if len(v) == n else f"must have {n} elements, has {len(v)}"

    ELEMENTS[check] = f"{n} values"
    return check


def all_finite(v: Any) -> str | None:
    return None if all(_finite(x) for x in v) else "every element must be a finite number"


def all_non_negative(v: Any) -> str | None:
    return None if all(_finite(x) and x >= 0 for x in v) else "every element must be >= 0"


def all_positive(v: Any) -> str | None:
    return None if all(_finite(x) and x > 0 for x in v) else "every element must be > 0"


def between(low: float, high: float, above_low: bool = False) -> Check:
    """low ≤ v ≤ high (low < v with ``above_low``), declared as the parameter's range."""
    def check(v: Any) -> str | None:
        ok = _finite(v) and (v > low if above_low else v >= low) and v <= high
        return None if ok else f"must be in {'(' if above_low else '['}{low:g}, {high:g}]"

    RANGES[check] = (low, high)
    if above_low:
        OPEN_BELOW.add(check)
    return check


def each_at_most(bounds: Sequence[float]) -> Check:
    """Element i at most bounds[i]: a rating no parameter may raise."""
    def check(v: Any) -> str | None:
        over = [i for i, (x, b) in enumerate(zip(v, bounds)) if not x <= b]
        return None if not over else (
            f"element(s) {over} above their bounds {[float(b) for b in bounds]}")

    ELEMENTS[check] = f"each ≤ {_listed(bounds)}"
    return check


def each_at_least(bounds: Sequence[float]) -> Check:
    """Element i at least bounds[i]: a floor a live limit may not be lowered below."""
    def check(v: Any) -> str | None:
        under = [i for i, (x, b) in enumerate(zip(v, bounds)) if not x >= b]
        return None if not under else (
            f"element(s) {under} below their floors {[float(b) for b in bounds]}")

    ELEMENTS[check] = f"each ≥ {_listed(bounds)}"
    return check


def _listed(bounds: Sequence[float]) -> str:
    return "[" + ", ".join(f"{float(b):.4g}" for b in bounds) + "]"


def element_constraints(p: Param) -> str:
    """What an array parameter's checks demand of its elements ('' for a scalar): rclpy
    declares ranges for scalars only, so ``ros2 param describe`` shows this text instead."""
    return ", ".join(ELEMENTS[c] for c in p.checks if c in ELEMENTS)


ELEMENTS.update({all_finite: "each finite", all_non_negative: "each ≥ 0",
                 all_positive: "each > 0"})
RANGES.update({
    positive: (0.0, LARGEST), non_negative: (0.0, LARGEST), at_least_one: (1.0, LARGEST),
    fraction: (0.0, 1.0),
})
OPEN_BELOW.add(positive)


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def resolve(params: Sequence[Param], values: dict[str, Any], where: str) -> dict[str, Any]:
    """``params``' defaults overridden by ``values`` (from a parameter file) and validated as
    :func:`declare` does, for the headless runner; ``where`` names the source in errors."""
    known = {p.name for p in params}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"{where}: unknown parameter(s) {unknown}")
    out: dict[str, Any] = {}
    for p in params:
        value = values.get(p.name, p.default)
        numeric = isinstance(p.default, float) and isinstance(value, int)
        if not numeric and not isinstance(value, type(p.default)):
            raise ParameterError(f"{where}: parameter '{p.name}': wrong type (expected "
                                 f"{type(p.default).__name__} like {p.default!r}), got {value!r}")
        value = float(value) if numeric else value
        if isinstance(value, list):
            value = [float(x) if isinstance(x, int) and not isinstance(x, bool)
                     and p.default and isinstance(p.default[0], float) else x for x in value]
        out[p.name] = checked(p, value, f"{where}: ")
    return out
