"""Message classes by type name, and CDR decoding with them, for bags and raw subscriptions.

The PyPI wheels have no ``rosidl_runtime_py``: the class of ``pkg/msg/Type`` is imported from
the package's ``msg`` module, and bytes are decoded by rclpy's own deserializer, so a bag is
read exactly as a subscriber would have received it.

Only packages of :data:`MESSAGE_PACKAGES` are imported: a type name comes from data (a bag, the
graph), and importing whatever package it names would run any ``<name>/msg.py`` an attacker
put on the import path.
"""

from __future__ import annotations

import functools
import importlib
from typing import Any

from rclpy.serialization import deserialize_message

from fwgp_ros.bag.definitions import split_type
from fwgp_ros.bag.errors import CorruptBagError, UnknownTypeError

# ROS 2's own interface packages (rcl_interfaces and common_interfaces), which the project's
# wheels install; a message of any other package is refused by name, never imported.
MESSAGE_PACKAGES = frozenset({
    "action_msgs", "actionlib_msgs", "builtin_interfaces", "diagnostic_msgs", "geometry_msgs",
    "lifecycle_msgs", "nav_msgs", "rcl_interfaces", "rosgraph_msgs", "sensor_msgs",
    "service_msgs", "shape_msgs", "statistics_msgs", "std_msgs", "stereo_msgs",
    "trajectory_msgs", "type_description_interfaces", "unique_identifier_msgs",
    "visualization_msgs",
})


@functools.cache
def message_class(type_name: str) -> type[Any]:
    """The Python class of ``type_name``; UnknownTypeError if its package is not installed
    or not one of :data:`MESSAGE_PACKAGES`."""
    package, name = split_type(type_name)
    if package not in MESSAGE_PACKAGES or not (name.isidentifier() and name[:1].isupper()):
        raise UnknownTypeError(f"message type {type_name}: package {package!r} is not one of "
                               "the ROS interface packages this tool reads")
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise UnknownTypeError(f"message type {type_name} is not installed ({exc})") from exc


class UndecodableError(ValueError):
    """Bytes that are no CDR of the message type they came as."""


def deserialized(data: bytes, cls: type[Any]) -> Any:
    """The ``cls`` message ``data`` (CDR) holds; UndecodableError if it holds none."""
    try:
        return deserialize_message(data, cls)
    except Exception as exc:  # rclpy raises bare RuntimeErrors and more from C
        raise UndecodableError(f"{len(data)} bytes that are no {cls.__name__}: {exc}") from exc


def decode(type_name: str, data: bytes) -> Any:
    """The message ``data`` (CDR) holds; CorruptBagError if it does not decode as that type."""
    try:
        return deserialized(data, message_class(type_name))
    except UndecodableError as exc:
        raise CorruptBagError(f"a {type_name} message does not decode: {exc}") from exc
