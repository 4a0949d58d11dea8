"""Parameters declared with descriptors and validated at startup, and live where that is safe.

A bad value must stop the node with a message naming the parameter, not crash it later. A
``live`` parameter (a gain, a limit: what a node reads afresh on every tick) may be changed with
``ros2 param set``; the same checks refuse a bad value with the reason, and the node's
``on_change`` applies a good one. Every other parameter is read-only, and its descriptor says
why (:attr:`fwgp_ros.parameters.Param.fixed`): the node built something from it at startup, it
is a safety bound, it sets the timing, ...
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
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

from fwgp_ros.parameters import (
    LARGEST,
    Param,
    ParameterError,
    checked,
    declared_range,
    element_constraints,
    read_only,
)
from fwgp_ros.ros.runner import LoopingNode

OnChange = Callable[[str, Any], None]


def declare(node: Node, params: Sequence[Param],
            on_change: OnChange | None = None) -> dict[str, Any]:
    """Declare ``params`` on ``node`` and return their validated values. The ``live`` ones
    can be set later: a good value is stored in the returned dict, then ``on_change(name,
    value)`` is called; the others are read-only."""
    values: dict[str, Any] = {}
    for p in params:
        settable = "settable at runtime" if p.live else read_only(p.fixed)
        elements = element_constraints(p)
        descriptor = ParameterDescriptor(
            description=p.description, read_only=not p.live,
            additional_constraints=f"{elements}; {settable}" if elements else settable)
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
        values[p.name] = checked(p, value, "")
    live = {p.name: p for p in params if p.live}
    if live:
        node.add_on_set_parameters_callback(
            lambda changed: _set_live(node, changed, live, values, on_change))
    return values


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


def _set_live(node: Node, changed: list[Parameter], live: dict[str, Param],
              values: dict[str, Any], on_change: OnChange | None) -> SetParametersResult:
    """All of ``changed`` that are in ``live`` pass their checks, then apply; or none does.
    rclpy has already refused read-only parameters and changes of type."""
    accepted: dict[str, Any] = {}
    for param in changed:
        p = live.get(param.name)
        if p is None:
            continue  # another group's parameter: its own callback judges it
        value = list(param.value) if isinstance(p.default, list | tuple) else param.value
        try:
            accepted[p.name] = checked(p, value, "")
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    for name, value in accepted.items():
        values[name] = value
        if on_change is not None:
            on_change(name, value)
        if isinstance(node, LoopingNode):  # anyone on the domain may set it, at any rate
            node.throttled("info", f"{name} set to {value}", key="parameter set")
    return SetParametersResult(successful=True)
