"""Message classes by type name, and CDR decoding with them, for bags and raw subscriptions.

The PyPI wheels have no ``rosidl_runtime_py``: the class of ``pkg/msg/Type`` is imported from
the package's ``msg`` module, and bytes are decoded by rclpy's own deserializer, so a bag is
read exactly as a subscriber would have received it.
"""

from __future__ import annotations

import functools
import importlib
from typing import Any

from rclpy.serialization import deserialize_message

from fwgp_ros.bag.definitions import split_type
from fwgp_ros.bag.errors import CorruptBagError, UnknownTypeError


@functools.cache
def message_class(type_name: str) -> type[Any]:
    """The Python class of ``type_name``; UnknownTypeError if its package is not installed."""
    package, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise UnknownTypeError(f"message type {type_name} is not installed ({exc})") from exc


def decode(type_name: str, data: bytes) -> Any:
    """The message ``data`` (CDR) holds; CorruptBagError if it does not decode as that type."""
    cls = message_class(type_name)
    try:
        return deserialize_message(data, cls)
    except Exception as exc:  # rclpy raises bare RuntimeErrors and more from C
        raise CorruptBagError(f"a {type_name} message does not decode: {exc}") from exc
