"""Falling fruit as a PettingZoo parallel env (documentation: :mod:`soc_envs.falling_fruit_v0`)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.aggregators import Aggregator
from soc_envs.core import falling_fruit as ff
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.falling_fruit import FallingFruitConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.dependency import AgentSpec, Decomposition, DependencyGraph
from soc_envs.envs import _state
from soc_envs.envs._checks import check_product_aggregator
from soc_envs.envs.base import ArrayCoreEnv, SoCParallelEnv

BODY_AGENT, ARM_AGENT = "body_0", "arm_0"


class FallingFruitEnv(ArrayCoreEnv):
    """Falling fruit with a body agent and an arm agent, B = 1 on the batched core.

    Args:
        decomposition: ``"acyclic"`` or ``"cyclic"``.
        width, height, reach: see :class:`soc_envs.core.falling_fruit.FallingFruitConfig`.
        max_cycles: truncation in steps (None, the default: the episode's natural H - 1).
        aggregator: an :class:`ActionProduct` of shape (3, 3) (default: over
            :data:`soc_envs.core.falling_fruit.FLAT_TABLE`; give one with ``epsilon`` to explore).
        render_mode: None, "human", "rgb_array" or "ansi".

    State: ``state_dict()`` / ``load_state_dict(state)`` (see
    :class:`~soc_envs.envs.base.SoCParallelEnv`); the core part is the game's arrays
    (:class:`~soc_envs.core.falling_fruit.FallingFruitState`).
    """

    metadata = {**SoCParallelEnv.metadata, "name": "falling_fruit_v0", "render_fps": 6}

    def __init__(
        self,
        decomposition: str = "acyclic",
        width: int = 10,
        height: int = 10,
        reach: int = 2,
        max_cycles: int | None = None,
        aggregator: Aggregator | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.decomposition = check_choice("decomposition", decomposition, ff.DECOMPOSITIONS)
        self.config = FallingFruitConfig(
            width=width,
            height=height,
            reach=reach,
            max_steps=None if max_cycles is None else check_int("max_cycles", max_cycles, minimum=1),
        )
        self.aggregator = check_product_aggregator(aggregator, ff.FLAT_TABLE, "falling fruit")
        self.possible_agents = [BODY_AGENT, ARM_AGENT]
        self._agent_index = {a: i for i, a in enumerate(self.possible_agents)}
        self.metadata = {**self.metadata, "num_flat_actions": ff.NUM_ACTIONS, "decomposition": self.decomposition}
        self._state: ff.FallingFruitState | None = None
        self.state_space = spaces.Box(0, 1, shape=(3, self.config.height, self.config.width), dtype=np.uint8)

    def _make_observation_space(self, agent: str) -> spaces.MultiDiscrete:
        """(fruit x, fruit y, body x[, basket x]); the acyclic body agent does not see the basket."""
        w, h = self.config.width, self.config.height
        if self.decomposition == "acyclic" and agent == BODY_AGENT:
            return spaces.MultiDiscrete([w, h, w])
        return spaces.MultiDiscrete([w, h, w, w])

    def _make_action_space(self, agent: str) -> spaces.Discrete:
        """Discrete(3): left, no-op, right (of the body, or of the basket relative to the body)."""
        return spaces.Discrete(ff.PART_ACTIONS)

    def dependency_graph(self) -> DependencyGraph:
        """Acyclic (arm depends on body) or cyclic (each on the other), as named."""
        return decomposition_spec(self.decomposition).graph()

    def state(self) -> np.ndarray:
        """uint8[3, H, W]: fruit, body and basket channels."""
        if self._state is None:
            raise ValueError("state() called before reset()")
        return ff.image(self.config, self._state)[0]

    def _observations(self) -> dict[str, np.ndarray]:
        full = ff.full_observation(self._state)[0]
        body = full[:3].copy() if self.decomposition == "acyclic" else full.copy()
        return {BODY_AGENT: body, ARM_AGENT: full.copy()}

    def _core_reset(self) -> tuple[dict, dict]:
        self._state = self._reset_game(self._uniforms)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def _core_step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        parts = np.array([[actions[BODY_AGENT], actions[ARM_AGENT]]], dtype=np.int64)
        flat = self.aggregator(parts, np.ones((1, 2), dtype=bool), ff.NUM_ACTIONS, self._aggregator_uniforms)
        body, arm = ff.split(flat)
        outcome = ff.step(self.config, self._state, body, arm)
        self._state = outcome.state
        local = ff.agent_rewards(self.decomposition, outcome)[0]
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        rewards = {BODY_AGENT: float(local[ff.BODY]), ARM_AGENT: float(local[ff.ARM])}
        info = {"flat_action": int(flat[0]), "flat_reward": float(outcome.reward[0])}
        infos = {a: dict(info) for a in self.agents}
        terminations = dict.fromkeys(self.agents, terminated)
        truncations = dict.fromkeys(self.agents, truncated)
        if terminated or truncated:
            self.agents = []
        return self._observations(), rewards, terminations, truncations, infos

    # -- state ---------------------------------------------------------------------------
    def _state_identity(self) -> dict:
        return _state.identity(self.metadata["name"], self.config, self.aggregator, decomposition=self.decomposition)

    def _reset_game(self, uniforms: BatchUniforms) -> ff.FallingFruitState:
        return ff.reset(self.config, uniforms)

    def _rgb(self) -> np.ndarray:
        return render.falling_fruit_rgb(self.config, self._state)

    def _ansi(self) -> str:
        return render.falling_fruit_ansi(self.config, self._state)


def decomposition_spec(decomposition: str) -> Decomposition:
    """The declared decomposition (paper, "Acyclic Dependency" / "Cyclic Dependency")."""
    check_choice("decomposition", decomposition, ff.DECOMPOSITIONS)
    everything = {"fruit_x", "fruit_y", "body_x", "basket_x"}
    drives = {"body": {"body_x", "basket_x"}, "arm": {"basket_x"}}
    if decomposition == "acyclic":
        agents = (
            AgentSpec(BODY_AGENT, {"fruit_x", "fruit_y", "body_x"}, {"body_x", "fruit_x"}, {"body"}),
            AgentSpec(ARM_AGENT, everything, {"basket_x", "fruit_x", "fruit_y"}, {"arm"}),
        )
    else:
        agents = (
            AgentSpec(BODY_AGENT, everything, {"basket_x", "fruit_x", "fruit_y"}, {"body"}),
            AgentSpec(ARM_AGENT, everything, {"basket_x", "fruit_x"}, {"arm"}),
        )
    return Decomposition(f"falling_fruit/{decomposition}", agents, drives)
