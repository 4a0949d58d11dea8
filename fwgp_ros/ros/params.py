"""Parameters declared with descriptors and validated at startup, and live where that is safe.

A bad value must stop the node with a message naming the parameter, not crash it later. A
``live`` parameter (a gain, a limit: what a node reads afresh on every tick) may be changed with
``ros2 param set``; the same checks refuse a bad value with the reason, and the node's
``on_change`` applies a good one. Every other parameter is read-only, because the node built
something from it at startup (a model, a filter, a subscription); its descriptor says so.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

Check = Callable[[Any], str | None]
OnChange = Callable[[str, Any], None]
READ_ONLY = "read-only: used once at startup; restart the node to change it"


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    checks: tuple[Check, ...] = ()
    live: bool = False  # settable at runtime (the node must then apply it: ``on_change``)


def declare(node: Node, params: Sequence[Param],
            on_change: OnChange | None = None) -> dict[str, Any]:
    """Declare ``params`` on ``node`` and return their validated values. The ``live`` ones
    can be set later: a good value is stored in the returned dict, then ``on_change(name,
    value)`` is called; the others are read-only."""
    values: dict[str, Any] = {}
    for p in params:
        descriptor = ParameterDescriptor(
            description=p.description, read_only=not p.live,
            additional_constraints="settable at runtime" if p.live else READ_ONLY)
        _add_range(descriptor, p)
        try:
            value = node.declare_parameter(p.name, p.default, descriptor).value
        except InvalidParameterValueException as exc:
            low, high = declared_range(p) or (math.nan, math.nan)
            bound = f">= {low:g}" if high == LARGEST else f"in [{low:g}, {high:g}]"
            raise ParameterError(f"parameter '{p.name}': must be {bound} (its declared range)"
                                 ) from exc
        except (InvalidParameterTypeException, ParameterException) as exc:
            raise ParameterError(
                f"parameter '{p.name}': wrong type (expected {type(p.default).__name__}"
                f" like {p.default!r}): {exc}"
            ) from exc
        if isinstance(p.default, list | tuple) and value is not None:
            value = list(value)
        values[p.name] = _checked(p, value, "")
    live = {p.name: p for p in params if p.live}
    if live:
        node.add_on_set_parameters_callback(
            lambda changed: _set_live(changed, live, values, on_change))
    return values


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


def _add_range(descriptor: ParameterDescriptor, p: Param) -> None:
    bounds = declared_range(p)
    if bounds is None:
        return
    low, high = bounds
    if isinstance(p.default, int):
        descriptor.integer_range = [IntegerRange(
            from_value=math.ceil(low), to_value=min(math.floor(high), sys.maxsize), step=0)]
    else:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=low, to_value=high, step=0.0)]


def _set_live(changed: list[Parameter], live: dict[str, Param], values: dict[str, Any],
              on_change: OnChange | None) -> SetParametersResult:
    """All of ``changed`` that are in ``live`` pass their checks, then apply; or none does.
    rclpy has already refused read-only parameters and changes of type."""
    accepted: dict[str, Any] = {}
    for param in changed:
        p = live.get(param.name)
        if p is None:
            continue  # another group's parameter: its own callback judges it
        value = list(param.value) if isinstance(p.default, list | tuple) else param.value
        try:
            accepted[p.name] = _checked(p, value, "")
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    for name, value in accepted.items():
        values[name] = value
        if on_change is not None:
            on_change(name, value)
    return SetParametersResult(successful=True)


def _checked(p: Param, value: Any, where: str) -> Any:
    for check in p.checks:
        problem = check(value)
        if problem:
            raise ParameterError(f"{where}parameter '{p.name}' = {value!r}: {problem}")
    return value


LARGEST = sys.float_info.max
RANGES: dict[Check, tuple[float, float]] = {}  # a check → the closed interval it implies
OPEN_BELOW: set[Check] = set()  # the checks whose interval excludes its lower end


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

    return check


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
        out[p.name] = _checked(p, value, f"{where}: ")
    return out
