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

**State** (for checkpoints): ``state_dict()`` returns everything that decides a view's
future as plain data: ``identity`` (class, config fields, ``obs_type``: what a state must
match to be loaded), ``has_reset``, ``done``, ``np_random_seed``, ``uniforms`` (the game's
random stream, :meth:`soc_envs.core.rng.BatchUniforms.state_dict`; None before the first
reset), ``core`` (the game's state arrays; None before the first reset) and ``spaces``
(the states of the action and observation spaces' own generators, which ``space.sample()``
uses, e.g. SB3's random actions; only those that have one). ``load_state_dict(state)``
restores it in place (``np_random`` stays the same object) and raises ``ValueError``,
changing nothing, for a state of another class, config or ``obs_type``; a restored view
continues bit for bit like the original. On a ``gymnasium.make`` env call them on
``env.unwrapped``: the wrappers keep flags of their own (``OrderEnforcing`` refuses
``step`` until the wrapper itself was reset; ``TimeLimit``, when asked for, counts steps),
so restore into a view built directly, or into a made one that has been reset.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from soc_envs import render
from soc_envs.core import catch, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.catch import CatchConfig
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.core.rng import BatchUniforms
from soc_envs.envs import _state
from soc_envs.envs._checks import check_action, check_render_mode, check_seed
from soc_envs.envs.catch import UNSET, catch_config
from soc_envs.render import FrameRendering

_STATE_KEYS = ("identity", "has_reset", "done", "np_random_seed", "uniforms", "core", "spaces")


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

    # -- state ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything that decides the view's future, as plain data (see the module docs)."""
        return {
            "identity": self._state_identity(),
            "has_reset": self._has_reset,
            "done": self._done,
            "np_random_seed": self._np_random_seed,
            "uniforms": _state.uniforms_state(self._uniforms),
            "core": _state.arrays_of(self._state) if self._has_reset else None,
            "spaces": _state.space_rngs(self._spaces()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned, in place; ValueError (nothing changed) if it does not fit."""
        _state.check_state(state, self._state_identity(), _STATE_KEYS)
        has_reset, done, seed = state["has_reset"], state["done"], state["np_random_seed"]
        if type(has_reset) is not bool or type(done) is not bool:
            raise ValueError(f"has_reset and done must be bools, got {has_reset!r}, {done!r}")
        if seed is not None and type(seed) is not int:
            raise ValueError(f"np_random_seed must be an int or None, got {seed!r}")
        uniforms = _state.uniforms_from_state(state["uniforms"])
        if (uniforms is not None, state["core"] is not None) != (has_reset, has_reset):
            raise ValueError("a flat env state has a random stream and a core state exactly when it has been reset")
        core = _state.arrays_into(self._core_template(), state["core"]) if has_reset else None
        generators = _state.space_rngs_from_state(state["spaces"], self._spaces())
        # everything is checked: from here on nothing raises
        self._uniforms = _state.adopt_uniforms(self._uniforms, uniforms)
        self._np_random = None if self._uniforms is None else self._uniforms.generators[0]
        self._np_random_seed = seed
        self._has_reset, self._done, self._state = has_reset, done, core
        _state.load_space_rngs(self._spaces(), generators)

    def _spaces(self) -> dict[str, spaces.Space]:
        return {"action": self.action_space, "observation": self.observation_space}

    def _state_identity(self) -> dict[str, Any]:
        return _state.identity(type(self).__name__, self.config)

    def _core_template(self) -> Any:
        """A state of the core of this view (its shapes and dtypes are what a loaded state must have)."""
        raise NotImplementedError


class CatchFlatEnv(_FlatEnv):
    """Flat Catch: the whole screen, the flat actions, the flat reward.

    Args:
        size: N (>= 5; not given: CatchConfig's 24).
        max_cycles: optional truncation in steps (not given: none), the name every soc_envs
            view uses (PettingZoo's); it sets the config's ``max_steps``.
        render_mode: None, "human", "rgb_array" or "ansi".
        config: a whole :class:`~soc_envs.core.catch.CatchConfig` instead of ``size`` and
            ``max_cycles`` (``ValueError`` if both are given); the view plays its ``size``
            and ``max_steps`` (the SoC fields do not change the flat game).
    """

    metadata = {**_FlatEnv.metadata, "render_fps": 15}

    def __init__(
        self,
        size: int = UNSET,
        max_cycles: int | None = UNSET,
        render_mode: str | None = None,
        config: CatchConfig | None = None,
    ) -> None:
        super().__init__(render_mode)
        if max_cycles is not UNSET and max_cycles is not None:
            check_int("max_cycles", max_cycles, minimum=1)  # the error names the view's parameter
        self.config = catch_config(config, size=size, max_steps=max_cycles)
        size = self.config.size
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

    def _core_template(self) -> catch.CatchState:
        return catch.reset(self.config, _state.scratch_uniforms())

    def _rgb(self) -> np.ndarray:
        return render.catch_rgb(self.config, self._state)

    def _ansi(self) -> str:
        return render.catch_ansi(self.config, self._state)


class PacBoyFlatEnv(_FlatEnv):
    """Flat Pac-Boy: the image (or the 17,252 features), 4 actions, the flat reward.

    Args:
        obs_type: "image" or "features".
        fruit_probability, fruit_reward, ghost_reward: see
            :class:`soc_envs.core.pac_boy.PacBoyConfig`.
        max_cycles: truncation in steps (the paper's 300), the config's ``max_steps``.
        render_mode: None, "human", "rgb_array" or "ansi".
    """

    metadata = {**_FlatEnv.metadata, "render_fps": 8}

    def __init__(
        self,
        obs_type: str = "image",
        fruit_probability: float = 0.5,
        fruit_reward: float = 1.0,
        ghost_reward: float = -10.0,
        max_cycles: int = 300,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(render_mode)
        self.obs_type = check_choice("obs_type", obs_type, ("image", "features"))
        self.config = PacBoyConfig(
            fruit_probability=fruit_probability,
            max_steps=check_int("max_cycles", max_cycles, minimum=1),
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

    def _state_identity(self) -> dict[str, Any]:
        return _state.identity(type(self).__name__, self.config, obs_type=self.obs_type)

    def _core_template(self) -> pac_boy.PacBoyState:
        return pac_boy.reset(self.config, _state.scratch_uniforms())

    def _rgb(self) -> np.ndarray:
        return render.pac_boy_rgb(self._state)

    def _ansi(self) -> str:
        return render.pac_boy_ansi(self._state)
