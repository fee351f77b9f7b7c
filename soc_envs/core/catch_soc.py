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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soc_envs.core import catch
from soc_envs.core.catch import SILENT, CatchConfig, CatchState
from soc_envs.core.rng import BatchUniforms

HIGH, LOW = 0, 1
"""Indices of the agents on the agent axis."""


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


def is_decision_step(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """bool[B]: the high agent's next action will be used."""
    return state.game.t % config.asi == 0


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


def step(config: CatchConfig, state: CatchSoCState, messages: np.ndarray, flat_actions: np.ndarray) -> CatchSoCStep:
    """Advance B envs one step.

    Args:
        config: the parameters.
        state: current states; not modified.
        messages: int[B] high-agent actions (ignored where it is not a decision step).
        flat_actions: int[B] the flat actions chosen by the aggregator from the low agent.
    """
    decision = is_decision_step(config, state)
    seen_message = state.message
    message = np.where(decision, messages, state.message).astype(np.int64)
    outcome = catch.step(config, state.game, flat_actions)
    flat = outcome.reward
    low_reward = flat + np.float32(config.comm_reward) * (flat_actions == seen_message)
    high_reward = flat.copy()
    if config.comm_penalty is not None:
        high_reward -= np.float32(config.comm_penalty) * (decision & (message != SILENT))
    length = np.where(decision, 0, state.interval_length)
    ret = np.where(decision, 0.0, state.interval_return) + config.high_gamma**length * high_reward
    done = outcome.terminated | outcome.truncated
    next_state = CatchSoCState(outcome.state, message, ret, length + 1)
    interval_end = done | is_decision_step(config, next_state)
    rewards = np.stack([high_reward, low_reward], axis=1).astype(np.float32)
    return CatchSoCStep(next_state, rewards, flat, outcome.terminated, outcome.truncated, interval_end)


def low_observation(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """uint8[B, bbox * bbox + num_messages]: the flattened box, then the one-hot message."""
    box = catch.bounding_box(config, state.game).reshape(state.message.shape[0], -1)
    one_hot = np.eye(config.num_messages, dtype=np.uint8)[state.message]
    return np.concatenate([box, one_hot], axis=1)


def high_observation(config: CatchConfig, state: CatchSoCState) -> np.ndarray:
    """uint8[B, 1, N, N]: the whole screen, channel first."""
    return catch.screen(config, state.game)[:, None]
