"""SB3 ``VecEnv`` flat views over the batched cores: B flat Catch or Pac-Boy games in one call.

Import this module only with stable-baselines3 installed (it imports SB3, hence torch);
``import soc_envs`` never does. Each game replays exactly the flat Gymnasium view
(``soc_envs/Catch-v0`` / ``soc_envs/PacBoy-v0``) seeded ``seed + i``, auto-resetting as
SB3 expects: a finished game's last observation is in its info's
``"terminal_observation"``, ``"TimeLimit.truncated"`` marks a truncation, and the returned
observation is already the first of the next episode.

These are SB3 adapters over the batched Gymnasium flat views of
:mod:`soc_envs.envs.flat_vector` (what ``gymnasium.make_vec`` returns; numba kernels when
installed): the stepping and the observations are theirs, the SB3 API (``seed``,
``step_async`` / ``step_wait``, float32 rewards, a list of infos) is this module's.

    from stable_baselines3 import DQN
    from soc_envs.integrations.sb3_vec import CatchFlatVecEnv
    venv = CatchFlatVecEnv(num_envs=8, size=24)
    venv.seed(0)
    DQN("CnnPolicy", venv, policy_kwargs={"normalize_images": False}).learn(1000)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from soc_envs.core._validate import check_choice, check_int
from soc_envs.core.pac_boy import PacBoyConfig
from soc_envs.envs.flat_vector import CatchFlatVectorEnv, PacBoyFlatVectorEnv


class _FlatVecEnv(VecEnv):
    """The SB3 API over a batched flat view (``vector_env``)."""

    metadata = {"render_modes": []}

    def __init__(self, vector_env: CatchFlatVectorEnv | PacBoyFlatVectorEnv) -> None:
        self.render_mode = None  # SB3 reads it; these batched views do not render
        self.vector_env = vector_env
        space = vector_env.single_observation_space
        super().__init__(vector_env.num_envs, space, vector_env.single_action_space)
        self._started = False
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Start every game; seeds given by :meth:`seed` apply here (game i: seed + i)."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None  # None: the streams go on
        obs, _ = self.vector_env.reset(seed=seeds)
        self._reset_seeds()
        self._started = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store ``actions`` (int[B] flat actions) for :meth:`step_wait`."""
        if not self._started:
            raise ValueError("step() called before reset(); call reset() first")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be int[{self.num_envs}], got {actions.dtype} {actions.shape}")
        if actions.min() < 0 or actions.max() >= self.action_space.n:
            raise ValueError(f"actions must be in [0, {self.action_space.n})")
        self._actions = actions.astype(np.int64)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        """Step every game: (obs, rewards float32[B], dones bool[B], infos)."""
        obs, rewards, terminated, truncated, vector_infos = self.vector_env.step(self._actions)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = vector_infos["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(truncated[i])
        return obs, rewards.astype(np.float32), done, infos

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


class CatchFlatVecEnv(_FlatVecEnv):
    """B flat Catch games: obs uint8[B, 1, N, N], actions int[B] in {0, 1, 2}, the flat reward.

    ``max_cycles`` truncates (None: never), as in every soc_envs view.

    Attributes:
        config: the games' :class:`~soc_envs.core.catch.CatchConfig`.
        vector_env: the :class:`~soc_envs.envs.flat_vector.CatchFlatVectorEnv` stepped.
    """

    def __init__(self, num_envs: int, size: int = 24, max_cycles: int | None = None) -> None:
        vector_env = CatchFlatVectorEnv(num_envs, size=size, max_cycles=max_cycles)
        self.config = vector_env.config
        super().__init__(vector_env)


class PacBoyFlatVecEnv(_FlatVecEnv):
    """B flat Pac-Boy games: obs the image uint8[B, 4, 11, 11] or the features uint8[B, 17252].

    ``max_cycles`` truncates (the paper's 300), as in every soc_envs view; ``**config`` are
    the other :class:`~soc_envs.core.pac_boy.PacBoyConfig` fields.

    Attributes:
        config: the games' :class:`~soc_envs.core.pac_boy.PacBoyConfig`.
        obs_type: ``"image"`` or ``"features"``.
        vector_env: the :class:`~soc_envs.envs.flat_vector.PacBoyFlatVectorEnv` stepped.
    """

    def __init__(self, num_envs: int, obs_type: str = "image", max_cycles: int = 300, **config: Any) -> None:
        self.obs_type = check_choice("obs_type", obs_type, ("image", "features"))
        if "max_steps" in config:
            raise TypeError("the truncation of every soc_envs view is max_cycles= (max_steps is the core's name)")
        # checked here, before num_envs, with PacBoyConfig's own errors for unknown fields
        self.config = PacBoyConfig(max_steps=check_int("max_cycles", max_cycles, minimum=1), **config)
        vector_env = PacBoyFlatVectorEnv(
            num_envs,
            obs_type=self.obs_type,
            fruit_probability=self.config.fruit_probability,
            fruit_reward=self.config.fruit_reward,
            ghost_reward=self.config.ghost_reward,
            max_cycles=self.config.max_steps,
        )
        super().__init__(vector_env)
