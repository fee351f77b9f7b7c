"""The Pac-Boy maze of the paper and the tables derived from it.

Coordinates: x is the column, y the row, (0, 0) the top-left corner. Open cells are
numbered 0 .. 75 in row-major order; every per-cell array below uses that numbering.
Pac-Boy starts on the last open cell (x=10, y=10), so the 75 fruit cells are the
open cells 0 .. 74 (ghost starts included) and fruit agent ``i`` owns open cell ``i``.
"""

from __future__ import annotations

import numpy as np

MAZE = (
    "....#.#....",
    ".##.#.#.##.",
    "...........",
    ".#.##.##.#.",
    ".#.##.##.#.",
    "G#..G....#.",
    ".###.#.###.",
    "...........",
    "###.###.###",
    "....###....",
    ".##.....##P",
)
"""``#`` wall, ``P`` Pac-Boy's start, ``G`` a ghost's start, ``.`` open."""

HEIGHT = len(MAZE)
WIDTH = len(MAZE[0])

UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3
"""Flat actions."""
NUM_ACTIONS = 4
ACTION_NAMES = ("up", "down", "left", "right")
_DELTAS = ((0, -1), (0, 1), (-1, 0), (1, 0))  # (dx, dy) per action

WALLS = np.array([[ch == "#" for ch in row] for row in MAZE], dtype=bool)
"""bool[11, 11], indexed [y, x]."""

_open_yx = np.argwhere(~WALLS)  # row-major order
CELL_Y = _open_yx[:, 0].astype(np.int64)
"""int64[76]: row of each open cell."""
CELL_X = _open_yx[:, 1].astype(np.int64)
"""int64[76]: column of each open cell."""
NUM_CELLS = len(CELL_X)

CELL_INDEX = np.full((HEIGHT, WIDTH), -1, dtype=np.int64)
"""int64[11, 11]: open-cell index at [y, x], -1 on walls."""
CELL_INDEX[CELL_Y, CELL_X] = np.arange(NUM_CELLS)


def _find(ch: str) -> list[int]:
    return [int(CELL_INDEX[y, x]) for y, row in enumerate(MAZE) for x, c in enumerate(row) if c == ch]


PACBOY_START = _find("P")[0]
GHOST_STARTS = np.array(_find("G"), dtype=np.int64)
"""int64[2]: ghost 0 starts at (0, 5), ghost 1 at (4, 5)."""
NUM_GHOSTS = len(GHOST_STARTS)

FRUIT_CELLS = np.array([c for c in range(NUM_CELLS) if c != PACBOY_START], dtype=np.int64)
"""int64[75]: the open cell of each fruit slot."""
NUM_FRUITS = len(FRUIT_CELLS)
FRUIT_OF_CELL = np.full(NUM_CELLS, -1, dtype=np.int64)
"""int64[76]: the fruit slot of each open cell, -1 for Pac-Boy's start."""
FRUIT_OF_CELL[FRUIT_CELLS] = np.arange(NUM_FRUITS)


def _move_table() -> np.ndarray:
    table = np.empty((NUM_CELLS, NUM_ACTIONS), dtype=np.int64)
    for cell in range(NUM_CELLS):
        for action, (dx, dy) in enumerate(_DELTAS):
            x, y = CELL_X[cell] + dx, CELL_Y[cell] + dy
            inside = 0 <= x < WIDTH and 0 <= y < HEIGHT
            table[cell, action] = CELL_INDEX[y, x] if inside and not WALLS[y, x] else cell
    return table


MOVE = _move_table()
"""int64[76, 4]: Pac-Boy's cell after each action (unchanged on a wall or the edge)."""


def _neighbour_table() -> tuple[np.ndarray, np.ndarray]:
    counts = np.zeros(NUM_CELLS, dtype=np.int64)
    table = np.zeros((NUM_CELLS, NUM_ACTIONS), dtype=np.int64)
    for cell in range(NUM_CELLS):
        legal = [int(m) for m in MOVE[cell] if m != cell]
        counts[cell] = len(legal)
        table[cell, : len(legal)] = legal
    return table, counts


NEIGHBOURS, NEIGHBOUR_COUNT = _neighbour_table()
"""int64[76, 4] legal neighbour cells (first NEIGHBOUR_COUNT[c] entries valid), int64[76]."""
