"""Standard normal draws for one vector a period, taken from the generator in blocks.

A call of numpy's generator costs about 2 µs whatever it draws; drawing ``BLOCK`` periods at a
time gives the same sequence as one draw a period (the generator fills a block in order), so a
seeded run is the same to the bit, at a fraction of the cost.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BLOCK = 500  # periods drawn at a time


class BlockNormals:
    def __init__(self, seed: int, width: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.block = np.empty((0, width))
        self.next = 0

    def draw(self) -> FloatArray:
        """The next period's ``width`` standard normal draws (a view: read, do not keep)."""
        row = self.upcoming()
        self.next += 1
        return row

    def upcoming(self) -> FloatArray:
        """What :meth:`draw` returns next, not yet taken (for a step that may fail)."""
        if self.next == self.block.shape[0]:
            self.block = self.rng.standard_normal((BLOCK, self.block.shape[1]))
            self.next = 0
        return self.block[self.next]
