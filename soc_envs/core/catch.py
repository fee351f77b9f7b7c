"""Catch: the flat game, batched (numpy only).

An N x N binary screen with two one-pixel objects. The ball starts in a uniformly random
column of the top row and falls one row per step; the paddle starts in the middle column
of the bottom row and moves left / stays / right by one pixel (clipped at the edges).
Within a step the paddle moves first, then the ball falls. When the ball reaches the
bottom row the episode terminates with +1 if ball and paddle share the column, else -1;
every other step gives 0. An episode is therefore exactly N - 1 steps long (as in
bsuite's Catch), unless ``max_steps`` truncates it earlier.

Every array has a leading batch axis B; a single env is B = 1. :func:`step_one` is
:func:`step` for one game on Python ints: a single env's step is then a few integer
operations instead of a dozen numpy calls on one-element arrays (each costs more than
the whole game). Both are tested equal bit for bit.

Observations are drawn from pixel indices (:func:`screen_pixels`, :func:`box_pixels`):
the functions that return fresh arrays (:func:`screen`, :func:`bounding_box`) and the
:class:`Canvas` that keeps a buffer up to date in place (it erases the pixels it lit the
last time and lights the new ones: a few pixels per game and step instead of N x N) read
the same indices, so they cannot disagree.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from soc_envs.core._validate import check_float, check_int, store
from soc_envs.core.rng import BatchUniforms

LEFT, STAY, RIGHT = 0, 1, 2
"""Flat actions (and the high agent's messages): paddle moves -1, 0, +1 pixel."""
NUM_ACTIONS = 3
SILENT = 3
"""The extra message of the communication-penalty variant: says nothing."""
PAPER_BBOX = 15
"""The paper's low-agent view: 15 x 15 pixels."""
FLAT_REWARDS = np.array([0.0, -1.0, 1.0], dtype=np.float32)
"""float32[3]: the flat reward of each outcome (0 the ball is falling, 1 miss, 2 catch)."""


@dataclass(frozen=True)
class CatchConfig:
    """Parameters of Catch and of its SoC decomposition.

    Every field is checked, then stored as a plain Python ``int`` / ``float`` (a numpy
    scalar is converted; an optional field left None stays None).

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
        # store the checked values: a numpy scalar becomes the Python number, so no kernel or learner sniffs types
        store(self, "size", check_int, minimum=5)
        store(self, "max_steps", check_int, optional=True, minimum=1)
        store(self, "asi", check_int, minimum=1)
        store(self, "comm_reward", check_float, minimum=0.0)
        store(self, "comm_penalty", check_float, optional=True, minimum=0.0)
        if self.bbox is None:
            object.__setattr__(self, "bbox", min(PAPER_BBOX, self.size))  # frozen: resolve once
        store(self, "bbox", check_int, minimum=1)
        if self.bbox > self.size:
            raise ValueError(f"bbox ({self.bbox}) must be <= size ({self.size})")
        store(self, "high_gamma", check_float, minimum=0.0, maximum=1.0)
        store(self, "low_gamma", check_float, minimum=0.0, maximum=1.0)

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
    # a gather from the table of clipped moves: cheaper than np.clip (whose Python wrapper
    # alone costs more than the clip at B ~ 1000) after an add and a subtract
    paddle_x = _paddle_moves(config.size)[state.paddle_x + actions]
    ball_y = state.ball_y + 1
    t = state.t + 1
    landed = ball_y == bottom
    caught = paddle_x == state.ball_x
    caught &= landed
    # FLAT_REWARDS[outcome] in two float32 operations: caught - landed + caught is +1, -1 or +0.0
    reward = np.subtract(caught, landed, dtype=np.float32)
    reward += caught
    if config.max_steps is None:
        truncated = np.zeros(landed.shape, dtype=bool)
    else:
        truncated = ~landed & (t >= config.max_steps)
    return CatchStep(CatchState(state.ball_x.copy(), ball_y, paddle_x, t), reward, landed, truncated)


def step_one(
    config: CatchConfig, ball_x: int, ball_y: int, paddle_x: int, t: int, action: int
) -> tuple[int, int, int, int, bool]:
    """:func:`step` for one game on Python ints (the B = 1 path of the PettingZoo envs).

    Args:
        config: the game parameters.
        ball_x: the ball's column (it does not change).
        ball_y: the ball's row.
        paddle_x: the paddle's column.
        t: steps taken in the episode.
        action: the flat action, an int in {LEFT, STAY, RIGHT}.

    Returns:
        ``(ball_y, paddle_x, t, outcome, truncated)``: the next state's changed fields as
        ints, the outcome (0 the ball is falling, 1 miss, 2 catch: the flat reward is
        ``FLAT_REWARDS[outcome]`` and the game terminated iff ``outcome > 0``), and
        whether ``max_steps`` truncated the episode (a bool).
    """
    bottom = config.size - 1
    paddle_x += action - 1
    if paddle_x < 0:
        paddle_x = 0
    elif paddle_x > bottom:
        paddle_x = bottom
    ball_y += 1
    t += 1
    if ball_y == bottom:
        return ball_y, paddle_x, t, 2 if paddle_x == ball_x else 1, False
    max_steps = config.max_steps
    return ball_y, paddle_x, t, 0, max_steps is not None and t >= max_steps


# -- observations -------------------------------------------------------------------------------


def screen_pixels(config: CatchConfig, state: CatchState) -> np.ndarray:
    """int64[2, B]: the lit pixels of each screen as flat indices ``row * N + column``.

    Row 0 is the ball, row 1 the paddle (the same pixel when the ball lies on the
    paddle). Pixel-major, so that each row is one contiguous int64[B] to compute and to
    offset (the games' pixel lists, not a batch of observations).
    """
    n = config.size
    out = np.empty((2, state.ball_x.shape[0]), dtype=np.int64)
    np.multiply(state.ball_y, n, out=out[0])
    out[0] += state.ball_x
    np.add(state.paddle_x, (n - 1) * n, out=out[1])
    return out


def screen_pixels_one(config: CatchConfig, ball_x: int, ball_y: int, paddle_x: int) -> tuple[int, int]:
    """:func:`screen_pixels` of one game on ints: (ball, paddle) flat indices."""
    n = config.size
    return ball_y * n + ball_x, (n - 1) * n + paddle_x


def box_pixels(config: CatchConfig, state: CatchState, out: np.ndarray | None = None) -> np.ndarray:
    """int64[2, B]: the lit pixels of each low-agent box as flat indices ``row * bbox + column``.

    Row 0 is the ball where it is inside the box, else the paddle's pixel again (lit
    anyway, so that one scatter serves every game); row 1 is the paddle, always at row
    ``bbox - 1``, column ``bbox // 2`` of the box. Pixel-major as :func:`screen_pixels`;
    ``out`` (int64[K, B], K >= 2) receives them in its first two rows when given. The
    values are :func:`box_pixels_one`'s (read from a table of it).
    """
    n, k = config.size, config.bbox
    if out is None:
        out = np.empty((2, state.ball_x.shape[0]), dtype=np.int64)
    # the box moves with the paddle: what it shows depends on the ball's row and on the
    # ball's column relative to the paddle, dx in [-(N - 1), N - 1]
    index = np.multiply(state.ball_y, 2 * n - 1, dtype=np.int64)
    index += state.ball_x
    index -= state.paddle_x
    np.take(_box_table(n, k), index, out=out[0])
    out[1] = box_paddle_pixel(config)
    return out


def box_pixels_one(config: CatchConfig, ball_x: int, ball_y: int, paddle_x: int) -> tuple[int, int]:
    """The lit pixels of one game's box, on ints: (ball if inside, else paddle; paddle) flat indices.

    The box is the bottom ``bbox`` rows, columns ``paddle_x - bbox // 2`` onwards.
    """
    k = config.bbox
    paddle = box_paddle_pixel(config)
    r = ball_y - (config.size - k)
    c = ball_x - paddle_x + k // 2
    return (r * k + c if 0 <= r < k and 0 <= c < k else paddle), paddle


def box_paddle_pixel(config: CatchConfig) -> int:
    """The paddle's flat index in the box, the same in every game and step: row ``bbox - 1``, column ``bbox // 2``."""
    k = config.bbox
    return (k - 1) * k + k // 2


@functools.lru_cache(maxsize=16)
def _box_table(size: int, bbox: int) -> np.ndarray:
    """int64[N * (2N - 1)]: :func:`box_pixels_one`'s first index at ``ball_y * (2N - 1) + dx``.

    dx = ball_x - paddle_x may be negative: those few entries (ball_y = 0, dx < 0) sit at
    the end, where numpy's negative indices read them; no other index reaches there.
    """
    config = CatchConfig(size=size, bbox=bbox)
    span = 2 * size - 1
    table = np.empty(size * span, dtype=np.int64)
    for ball_y in range(size):
        for dx in range(-(size - 1), size):
            table[ball_y * span + dx] = box_pixels_one(config, dx, ball_y, 0)[0]
    return table


@functools.lru_cache(maxsize=16)
def _paddle_moves(size: int) -> np.ndarray:
    """int64[N + 2]: the paddle's next column at ``paddle_x + action`` (moves action - 1, clipped)."""
    return np.clip(np.arange(size + 2) - 1, 0, size - 1)


def paint(pixels: np.ndarray, width: int) -> np.ndarray:
    """uint8[B, width]: a fresh zero array with ``pixels`` (int[K, B], K pixels of each game) set to 1."""
    batch = pixels.shape[1]
    out = np.zeros((batch, width), dtype=np.uint8)
    out.reshape(-1)[(pixels + _row_starts(batch, width)).reshape(-1)] = 1
    return out


class Canvas:
    """An observation buffer ``uint8[B, width]`` kept up to date in place.

    :meth:`show` erases the pixels it lit the last time and lights the new ones: a few
    writes per game instead of rewriting ``width`` bytes. Its buffer then equals
    :func:`paint` of the same pixels plus the constant ones, byte for byte (tested).
    :meth:`show` returns a read-only view of the buffer: a write by its user would break
    what the next erase relies on (that only the pixels it lit are set).

    Args:
        batch: B.
        width: bytes per game.
        constant: bytes lit in every game at every step (the box's paddle pixel): they
            are written as one column each instead of scattered, and are not passed to
            :meth:`show`.
    """

    def __init__(self, batch: int, width: int, constant: tuple[int, ...] = ()) -> None:
        self.buffer = np.zeros((batch, width), dtype=np.uint8)
        self._flat = self.buffer.reshape(-1)
        self._view = self.buffer.view()
        self._view.flags.writeable = False
        self._starts = _row_starts(batch, width)
        self._constant = list(constant)
        self._lit: np.ndarray | None = None

    def show(self, pixels: np.ndarray) -> np.ndarray:
        """Make the buffer hold exactly ``pixels`` (int[K, B], K pixels of each game) and the constant bytes.

        Returns:
            uint8[B, width]: a read-only view of the buffer (the same object every call).
        """
        if self._lit is not None:
            self._flat[self._lit] = 0  # every erase before any write: old and new pixels may coincide
        lit = (pixels + self._starts).reshape(-1)
        self._flat[lit] = 1
        if self._constant:
            self.buffer[:, self._constant] = 1  # an erased pixel may have been a constant one
        self._lit = lit
        return self._view


@functools.lru_cache(maxsize=16)
def _row_starts(batch: int, width: int) -> np.ndarray:
    """int64[B]: where each game's bytes start in a flat uint8[B * width] (read-only, cached)."""
    starts = np.arange(0, batch * width, width, dtype=np.int64)
    starts.flags.writeable = False
    return starts


def screen(config: CatchConfig, state: CatchState) -> np.ndarray:
    """uint8[B, N, N] binary screens: 1 at the ball and at the paddle."""
    n = config.size
    return paint(screen_pixels(config, state), n * n).reshape(-1, n, n)


def box_origin(config: CatchConfig, state: CatchState) -> tuple[int, np.ndarray]:
    """Top-left corner of the low agent's view: (row, int64[B] column; may be < 0)."""
    return config.size - config.bbox, state.paddle_x - config.bbox // 2


def bounding_box(config: CatchConfig, state: CatchState) -> np.ndarray:
    """uint8[B, bbox, bbox]: the bottom ``bbox`` rows, centred on the paddle, zero-padded.

    The paddle is always at row ``bbox - 1``, column ``bbox // 2``; the ball shows only
    when it is inside the box.
    """
    k = config.bbox
    return paint(box_pixels(config, state), k * k).reshape(-1, k, k)
