"""Catch's SoC step and observations for B games as one compiled loop (numba).

:func:`step` is :func:`soc_envs.core.catch_soc.step` followed by the observations of
:class:`soc_envs.vector.CatchVectorEnv` (:func:`soc_envs.core.catch.screen_pixels`,
:func:`soc_envs.core.catch_soc.low_pixels`), game by game in one pass: the numpy step is
about 55 calls of ~1 µs each at any B, this is one call and a few ns per game. The
rewards are computed with the same float32 / float64 operations in the same order as
the numpy step, so both give the same bits (signed zeros included; tested).

Importing this module imports numba: do it only once :func:`soc_envs.kernels.resolve_backend`
said ``"numba"``.
"""

from __future__ import annotations

import numpy as np

from soc_envs.core.catch import SILENT, CatchConfig, CatchState, box_pixels_one
from soc_envs.core.catch_soc import CatchSoCState, StepTables
from soc_envs.kernels import jit
from soc_envs.kernels.streams import refill, start_of

NO_LIMIT = -1
"""``max_steps`` of a config without truncation, as the kernels take it."""

BALL_X, BALL_Y, PADDLE_X, T, MESSAGE, INTERVAL_LENGTH = range(6)
"""Rows of the int64[6, B] state matrix the kernels read (:func:`state_matrix`)."""

INVALID = -1
""":func:`step`'s return value when an action is out of range (nothing was changed)."""


def state_matrix(state: CatchSoCState) -> tuple[np.ndarray, CatchSoCState]:
    """``(ints, view)``: the integer fields of ``state`` as one int64[6, B] matrix, and a state of its rows.

    The kernels take the state as one matrix (each argument of a numba call costs about
    0.1 µs to type-check); ``view`` is a :class:`CatchSoCState` whose integer arrays are
    rows of ``ints`` (and whose ``interval_return`` is a copy), so the numpy functions
    (``reset_rows``, ``is_decision_step``) update and read the same memory.
    """
    g = state.game
    ints = np.stack([g.ball_x, g.ball_y, g.paddle_x, g.t, state.message, state.interval_length]).astype(np.int64)
    game = CatchState(ints[BALL_X], ints[BALL_Y], ints[PADDLE_X], ints[T])
    return ints, CatchSoCState(game, ints[MESSAGE], state.interval_return.astype(np.float64), ints[INTERVAL_LENGTH])


def parameters(config: CatchConfig, tables: StepTables) -> tuple:
    """The kernel arguments that depend only on ``config``, in :func:`step`'s order.

    Returns:
        ``(ints, floats, decision, powers, box_table)``: int64[5] ``(size, bbox, max_steps
        or NO_LIMIT, has a penalty, num_messages)``, float32[2] ``(comm_reward, comm_penalty
        or 0)``, ``tables.decision`` (bool[T]: the asi enters through it), ``tables.powers``
        (float64[L]: the high agent's discount enters through it) and :func:`box_table`.
    """
    penalty = config.comm_penalty is not None
    ints = np.array(
        [
            config.size,
            config.bbox,
            NO_LIMIT if config.max_steps is None else config.max_steps,
            penalty,
            config.num_messages,
        ],
        dtype=np.int64,
    )
    floats = np.array([config.comm_reward, config.comm_penalty if penalty else 0.0], dtype=np.float32)
    return ints, floats, tables.decision, tables.powers, box_table(config)


def box_table(config: CatchConfig) -> np.ndarray:
    """int64[N * (2N - 1)]: the box pixel lit by the ball (or the paddle's), at ``ball_y * (2N - 1) + dx + N - 1``.

    dx = ball_x - paddle_x; the values are :func:`soc_envs.core.catch.box_pixels_one`'s.
    A lookup instead of the inside-the-box test: which way that test goes is random
    from game to game, and a mispredicted branch costs more than the whole rest of a step.
    """
    n = config.size
    return np.array(
        [box_pixels_one(config, dx, ball_y, 0)[0] for ball_y in range(n) for dx in range(-(n - 1), n)], dtype=np.int64
    )


@jit
def step(
    state,
    interval_return,
    messages,
    flat_actions,
    ints,
    floats,
    decision_table,
    powers,
    box_table,
    rewards,
    flat_reward,
    flags,
    flat_copy,
    return_out,
    length_out,
    screen,
    box,
    incremental,
):
    """Advance B games one step, updating the state and the observation buffers in place.

    The state must be one the dynamics produce (every ball above the bottom row: finished
    games are reset before the next step); the indices are not bounds-checked.

    Args:
        state: int64[6, B], the integer fields (rows :data:`BALL_X` .. :data:`INTERVAL_LENGTH`).
        interval_return: float64[B], the high agent's discounted reward since its decision.
        messages: int64[B], the high agent's actions (read at decision steps only).
        flat_actions: int64[B], the flat actions.
        ints: int64[5] from :func:`parameters`.
        floats: float32[2] from :func:`parameters`.
        decision_table: bool[T], ``StepTables.decision``.
        powers: float64[L], ``StepTables.powers``.
        box_table: int64[N * (2N - 1)], :func:`box_table`.
        rewards: float32[B, 2] out: high and low rewards.
        flat_reward: float32[B] out.
        flags: bool[4, B] out: terminated, truncated, interval end, next step is a decision step.
        flat_copy: int64[B] out: a copy of ``flat_actions`` (``infos["flat_action"]``).
        return_out: float64[B] out: ``interval_return`` after the step.
        length_out: int64[B] out: the interval length after the step.
        screen: uint8[B, N * N], the high observations.
        box: uint8[B, bbox**2 + M], the low observations.
        incremental: the buffers hold the observations of the state before the step
            (erase the old pixels, light the new ones: a few bytes per game); False
            rewrites every byte (a fresh ``np.empty`` buffer).

    Returns:
        The number of games that ended, or :data:`INVALID` (nothing changed) when a flat
        action is outside {0, 1, 2} or a message outside ``[0, num_messages)``.
    """
    size, bbox, max_steps, has_penalty, num_messages = ints[0], ints[1], ints[2], ints[3], ints[4]
    batch = state.shape[1]
    bad = False
    for i in range(batch):  # check everything before changing anything (no early exit: it vectorises)
        bad |= (flat_actions[i] < 0) | (flat_actions[i] > 2) | (messages[i] < 0) | (messages[i] >= num_messages)
    if bad:
        return INVALID
    comm_reward, comm_penalty = floats[0], floats[1]
    bottom = size - 1
    box_paddle = (bbox - 1) * bbox + bbox // 2
    screen_width, box_width = screen.shape[1], box.shape[1]
    span = 2 * size - 1  # box_table's row length
    # The tables cover every t and interval length the dynamics reach (StepTables); the
    # clamps only keep the reads inside them. (A fallback for longer states, `t % asi` or
    # `high_gamma ** length`, costs 2-3x the whole step even when never taken: LLVM computes both sides of
    # the select, and an integer division or a pow per game is the most expensive thing here.)
    last_t, last_length = decision_table.shape[0] - 1, powers.shape[0] - 1
    ended = 0
    for i in range(batch):
        bx, by, px, ti, seen = state[BALL_X, i], state[BALL_Y, i], state[PADDLE_X, i], state[T, i], state[MESSAGE, i]
        if incremental:
            screen[i, by * size + bx] = 0
            screen[i, bottom * size + px] = 0
            box[i, box_table[by * span + bx - px + bottom]] = 0
            box[i, bbox * bbox + seen] = 0
        else:
            screen[i, :screen_width] = 0
            box[i, :box_width] = 0
        decision = decision_table[min(ti, last_t)]
        held = messages[i] if decision else seen
        action = flat_actions[i]
        # catch.step: the paddle moves (clipped), then the ball falls
        px = min(max(px + action - 1, 0), bottom)
        by += 1
        ti += 1
        landed = by == bottom
        caught = landed and px == bx
        # the numpy step's float32 arithmetic: (caught - landed) + caught
        flat = (np.float32(caught) - np.float32(landed)) + np.float32(caught)
        low = comm_reward * np.float32(action == seen) + flat
        high = flat
        if has_penalty:
            high = flat - comm_penalty * np.float32(decision and held != SILENT)
        length = 0 if decision else state[INTERVAL_LENGTH, i]
        ret = 0.0 if decision else interval_return[i]
        ret += powers[min(length, last_length)] * np.float64(high)
        trunc = (not landed) and max_steps != NO_LIMIT and ti >= max_steps
        next_decision = decision_table[min(ti, last_t)]
        state[BALL_Y, i], state[PADDLE_X, i], state[T, i], state[MESSAGE, i] = by, px, ti, held
        state[INTERVAL_LENGTH, i] = length + 1
        interval_return[i] = ret
        return_out[i], length_out[i] = ret, length + 1
        rewards[i, 0], rewards[i, 1], flat_reward[i] = high, low, flat
        flat_copy[i] = action
        flags[0, i], flags[1, i] = landed, trunc
        # catch_soc.step: a max_steps truncation ends the interval (only a config with one truncates)
        flags[2, i] = landed or trunc or next_decision
        flags[3, i] = next_decision
        ended += landed or trunc
        screen[i, by * size + bx] = 1
        screen[i, bottom * size + px] = 1
        box[i, box_table[by * span + bx - px + bottom]] = 1
        box[i, box_paddle] = 1
        box[i, bbox * bbox + held] = 1
    return ended


@jit
def paint(ball_x, ball_y, paddle_x, message, size, bbox, box_table, screen, box):
    """Write every game's observations from scratch (a reset, or fresh arrays after episode ends).

    Args:
        ball_x: int64[B], the state, as ``ball_y``, ``paddle_x`` and ``message``.
        ball_y: int64[B].
        paddle_x: int64[B].
        message: int64[B].
        size: N.
        bbox: the box side.
        box_table: int64[N * (2N - 1)], :func:`box_table`.
        screen: uint8[B, N * N] out.
        box: uint8[B, bbox**2 + M] out.
    """
    bottom = size - 1
    for i in range(ball_x.shape[0]):
        screen[i, :] = 0
        box[i, :] = 0
        screen[i, ball_y[i] * size + ball_x[i]] = 1
        screen[i, bottom * size + paddle_x[i]] = 1
        box[i, box_table[ball_y[i] * (2 * size - 1) + ball_x[i] - paddle_x[i] + bottom]] = 1
        box[i, (bbox - 1) * bbox + bbox // 2] = 1
        box[i, bbox * bbox + message[i]] = 1


@jit
def _light(screen, box, i, bx, by, px, message, size, bbox, box_table, value):
    """Set game ``i``'s changing pixels (screen ball and paddle, box ball, message) to ``value``."""
    bottom = size - 1
    screen[i, by * size + bx] = value
    screen[i, bottom * size + px] = value
    box[i, box_table[by * (2 * size - 1) + bx - px + bottom]] = value
    box[i, bbox * bbox + message] = value


@jit
def end_episodes(
    state,
    interval_return,
    done,
    uniforms,
    positions,
    generators,
    ints,
    box_table,
    initial_message,
    next_decision,
    screen,
    box,
    final_screen,
    final_box,
    final_shown,
    incremental,
):
    """Reset the games that ended, in place (:func:`soc_envs.core.catch_soc.reset_rows`).

    Each reset game reads its next uniform as ``BatchUniforms.draw(1, rows)`` does
    (:mod:`soc_envs.kernels.streams`: a block with none left is refilled first). With ``incremental`` it also
    updates the in-place buffers: the final-observation buffers of every game (as the
    numpy env paints them: all B games' observations before the resets) and the
    observation buffers of the reset games.

    Args:
        state: int64[6, B], as :func:`step`'s.
        interval_return: float64[B].
        done: bool[B], the games to reset.
        uniforms: float64[B, block], the reset stream's uniforms (:func:`soc_envs.kernels.streams.stream`).
        positions: int64[B], their read positions (advanced by one per reset game).
        generators: their generators (typed list).
        ints: int64[5] from :func:`parameters`.
        box_table: int64[N * (2N - 1)], :func:`box_table`.
        initial_message: the message a new episode starts with.
        next_decision: bool[B] out: set for the reset games (t = 0 is a decision step).
        screen: uint8[B, N * N], the high observations (``incremental`` only).
        box: uint8[B, bbox**2 + M], the low observations (``incremental`` only).
        final_screen: uint8[B, N * N], the final high observations (``incremental`` only).
        final_box: uint8[B, bbox**2 + M], the final low observations (``incremental`` only).
        final_shown: int64[B, 4], the state ``(ball_x, ball_y, paddle_x, message)`` the final
            buffers show (zeros before their first use: erasing its pixels in zero buffers
            is harmless), updated.
        incremental: update the buffers (False: the caller paints fresh arrays).
    """
    size, bbox = ints[0], ints[1]
    paddle = (bbox - 1) * bbox + bbox // 2
    for i in range(state.shape[1]):
        bx, by, px, message = state[BALL_X, i], state[BALL_Y, i], state[PADDLE_X, i], state[MESSAGE, i]
        if incremental:
            s = final_shown[i]
            _light(final_screen, final_box, i, s[0], s[1], s[2], s[3], size, bbox, box_table, 0)
            _light(final_screen, final_box, i, bx, by, px, message, size, bbox, box_table, 1)
            final_box[i, paddle] = 1  # an erased pixel may have been the box's paddle
            s[0], s[1], s[2], s[3] = bx, by, px, message
        if not done[i]:
            continue
        start = start_of(positions, i, 1, uniforms.shape[1])
        if start < 0:
            start = refill(uniforms, positions, generators, i, 1)
        u = uniforms[i, start]
        ball_x = min(np.int64(u * size), size - 1)  # BatchUniforms.choice: min(int(u * N), N - 1)
        state[BALL_X, i], state[BALL_Y, i], state[PADDLE_X, i], state[T, i] = ball_x, 0, size // 2, 0
        state[MESSAGE, i], state[INTERVAL_LENGTH, i] = initial_message, 0
        interval_return[i] = 0.0
        next_decision[i] = True
        if incremental:
            _light(screen, box, i, bx, by, px, message, size, bbox, box_table, 0)
            _light(screen, box, i, ball_x, 0, size // 2, initial_message, size, bbox, box_table, 1)
            box[i, paddle] = 1
