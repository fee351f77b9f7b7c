"""Fruit collection: the paper's first motivating example, batched (numpy only).

A robot walks on an N x N grid (x = column, y = row, (0, 0) top left) holding ``n``
fruits. It has 9 flat actions, the 8 directional moves and a no-op; a move off the
grid is clipped to the edge. Flat action ``a`` moves the robot by
``(dx, dy) = (a % 3 - 1, a // 3 - 1)``, so 4 is the no-op, 1 north, 7 south, 3 west, 5
east. The fruit on the robot's new cell, if any, is eaten. The flat reward is +1 at
the step that eats the last fruit (the episode then terminates), 0 otherwise;
``max_steps`` truncates.

**Initial states (decided):** the robot starts on a uniformly random cell and the ``n``
fruits on ``n`` distinct uniformly random cells other than the robot's.

The decompositions (their rewards are computed here, their agents live in the adapter):

- ``per_fruit``: agent j's local state is (robot x, robot y, fruit j x, fruit j y); its
  reward is +1 at the step its fruit is eaten, when its part ends.
- ``axes`` (one fruit): the horizontal agent picks from {west, no-op, east} and sees
  (robot x, fruit x); the vertical agent picks from {north, no-op, south} and sees
  (robot y, fruit y). Each gets +1 at every step after which its coordinate equals the
  fruit's **(decided: every step, so that staying aligned is the unique best move)**.
  The flat action is :data:`AXES_TABLE` ``[horizontal, vertical]``.

Every array has a leading batch axis B; a single env is B = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soc_envs.core._validate import check_int, store
from soc_envs.core.rng import BatchUniforms

NUM_ACTIONS = 9
"""Flat actions: 8 moves and the no-op."""
NOOP = 4
DX = np.array([-1, 0, 1, -1, 0, 1, -1, 0, 1], dtype=np.int64)
"""int64[9]: the x move of each flat action."""
DY = np.array([-1, -1, -1, 0, 0, 0, 1, 1, 1], dtype=np.int64)
"""int64[9]: the y move of each flat action (north is -1)."""
ACTION_NAMES = ("north-west", "north", "north-east", "west", "no-op", "east", "south-west", "south", "south-east")
AXIS_ACTIONS = 3
"""Partial actions of each axes agent: 0 west / north, 1 no-op, 2 east / south."""
AXES_TABLE = (np.arange(3)[None, :] * 3 + np.arange(3)[:, None]).astype(np.int64)
"""int64[3, 3]: ``AXES_TABLE[h, v] = 3 v + h``, the flat action of (horizontal, vertical) partial actions."""
DECOMPOSITIONS = ("per_fruit", "axes")


@dataclass(frozen=True)
class FruitCollectionConfig:
    """Parameters of fruit collection.

    Every field is checked, then stored as a plain Python ``int`` (a numpy
    scalar is converted; an optional field left None stays None).

    Attributes:
        size: N, the grid is N x N cells (N >= 2; the paper uses 10).
        num_fruits: n, fruits per episode (1 <= n < N * N).
        max_steps: truncate an episode after this many steps (None: never).
    """

    size: int = 10
    num_fruits: int = 1
    max_steps: int | None = 100

    def __post_init__(self) -> None:
        # store the checked values: a numpy scalar becomes the Python int, so no kernel or learner sniffs types
        store(self, "size", check_int, minimum=2)
        store(self, "num_fruits", check_int, minimum=1)
        if self.num_fruits >= self.size * self.size:
            raise ValueError(f"num_fruits ({self.num_fruits}) must be < size * size ({self.size * self.size})")
        store(self, "max_steps", check_int, optional=True, minimum=1)

    @property
    def num_cells(self) -> int:
        """N * N."""
        return self.size * self.size


@dataclass
class FruitCollectionState:
    """State of B games.

    Attributes:
        robot_x, robot_y: int64[B], the robot's cell.
        fruit_x, fruit_y: int64[B, n], every fruit's cell (kept after it is eaten).
        present: bool[B, n], the fruit is still there.
        t: int64[B], steps taken in the current episode.
    """

    robot_x: np.ndarray
    robot_y: np.ndarray
    fruit_x: np.ndarray
    fruit_y: np.ndarray
    present: np.ndarray
    t: np.ndarray

    def copy(self) -> FruitCollectionState:
        """A deep copy (the arrays are copied)."""
        return FruitCollectionState(
            self.robot_x.copy(),
            self.robot_y.copy(),
            self.fruit_x.copy(),
            self.fruit_y.copy(),
            self.present.copy(),
            self.t.copy(),
        )


def _layout(config: FruitCollectionConfig, uniforms: BatchUniforms, rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """Robot cell int64[R] and fruit cells int64[R, n] for ``rows``; 1 + n uniforms per row."""
    u = uniforms.draw(1 + config.num_fruits, rows)
    cells = config.num_cells
    count = rows.size
    taken = np.zeros((count, cells), dtype=bool)
    robot = np.minimum((u[:, 0] * cells).astype(np.int64), cells - 1)
    taken[np.arange(count), robot] = True
    fruits = np.empty((count, config.num_fruits), dtype=np.int64)
    for j in range(config.num_fruits):
        free = cells - 1 - j
        k = np.minimum((u[:, 1 + j] * free).astype(np.int64), free - 1)
        # the (k+1)-th free cell of each row
        rank = np.cumsum(~taken, axis=1)
        cell = np.argmax(~taken & (rank == (k + 1)[:, None]), axis=1)
        fruits[:, j] = cell
        taken[np.arange(count), cell] = True
    return robot, fruits


def reset(config: FruitCollectionConfig, uniforms: BatchUniforms) -> FruitCollectionState:
    """Initial states of every env of the batch (1 + n uniforms per env)."""
    batch = uniforms.batch_size
    robot, fruits = _layout(config, uniforms, np.arange(batch))
    n = config.size
    return FruitCollectionState(
        robot_x=robot % n,
        robot_y=robot // n,
        fruit_x=fruits % n,
        fruit_y=fruits // n,
        present=np.ones((batch, config.num_fruits), dtype=bool),
        t=np.zeros(batch, dtype=np.int64),
    )


def reset_rows(
    config: FruitCollectionConfig, state: FruitCollectionState, uniforms: BatchUniforms, rows: np.ndarray
) -> None:
    """Reset the envs ``rows`` (int[R]) of ``state`` in place (auto-reset of vector envs)."""
    if rows.size == 0:
        return
    robot, fruits = _layout(config, uniforms, rows)
    n = config.size
    state.robot_x[rows] = robot % n
    state.robot_y[rows] = robot // n
    state.fruit_x[rows] = fruits % n
    state.fruit_y[rows] = fruits // n
    state.present[rows] = True
    state.t[rows] = 0


@dataclass
class FruitCollectionStep:
    """Outcome of one batched step.

    Attributes:
        state: the next state.
        reward: float32[B], the flat reward: +1 when the last fruit is eaten.
        eaten: bool[B, n], the fruits eaten at this step (at most one per env).
        terminated: bool[B], every fruit is eaten.
        truncated: bool[B], ``max_steps`` reached with fruit left.
    """

    state: FruitCollectionState
    reward: np.ndarray
    eaten: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def step(config: FruitCollectionConfig, state: FruitCollectionState, actions: np.ndarray) -> FruitCollectionStep:
    """Advance every game one step (deterministic: fruit collection is random only at reset).

    Args:
        config: the parameters.
        state: the current states; not modified.
        actions: int[B] flat actions in [0, 9).
    """
    edge = config.size - 1
    x = np.clip(state.robot_x + DX[actions], 0, edge)
    y = np.clip(state.robot_y + DY[actions], 0, edge)
    eaten = state.present & (state.fruit_x == x[:, None]) & (state.fruit_y == y[:, None])
    present = state.present & ~eaten
    t = state.t + 1
    terminated = ~present.any(axis=1)
    reward = terminated.astype(np.float32)
    if config.max_steps is None:
        truncated = np.zeros_like(terminated)
    else:
        truncated = ~terminated & (t >= config.max_steps)
    next_state = FruitCollectionState(x, y, state.fruit_x.copy(), state.fruit_y.copy(), present, t)
    return FruitCollectionStep(next_state, reward, eaten, terminated, truncated)


def per_fruit_rewards(outcome: FruitCollectionStep) -> np.ndarray:
    """float32[B, n]: the ``per_fruit`` agents' rewards, +1 for the fruit eaten at this step."""
    return outcome.eaten.astype(np.float32)


def axes_rewards(state: FruitCollectionState) -> np.ndarray:
    """float32[B, 2]: the ``axes`` agents' rewards (horizontal, vertical) on arriving in ``state``.

    +1 where the robot's coordinate equals fruit 0's.
    """
    horizontal = state.robot_x == state.fruit_x[:, 0]
    vertical = state.robot_y == state.fruit_y[:, 0]
    return np.stack([horizontal, vertical], axis=1).astype(np.float32)


def per_fruit_observations(state: FruitCollectionState) -> np.ndarray:
    """int64[B, n, 4]: agent j's local state (robot x, robot y, fruit j x, fruit j y)."""
    n = state.fruit_x.shape[1]
    robot = np.stack([state.robot_x, state.robot_y], axis=1)[:, None, :].repeat(n, axis=1)
    return np.concatenate([robot, np.stack([state.fruit_x, state.fruit_y], axis=2)], axis=2)


def axes_observations(state: FruitCollectionState) -> np.ndarray:
    """int64[B, 2, 2]: (robot x, fruit x) for the horizontal agent, (robot y, fruit y) for the vertical."""
    horizontal = np.stack([state.robot_x, state.fruit_x[:, 0]], axis=1)
    vertical = np.stack([state.robot_y, state.fruit_y[:, 0]], axis=1)
    return np.stack([horizontal, vertical], axis=1)


def image(config: FruitCollectionConfig, state: FruitCollectionState) -> np.ndarray:
    """uint8[B, 2, N, N]: channel 0 the robot, channel 1 the fruits still present."""
    batch = state.robot_x.shape[0]
    n = config.size
    out = np.zeros((batch, 2, n, n), dtype=np.uint8)
    rows = np.arange(batch)
    out[rows, 0, state.robot_y, state.robot_x] = 1
    b, j = np.nonzero(state.present)
    out[b, 1, state.fruit_y[b, j], state.fruit_x[b, j]] = 1
    return out
