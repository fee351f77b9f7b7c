"""Catch: the flat game, batched (numpy only).

An N x N binary screen with two one-pixel objects. The ball starts in a uniformly random
column of the top row and falls one row per step; the paddle starts in the middle column
of the bottom row and moves left / stays / right by one pixel (clipped at the edges).
Within a step the paddle moves first, then the ball falls. When the ball reaches the
bottom row the episode terminates with +1 if ball and paddle share the column, else -1;
every other step gives 0. An episode is therefore exactly N - 1 steps long (as in
bsuite's Catch), unless ``max_steps`` truncates it earlier.

Every array has a leading batch axis B; a single env is B = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soc_envs.core._validate import check_float, check_int
from soc_envs.core.rng import BatchUniforms

LEFT, STAY, RIGHT = 0, 1, 2
"""Flat actions (and the high agent's messages): paddle moves -1, 0, +1 pixel."""
NUM_ACTIONS = 3
SILENT = 3
"""The extra message of the communication-penalty variant: says nothing."""
PAPER_BBOX = 15
"""The paper's low-agent view: 15 x 15 pixels."""
_MOVES = np.array([-1, 0, 1], dtype=np.int64)


@dataclass(frozen=True)
class CatchConfig:
    """Parameters of Catch and of its SoC decomposition.

    Attributes:
        size: N, the screen is N x N pixels (N >= 5; the paper uses 24, 48, 84).
        max_steps: truncate an episode after this many steps (None: never; an episode
            ends by itself after N - 1 steps).
        asi: action-selection interval of the high agent, in steps (>= 1).
        comm_reward: bonus to the low agent's reward when its action equals the
            message it sees (>= 0).
        comm_penalty: None for the plain model (messages left / no-op / right). A
            number >= 0 adds the silent message and charges the high agent this
            penalty at every decision step where it sends a message other than silent.
        bbox: side of the low agent's square view, in pixels (1 <= bbox <= N); None
            (the default) means the paper's 15, or N for screens smaller than 15.
        high_gamma: discount of the high agent, per step (used for interval rewards).
        low_gamma: discount of the low agent, per step (metadata for learners).
    """

    size: int = 24
    max_steps: int | None = None
    asi: int = 2
    comm_reward: float = 0.1
    comm_penalty: float | None = None
    bbox: int | None = None
    high_gamma: float = 0.99
    low_gamma: float = 0.65

    def __post_init__(self) -> None:
        check_int("size", self.size, minimum=5)
        if self.max_steps is not None:
            check_int("max_steps", self.max_steps, minimum=1)
        check_int("asi", self.asi, minimum=1)
        check_float("comm_reward", self.comm_reward, minimum=0.0)
        if self.comm_penalty is not None:
            check_float("comm_penalty", self.comm_penalty, minimum=0.0)
        if self.bbox is None:
            object.__setattr__(self, "bbox", min(PAPER_BBOX, self.size))  # frozen: resolve once
        check_int("bbox", self.bbox, minimum=1)
        if self.bbox > self.size:
            raise ValueError(f"bbox ({self.bbox}) must be <= size ({self.size})")
        check_float("high_gamma", self.high_gamma, minimum=0.0, maximum=1.0)
        check_float("low_gamma", self.low_gamma, minimum=0.0, maximum=1.0)

    @property
    def num_messages(self) -> int:
        """Messages of the high agent: 3, or 4 with the silent one."""
        return NUM_ACTIONS if self.comm_penalty is None else NUM_ACTIONS + 1

    @property
    def initial_message(self) -> int:
        """The message the low agent sees before the high agent first speaks."""
        return STAY if self.comm_penalty is None else SILENT

    @property
    def episode_steps(self) -> int:
        """Steps of an episode: N - 1, or ``max_steps`` if that is smaller."""
        natural = self.size - 1
        return natural if self.max_steps is None else min(natural, self.max_steps)


@dataclass
class CatchState:
    """State of B Catch games. All arrays are int64[B].

    Attributes:
        ball_x: ball column, 0 .. N-1.
        ball_y: ball row, 0 (top) .. N-1 (bottom).
        paddle_x: paddle column (its row is always N-1).
        t: steps taken in the current episode.
    """

    ball_x: np.ndarray
    ball_y: np.ndarray
    paddle_x: np.ndarray
    t: np.ndarray

    def copy(self) -> CatchState:
        """A deep copy (the arrays are copied)."""
        return CatchState(self.ball_x.copy(), self.ball_y.copy(), self.paddle_x.copy(), self.t.copy())


def reset(config: CatchConfig, uniforms: BatchUniforms) -> CatchState:
    """Initial states for every env of the batch (draws one uniform per env)."""
    batch = uniforms.batch_size
    ball_x = uniforms.choice(np.full(batch, config.size, dtype=np.int64))
    return CatchState(
        ball_x=ball_x,
        ball_y=np.zeros(batch, dtype=np.int64),
        paddle_x=np.full(batch, config.size // 2, dtype=np.int64),
        t=np.zeros(batch, dtype=np.int64),
    )


def reset_rows(config: CatchConfig, state: CatchState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
    """Reset the envs ``rows`` (int[R]) of ``state`` in place (auto-reset of vector envs)."""
    state.ball_x[rows] = uniforms.choice(np.full(rows.size, config.size, dtype=np.int64), rows)
    state.ball_y[rows] = 0
    state.paddle_x[rows] = config.size // 2
    state.t[rows] = 0


@dataclass
class CatchStep:
    """Outcome of one batched step.

    Attributes:
        state: the next state.
        reward: float32[B], +1 catch, -1 miss, 0 otherwise.
        terminated: bool[B], the ball reached the bottom row.
        truncated: bool[B], ``max_steps`` reached before termination.
    """

    state: CatchState
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def step(config: CatchConfig, state: CatchState, actions: np.ndarray) -> CatchStep:
    """Advance every game one step (no randomness: Catch is random only at reset).

    Args:
        config: the game parameters.
        state: the current states; not modified.
        actions: int[B] flat actions in {LEFT, STAY, RIGHT}.
    """
    bottom = config.size - 1
    paddle_x = np.clip(state.paddle_x + _MOVES[actions], 0, bottom)
    ball_y = state.ball_y + 1
    t = state.t + 1
    landed = ball_y == bottom
    caught = landed & (paddle_x == state.ball_x)
    reward = np.where(caught, 1.0, np.where(landed, -1.0, 0.0)).astype(np.float32)
    truncated = ~landed & (t >= config.max_steps) if config.max_steps is not None else np.zeros_like(landed)
    return CatchStep(CatchState(state.ball_x.copy(), ball_y, paddle_x, t), reward, landed, truncated)


def screen(config: CatchConfig, state: CatchState) -> np.ndarray:
    """uint8[B, N, N] binary screens: 1 at the ball and at the paddle."""
    batch = state.ball_x.shape[0]
    n = config.size
    out = np.zeros((batch, n, n), dtype=np.uint8)
    rows = np.arange(batch)
    out[rows, state.ball_y, state.ball_x] = 1
    out[rows, n - 1, state.paddle_x] = 1
    return out


def box_origin(config: CatchConfig, state: CatchState) -> tuple[int, np.ndarray]:
    """Top-left corner of the low agent's view: (row, int64[B] column; may be < 0)."""
    return config.size - config.bbox, state.paddle_x - config.bbox // 2


def bounding_box(config: CatchConfig, state: CatchState) -> np.ndarray:
    """uint8[B, bbox, bbox]: the bottom ``bbox`` rows, centred on the paddle, zero-padded.

    The paddle is always at row ``bbox - 1``, column ``bbox // 2``; the ball shows only
    when it is inside the box.
    """
    batch = state.ball_x.shape[0]
    k = config.bbox
    out = np.zeros((batch, k, k), dtype=np.uint8)
    top, left = box_origin(config, state)
    rows = np.arange(batch)
    out[:, k - 1, k // 2] = 1
    r = state.ball_y - top
    c = state.ball_x - left
    inside = (r >= 0) & (r < k) & (c >= 0) & (c < k)
    out[rows[inside], r[inside], c[inside]] = 1
    return out
