"""Falling fruit: the paper's example of acyclic and cyclic dependencies, batched (numpy only).

A fruit falls one row per step from a uniformly random column of the top row of a
W x H grid. On the bottom row a robot's body moves {left, no-op, right} by one cell;
a basket on an arm sits ``offset`` cells left or right of the body, and the arm moves
it {left, no-op, right} by one cell relative to the body, within ``reach`` cells
(``|offset| <= reach``). The basket always stays on the grid: after the body moves,
the offset is clipped to ``[max(-reach, -body), min(reach, W - 1 - body)]``, so
(body x, basket x) is the whole controllable state. Within a step the body moves, then
the arm, then the fruit falls. When the fruit reaches the bottom row the episode
terminates with flat reward +1 if the basket is under it (a catch), else 0; an episode
is therefore exactly H - 1 steps.

**Decided** (the paper gives no numbers): W = H = 10, reach 2; the body starts on a
uniformly random column with the basket on it (offset 0); a miss gives 0.

Flat actions: the product of the two partial actions, ``flat = 3 * body + arm``
(:data:`FLAT_TABLE`), with 0 left, 1 no-op, 2 right for each.

The decompositions (paper, "Acyclic Dependency" and "Cyclic Dependency"):

- ``acyclic``: the body agent sees (fruit x, fruit y, body x) and gets +1 at every step
  after which body x = fruit x; the arm agent sees (fruit x, fruit y, body x, basket x)
  and gets +1 on a catch.
- ``cyclic``: both see (fruit x, fruit y, body x, basket x); the body agent gets +1 on a
  catch, the arm agent +1 at every step after which basket x = fruit x.

**Decided:** the alignment rewards ("+1 if body x = fruit x") are paid at every step,
not only at the landing, as the paper's r(x, a, x') reads.

Every array has a leading batch axis B; a single env is B = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soc_envs.core._validate import check_int, store
from soc_envs.core.rng import BatchUniforms

LEFT, STAY, RIGHT = 0, 1, 2
"""Partial actions of the body and of the arm."""
PART_ACTIONS = 3
NUM_ACTIONS = 9
FLAT_TABLE = (np.arange(3)[:, None] * 3 + np.arange(3)[None, :]).astype(np.int64)
"""int64[3, 3]: ``FLAT_TABLE[body, arm] = 3 body + arm``, the flat action."""
DECOMPOSITIONS = ("acyclic", "cyclic")
BODY, ARM = 0, 1
"""Indices of the agents on the agent axis."""
_MOVES = np.array([-1, 0, 1], dtype=np.int64)


@dataclass(frozen=True)
class FallingFruitConfig:
    """Parameters of falling fruit.

    Every field is checked, then stored as a plain Python ``int`` (a numpy
    scalar is converted; an optional field left None stays None).

    Attributes:
        width: W, columns (>= 2).
        height: H, rows (>= 2); an episode is H - 1 steps.
        reach: how far the basket can be from the body, in cells (0 <= reach < W).
        max_steps: truncate an episode after this many steps (None: only the landing ends it).
    """

    width: int = 10
    height: int = 10
    reach: int = 2
    max_steps: int | None = None

    def __post_init__(self) -> None:
        # store the checked values: a numpy scalar becomes the Python int, so no kernel or learner sniffs types
        store(self, "width", check_int, minimum=2)
        store(self, "height", check_int, minimum=2)
        store(self, "reach", check_int, minimum=0)
        if self.reach >= self.width:
            raise ValueError(f"reach ({self.reach}) must be < width ({self.width})")
        store(self, "max_steps", check_int, optional=True, minimum=1)

    @property
    def episode_steps(self) -> int:
        """Steps of an episode: H - 1, or ``max_steps`` if that is smaller."""
        natural = self.height - 1
        return natural if self.max_steps is None else min(natural, self.max_steps)


@dataclass
class FallingFruitState:
    """State of B games; all arrays int64[B].

    Attributes:
        fruit_x, fruit_y: the fruit's cell (row 0 is the top).
        body_x: the body's column (on the bottom row).
        offset: basket x - body x, in [-reach, reach].
        t: steps taken in the current episode.
    """

    fruit_x: np.ndarray
    fruit_y: np.ndarray
    body_x: np.ndarray
    offset: np.ndarray
    t: np.ndarray

    @property
    def basket_x(self) -> np.ndarray:
        """int64[B]: the basket's column."""
        return self.body_x + self.offset

    def copy(self) -> FallingFruitState:
        """A deep copy."""
        return FallingFruitState(
            self.fruit_x.copy(), self.fruit_y.copy(), self.body_x.copy(), self.offset.copy(), self.t.copy()
        )


def reset(config: FallingFruitConfig, uniforms: BatchUniforms) -> FallingFruitState:
    """Initial states of every env (2 uniforms per env: fruit column, body column)."""
    batch = uniforms.batch_size
    u = uniforms.draw(2)
    columns = np.minimum((u * config.width).astype(np.int64), config.width - 1)
    return FallingFruitState(
        fruit_x=columns[:, 0],
        fruit_y=np.zeros(batch, dtype=np.int64),
        body_x=columns[:, 1],
        offset=np.zeros(batch, dtype=np.int64),
        t=np.zeros(batch, dtype=np.int64),
    )


def reset_rows(config: FallingFruitConfig, state: FallingFruitState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
    """Reset the envs ``rows`` (int[R]) of ``state`` in place."""
    if rows.size == 0:
        return
    u = uniforms.draw(2, rows)
    columns = np.minimum((u * config.width).astype(np.int64), config.width - 1)
    state.fruit_x[rows] = columns[:, 0]
    state.fruit_y[rows] = 0
    state.body_x[rows] = columns[:, 1]
    state.offset[rows] = 0
    state.t[rows] = 0


@dataclass
class FallingFruitStep:
    """Outcome of one batched step.

    Attributes:
        state: the next state.
        reward: float32[B], the flat reward: +1 on a catch.
        caught: bool[B], the fruit landed in the basket at this step.
        terminated: bool[B], the fruit reached the bottom row.
        truncated: bool[B], ``max_steps`` reached before that.
    """

    state: FallingFruitState
    reward: np.ndarray
    caught: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def split(flat_actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(body int64[B], arm int64[B]) partial actions of flat actions int[B]."""
    flat_actions = np.asarray(flat_actions, dtype=np.int64)
    return flat_actions // PART_ACTIONS, flat_actions % PART_ACTIONS


def step(
    config: FallingFruitConfig, state: FallingFruitState, body_actions: np.ndarray, arm_actions: np.ndarray
) -> FallingFruitStep:
    """Advance every game one step (deterministic: falling fruit is random only at reset).

    Args:
        config: the parameters.
        state: the current states; not modified.
        body_actions: int[B] in {LEFT, STAY, RIGHT}.
        arm_actions: int[B] in {LEFT, STAY, RIGHT}.
    """
    edge = config.width - 1
    body = np.clip(state.body_x + _MOVES[body_actions], 0, edge)
    low = np.maximum(-config.reach, -body)
    high = np.minimum(config.reach, edge - body)
    offset = np.clip(state.offset + _MOVES[arm_actions], low, high)
    fruit_y = state.fruit_y + 1
    t = state.t + 1
    landed = fruit_y == config.height - 1
    caught = landed & (body + offset == state.fruit_x)
    if config.max_steps is None:
        truncated = np.zeros_like(landed)
    else:
        truncated = ~landed & (t >= config.max_steps)
    next_state = FallingFruitState(state.fruit_x.copy(), fruit_y, body, offset, t)
    return FallingFruitStep(next_state, caught.astype(np.float32), caught, landed, truncated)


def agent_rewards(decomposition: str, outcome: FallingFruitStep) -> np.ndarray:
    """float32[B, 2]: the (body, arm) rewards of ``decomposition`` ("acyclic" or "cyclic")."""
    s = outcome.state
    catch = outcome.caught.astype(np.float32)
    if decomposition == "acyclic":
        return np.stack([(s.body_x == s.fruit_x).astype(np.float32), catch], axis=1)
    if decomposition == "cyclic":
        return np.stack([catch, (s.basket_x == s.fruit_x).astype(np.float32)], axis=1)
    raise ValueError(f"decomposition must be one of {DECOMPOSITIONS}, got {decomposition!r}")


def full_observation(state: FallingFruitState) -> np.ndarray:
    """int64[B, 4]: (fruit x, fruit y, body x, basket x), the flat state."""
    return np.stack([state.fruit_x, state.fruit_y, state.body_x, state.basket_x], axis=1)


def image(config: FallingFruitConfig, state: FallingFruitState) -> np.ndarray:
    """uint8[B, 3, H, W]: channels fruit, body, basket (both on the bottom row)."""
    batch = state.fruit_x.shape[0]
    out = np.zeros((batch, 3, config.height, config.width), dtype=np.uint8)
    rows = np.arange(batch)
    bottom = config.height - 1
    out[rows, 0, state.fruit_y, state.fruit_x] = 1
    out[rows, 1, bottom, state.body_x] = 1
    out[rows, 2, bottom, state.basket_x] = 1
    return out
