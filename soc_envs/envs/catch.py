"""Catch's SoC model as a PettingZoo parallel env (documentation: :mod:`soc_envs.catch_v0`)."""

from __future__ import annotations

import dataclasses

import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.aggregators import PARTIAL, Aggregator, Projection, make_aggregator
from soc_envs.core import catch_soc
from soc_envs.core._validate import check_int
from soc_envs.core.catch import NUM_ACTIONS, CatchConfig
from soc_envs.dependency import FLAT, AgentSpec, Decomposition, DependencyGraph
from soc_envs.envs.base import SoCParallelEnv

HIGH_AGENT, LOW_AGENT = "high_0", "low_0"


class CatchEnv(SoCParallelEnv):
    """Catch with a high agent (messages) and a low agent (paddle), B = 1 on the batched core.

    Args:
        size, asi, comm_reward, comm_penalty, bbox, high_gamma, low_gamma: see
            :class:`soc_envs.core.catch.CatchConfig`.
        max_cycles: truncate after this many steps (None: the episode's natural N - 1).
        aggregator: how the low agent's output becomes the flat action (default
            ``"projection"``: its action passes through). A vote or preference
            aggregator changes the low agent's action space accordingly.
        render_mode: None, "human", "rgb_array" or "ansi".
    """

    metadata = {**SoCParallelEnv.metadata, "name": "catch_v0", "render_fps": 15}

    def __init__(
        self,
        size: int = 24,
        asi: int = 2,
        comm_reward: float = 0.1,
        comm_penalty: float | None = None,
        bbox: int | None = None,
        high_gamma: float = 0.99,
        low_gamma: float = 0.65,
        max_cycles: int | None = None,
        aggregator: str | Aggregator | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.config = CatchConfig(
            size=size,
            max_steps=None if max_cycles is None else check_int("max_cycles", max_cycles, minimum=1),
            asi=asi,
            comm_reward=comm_reward,
            comm_penalty=comm_penalty,
            bbox=bbox,
            high_gamma=high_gamma,
            low_gamma=low_gamma,
        )
        self.aggregator = Projection() if aggregator is None else make_aggregator(aggregator)
        if self.aggregator.input_kind == PARTIAL and not isinstance(self.aggregator, Projection):
            raise ValueError(f"Catch has one acting agent; {self.aggregator!r} does not apply (use projection)")
        self.possible_agents = [HIGH_AGENT, LOW_AGENT]
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.metadata = {
            **self.metadata,
            "discounts": {HIGH_AGENT: self.config.high_gamma, LOW_AGENT: self.config.low_gamma},
            "asi": self.config.asi,
            "num_flat_actions": NUM_ACTIONS,
        }
        self._state: catch_soc.CatchSoCState | None = None
        n = self.config.size
        self.state_space = spaces.Box(0, 1, shape=(1, n, n), dtype=np.uint8)

    @property
    def max_cycles(self) -> int | None:
        """Truncation in steps (None: none); settable, as ``parallel_api_test`` does."""
        return self.config.max_steps

    @max_cycles.setter
    def max_cycles(self, value: int | None) -> None:
        checked = None if value is None else check_int("max_cycles", value, minimum=1)
        self.config = dataclasses.replace(self.config, max_steps=checked)

    def _make_observation_space(self, agent: str) -> spaces.Box:
        """high_0: uint8[1, N, N] screen; low_0: uint8[bbox * bbox + messages] box + one-hot."""
        if agent == HIGH_AGENT:
            n = self.config.size
            return spaces.Box(0, 1, shape=(1, n, n), dtype=np.uint8)
        return spaces.Box(0, 1, shape=(self.config.bbox**2 + self.config.num_messages,), dtype=np.uint8)

    def _make_action_space(self, agent: str) -> spaces.Space:
        """high_0: Discrete(3) messages (4 with the silent one); low_0: the aggregator's input."""
        if agent == HIGH_AGENT:
            return spaces.Discrete(self.config.num_messages)
        if isinstance(self.aggregator, Projection):
            return spaces.Discrete(NUM_ACTIONS)
        return self.aggregator.agent_action_space(NUM_ACTIONS)

    def dependency_graph(self) -> DependencyGraph:
        """Cyclic: the low agent sees the high agent's message, the high agent sees the paddle the low agent moves."""
        return decomposition_spec().graph()

    def state(self) -> np.ndarray:
        """uint8[1, N, N]: the global state, the whole screen (what ``high_0`` sees)."""
        if self._state is None:
            raise ValueError("state() called before reset()")
        return catch_soc.high_observation(self.config, self._state)[0]

    @property
    def state_arrays(self) -> catch_soc.CatchSoCState:
        """The core state (B = 1); a copy, so it can be stored."""
        if self._state is None:
            raise ValueError("no state before reset()")
        return self._state.copy()

    def _observations(self) -> dict[str, np.ndarray]:
        return {
            HIGH_AGENT: catch_soc.high_observation(self.config, self._state)[0],
            LOW_AGENT: catch_soc.low_observation(self.config, self._state)[0],
        }

    def _core_reset(self) -> tuple[dict, dict]:
        self._state = catch_soc.reset(self.config, self._uniforms)
        self.agents = list(self.possible_agents)
        infos = {HIGH_AGENT: {"decision_step": True}, LOW_AGENT: {}}
        return self._observations(), infos

    def _core_step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        low = np.asarray(actions[LOW_AGENT])[None, None]  # [B=1, n=1(, A)]
        flat = self.aggregator(low, np.ones((1, 1), dtype=bool), NUM_ACTIONS, self._aggregator_uniforms)
        messages = np.array([actions[HIGH_AGENT]], dtype=np.int64)
        outcome = catch_soc.step(self.config, self._state, messages, flat)
        self._state = outcome.state
        flat_action, flat_reward = int(flat[0]), float(outcome.flat_reward[0])
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        rewards = {HIGH_AGENT: float(outcome.rewards[0, 0]), LOW_AGENT: float(outcome.rewards[0, 1])}
        decides_next = bool(catch_soc.is_decision_step(self.config, self._state)[0])
        common = {"flat_action": flat_action, "flat_reward": flat_reward}
        infos = {
            HIGH_AGENT: {
                **common,
                "decision_step": decides_next and not (terminated or truncated),
                "interval_end": bool(outcome.interval_end[0]),
                "interval_reward": float(self._state.interval_return[0]),
                "interval_length": int(self._state.interval_length[0]),
            },
            LOW_AGENT: {**common, "message": int(self._state.message[0])},
        }
        observations = self._observations()
        terminations = dict.fromkeys(self.agents, terminated)
        truncations = dict.fromkeys(self.agents, truncated)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _rgb(self) -> np.ndarray:
        return render.catch_rgb(self.config, self._state.game, int(self._state.message[0]))

    def _ansi(self) -> str:
        return render.catch_ansi(self.config, self._state.game)


def decomposition_spec() -> Decomposition:
    """Catch's SoC model declared as data (paper, "Catch").

    The high agent sees the screen (ball and paddle) and chooses messages; the low agent
    sees the box (ball and paddle) and the message, and chooses the flat action, which
    moves the paddle. Its reward depends on the message (the communication bonus).
    """
    agents = (
        AgentSpec(HIGH_AGENT, {"ball", "paddle_x"}, {"ball", "paddle_x", "message"}, {"message"}),
        AgentSpec(LOW_AGENT, {"ball", "paddle_x", "message"}, {"ball", "paddle_x", "message"}, {FLAT}),
    )
    return Decomposition("catch", agents, {"message": {"message"}, FLAT: {"paddle_x"}})
