"""The flat Pac-Boy view's image, :func:`soc_envs.core.pac_boy.image`, painted in one compiled loop (numba).

The batched flat view (:class:`soc_envs.envs.flat_vector.PacBoyFlatVectorEnv`) paints B
images a step. numpy's fancy indexing costs about as much as the game step itself (the
fruit channel alone is ~40 index writes per game); here each game's image starts as a block
copy of a walls-only template, then one compiled loop writes its ones and, without a
branch, each fruit slot's flag. Same bytes as the numpy function (tested).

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


TEMPLATE = np.concatenate([WALLS, np.zeros(3 * AREA, dtype=np.uint8)])
"""uint8[4 * 121]: an image with the walls and nothing else, the start of every game's image."""


@jit
def paint(pacboy, ghosts, fruits, cell_flat, fruit_flat, out):
    """Write the ghosts, fruits and Pac-Boy of B games into ``out`` (uint8[B, 4 * 121], each row :data:`TEMPLATE`).

    ``pacboy`` int64[B], ``ghosts`` int64[B, 2] (open-cell indices), ``fruits`` bool[B, 75].
    """
    area = out.shape[1] // 4
    for b in range(out.shape[0]):
        row = out[b]
        for g in range(ghosts.shape[1]):
            row[area + cell_flat[ghosts[b, g]]] = 1
        for s in range(fruits.shape[1]):
            # the flag itself, 0 or 1, over the template's 0: no branch. A branch on a fruit that is
            # there half the time mispredicts often; that cost about 4x the whole kernel (300 vs 75
            # us at B = 1024)
            row[2 * area + fruit_flat[s]] = fruits[b, s]
        row[3 * area + cell_flat[pacboy[b]]] = 1


def image(state: PacBoyState) -> np.ndarray:
    """uint8[B, 4, 11, 11]: :func:`soc_envs.core.pac_boy.image` of ``state``, compiled."""
    batch = state.pacboy.shape[0]
    out = np.empty((batch, 4 * AREA), dtype=np.uint8)
    # numpy's broadcast copy writes the walls and the zeros row by row as block copies; a byte
    # loop in the kernel took as long as the game step itself (about 1.2 us a game)
    out[:] = TEMPLATE
    pacboy = np.ascontiguousarray(state.pacboy, dtype=np.int64)
    ghosts = np.ascontiguousarray(state.ghosts, dtype=np.int64)
    fruits = np.ascontiguousarray(state.fruits, dtype=np.bool_)
    paint(pacboy, ghosts, fruits, CELL_FLAT, FRUIT_FLAT, out)
    return out.reshape(batch, 4, maze.HEIGHT, maze.WIDTH)
