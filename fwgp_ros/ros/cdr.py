"""Canonical CDR (XCDR1, plain, little endian) bytes of rclpy messages, for the bags we write.

Why not rclpy's ``serialize_message``: with rmw_fastrtps (Jazzy) it returns the *estimated*
size (``rmw_serialize`` sets ``buffer_length`` to ``get_serialized_size``, which adds the
8-byte alignment of a float64 sequence's elements even when the sequence is empty), and its
padding bytes are never written (uninitialised heap). A JointState with empty ``velocity`` and
``effort`` thus comes out 8 bytes too long: rosbags, which allows at most 3 bytes of final
padding, refuses it ("CDR message size mismatch"), and two calls on one message may differ.

CDR (OMG CORBA CDR / DDS-XTypes 1.3 XCDR1) aligns each *primitive* to its size, relative to
the byte after the 4-byte encapsulation header; a sequence is a uint32 count and its
elements, so an empty sequence is the count alone: no element, hence no padding. That is what
Fast DDS puts on the wire (the recorder's bytes), what rosbags and mcap_ros2 decode, and what
:func:`serialize` writes, with every padding byte zero so that a message always gives the
same bytes. rclpy's ``deserialize_message`` reads both forms.
"""

from __future__ import annotations

import functools
import importlib
import struct
from collections.abc import Callable
from typing import Any

import numpy as np
from rosidl_parser import definition as d

HEADER = b"\x00\x01\x00\x00"  # CDR_LE, options 0
# rosidl basic type -> (struct code, size); octet and char are one byte each.
BASIC = {
    "boolean": ("?", 1), "octet": ("B", 1), "char": ("B", 1), "uint8": ("B", 1),
    "int8": ("b", 1), "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4),
    "int32": ("i", 4), "uint64": ("Q", 8), "int64": ("q", 8), "float": ("f", 4),
    "double": ("d", 8),
}
Encoder = Callable[[Any, bytearray], None]


def serialize(msg: Any) -> bytes:
    """The CDR bytes of ``msg`` (with the encapsulation header), as Fast DDS sends them."""
    out = bytearray(HEADER)
    _encoder(type(msg))(msg, out)
    return bytes(out)


def _align(out: bytearray, size: int) -> None:
    pad = -(len(out) - 4) % size
    if pad:
        out += b"\x00" * pad


def _byte_value(value: Any) -> int:
    """octet fields hold ``bytes`` of length 1, char fields a 1-character ``str``."""
    if isinstance(value, bytes | bytearray):
        return value[0]
    if isinstance(value, str):
        return ord(value)
    return int(value)


def _basic(type_name: str) -> Encoder:
    code, size = BASIC[type_name]
    fmt = struct.Struct("<" + code)
    convert = _byte_value if type_name in ("octet", "char") else None

    def encode(value: Any, out: bytearray) -> None:
        _align(out, size)
        out += fmt.pack(convert(value) if convert else value)

    return encode


def _string(value: str, out: bytearray) -> None:
    data = value.encode()
    _align(out, 4)
    out += struct.pack("<I", len(data) + 1)
    out += data
    out += b"\x00"


def _count(n: int, out: bytearray) -> None:
    _align(out, 4)
    out += struct.pack("<I", n)


def _basic_elements(type_name: str) -> Callable[[Any, bytearray], int]:
    """Writes a run of basic values (aligned only if there is one); returns how many."""
    code, size = BASIC[type_name]
    dtype = np.dtype("<" + code)
    if type_name in ("octet", "char"):
        def convert(values: Any) -> Any:
            if isinstance(values, bytes | bytearray):
                return np.frombuffer(values, np.uint8)
            return np.asarray([_byte_value(v) for v in values], np.uint8)
    else:
        def convert(values: Any) -> Any:
            return np.asarray(values, dtype)

    def encode(values: Any, out: bytearray) -> int:
        array = convert(values)
        if array.size:
            _align(out, size)
            out += array.astype(dtype, copy=False).tobytes()
        return int(array.size)

    return encode


def _field(typ: d.AbstractType) -> Encoder:
    if isinstance(typ, d.BasicType):
        if typ.typename not in BASIC:
            raise TypeError(f"CDR of {typ.typename} is not supported")
        return _basic(typ.typename)
    if isinstance(typ, d.AbstractString):
        return _string
    if isinstance(typ, d.AbstractWString):
        raise TypeError("CDR of wstring is not supported")
    if isinstance(typ, d.NamespacedType):
        return _nested(typ)
    if isinstance(typ, d.AbstractNestedType):
        element = typ.value_type
        bounded = isinstance(typ, d.Array)
        if isinstance(element, d.BasicType) and element.typename in BASIC:
            elements = _basic_elements(element.typename)
            if bounded:
                def fixed_basic(values: Any, out: bytearray) -> None:
                    elements(values, out)
                return fixed_basic

            def sequence_basic(values: Any, out: bytearray) -> None:
                _count(len(values), out)
                elements(values, out)
            return sequence_basic
        one = _field(element)

        def nested(values: Any, out: bytearray) -> None:
            if not bounded:
                _count(len(values), out)
            for value in values:
                one(value, out)
        return nested
    raise TypeError(f"CDR of {typ} is not supported")


def _nested(typ: d.NamespacedType) -> Encoder:
    module = importlib.import_module(".".join(typ.namespaces))
    cls = getattr(module, typ.name)

    def encode(value: Any, out: bytearray) -> None:
        _encoder(cls)(value, out)

    return encode


@functools.cache
def _encoder(cls: type[Any]) -> Encoder:
    """The encoder of one message class, built once from its rosidl field types."""
    names = list(cls.get_fields_and_field_types())  # in order; __slots__ has one more
    fields = [("_" + name, _field(typ)) for name, typ in zip(names, cls.SLOT_TYPES,
                                                             strict=True)]
    if not fields:  # an empty message carries rosidl's one uint8 placeholder
        def empty(_msg: Any, out: bytearray) -> None:
            out += b"\x00"
        return empty

    def encode(msg: Any, out: bytearray) -> None:
        for slot, field in fields:
            field(getattr(msg, slot), out)

    return encode

