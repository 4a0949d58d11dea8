"""The ``fwgp/model`` message: a sparse online GP's state as named array blocks."""

from __future__ import annotations

import math

import numpy as np
from std_msgs.msg import Float64MultiArray

from fwgp_ros.models.sogp import SparseOnlineGP
from fwgp_ros.ros.array_blocks import LayoutError, pack, unpack

MATRIX_BLOCKS = ("basis", "M", "S", "Q", "alpha", "C")  # alpha, C: the older layout (old bags)


STAMP_BLOCK = "stamp"  # s: stamp of the newest sample learned (-1 before the first)


def model_to_msg(gp: SparseOnlineGP, stamp: float = -1.0) -> Float64MultiArray:
    return pack({**gp.state(), STAMP_BLOCK: np.array(stamp)})


def msg_to_model(
    msg: Float64MultiArray, input_dim: int, output_dim: int, max_size: int | None = None,
    max_abs_mean: float = math.inf,
) -> tuple[SparseOnlineGP, float]:
    """The GP a message carries and its stamp (-inf if it has none); LayoutError if it is
    malformed (:func:`screened`) or inconsistent (:func:`model_of`)."""
    state, stamp = screened(msg, input_dim, max_size)
    return model_of(state, input_dim, output_dim, max_abs_mean), stamp


def screened(
    msg: Float64MultiArray, input_dim: int, max_size: int | None = None
) -> tuple[dict[str, np.ndarray], float]:
    """The state arrays and stamp of a message whose layout, basis size (at most ``max_size``)
    and values (finite) are a model's: the cheap checks, O(m²) with no factorisation, so a
    receiver can screen every message it gets. LayoutError otherwise."""
    blocks = unpack(msg)
    if max_size is not None and "basis" in blocks and blocks["basis"].shape[0] > max_size:
        raise LayoutError(f"model of {blocks['basis'].shape[0]} basis points exceeds the "
                          f"receiver's limit of {max_size}")
    if not all(np.isfinite(block).all() for block in blocks.values()):
        raise LayoutError("model holds values that are not finite")
    stamp = float("-inf")
    if STAMP_BLOCK in blocks:
        if blocks[STAMP_BLOCK].size != 1:
            raise LayoutError(f"block {STAMP_BLOCK!r} holds {blocks[STAMP_BLOCK].size} values")
        stamp = float(blocks.pop(STAMP_BLOCK)[0, 0])
    state: dict[str, np.ndarray] = {}
    for name, block in blocks.items():
        if name in MATRIX_BLOCKS:
            state[name] = block
        elif block.size == 1:
            state[name] = block.reshape(())
        elif name == "width" and block.size == input_dim:
            state[name] = block.ravel()
        else:
            raise LayoutError(f"block {name!r} holds {block.size} values, expected one")
    return state, stamp


def model_of(
    state: dict[str, np.ndarray], input_dim: int, output_dim: int,
    max_abs_mean: float = math.inf,
) -> SparseOnlineGP:
    """The GP of screened ``state``: LayoutError if it is of other dimensions, inconsistent
    (its check costs m³) or has a mean at a basis point beyond ``max_abs_mean`` (a finite
    model can still overflow when inverted)."""
    try:
        gp = SparseOnlineGP.from_state(state)
    except (ValueError, TypeError) as exc:
        raise LayoutError(str(exc)) from exc
    if gp.input_dim != input_dim or gp.output_dim != output_dim:
        raise LayoutError(
            f"model maps R^{gp.input_dim} -> R^{gp.output_dim}, expected "
            f"R^{input_dim} -> R^{output_dim}"
        )
    if gp.size and np.abs(gp.predict_batch(gp.basis)[0]).max() > max_abs_mean:
        raise LayoutError(f"model's mean exceeds {max_abs_mean:g} at a basis point")
    return gp
