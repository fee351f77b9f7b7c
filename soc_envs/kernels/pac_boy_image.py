"""The flat Pac-Boy view's image, :func:`soc_envs.core.pac_boy.image`, painted in one compiled loop (numba).

The batched flat view (:class:`soc_envs.envs.flat_vector.PacBoyFlatVectorEnv`) paints B
images a step; numpy's fancy indexing costs about as much as the game step itself
(the fruit channel alone is ~40 index writes per game), this loop a memset and ~40 byte
writes per game. Same bytes as the numpy function (tested).

Import this module only once the backend resolved to ``"numba"`` (it imports numba).
"""

from __future__ import annotations

import numpy as np

from soc_envs.core import pac_boy_maze as maze
from soc_envs.core.pac_boy import PacBoyState
from soc_envs.kernels import jit

AREA = maze.HEIGHT * maze.WIDTH
WALLS = maze.WALLS.astype(np.uint8).reshape(-1)
"""uint8[121]: the walls channel, row-major."""
CELL_FLAT = maze.CELL_Y * maze.WIDTH + maze.CELL_X
"""int64[76]: each open cell's position in a row-major channel."""
FRUIT_FLAT = CELL_FLAT[maze.FRUIT_CELLS]
"""int64[75]: each fruit slot's position in a row-major channel."""


@jit
def paint(pacboy, ghosts, fruits, walls, cell_flat, fruit_flat, out):
    """Write the images of B games into ``out`` (uint8[B, 4 * 121]: walls, ghosts, fruits, Pac-Boy).

    ``pacboy`` int64[B], ``ghosts`` int64[B, 2] (open-cell indices), ``fruits`` bool[B, 75].
    """
    area = walls.shape[0]
    for b in range(out.shape[0]):
        row = out[b]
        for k in range(area):
            row[k] = walls[k]
        for k in range(area, row.shape[0]):
            row[k] = 0
        for g in range(ghosts.shape[1]):
            row[area + cell_flat[ghosts[b, g]]] = 1
        for s in range(fruits.shape[1]):
            if fruits[b, s]:
                row[2 * area + fruit_flat[s]] = 1
        row[3 * area + cell_flat[pacboy[b]]] = 1


def image(state: PacBoyState) -> np.ndarray:
    """uint8[B, 4, 11, 11]: :func:`soc_envs.core.pac_boy.image` of ``state``, compiled."""
    batch = state.pacboy.shape[0]
    out = np.empty((batch, 4 * AREA), dtype=np.uint8)
    pacboy = np.ascontiguousarray(state.pacboy, dtype=np.int64)
    ghosts = np.ascontiguousarray(state.ghosts, dtype=np.int64)
    fruits = np.ascontiguousarray(state.fruits, dtype=np.bool_)
    paint(pacboy, ghosts, fruits, WALLS, CELL_FLAT, FRUIT_FLAT, out)
    return out.reshape(batch, 4, maze.HEIGHT, maze.WIDTH)
