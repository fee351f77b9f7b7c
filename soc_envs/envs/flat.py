"""Flat single-agent views for SB3 and other Gymnasium learners, over the same cores.

``soc_envs/Catch-v0``: obs ``Box(0, 1, (1, N, N), uint8)`` (the screen, channel first),
actions ``Discrete(3)``, the flat reward. ``soc_envs/PacBoy-v0``: obs the 4-channel image
``Box(0, 1, (4, 11, 11), uint8)`` (walls / ghosts / fruits / Pac-Boy) or, with
``obs_type="features"``, the 17,252 binary features ``Box(0, 1, (17252,), uint8)``;
actions ``Discrete(4)``.

Both infos carry ``agent_rewards``: float32[n], the step's reward split by SoC agent,
aligned with the parallel env's ``possible_agents``, so a reward-decomposition learner
(HRA-style) can train on the flat view. For Pac-Boy the split sums to the flat reward.
For Catch (``high_0``, ``low_0``) both entries are the flat reward: the communication
terms of the SoC rewards need the high agent, which the flat view does not have.
Pac-Boy's info also holds ``active_agents`` (bool[77]: fruit present, ghosts) and, for
``obs_type="features"``, ``active_features`` (int64[K], the indices of the ones), so a
linear learner never needs a dense 17,252 product.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.core import catch, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice
from soc_envs.core.catch import CatchConfig
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs._checks import check_action, check_render_mode, check_seed
from soc_envs.render import FrameRendering


class _FlatEnv(FrameRendering, gym.Env):
    """Shared episode bookkeeping, checks and rendering of the flat views."""

    metadata = {"render_modes": ["human", "rgb_array", "ansi"], "render_fps": 10}

    def __init__(self, render_mode: str | None) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self._uniforms: BatchUniforms | None = None
        self._done = True
        self._has_reset = False
        self._window = None

    def _start(self, seed: int | None, options: dict | None) -> None:
        if options is not None and not isinstance(options, dict):
            raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
        if seed is not None or self._uniforms is None:
            super().reset(seed=check_seed(seed))
            self._uniforms = BatchUniforms([self.np_random])
        self._has_reset = True
        self._done = False

    def _check_step(self, action: Any) -> int:
        if not self._has_reset:
            raise ValueError("step() called before reset(); call reset() first")
        if self._done:
            raise ValueError("step() called after the episode ended; call reset() to start a new one")
        return check_action("the agent", self.action_space, action)


class CatchFlatEnv(_FlatEnv):
    """Flat Catch: the whole screen, the flat actions, the flat reward.

    Args:
        size: N (>= 5).
        max_steps: optional truncation in steps.
        render_mode: None, "human", "rgb_array" or "ansi".
    """

    metadata = {**_FlatEnv.metadata, "render_fps": 15}

    def __init__(self, size: int = 24, max_steps: int | None = None, render_mode: str | None = None) -> None:
        super().__init__(render_mode)
        self.config = CatchConfig(size=size, max_steps=max_steps)
        self.observation_space = spaces.Box(0, 1, shape=(1, size, size), dtype=np.uint8)
        self.action_space = spaces.Discrete(catch.NUM_ACTIONS)
        self._state: catch.CatchState | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: (obs uint8[1, N, N], info)."""
        self._start(seed, options)
        self._state = catch.reset(self.config, self._uniforms)
        return catch.screen(self.config, self._state)[0][None], {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step: (obs, reward, terminated, truncated, info with ``agent_rewards``)."""
        action = self._check_step(action)
        outcome = catch.step(self.config, self._state, np.array([action]))
        self._state = outcome.state
        reward = float(outcome.reward[0])
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        self._done = terminated or truncated
        info = {"agent_rewards": np.array([reward, reward], dtype=np.float32)}
        return catch.screen(self.config, self._state)[0][None], reward, terminated, truncated, info

    def _rgb(self) -> np.ndarray:
        return render.catch_rgb(self.config, self._state)

    def _ansi(self) -> str:
        return render.catch_ansi(self.config, self._state)


class PacBoyFlatEnv(_FlatEnv):
    """Flat Pac-Boy: the image (or the 17,252 features), 4 actions, the flat reward.

    Args:
        obs_type: "image" or "features".
        fruit_probability, fruit_reward, ghost_reward, max_steps: see
            :class:`soc_envs.core.pac_boy.PacBoyConfig`.
        render_mode: None, "human", "rgb_array" or "ansi".
    """

    metadata = {**_FlatEnv.metadata, "render_fps": 8}

    def __init__(
        self,
        obs_type: str = "image",
        fruit_probability: float = 0.5,
        fruit_reward: float = 1.0,
        ghost_reward: float = -10.0,
        max_steps: int = 300,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.obs_type = check_choice("obs_type", obs_type, ("image", "features"))
        self.config = PacBoyConfig(
            fruit_probability=fruit_probability,
            max_steps=max_steps,
            fruit_reward=fruit_reward,
            ghost_reward=ghost_reward,
        )
        if self.obs_type == "image":
            self.observation_space = spaces.Box(0, 1, shape=(4, maze.HEIGHT, maze.WIDTH), dtype=np.uint8)
        else:
            self.observation_space = spaces.Box(0, 1, shape=(pac_boy_soc.NUM_FEATURES,), dtype=np.uint8)
        self.action_space = spaces.Discrete(maze.NUM_ACTIONS)
        self._state: pac_boy.PacBoyState | None = None

    def _observe(self) -> tuple[np.ndarray, dict]:
        info: dict[str, Any] = {"active_agents": pac_boy_soc.active(self._state)[0]}
        if self.obs_type == "image":
            return pac_boy.image(self._state)[0], info
        _, active = pac_boy_soc.active_features(self._state)
        info["active_features"] = active
        obs = np.zeros(pac_boy_soc.NUM_FEATURES, dtype=np.uint8)
        obs[active] = 1
        return obs, info

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode: (obs, info)."""
        self._start(seed, options)
        self._state = pac_boy.reset(self.config, self._uniforms)
        return self._observe()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One step: (obs, reward, terminated, truncated, info with ``agent_rewards``)."""
        action = self._check_step(action)
        outcome = pac_boy.step(self.config, self._state, np.array([action]), self._uniforms)
        self._state = outcome.state
        terminated, truncated = bool(outcome.terminated[0]), bool(outcome.truncated[0])
        self._done = terminated or truncated
        obs, info = self._observe()
        info["agent_rewards"] = pac_boy_soc.agent_rewards(self.config, outcome)[0]
        return obs, float(outcome.reward[0]), terminated, truncated, info

    def _rgb(self) -> np.ndarray:
        return render.pac_boy_rgb(self._state)

    def _ansi(self) -> str:
        return render.pac_boy_ansi(self._state)
