"""Fruit collection as a PettingZoo parallel env (documentation: :mod:`soc_envs.fruit_collection_v0`)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.aggregators import PREFERENCES, VOTE, Aggregator, Projection, SumQ, make_aggregator
from soc_envs.core import fruit_collection as fc
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.fruit_collection import FruitCollectionConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.dependency import FLAT, AgentSpec, Decomposition, DependencyGraph
from soc_envs.envs import _state
from soc_envs.envs._checks import check_product_aggregator
from soc_envs.envs.base import ArrayCoreEnv, SoCParallelEnv

HORIZONTAL_AGENT, VERTICAL_AGENT = "horizontal_0", "vertical_0"


class FruitCollectionEnv(ArrayCoreEnv):
    """Fruit collection with one agent per fruit or, for one fruit, a horizontal and a vertical agent.

    Args:
        num_fruits, size: see :class:`soc_envs.core.fruit_collection.FruitCollectionConfig`.
        decomposition: ``"per_fruit"`` or ``"axes"`` (``num_fruits=1`` only).
        aggregator: ``per_fruit``: a vote or preference aggregator (default ``"sum"``);
            ``axes``: an :class:`ActionProduct` of shape (3, 3) (default: over
            :data:`soc_envs.core.fruit_collection.AXES_TABLE`).
        max_cycles: truncation in steps (default 100; None: never).
        render_mode: None, "human", "rgb_array" or "ansi".

    State: ``state_dict()`` / ``load_state_dict(state)`` (see
    :class:`~soc_envs.envs.base.SoCParallelEnv`); the core part is the game's arrays
    (:class:`~soc_envs.core.fruit_collection.FruitCollectionState`).
    """

    metadata = {**SoCParallelEnv.metadata, "name": "fruit_collection_v0", "render_fps": 8}

    def __init__(
        self,
        num_fruits: int = 1,
        decomposition: str = "per_fruit",
        size: int = 10,
        max_cycles: int | None = 100,
        aggregator: str | Aggregator | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.decomposition = check_choice("decomposition", decomposition, fc.DECOMPOSITIONS)
        self.config = FruitCollectionConfig(
            size=size,
            num_fruits=num_fruits,
            max_steps=None if max_cycles is None else check_int("max_cycles", max_cycles, minimum=1),
        )
        if self.decomposition == "axes":
            if self.config.num_fruits != 1:
                raise ValueError(f"the axes decomposition needs num_fruits=1, got {self.config.num_fruits}")
            self.aggregator = check_product_aggregator(aggregator, fc.AXES_TABLE, "the axes decomposition")
            self.possible_agents = [HORIZONTAL_AGENT, VERTICAL_AGENT]
        else:
            self.aggregator = _ensemble_aggregator(aggregator)
            self.possible_agents = [f"fruit_{j}" for j in range(self.config.num_fruits)]
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.metadata = {
            **self.metadata,
            "num_flat_actions": fc.NUM_ACTIONS,
            "decomposition": self.decomposition,
        }
        self._state: fc.FruitCollectionState | None = None
        n = self.config.size
        self.state_space = spaces.Box(0, 1, shape=(2, n, n), dtype=np.uint8)

    def _make_observation_space(self, agent: str) -> spaces.MultiDiscrete:
        """per_fruit: (robot x, robot y, fruit x, fruit y); axes: (robot, fruit) coordinate on its axis."""
        n = self.config.size
        return spaces.MultiDiscrete([n, n] if self.decomposition == "axes" else [n, n, n, n])

    def _make_action_space(self, agent: str) -> spaces.Space:
        """axes: Discrete(3) partial actions; per_fruit: what the aggregator takes over the 9 flat actions."""
        if self.decomposition == "axes":
            return spaces.Discrete(fc.AXIS_ACTIONS)
        if isinstance(self.aggregator, Projection):
            return spaces.Discrete(fc.NUM_ACTIONS)
        return self.aggregator.agent_action_space(fc.NUM_ACTIONS)

    def dependency_graph(self) -> DependencyGraph:
        """Independent in both decompositions (see :func:`decomposition_spec`)."""
        return decomposition_spec(self.decomposition, self.config.num_fruits).graph()

    def state(self) -> np.ndarray:
        """uint8[2, N, N]: the robot (channel 0) and the fruits left (channel 1)."""
        if self._state is None:
            raise ValueError("state() called before reset()")
        return fc.image(self.config, self._state)[0]

    def _observations(self, agents: list[str]) -> dict[str, np.ndarray]:
        if self.decomposition == "axes":
            local = fc.axes_observations(self._state)[0]
        else:
            local = fc.per_fruit_observations(self._state)[0]
        return {a: local[self._agent_index[a]].copy() for a in agents}

    def _live_agents(self) -> list[str]:
        if self.decomposition == "axes":
            return list(self.possible_agents)
        return [a for a, live in zip(self.possible_agents, self._state.present[0], strict=True) if live]

    def _core_reset(self) -> tuple[dict, dict]:
        self._state = self._reset_game(self._uniforms)
        self.agents = self._live_agents()
        return self._observations(self.agents), {a: {} for a in self.agents}

    def _core_step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        acted = self.agents
        if self.decomposition == "axes":
            parts = np.array([[actions[HORIZONTAL_AGENT], actions[VERTICAL_AGENT]]], dtype=np.int64)
            flat = self.aggregator(parts, np.ones((1, 2), dtype=bool), fc.NUM_ACTIONS, self._aggregator_uniforms)
        else:
            n = self.config.num_fruits
            if self.aggregator.input_kind == PREFERENCES:
                outputs = np.zeros((1, n, fc.NUM_ACTIONS), dtype=np.float32)
            else:
                outputs = np.zeros((1, n), dtype=np.int64)
            for agent, action in actions.items():
                outputs[0, self._agent_index[agent]] = action
            flat = self.aggregator(outputs, self._state.present, fc.NUM_ACTIONS, self._aggregator_uniforms)
        outcome = fc.step(self.config, self._state, flat)
        self._state = outcome.state
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        if self.decomposition == "axes":
            local = fc.axes_rewards(outcome.state)[0]
            terminations = dict.fromkeys(acted, terminated)
        else:
            local = fc.per_fruit_rewards(outcome)[0]
            eaten = outcome.eaten[0]
            terminations = {a: terminated or bool(eaten[self._agent_index[a]]) for a in acted}
        rewards = {a: float(local[self._agent_index[a]]) for a in acted}
        truncations = dict.fromkeys(acted, truncated)
        info = {"flat_action": int(flat[0]), "flat_reward": float(outcome.reward[0])}
        infos = {a: dict(info) for a in acted}
        observations = self._observations(acted)
        self.agents = [] if terminated or truncated else self._live_agents()
        return observations, rewards, terminations, truncations, infos

    # -- state ---------------------------------------------------------------------------
    def _state_identity(self) -> dict:
        return _state.identity(self.metadata["name"], self.config, self.aggregator, decomposition=self.decomposition)

    def _reset_game(self, uniforms: BatchUniforms) -> fc.FruitCollectionState:
        return fc.reset(self.config, uniforms)

    def _rgb(self) -> np.ndarray:
        return render.fruit_collection_rgb(self.config, self._state)

    def _ansi(self) -> str:
        return render.fruit_collection_ansi(self.config, self._state)


def decomposition_spec(decomposition: str, num_fruits: int = 1) -> Decomposition:
    """The declared decomposition: what each agent observes, is rewarded for, and chooses.

    ``per_fruit`` agents are ensemble agents: each learns over the flat actions (its
    action part is the flat action), so the graph is independent given the aggregator.
    ``axes`` agents choose one axis each and see only that axis: independent too.
    """
    if decomposition == "axes":
        agents = (
            AgentSpec(HORIZONTAL_AGENT, {"robot_x", "fruit_x"}, {"robot_x", "fruit_x"}, {"horizontal"}),
            AgentSpec(VERTICAL_AGENT, {"robot_y", "fruit_y"}, {"robot_y", "fruit_y"}, {"vertical"}),
        )
        drives = {"horizontal": {"robot_x"}, "vertical": {"robot_y"}}
        return Decomposition("fruit_collection/axes", agents, drives)
    check_choice("decomposition", decomposition, fc.DECOMPOSITIONS)
    agents = tuple(
        AgentSpec(f"fruit_{j}", {"robot_x", "robot_y", f"fruit_{j}"}, {f"present_{j}"}, {FLAT})
        for j in range(num_fruits)
    )
    drives = {FLAT: {"robot_x", "robot_y", *(f"present_{j}" for j in range(num_fruits))}}
    return Decomposition(f"fruit_collection/per_fruit (n={num_fruits})", agents, drives)


def _ensemble_aggregator(aggregator: str | Aggregator | None) -> Aggregator:
    if aggregator is None:
        return SumQ()
    agg = make_aggregator(aggregator)
    if agg.input_kind not in (VOTE, PREFERENCES) and not isinstance(agg, Projection):
        raise ValueError(f"{agg!r} combines partial actions; per_fruit agents each give a whole flat action")
    return agg
