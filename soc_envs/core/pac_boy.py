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
from soc_envs.core._validate import check_float, check_int, store
from soc_envs.core.rng import BatchUniforms


@dataclass(frozen=True)
class PacBoyConfig:
    """Parameters of the Pac-Boy game.

    Every field is checked, then stored as a plain Python ``int`` / ``float`` (a numpy
    scalar is converted).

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
        # store the checked values: a numpy scalar becomes the Python number, so no kernel or learner sniffs types
        store(self, "fruit_probability", check_float, minimum=0.0, maximum=1.0, open_minimum=True)
        store(self, "max_steps", check_int, minimum=1)
        store(self, "fruit_reward", check_float)
        store(self, "ghost_reward", check_float)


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
    if batch == 1 and uniforms.batch_size == 1 and isinstance(actions, np.ndarray) and actions.shape == (1,):
        if actions.dtype.kind in "iu":
            return _step_one(config, state, int(actions[0]), uniforms)
    actions = np.asarray(actions)
    plain = actions.shape == (batch,) and actions.dtype.kind in "iu"
    if plain and 0 <= actions.min() and actions.max() < maze.NUM_ACTIONS:
        # legal actions (the usual case): a flat 1-D take instead of 2-D fancy indexing
        pacboy = np.take(_MOVE_FLAT, state.pacboy * maze.NUM_ACTIONS + actions)
    else:
        pacboy = maze.MOVE[state.pacboy, actions]  # numpy's rules, errors and wrap-around included
    u = uniforms.draw(maze.NUM_GHOSTS)
    counts = np.take(maze.NEIGHBOUR_COUNT, state.ghosts)
    pick = np.minimum((u * counts).astype(np.int64), counts - 1)
    ghosts = np.take(_NEIGHBOURS_FLAT, state.ghosts * maze.NUM_ACTIONS + pick)
    pac_col, old_col = pacboy[:, None], state.pacboy[:, None]
    contact = (ghosts == pac_col) | ((ghosts == old_col) & (state.ghosts == pac_col))
    slot = np.take(maze.FRUIT_OF_CELL, pacboy)
    on_fruit_cell = slot >= 0
    cell = np.arange(0, batch * maze.NUM_FRUITS, maze.NUM_FRUITS) + np.maximum(slot, 0)  # flat [b, slot]
    has_fruit = on_fruit_cell & np.take(state.fruits.reshape(-1), cell)
    eaten = np.where(has_fruit, slot, -1)
    fruits = state.fruits.copy()
    fruits.reshape(-1)[cell[has_fruit]] = False
    ghost_count = contact[:, 0].astype(np.int64)  # contact.sum(axis=1), cheaper over two columns
    for g in range(1, maze.NUM_GHOSTS):
        ghost_count += contact[:, g]
    reward = (config.fruit_reward * has_fruit + config.ghost_reward * ghost_count).astype(np.float32)
    t = state.t + 1
    terminated = ~fruits.any(axis=1)
    truncated = ~terminated & (t >= config.max_steps)
    return PacBoyStep(PacBoyState(pacboy, ghosts, fruits, t), eaten, contact, reward, terminated, truncated)


_MOVE_FLAT = maze.MOVE.reshape(-1)
_NEIGHBOURS_FLAT = maze.NEIGHBOURS.reshape(-1)
# The tables as nested lists, for the B = 1 path (list indexing by Python ints is what
# makes one game step cheap: numpy's per-call overhead dominates at B = 1).
_MOVE = maze.MOVE.tolist()
_NEIGHBOURS = maze.NEIGHBOURS.tolist()
_NEIGHBOUR_COUNT = maze.NEIGHBOUR_COUNT.tolist()
_FRUIT_OF_CELL = maze.FRUIT_OF_CELL.tolist()


@dataclass
class PacBoyStepOne:
    """Outcome of one step of a single game (B = 1), on Python scalars.

    Attributes:
        state: the next state (arrays with B = 1, as :class:`PacBoyStep`'s).
        eaten: the fruit slot eaten, -1 if none.
        contact: per ghost, in contact with Pac-Boy.
        reward: the flat reward, rounded to float32 as :class:`PacBoyStep`'s.
        terminated: the last fruit was eaten.
        truncated: ``max_steps`` reached with fruit left.
    """

    state: PacBoyState
    eaten: int
    contact: list[bool]
    reward: float
    terminated: bool
    truncated: bool


def step_one(config: PacBoyConfig, state: PacBoyState, action: int, uniforms: BatchUniforms) -> PacBoyStepOne:
    """:func:`step` for one game (B = 1) and a Python int action: the same rules, results and draws.

    Runs on Python scalars (list lookups in the maze tables), since numpy's per-call
    overhead is most of a B = 1 step; :func:`step` uses it for B = 1 (tested equal to
    the batched code). A negative action wraps around, as numpy's indexing does.
    """
    old = int(state.pacboy[0])
    pacboy = _MOVE[old][action]
    ghosts, contact = [], []
    for ghost, u in zip(state.ghosts[0].tolist(), uniforms.draw_one(maze.NUM_GHOSTS), strict=True):
        count = _NEIGHBOUR_COUNT[ghost]
        moved = _NEIGHBOURS[ghost][min(int(u * count), count - 1)]
        ghosts.append(moved)
        contact.append(moved == pacboy or (moved == old and ghost == pacboy))
    slot = _FRUIT_OF_CELL[pacboy]
    fruits = state.fruits.copy()
    has_fruit = slot >= 0 and bool(fruits[0, slot])
    if has_fruit:
        fruits[0, slot] = False
    reward = float(np.float32(config.fruit_reward * has_fruit + config.ghost_reward * sum(contact)))
    t = state.t + 1  # an array op keeps state.t's dtype
    terminated = not fruits.any()
    truncated = not terminated and int(t[0]) >= config.max_steps
    next_state = PacBoyState(np.array([pacboy], dtype=np.int64), np.array([ghosts], dtype=np.int64), fruits, t)
    return PacBoyStepOne(next_state, slot if has_fruit else -1, contact, reward, terminated, truncated)


def _step_one(config: PacBoyConfig, state: PacBoyState, action: int, uniforms: BatchUniforms) -> PacBoyStep:
    one = step_one(config, state, action, uniforms)
    return PacBoyStep(
        one.state,
        np.array([one.eaten], dtype=np.int64),
        np.array([one.contact], dtype=bool),
        np.array([one.reward], dtype=np.float32),
        np.array([one.terminated]),
        np.array([one.truncated]),
    )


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
