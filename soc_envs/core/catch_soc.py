"""Catch's SoC decomposition (paper, section "Catch"), batched.

Two agents, on an agent axis in this order: the high agent (index 0) sends messages
only; the low agent (index 1) acts on the environment.

- The high agent sees the whole screen and picks a message in {left, no-op, right}
  (plus *silent* with ``comm_penalty``). It decides only every ``asi`` steps: at
  steps t = 0, asi, 2 asi, ... of an episode; in between its last message is held and
  its actions are ignored. Its reward is the flat reward (+1 catch, -1 miss), minus
  ``comm_penalty`` at each decision step where it sends a non-silent message.
- The low agent sees the bounding box around the paddle and the message sent at the
  previous step (communication reaches other agents one step later). Its reward is the
  flat reward plus ``comm_reward`` when the flat action equals that message.

For SMDP learners the high agent's reward over its interval is accumulated here:
``interval_return = sum_k high_gamma**k * r_high[t0 + k]`` over the ``interval_length``
steps since its last decision.

:func:`step_one` / :func:`reset_one` are :func:`step` / :func:`reset` for one env on
Python numbers (a :data:`StateOne` tuple), the B = 1 path of the PettingZoo env; both
paths read their rewards and discounts from the same :func:`step_tables` (computed with
numpy's float32 / float64 arithmetic once per config) and are tested equal bit for bit.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from soc_envs.core import catch
from soc_envs.core.catch import SILENT, CatchConfig, CatchState
from soc_envs.core.rng import BatchUniforms

HIGH, LOW = 0, 1
"""Indices of the agents on the agent axis."""

StateOne = tuple[int, int, int, int, int, float, int]
"""One env's state on Python numbers: ``(ball_x, ball_y, paddle_x, t, message,
interval_return, interval_length)``, the fields of :class:`CatchSoCState` at B = 1."""


@dataclass(frozen=True)
class StepTables:
    """What a step reads that depends only on the config, computed once per config.

    Rewards are tables over (outcome, flag): outcome 0 the ball is falling, 1 miss,
    2 catch; the index is ``2 * outcome + flag``. Computed with numpy float32
    arithmetic exactly as the batched step computes them, then kept as Python floats.

    Attributes:
        flat: the flat reward of each outcome.
        low: the low agent's reward, flag = its action equals the message it saw.
        high: the high agent's reward, flag = a non-silent message was sent at a
            decision step (charged ``comm_penalty``; no effect without a penalty).
        powers: float64[L], ``high_gamma ** k`` for k < L = min(asi, episode_steps + 1),
            every interval length the dynamics produce.
        powers_one: ``powers`` as Python floats.
        decision: bool[T], ``t % asi == 0`` for t < T = episode_steps + 2.
    """

    flat: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    powers: np.ndarray
    powers_one: tuple[float, ...]
    decision: np.ndarray


@functools.lru_cache(maxsize=64)
def step_tables(config: CatchConfig) -> StepTables:
    """The :class:`StepTables` of ``config`` (cached: configs are frozen and hashable)."""
    outcome = np.repeat(np.arange(3), 2)
    flag = np.tile([False, True], 3)
    flat = catch.FLAT_REWARDS[outcome]
    low = flat + np.float32(config.comm_reward) * flag
    high = flat.copy()
    if config.comm_penalty is not None:
        high -= np.float32(config.comm_penalty) * flag
    powers = config.high_gamma ** np.arange(min(config.asi, config.episode_steps + 1))
    return StepTables(
        flat=tuple(catch.FLAT_REWARDS.tolist()),
        low=tuple(low.tolist()),
        high=tuple(high.tolist()),
        powers=powers,
        powers_one=tuple(powers.tolist()),
        decision=np.arange(config.episode_steps + 2) % config.asi == 0,
    )


def _powers(config: CatchConfig, tables: StepTables, length: np.ndarray) -> np.ndarray:
    try:
        return tables.powers[length]  # a gather: pow itself costs ~10 ns per element
    except IndexError:  # a hand-built state with a longer interval than the dynamics make
        return config.high_gamma**length


def _decision(config: CatchConfig, tables: StepTables, t: np.ndarray) -> np.ndarray:
    try:
        return tables.decision[t]  # a gather: an int64 modulo costs ~6 ns per element
    except IndexError:  # a hand-built state past the episode's end
        return t % config.asi == 0


@dataclass
class CatchSoCState:
    """Game plus decomposition state, arrays with a leading batch axis B.

    Attributes:
        game: the flat Catch state.
        message: int64[B], the last message of the high agent (what the low agent sees).
        interval_return: float64[B], discounted high-agent reward since its last decision.
        interval_length: int64[B], steps since the high agent's last decision.
    """

    game: CatchState
    message: np.ndarray
    interval_return: np.ndarray
    interval_length: np.ndarray

    def copy(self) -> CatchSoCState:
        """A deep copy."""
        return CatchSoCState(
            self.game.copy(), self.message.copy(), self.interval_return.copy(), self.interval_length.copy()
        )


def reset(config: CatchConfig, uniforms: BatchUniforms) -> CatchSoCState:
    """Initial states of B envs; the first step of an episode is a decision step."""
    game = catch.reset(config, uniforms)
    batch = uniforms.batch_size
    return CatchSoCState(
        game=game,
        message=np.full(batch, config.initial_message, dtype=np.int64),
        interval_return=np.zeros(batch, dtype=np.float64),
        interval_length=np.zeros(batch, dtype=np.int64),
    )


def reset_rows(config: CatchConfig, state: CatchSoCState, uniforms: BatchUniforms, rows: np.ndarray) -> None:
    """Reset the envs ``rows`` (int[R]) of ``state`` in place (auto-reset of vector envs)."""
    catch.reset_rows(config, state.game, uniforms, rows)
    state.message[rows] = config.initial_message
    state.interval_return[rows] = 0.0
    state.interval_length[rows] = 0


def is_decision_step(config: CatchConfig, state: CatchSoCState, tables: StepTables | None = None) -> np.ndarray:
    """bool[B]: the high agent's next action will be used (``tables`` as for :func:`step`)."""
    return _decision(config, step_tables(config) if tables is None else tables, state.game.t)


@dataclass
class CatchSoCStep:
    """Outcome of one SoC step.

    Attributes:
        state: the next state.
        rewards: float32[B, 2], the agents' local rewards (high, low).
        flat_reward: float32[B], the game's reward.
        terminated: bool[B].
        truncated: bool[B].
        interval_end: bool[B], the high agent's interval ended at this step (its next
            action is a decision, or the episode ended); ``state.interval_return`` and
            ``state.interval_length`` then hold the completed interval.
    """

    state: CatchSoCState
    rewards: np.ndarray
    flat_reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    interval_end: np.ndarray


def step(
    config: CatchConfig,
    state: CatchSoCState,
    messages: np.ndarray,
    flat_actions: np.ndarray,
    tables: StepTables | None = None,
) -> CatchSoCStep:
    """Advance B envs one step.

    Args:
        config: the parameters.
        state: current states; not modified.
        messages: int[B] high-agent actions (ignored where it is not a decision step).
        flat_actions: int[B] the flat actions chosen by the aggregator from the low agent.
        tables: ``step_tables(config)``, to save the cache lookup (None: look it up).
    """
    if tables is None:
        tables = step_tables(config)
    decision = _decision(config, tables, state.game.t)
    seen_message = state.message
    message = np.where(decision, messages, seen_message).astype(np.int64, copy=False)
    outcome = catch.step(config, state.game, flat_actions)
    flat = outcome.reward
    rewards = np.empty((flat.shape[0], 2), dtype=np.float32)
    low_reward = rewards[:, LOW]
    np.multiply(np.float32(config.comm_reward), flat_actions == seen_message, out=low_reward)
    low_reward += flat
    high_reward = flat  # a contiguous array for the products below; copied into rewards
    if config.comm_penalty is not None:
        high_reward = flat - np.float32(config.comm_penalty) * (decision & (message != SILENT))
    rewards[:, HIGH] = high_reward
    length = np.where(decision, 0, state.interval_length)
    ret = np.where(decision, 0.0, state.interval_return)
    ret += _powers(config, tables, length) * high_reward
    length += 1
    done = outcome.terminated | outcome.truncated if config.max_steps is not None else outcome.terminated
    interval_end = done | _decision(config, tables, outcome.state.t)
    next_state = CatchSoCState(outcome.state, message, ret, length)
    return CatchSoCStep(next_state, rewards, flat, outcome.terminated, outcome.truncated, interval_end)


def reset_one(config: CatchConfig, uniforms: BatchUniforms) -> StateOne:
    """:func:`reset` of one env (``uniforms`` of batch size 1), as a :data:`StateOne`."""
    ball_x = int(uniforms.choice(np.full(1, config.size, dtype=np.int64))[0])  # catch.reset()'s one draw
    return ball_x, 0, config.size // 2, 0, config.initial_message, 0.0, 0


def step_one(
    config: CatchConfig, tables: StepTables, state: StateOne, message: int, flat_action: int
) -> tuple[StateOne, float, float, float, bool, bool, bool]:
    """:func:`step` of one env on Python numbers.

    Args:
        config: the parameters.
        tables: ``step_tables(config)`` (passed in: a cache lookup hashes the config).
        state: the current state (not modified: tuples are immutable).
        message: the high agent's action, an int (ignored unless a decision step).
        flat_action: the flat action, an int.

    Returns:
        ``(next_state, high_reward, low_reward, flat_reward, terminated, truncated,
        interval_end)``: rewards are Python floats holding float32 values, as ``float()``
        of the batched step's ``rewards`` and ``flat_reward``.
    """
    ball_x, ball_y, paddle_x, t, held, ret, length = state
    asi = config.asi
    decision = t % asi == 0
    seen = held
    if decision:
        held = message
        ret, length = 0.0, 0
    ball_y, paddle_x, t, outcome, truncated = catch.step_one(config, ball_x, ball_y, paddle_x, t, flat_action)
    row = 2 * outcome
    low = tables.low[row + (flat_action == seen)]
    high = tables.high[row + (decision and held != SILENT)]
    powers = tables.powers_one
    ret += (powers[length] if length < len(powers) else float(_powers(config, tables, np.array([length]))[0])) * high
    terminated = outcome > 0
    interval_end = terminated or truncated or t % asi == 0
    return (
        (ball_x, ball_y, paddle_x, t, held, ret, length + 1),
        high,
        low,
        tables.flat[outcome],
        terminated,
        truncated,
        interval_end,
    )


def state_of(states: list[StateOne]) -> CatchSoCState:
    """The batched :class:`CatchSoCState` (B = len(states)) holding ``states``."""
    columns = list(zip(*states, strict=True))
    ints = [np.array(c, dtype=np.int64) for c in columns]
    game = CatchState(ints[0], ints[1], ints[2], ints[3])
    return CatchSoCState(game, ints[4], np.array(columns[5], dtype=np.float64), ints[6])


def states_of(state: CatchSoCState) -> list[StateOne]:
    """The :data:`StateOne` of every env of ``state`` (the inverse of :func:`state_of`)."""
    g = state.game
    return list(
        zip(
            g.ball_x.tolist(),
            g.ball_y.tolist(),
            g.paddle_x.tolist(),
            g.t.tolist(),
            state.message.tolist(),
            state.interval_return.tolist(),
            state.interval_length.tolist(),
            strict=True,
        )
    )


def low_pixels(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """int64[3, B]: the lit bytes of each low observation: box ball (or paddle), message, box paddle.

    Pixel-major, as :func:`catch.box_pixels`; the last row is the same for every game
    (:func:`catch.box_paddle_pixel`), so ``[:2]`` are the bytes that change.
    """
    out = np.empty((3, state.message.shape[0]), dtype=np.int64)
    catch.box_pixels(config, state.game, out[::2])
    np.add(state.message, config.bbox**2, out=out[1])
    return out


def pixels_one(config: CatchConfig, state: StateOne) -> tuple[int, int, int, int, int]:
    """The lit bytes of one env's observations, as ints.

    Returns:
        ``(screen ball, screen paddle, box ball or paddle, box paddle, message)``: what
        :func:`catch.screen_pixels` (high observation) and :func:`low_pixels` (low
        observation) give at B = 1.
    """
    ball_x, ball_y, paddle_x, _, message, _, _ = state
    screen_ball, screen_paddle = catch.screen_pixels_one(config, ball_x, ball_y, paddle_x)
    box_ball, box_paddle = catch.box_pixels_one(config, ball_x, ball_y, paddle_x)
    return screen_ball, screen_paddle, box_ball, box_paddle, config.bbox**2 + message


def low_observation(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """uint8[B, bbox * bbox + num_messages]: the flattened box, then the one-hot message."""
    return catch.paint(low_pixels(config, state), config.bbox**2 + config.num_messages)


def high_observation(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """uint8[B, 1, N, N]: the whole screen, channel first."""
    return catch.screen(config, state.game)[:, None]
