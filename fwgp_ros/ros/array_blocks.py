"""Named 2-D arrays in one Float64MultiArray: how ``fwgp/model`` carries a GP.

Each ``layout.dim`` entry is one block: ``label`` its name, ``size`` its rows, ``stride`` its
columns; the blocks' row-major data follow each other in ``data`` in the order of ``dim``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension


class LayoutError(ValueError):
    """The message's layout does not describe its data."""


def pack(blocks: Mapping[str, np.ndarray]) -> Float64MultiArray:
    msg = Float64MultiArray()
    parts = []
    for name, value in blocks.items():
        a = np.atleast_2d(np.asarray(value, dtype=float))
        if a.ndim != 2:
            raise ValueError(f"block {name!r} has {a.ndim} dimensions, expected at most 2")
        msg.layout.dim.append(MultiArrayDimension(label=name, size=a.shape[0], stride=a.shape[1]))
        parts.append(a.ravel())
    msg.data = np.concatenate(parts).tolist() if parts else []
    return msg


def unpack(msg: Float64MultiArray) -> dict[str, np.ndarray]:
    """The blocks of ``msg``; LayoutError if sizes, names or values are inconsistent."""
    data = np.asarray(msg.data, dtype=float)
    offset = msg.layout.data_offset
    blocks: dict[str, np.ndarray] = {}
    for dim in msg.layout.dim:
        if dim.label in blocks or not dim.label:
            raise LayoutError(f"block label {dim.label!r} is empty or repeated")
        n = dim.size * dim.stride
        if offset + n > data.size:
            raise LayoutError(f"block {dim.label!r} runs past the end of the data")
        blocks[dim.label] = data[offset : offset + n].reshape(dim.size, dim.stride)
        offset += n
    if offset != data.size:
        raise LayoutError(f"layout covers {offset} values, the message has {data.size}")
    if not np.all(np.isfinite(data)):
        raise LayoutError("the data holds NaN or Inf")
    return blocks
