"""SB3 ``VecEnv`` flat views over the batched cores: B flat Catch or Pac-Boy games in one call.

Import this module only with stable-baselines3 installed (it imports SB3, hence torch);
``import soc_envs`` never does. Each game replays exactly the flat Gymnasium view
(``soc_envs/Catch-v0`` / ``soc_envs/PacBoy-v0``) seeded ``seed + i``, auto-resetting as
SB3 expects: a finished game's last observation is in its info's
``"terminal_observation"``, ``"TimeLimit.truncated"`` marks a truncation, and the returned
observation is already the first of the next episode.

    from stable_baselines3 import DQN
    from soc_envs.integrations.sb3_vec import CatchFlatVecEnv
    venv = CatchFlatVecEnv(num_envs=8, size=24)
    venv.seed(0)
    DQN("CnnPolicy", venv, policy_kwargs={"normalize_images": False}).learn(1000)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from soc_envs.core import catch, pac_boy, pac_boy_soc
from soc_envs.core import pac_boy_maze as maze
from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.catch import CatchConfig
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.core.rng import BatchUniforms


class _CoreVecEnv(VecEnv):
    """The VecEnv plumbing; subclasses provide the core calls and the observation."""

    metadata = {"render_modes": []}

    def __init__(self, num_envs: int, observation_space: spaces.Space, action_space: spaces.Discrete) -> None:
        self.render_mode = None  # SB3 reads it; these batched views do not render
        super().__init__(check_int("num_envs", num_envs, minimum=1), observation_space, action_space)
        self._uniforms: BatchUniforms | None = None
        self._state: Any = None
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Start every game; seeds given by :meth:`seed` apply here (game i: seed + i)."""
        if self._uniforms is None or any(s is not None for s in self._seeds):
            generators = [seeding.np_random(s)[0] for s in self._seeds]
            self._uniforms = BatchUniforms(generators)
        self._reset_seeds()
        self._state = self._core_reset()
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        """Store ``actions`` (int[B] flat actions) for :meth:`step_wait`."""
        if self._state is None:
            raise ValueError("step() called before reset(); call reset() first")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be int[{self.num_envs}], got {actions.dtype} {actions.shape}")
        if actions.min() < 0 or actions.max() >= self.action_space.n:
            raise ValueError(f"actions must be in [0, {self.action_space.n})")
        self._actions = actions.astype(np.int64)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every game: (obs, rewards float32[B], dones bool[B], infos)."""
        outcome = self._core_step(self._actions)
        self._state = outcome.state
        done = outcome.terminated | outcome.truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done.any():
            final = self._observe()
            rows = np.nonzero(done)[0]
            for i in rows:
                infos[i]["terminal_observation"] = final[i]
                infos[i]["TimeLimit.truncated"] = bool(outcome.truncated[i])
            self._core_reset_rows(rows)
        return self._observe(), outcome.reward.astype(np.float32), done, infos

    def close(self) -> None:
        """Nothing to release."""

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The attribute of this (single, batched) object, once per selected game."""
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set the attribute on this object (it is shared by every game)."""
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        """Call a method of this object once per selected game."""
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No game is wrapped."""
        return [False] * len(self._get_indices(indices))


class CatchFlatVecEnv(_CoreVecEnv):
    """B flat Catch games: obs uint8[B, 1, N, N], actions int[B] in {0, 1, 2}, the flat reward.

    ``max_cycles`` truncates (None: never), as in every soc_envs view.
    """

    def __init__(self, num_envs: int, size: int = 24, max_cycles: int | None = None) -> None:
        max_steps = None if max_cycles is None else check_int("max_cycles", max_cycles, minimum=1)
        self.config = CatchConfig(size=size, max_steps=max_steps)
        obs = spaces.Box(0, 1, shape=(1, size, size), dtype=np.uint8)
        super().__init__(num_envs, obs, spaces.Discrete(catch.NUM_ACTIONS))

    def _core_reset(self) -> catch.CatchState:
        return catch.reset(self.config, self._uniforms)

    def _core_reset_rows(self, rows: np.ndarray) -> None:
        catch.reset_rows(self.config, self._state, self._uniforms, rows)

    def _core_step(self, actions: np.ndarray) -> catch.CatchStep:
        return catch.step(self.config, self._state, actions)

    def _observe(self) -> np.ndarray:
        return catch.screen(self.config, self._state)[:, None]


class PacBoyFlatVecEnv(_CoreVecEnv):
    """B flat Pac-Boy games: obs the image uint8[B, 4, 11, 11] or the features uint8[B, 17252].

    ``max_cycles`` truncates (the paper's 300), as in every soc_envs view; ``**config`` are
    the other :class:`~soc_envs.core.pac_boy.PacBoyConfig` fields.
    """

    def __init__(self, num_envs: int, obs_type: str = "image", max_cycles: int = 300, **config: Any) -> None:
        self.obs_type = check_choice("obs_type", obs_type, ("image", "features"))
        if "max_steps" in config:
            raise TypeError("the truncation of every soc_envs view is max_cycles= (max_steps is the core's name)")
        self.config = PacBoyConfig(max_steps=check_int("max_cycles", max_cycles, minimum=1), **config)
        if obs_type == "image":
            obs = spaces.Box(0, 1, shape=(4, maze.HEIGHT, maze.WIDTH), dtype=np.uint8)
        else:
            obs = spaces.Box(0, 1, shape=(pac_boy_soc.NUM_FEATURES,), dtype=np.uint8)
        super().__init__(num_envs, obs, spaces.Discrete(maze.NUM_ACTIONS))

    def _core_reset(self) -> pac_boy.PacBoyState:
        return pac_boy.reset(self.config, self._uniforms)

    def _core_reset_rows(self, rows: np.ndarray) -> None:
        pac_boy.reset_rows(self.config, self._state, self._uniforms, rows)

    def _core_step(self, actions: np.ndarray) -> pac_boy.PacBoyStep:
        return pac_boy.step(self.config, self._state, actions, self._uniforms)

    def _observe(self) -> np.ndarray:
        if self.obs_type == "image":
            return pac_boy.image(self._state)
        return pac_boy_soc.features(self._state)
