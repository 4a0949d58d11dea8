"""What an MCAP chunk may declare before it is decompressed.

The mcap library decompresses a chunk whole into memory: zstd up to the size the chunk record
declares (or its frame header), lz4 to whatever the frame holds. A few kilobytes can declare
gigabytes, so every chunk is judged by its declarations first, and one beyond the budget is
refused unread: the reader through the summary's chunk index, ``bag_recover`` record by
record.
"""

from __future__ import annotations

import struct
from typing import BinaryIO

import lz4.frame
import zstandard

MAX_CHUNK_BYTES = 256 << 20  # the largest chunk decompressed (the recorder writes 64 KiB)
LZ4_MAX_RATIO = 256  # lz4 expands a byte to at most ~255: beyond, a frame must declare its size
CHUNK_OPCODE = 0x06
_HEAD = struct.Struct("<BQQQQI")  # opcode, record length, start, end, uncompressed size, crc
_FRAME_HEAD = 32  # bytes of the compressed data enough for a zstd or lz4 frame header


def problem(compression: str, uncompressed_size: int, compressed_size: int,
            head: bytes) -> str | None:
    """Why a chunk with these declarations (``head``: its compressed data's first bytes) may
    not be decompressed, or None."""
    declared = uncompressed_size
    if compression == "zstd":
        try:
            declared = max(declared, zstandard.frame_content_size(head))
        except zstandard.ZstdError:
            return "its zstd frame header does not parse"
    elif compression == "lz4":
        try:
            in_frame = lz4.frame.get_frame_info(head)["content_size"]
        except RuntimeError:
            return "its lz4 frame header does not parse"
        declared = max(declared, in_frame or compressed_size * LZ4_MAX_RATIO)
    elif compression:
        return f"compression {compression!r} is not zstd, lz4 or none"
    return too_large(declared)


def too_large(declared: int) -> str | None:
    """Why a chunk declaring ``declared`` bytes uncompressed is refused, or None."""
    if declared > MAX_CHUNK_BYTES:
        return f"it declares {declared} bytes uncompressed, more than the {MAX_CHUNK_BYTES} taken"
    return None


def indexed_chunk_problem(f: BinaryIO, offset: int) -> str | None:
    """:func:`problem` for the chunk record at ``offset`` of ``f``, read from its header."""
    f.seek(offset)
    fixed = f.read(_HEAD.size + 4)
    if len(fixed) < _HEAD.size + 4:
        return "its record ends early"
    opcode, _, _, _, size, _ = _HEAD.unpack_from(fixed)
    if opcode != CHUNK_OPCODE:
        return "the index points at no chunk"
    (name_length,) = struct.unpack_from("<I", fixed, _HEAD.size)
    if name_length > 64:
        return "its compression name is not one"
    rest = f.read(name_length + 8 + _FRAME_HEAD)
    if len(rest) < name_length + 8:
        return "its record ends early"
    compression = rest[:name_length].decode("utf-8", "replace")
    (compressed_size,) = struct.unpack_from("<Q", rest, name_length)
    return problem(compression, size, compressed_size, rest[name_length + 8:])
