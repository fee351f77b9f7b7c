"""Pac-Boy: the flat game, batched (numpy only).

Rules (paper, section "Pac-Boy"): Pac-Boy moves up / down / left / right in the 11 x 11
maze of :mod:`soc_envs.core.pac_boy_maze`; a move into a wall or off the grid leaves
him in place. At reset each of the 75 fruit cells holds a fruit with probability
``fruit_probability`` (0.5), and the two ghosts start at (0, 5) and (4, 5). Within a
step: Pac-Boy moves, then each ghost moves to a uniformly random legal neighbour (ghosts
never stand still), then contacts and the fruit are checked. A ghost is in contact when
it shares Pac-Boy's new cell, or when it and Pac-Boy swapped cells. Rewards: +1 for the
fruit on Pac-Boy's new cell (eaten), -10 per ghost in contact (so -20 is possible);
contacts do not end the episode. The episode terminates when the last fruit is eaten and
is truncated after ``max_steps`` (300) steps.

**(decided)** A reset that draws no fruit at all (probability 0.5**75 by default) draws
again, so every episode has something to eat.

Every array has a leading batch axis B; a single env is B = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_float, check_int
from soc_envs.core.rng import BatchUniforms


@dataclass(frozen=True)
class PacBoyConfig:
    """Parameters of the Pac-Boy game.

    Attributes:
        fruit_probability: chance that a fruit cell holds a fruit at reset, in (0, 1].
        max_steps: truncation, in steps (>= 1).
        fruit_reward: reward per fruit eaten.
        ghost_reward: reward per ghost in contact (negative in the paper).
    """

    fruit_probability: float = 0.5
    max_steps: int = 300
    fruit_reward: float = 1.0
    ghost_reward: float = -10.0

    def __post_init__(self) -> None:
        p = check_float("fruit_probability", self.fruit_probability, minimum=0.0, maximum=1.0, open_minimum=True)
        del p
        check_int("max_steps", self.max_steps, minimum=1)
        check_float("fruit_reward", self.fruit_reward)
        check_float("ghost_reward", self.ghost_reward)


@dataclass
class PacBoyState:
    """State of B games.

    Attributes:
        pacboy: int64[B], Pac-Boy's open-cell index.
        ghosts: int64[B, 2], each ghost's open-cell index.
        fruits: bool[B, 75], fruit present per fruit slot.
        t: int64[B], steps taken in the current episode.
    """

    pacboy: np.ndarray
    ghosts: np.ndarray
    fruits: np.ndarray
    t: np.ndarray

    def copy(self) -> PacBoyState:
        """A deep copy."""
        return PacBoyState(self.pacboy.copy(), self.ghosts.copy(), self.fruits.copy(), self.t.copy())


def _draw_fruits(config: PacBoyConfig, uniforms: BatchUniforms, rows: np.ndarray) -> np.ndarray:
    fruits = uniforms.draw(maze.NUM_FRUITS, rows) < config.fruit_probability
    empty = ~fruits.any(axis=1)
    while empty.any():
        fruits[empty] = uniforms.draw(maze.NUM_FRUITS, rows[empty]) < config.fruit_probability
        empty = ~fruits.any(axis=1)
    return fruits


def reset(config: PacBoyConfig, uniforms: BatchUniforms) -> PacBoyState:
    """Initial states of every env of the batch (75 uniforms per env)."""
    batch = uniforms.batch_size
    return PacBoyState(
        pacboy=np.full(batch, maze.PACBOY_START, dtype=np.int64),
        ghosts=np.tile(maze.GHOST_STARTS, (batch, 1)),
        fruits=_draw_fruits(config, uniforms, np.arange(batch)),
        t=np.zeros(batch, dtype=np.int64),
    )


def reset_rows(config: PacBoyConfig, state: PacBoyState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
    """Reset the envs ``rows`` (int[R]) of ``state`` in place (auto-reset of vector envs)."""
    state.pacboy[rows] = maze.PACBOY_START
    state.ghosts[rows] = maze.GHOST_STARTS
    state.fruits[rows] = _draw_fruits(config, uniforms, rows)
    state.t[rows] = 0


@dataclass
class PacBoyStep:
    """Outcome of one batched step.

    Attributes:
        state: the next state.
        eaten: int64[B], the fruit slot eaten at this step, -1 if none.
        contact: bool[B, 2], ghost in contact with Pac-Boy at this step.
        reward: float32[B], the flat reward.
        terminated: bool[B], the last fruit was eaten.
        truncated: bool[B], ``max_steps`` reached with fruit left.
    """

    state: PacBoyState
    eaten: np.ndarray
    contact: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def step(config: PacBoyConfig, state: PacBoyState, actions: np.ndarray, uniforms: BatchUniforms) -> PacBoyStep:
    """Advance every game one step (two uniforms per env, one per ghost).

    Args:
        config: the game parameters.
        state: current states; not modified.
        actions: int[B] flat actions (UP, DOWN, LEFT, RIGHT).
        uniforms: the batch's random streams.
    """
    batch = state.pacboy.shape[0]
    rows = np.arange(batch)
    pacboy = maze.MOVE[state.pacboy, actions]
    u = uniforms.draw(maze.NUM_GHOSTS)
    counts = maze.NEIGHBOUR_COUNT[state.ghosts]
    pick = np.minimum((u * counts).astype(np.int64), counts - 1)
    ghosts = maze.NEIGHBOURS[state.ghosts, pick]
    contact = (ghosts == pacboy[:, None]) | ((ghosts == state.pacboy[:, None]) & (state.ghosts == pacboy[:, None]))
    slot = maze.FRUIT_OF_CELL[pacboy]
    has_fruit = np.zeros(batch, dtype=bool)
    on_fruit_cell = slot >= 0
    has_fruit[on_fruit_cell] = state.fruits[rows[on_fruit_cell], slot[on_fruit_cell]]
    eaten = np.where(has_fruit, slot, -1)
    fruits = state.fruits.copy()
    fruits[rows[has_fruit], slot[has_fruit]] = False
    reward = (config.fruit_reward * has_fruit + config.ghost_reward * contact.sum(axis=1)).astype(np.float32)
    t = state.t + 1
    terminated = ~fruits.any(axis=1)
    truncated = ~terminated & (t >= config.max_steps)
    return PacBoyStep(PacBoyState(pacboy, ghosts, fruits, t), eaten, contact, reward, terminated, truncated)


def image(state: PacBoyState) -> np.ndarray:
    """uint8[B, 4, 11, 11] binary image, channels walls / ghosts / fruits / Pac-Boy."""
    batch = state.pacboy.shape[0]
    rows = np.arange(batch)
    out = np.zeros((batch, 4, maze.HEIGHT, maze.WIDTH), dtype=np.uint8)
    out[:, 0] = maze.WALLS
    for g in range(maze.NUM_GHOSTS):
        out[rows, 1, maze.CELL_Y[state.ghosts[:, g]], maze.CELL_X[state.ghosts[:, g]]] = 1
    b, s = np.nonzero(state.fruits)
    out[b, 2, maze.CELL_Y[maze.FRUIT_CELLS[s]], maze.CELL_X[maze.FRUIT_CELLS[s]]] = 1
    out[rows, 3, maze.CELL_Y[state.pacboy], maze.CELL_X[state.pacboy]] = 1
    return out
