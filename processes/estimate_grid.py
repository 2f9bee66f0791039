"""The grid localization's estimate finds its cluster on (:meth:`processes.localization.
Localization.estimate`): cells of the cluster radius over the field and its margin, with an
empty border cell all around, and the densest 3 x 3 block of cells of a weighted cloud.

Written for few numpy calls (the estimate runs on every step, and the calls' overhead, not the
arithmetic on a few hundred particles, is what costs): the blocks' cells and membership are
tables built once per grid, so a block's sum is one gather and one reduction, and its members
one lookup.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from processes.field import HALF_LENGTH_M, HALF_WIDTH_M
from processes.goalpost_model import MARGIN_M


@functools.lru_cache(maxsize=4)
def _blocks(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """The 3 x 3 blocks of an ``nx`` x ``ny`` grid with an empty border: per block (flat over the
    ``nx - 2`` x ``ny - 2`` inner cells), its nine cells' flat indices, ``(9, blocks)``, in the
    order a block's sum adds them (row-major offsets: always the same order, so the same
    particles give the same estimate), and whether each cell of the grid is in it, ``(blocks,
    nx * ny)``."""
    bx, by = np.meshgrid(np.arange(1, nx - 1), np.arange(1, ny - 1), indexing="ij")
    cells = np.array([((bx + dx) * ny + (by + dy)).ravel() for dx in (-1, 0, 1) for dy in (-1, 0, 1)])
    member = np.zeros((cells.shape[1], nx * ny), dtype=bool)
    member[np.arange(cells.shape[1])[None, :], cells] = True
    cells.flags.writeable = member.flags.writeable = False
    return cells, member


class EstimateGrid:
    """Square cells of ``cell_m`` covering the field, its margin and a border."""

    def __init__(self, cell_m: float) -> None:
        self.cell_m = cell_m
        self.x0 = -HALF_LENGTH_M - MARGIN_M - cell_m
        self.y0 = -HALF_WIDTH_M - MARGIN_M - cell_m
        self.shape = (int(math.ceil(-2 * self.x0 / cell_m)) + 1, int(math.ceil(-2 * self.y0 / cell_m)) + 1)
        self.inv_cell = 1.0 / cell_m
        self._block_cells, self._block_member = _blocks(*self.shape)

    def densest_block(self, xs: np.ndarray, ys: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Per particle (at ``xs``, ``ys`` with weights ``w``), whether it lies in the 3 x 3 block
        of cells holding the most weight (the first such block in row-major order)."""
        nx, ny = self.shape
        ix = ((xs - self.x0) * self.inv_cell).astype(np.intp)
        iy = ((ys - self.y0) * self.inv_cell).astype(np.intp)
        # clipped to 1 .. n-2, so the border cells are empty and the 3 x 3 sums need no padding
        np.minimum(np.maximum(ix, 1, out=ix), nx - 2, out=ix)
        np.minimum(np.maximum(iy, 1, out=iy), ny - 2, out=iy)
        cells = ix * ny + iy
        grid = np.bincount(cells, weights=w, minlength=nx * ny)
        # a reduction over the first axis adds a block's nine cells one after the other
        block = np.add.reduce(grid[self._block_cells], axis=0)
        return self._block_member[int(np.argmax(block))][cells]
